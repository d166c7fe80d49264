"""The "any shape" study's cell cache, staged run, cost estimate, targets table and script (tiny settings)."""

import itertools
import json
import math
import os
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from script_module import load_script

from rasec_opt.bench import EpisodeBatch
from rasec_opt.bench_task import Task, run_task
from rasec_opt.presets import Preset
from rasec_opt.problem import resolve_problem_path
from rasec_opt.solvers import solver_class
from rasec_opt.studies import cells, shapes_run
from rasec_opt.studies.cells import CellCache, missing, run_cells
from rasec_opt.studies.code_digest import code_digest, solver_digest, solver_files
from rasec_opt.studies.shapes_report import shapes_targets, shapes_text
from rasec_opt.studies.shapes_run import (
    ShapesRun,
    estimate_text,
    run_shapes,
    shapes_estimate,
    shapes_pilot,
)

ROOT = Path(__file__).resolve().parents[1]
TWO = (("paper_two_rings", "planar", False),)


def _batch(trials=2):
    b = EpisodeBatch(trials)
    key = b.add("paper_two_rings", "grid_exact", None, curves=False, max_step_mm=10.0, max_base_rotation_deg=5.0)
    return b, key


def test_the_cache_keeps_each_episode_and_runs_only_the_missing_seeds(tmp_path):
    cache = CellCache(tmp_path / "cells", "d1")
    b, key = _batch(1)
    first = run_cells(b, cache, seeds={key: 1})[key]
    assert [e["seed"] for e in first] == [0] and "region" not in first[0]
    assert missing(b, cache, {key: 2})[key] == [1]
    b2, key2 = _batch(2)  # the same cell with more seeds: seed 0 read back, seed 1 run
    assert cache.path(key2) == cache.path(key)
    both = run_cells(b2, cache)[key2]
    assert [e["seed"] for e in both] == [0, 1] and both[0] == first[0]
    # a line cut short by a stop mid-write is skipped, the others kept
    with cache.path(key).open("a") as f:
        f.write('{"seed": 7, "f1": 0.')
    assert sorted(cache.load(key)) == [0, 1]
    # other code (another digest): nothing reused
    assert missing(b2, CellCache(tmp_path / "cells", "d2"))[key2] == [0, 1]
    # other settings: another cell
    b3 = EpisodeBatch(2)
    k3 = b3.add("paper_two_rings", "grid_exact", None, curves=False, max_step_mm=10.0, max_base_rotation_deg=6.0)
    assert cache.path(k3) != cache.path(key) and missing(b3, cache)[k3] == [0, 1]


def _head(cache, key):
    return json.dumps({"cell": cells._cell_id(key), "digest": cache.digest_of(key)}) + "\n"


def _summary(seed, kw=None, **more):
    """An episode summary with every field a study keeps (as a worker's, slimmed)."""
    ep = {"seed": seed, "problem": "paper_two_rings", "solver": "grid_exact", "shape_class": None, "iterations": 3,
          "precision": 0.5, "recall": 0.5, "f1": 0.5, "travel_mm": 100.0, "rotation_deg": 10.0, "violations": 0,
          "budget_violations": 0, "fallbacks": 0, "total_travel_mm": None, "total_base_rotation_deg": 190.0,
          "max_step_mm": 10.0, "max_base_rotation_deg": 5.0, "robot": "planar", "step_ms": [1.0, 2.0],
          "step_travel_mm": [0.0, 1.0, 1.0], "episode_s": 0.1}
    assert set(ep) == set(cells.KEPT)
    return {**ep, **(kw or {}), **more}


_BAD = [{"seed": "0"}, {"seed": True}, {"seed": -1}, {"f1": "high"}, {"f1": None}, {"violations": 1.5},
        {"violations": [1]}, {"step_ms": [0.5, {"a": 1}]}, {"problem": 5}, {"__class__": "os.system"},
        {"episode_s": [1, 2]}]


@pytest.mark.parametrize("line", [json.dumps(_summary(3, bad)) for bad in _BAD] + [
    json.dumps({k: v for k, v in _summary(3).items() if k != "f1"}), "[0, 1]", "[" * 50_000 + "]" * 50_000,
    json.dumps(_summary(3, problem="x" * (cells.MAX_LINE_CHARS + 10))),
])
def test_a_cell_file_line_that_is_not_an_episode_is_skipped(tmp_path, line):
    cache = CellCache(tmp_path / "cells", "d")
    _, key = _batch(1)
    p = cache.path(key)
    p.parent.mkdir(parents=True)
    p.write_text(_head(cache, key) + line + "\n" + json.dumps(_summary(1, step_ms=[None, 2.0])) + "\n")
    got = cache.load(key)
    assert list(got) == [1] and math.isnan(got[1]["step_ms"][0])  # JSON's None for a NaN: NaN again
    assert {**got[1], "step_ms": [0.0, 2.0]} == _summary(1, step_ms=[0.0, 2.0])


def test_an_episode_told_after_a_line_cut_short_is_kept(tmp_path):
    cache = CellCache(tmp_path / "cells", "d")
    _, key = _batch(1)
    cache.append(key, _summary(0))
    with cache.path(key).open("a") as f:
        f.write('{"seed": 7, "f1": 0.')  # a stop mid-write
    cache.append(key, _summary(2))
    assert sorted(cache.load(key)) == [0, 2]


def test_a_cell_path_that_is_no_regular_file_is_never_read_or_written(tmp_path):
    cache = CellCache(tmp_path / "cells", "d")
    _, key = _batch(1)
    p = cache.path(key)
    p.parent.mkdir(parents=True)
    elsewhere = tmp_path / "elsewhere.jsonl"
    elsewhere.write_text(_head(cache, key) + '{"seed": 0, "f1": 1.0}\n')
    p.symlink_to(elsewhere)
    assert cache.load(key) == {}  # a link is not followed
    for target in (elsewhere, tmp_path / "missing", "/dev/null"):
        p.unlink()
        p.symlink_to(target)
        with pytest.raises(ValueError, match="study cell file"):
            cache.append(key, _summary(0))
    assert elsewhere.read_text().count("\n") == 2 and not (tmp_path / "missing").exists()
    p.unlink()
    os.link(elsewhere, p)  # a hard link: the same file under another name
    with pytest.raises(ValueError, match="hard link"):
        cache.append(key, _summary(0))
    p.unlink()
    p.write_text("precious\n")  # somebody else's file at the cell's name
    with pytest.raises(ValueError, match="header"):
        cache.append(key, _summary(0))
    assert p.read_text() == "precious\n" and elsewhere.read_text().count("\n") == 2
    p.unlink()
    p.mkdir()
    assert cache.load(key) == {}
    with pytest.raises(ValueError, match="study cell file"):
        cache.append(key, _summary(0))
    p.rmdir()
    os.mkfifo(p)
    assert cache.load(key) == {}  # not opened for reading as a file: no hang
    with pytest.raises(ValueError, match="study cell file"):
        cache.append(key, _summary(0))


def test_a_deadline_stops_the_sweep_and_keeps_what_finished(tmp_path, monkeypatch):
    clock = itertools.count(0.0)
    monkeypatch.setattr(cells, "time", SimpleNamespace(time=lambda: next(clock)))
    cache = CellCache(tmp_path / "cells", "d")
    b, key = _batch(2)
    got = run_cells(b, cache, deadline=0.5)  # the clock reads 0 before the sweep, 1 when the first episode ends
    assert [e["seed"] for e in got[key]] == [0] and missing(b, cache)[key] == [1]


def _fake_run_tasks(clock):
    """run_tasks without episodes: each task 'takes' one tick of ``clock`` and gives a small summary."""
    def run(tasks, jobs=1, progress=None):
        for t in tasks:
            clock["t"] += 1.0
            progress({**_summary(t.seed, solver=t.preset.name), "index": t.index})
        return [], "fake"
    return run


def test_every_cell_advances_in_step(tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(cells, "run_tasks", _fake_run_tasks({"t": 0.0}))
    b = EpisodeBatch(2)
    a = b.add("paper_two_rings", "grid_exact", None, trials=2)
    c = b.add("paper_two_rings", "route", None, trials=4)
    run_cells(b, None, progress=lambda ep: seen.append((ep["solver"], ep["seed"])))
    # by the share of each cell's seeds done, ties in cell order
    assert seen == [("grid_exact", 0), ("route", 0), ("route", 1), ("grid_exact", 1), ("route", 2), ("route", 3)]
    assert a != c


def test_a_partial_run_makes_the_tables_of_what_finished(tmp_path, monkeypatch):
    clock = {"t": 0.0}
    fake = SimpleNamespace(time=lambda: clock["t"])
    monkeypatch.setattr(cells, "run_tasks", _fake_run_tasks(clock))
    monkeypatch.setattr(cells, "time", fake)
    monkeypatch.setattr(shapes_run, "time", fake)
    run = ShapesRun(trials=1, solvers=("grid_exact",), families=TWO[:1], noise_solvers=(), free_solvers=("grid_exact",))
    cache = CellCache(tmp_path / "cells", "d")
    # RASEC's one episode ends at 1, the first of stage 2's two at 2: past the deadline (1.5)
    rows, info = run_shapes(run, cache, log=lambda s: None, stop_after_s=1.5, partial=True)
    assert info["episodes_left"] == 1 and info["episodes_run"] == 2
    assert {(r["solver"], r["condition"]) for r in rows} == {("rasec", "rasec"), ("grid_exact", "free")}
    rows, info = run_shapes(run, cache, log=lambda s: None)  # resumed: the one left
    assert info["episodes_run"] == 1 and {r["condition"] for r in rows} == {"rasec", "free", "limits"}


def test_the_code_digest_follows_the_library_not_the_studies(tmp_path):
    for d in ("rasec_opt/studies", "problems", "solvers"):
        (tmp_path / d).mkdir(parents=True)
    (tmp_path / "rasec_opt/gp.py").write_text("a = 1\n")
    d0 = code_digest(tmp_path)
    (tmp_path / "rasec_opt/studies/shapes.py").write_text("b = 2\n")
    assert code_digest(tmp_path) == d0
    (tmp_path / "problems/x.toml").write_text("[problem]\n")
    d1 = code_digest(tmp_path)
    (tmp_path / "rasec_opt/gp.py").write_text("a = 2\n")
    assert len({d0, d1, code_digest(tmp_path)}) == 3


def test_a_solvers_digest_follows_the_imports_of_the_task_and_the_solver(tmp_path):
    lib = tmp_path / "rasec_opt"
    for d in ("solvers", "regions", "studies", "robots"):
        (lib / d).mkdir(parents=True)
        (lib / d / "__init__.py").write_text("")
    (lib / "__init__.py").write_text("")
    (lib / "bench_task.py").write_text("from .planner import plan\nfrom . import robots\n")
    (lib / "planner.py").write_text("from typing import TYPE_CHECKING\nfrom .solvers import base\n"
                                    "if TYPE_CHECKING:\n    from .regions import r\n")
    (lib / "plots.py").write_text("from .regions import r\n")
    (lib / "robots/__init__.py").write_text("import importlib\nimportlib.import_module('.x', __name__)\n")
    (lib / "robots/x.py").write_text("")
    (lib / "solvers/__init__.py").write_text("import importlib\nimportlib.import_module('.c', __name__)\n")
    (lib / "solvers/base.py").write_text("")
    (lib / "solvers/a.py").write_text("def f():\n    from .b import g\n    from ..regions.q import h\n")
    (lib / "solvers/b.py").write_text("")
    (lib / "solvers/c.py").write_text("")
    (lib / "regions/q.py").write_text("")
    (lib / "regions/r.py").write_text("")
    (lib / "studies/shapes.py").write_text("")
    got = {p.relative_to(tmp_path).as_posix() for p in solver_files("rasec_opt.solvers.a", tmp_path)}
    assert got == {"rasec_opt/__init__.py", "rasec_opt/bench_task.py", "rasec_opt/planner.py",
                   "rasec_opt/robots/__init__.py", "rasec_opt/robots/x.py", "rasec_opt/solvers/__init__.py",
                   "rasec_opt/solvers/base.py", "rasec_opt/solvers/a.py", "rasec_opt/solvers/b.py",
                   "rasec_opt/regions/__init__.py", "rasec_opt/regions/q.py"}
    # in the library itself: route's modules do not count for RASEC, the planner counts for both, the plots for none
    rasec = {p.name for p in solver_files("rasec_opt.solvers.scoring")}
    route = {p.name for p in solver_files("rasec_opt.solvers.route")}
    assert "route.py" in route and "route.py" not in rasec and "planner.py" in rasec & route
    assert "plots.py" not in rasec | route
    assert solver_digest("rasec") != solver_digest("route")


LIMITS = {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0, "total_travel_mm": 300.0, "total_base_rotation_deg": 90.0}


@pytest.mark.parametrize("solver,problem,over", [
    ("rasec", "random_shapes", {"max_step_mm": 10.0}),
    ("grid_exact", "oval", {**LIMITS, "robot": "ur5", "max_base_rotation_deg": 0.5, "total_base_rotation_deg": 9.0}),
    ("route", "random_rings", LIMITS),
    ("multistep", "paper_two_rings", LIMITS),
    ("casadi_joint", "c_groove", LIMITS),
])
def test_every_module_an_episode_calls_into_is_in_its_solvers_digest(solver, problem, over):
    ran: set[str] = set()

    def prof(frame, event, arg):
        if event == "call":
            ran.add(frame.f_code.co_filename)

    task = Task(str(resolve_problem_path(problem)), Preset(name=solver, solver=solver, options={}, problem=over,
                                                           source="<test>"), 1, 6, 0, False)
    sys.setprofile(prof)
    try:
        run_task(task)
    finally:
        sys.setprofile(None)
    lib = ROOT / "rasec_opt"
    called = {Path(f).resolve() for f in ran if f.startswith(str(lib))}
    counted = set(solver_files(solver_class(solver).__module__))
    assert len(called) > 20 and not sorted(str(f.relative_to(ROOT)) for f in called - counted)


def test_a_run_whose_code_changed_makes_no_table(tmp_path):
    run = ShapesRun(trials=1, solvers=("grid_exact",), families=TWO, noise_solvers=(), free_solvers=())
    rows, info = run_shapes(run, CellCache(tmp_path / "cells", lambda s: "the code at the start"), log=lambda s: None)
    assert rows is None and info["code_changed"] == ["rasec", "grid_exact"]


def test_a_tiny_run_estimates_runs_and_resumes(tmp_path):
    run = ShapesRun(trials=1, solvers=("grid_exact",), families=TWO, noise_solvers=())
    cache = CellCache(tmp_path / "cells", "d")
    rows, info = run_shapes(run, cache, log=lambda s: None, stop_after_s=1e-9)
    assert rows is None and info["episodes_left"] == 1 and info["episodes_run"] == 0  # RASEC's one, not run
    est = {(r["solver"], r["condition"]): r for r in shapes_estimate(run, cache) if r["robot"] == "planar"}
    # one seed: RASEC (clean only: no solver has the noise variant), grid_exact free and under limits
    assert {k: r["episodes"] for k, r in est.items()} == {("rasec", "rasec"): 1, ("grid_exact", "free"): 1,
                                                          ("grid_exact", "limits"): 1}
    assert "not measured yet" in "\n".join(estimate_text(list(est.values()), 1))
    shapes_pilot(run, cache, log=lambda s: None)
    est = shapes_estimate(run, cache)
    assert sum(r["episodes"] for r in est) == 0 and all(r["s_per_episode"] > 0 for r in est)
    rows, info = run_shapes(run, cache, log=lambda s: None)
    assert info["episodes_run"] == 0 and info["episodes_reused"] == 3  # the pilot's episodes are the run's
    lim = next(r for r in rows if r["condition"] == "limits")
    ra = next(r for r in rows if r["solver"] == "rasec")
    assert lim["total_travel_mm"] == ra["travel_mm"] and lim["violations"] == lim["budget_violations"] == 0
    fresh, info2 = run_shapes(run, None, log=lambda s: None)  # no cache: the same rows, every episode run
    assert info2["episodes_run"] == 3 and [r["f1_trials"] for r in fresh] == [r["f1_trials"] for r in rows]


def _rows():
    """Two rings: route 0.99 (met), lattice 0.90; random_shapes per class; noise, freedom."""
    def row(fam, solver, cond, f1, variant="clean", cls=None, viol=0):
        return {"problem": fam, "robot": "planar", "variant": variant, "solver": solver, "condition": cond,
                "shape_class": cls, "trials": 2, "f1": f1, "f1_se": 0.01, "f1_trials": [f1 - 0.01, f1 + 0.01],
                "seeds": [0, 1], "travel_mm": 400.0, "rotation_deg": 180.0, "violations": viol,
                "budget_violations": 0, "reprobes_in_place": 0, "step_ms_median": 1.0,
                "total_travel_mm": 400.0, "total_base_rotation_deg": 180.0}
    rows = [row("paper_two_rings", "rasec", "rasec", 0.85, viol=40)]
    for s, f in (("route", 0.99), ("lattice", 0.90)):
        rows += [row("paper_two_rings", s, "limits", f), row("paper_two_rings", s, "limits", f - 0.03, "noise"),
                 row("paper_two_rings", s, "free", f + (0.0 if s == "route" else -0.05))]
    rows += [row("random_shapes", "rasec", "rasec", 0.70), row("random_shapes", "route", "limits", 0.80),
             row("random_shapes", "lattice", "limits", 0.70)]
    for c, ra, rt in (("disc", 0.80, 0.86), ("arc", 0.60, 0.64)):
        rows += [row("random_shapes", "rasec", "rasec", ra, cls=c), row("random_shapes", "route", "limits", rt, cls=c),
                 row("random_shapes", "lattice", "limits", 0.5, cls=c)]
    return rows


def test_the_targets_table_says_measured_and_met_per_solver():
    T = {(t["target"], t["solver"]): t for t in shapes_targets(_rows())}
    assert T[("two rings ≥ 0.98", "route")]["met"] is True and T[("two rings ≥ 0.98", "lattice")]["met"] is False
    assert T[("two rings ≥ 0.98", "rasec")]["measured"] == "0.850"
    assert T[("oval ≥ 0.95", "route")]["met"] is None  # not run
    assert T[("every shape class ≥ RASEC + 0.05", "route")]["measured"] == "1/2 classes"  # disc yes, arc no
    assert T[("σ = 0.1 costs ≤ 0.02", "route")]["met"] is False  # −0.03
    assert T[("freedom check on every family", "lattice")]["measured"] == "0/1 families"
    assert T[("zero step or budget violations", "route")]["met"] is True  # RASEC's 40 do not count
    text = "\n".join(shapes_text(_rows(), 2))
    assert "| two rings ≥ 0.98 | 0.850 | 0.990 ✓ | 0.900 ✗ |" in text
    assert "| disc | 2 | 0.800 | 0.850 | 0.860 ✓ | 0.500 ✗ |" in text
    assert "| classes at the bar | | | | 1/2 | 0/2 |" in text
    assert "**a small run**" in text


def _script():
    return load_script("benchmarks/any_shape.py")


def test_the_scripts_free_trials_are_all_or_per_solver(capsys):
    mod = _script()
    assert mod._args(["--free-trials", "3"]).free_trials == 3
    assert mod._args(["--free-trials", "multistep=2", "route=1"]).free_trials == (("multistep", 2), ("route", 1))
    for bad in (["nope=2"], ["multistep=11"], ["0"], ["2", "route=1"]):
        with pytest.raises(SystemExit) as e:
            mod._args(["--free-trials", *bad])
        assert e.value.code == 2
    assert "--free-trials: expected N or SOLVER=N" in capsys.readouterr().err


def test_the_script_writes_its_tables_and_resumes(tmp_path, capsys):
    mod = _script()
    argv = ["--trials", "1", "--families", "paper_two_rings", "--solvers", "grid_exact", "--free-solvers",
            "--noise-solvers", "--no-pilot", "--out", str(tmp_path / "s")]
    mod.main(argv)
    out = json.loads((tmp_path / "s.json").read_text())
    assert {r["robot"] for r in out["rows"]} == {"planar", "ur5"} and out["episodes_run"] == 4
    assert "| two rings ≥ 0.98 |" in (tmp_path / "s.md").read_text()
    mod.main(argv)
    assert json.loads((tmp_path / "s.json").read_text())["episodes_run"] == 0
    assert "Estimate: 0 episodes" in capsys.readouterr().out
