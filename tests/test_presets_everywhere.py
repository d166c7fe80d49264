"""A preset means the same thing in Planner, `run` and `bench`; the listings show every file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cli_invoke import invoke

from rasec_opt import Limits, Planner, PlannerError, load_problem
from rasec_opt.bench import run_bench
from rasec_opt.datafiles import use_dirs
from rasec_opt.presets import PresetError, load_preset, preset_paths
from rasec_opt.problem import problem_paths
from rasec_opt.solvers import make_solver


@pytest.mark.parametrize("name", ["grid_exact_hybrid", "lattice_energy", "casadi_joint"])
def test_planner_preset_is_the_presets_solver_options_and_overrides(name):
    base = load_problem("paper_two_rings")
    pr = load_preset(name)
    p = Planner(base, preset=name)
    want = pr.apply(base)
    # solver_options holds every option of the solver: the preset's, and the defaults of the rest
    assert (p.solver_name, p.preset) == (pr.solver, name)
    assert p.solver_options == make_solver(pr.solver, **pr.options).options()
    assert pr.options.items() <= p.solver_options.items()
    for section in ("constraints", "robot_config", "model"):
        assert getattr(p.problem, section) == getattr(want, section), section
    # a keyword option replaces the preset's option of that name, the others stay
    key = next(iter(pr.options), None)
    if key is not None:
        q = Planner(base, preset=pr, **{key: pr.options[key]})
        assert q.solver_options == p.solver_options


def test_limits_given_to_the_planner_replace_the_presets():
    """The planner guide's advice for a robot of one's own: a preset's limits replace the problem's,
    and limits= (applied after the preset) put the robot's own back."""
    ws = {"workspace": {"size_mm": [20, 20], "spacing_mm": 2.0}, "model": {"level": "adaptive"},
          "robot": {"model": "planar", "start_mm": [0, 0]}, "constraints": {"max_base_rotation_deg": 0.5}}
    assert Planner(ws, preset="route").problem.constraints == Limits(10.0, 5.0, 400.0, 190.0)
    own = Planner(ws, preset="route", limits={"max_base_rotation_deg": 0.5}).problem.constraints
    assert own == Limits(10.0, 0.5, 400.0, 190.0)


def test_planner_preset_runs_the_same_probes_as_the_solver_by_hand():
    base = load_problem("paper_two_rings")
    pr = load_preset("grid_exact_hybrid")
    a = Planner(base, preset="grid_exact_hybrid", seed=3)
    b = Planner(pr.apply(base), pr.solver, seed=3, **pr.options)
    for _ in range(6):
        pa, pb = a.ask(), b.ask()
        assert np.array_equal(pa.point_mm, pb.point_mm)
        a.tell(pa.point_mm, 0.3)
        b.tell(pb.point_mm, 0.3)


def test_planner_refuses_solver_and_preset_together_and_unknown_presets():
    with pytest.raises(PlannerError, match="solver, preset: give one of them"):
        Planner("paper_two_rings", "rasec", preset="lattice")
    with pytest.raises(PresetError, match="nope: no such solver preset"):
        Planner("paper_two_rings", preset="nope")


@pytest.mark.parametrize("preset", ["grid_exact", "bands_energy"])
def test_run_preset_gives_the_bench_numbers(preset, tmp_path, capsys):
    out = tmp_path / "run.json"
    code, _, err = invoke(["run", "paper_two_rings", "--preset", preset, "--probes", "12", "--seed", "1",
                           "--json", str(out)], capsys)
    assert code == 0, err
    got = json.loads(out.read_text())
    (row,) = [e for e in run_bench(["paper_two_rings"], [preset], trials=2, iterations=12).episodes if e["seed"] == 1]
    assert got["solver"] == load_preset(preset).solver
    for key in ("f1", "precision", "recall", "travel_mm", "rotation_deg"):
        assert got[key] == pytest.approx(row[key], abs=1e-12), key
    assert got["max_step_mm"] == load_preset(preset).problem.get("max_step_mm")


def test_run_flags_override_the_preset(tmp_path, capsys):
    out = tmp_path / "run.json"
    code, _, err = invoke(["run", "paper_two_rings", "--preset", "grid_exact", "--max-step-mm", "4", "--probes", "8",
                           "-o", "theta=0.2", "--json", str(out)], capsys)
    assert code == 0, err
    got = json.loads(out.read_text())
    assert got["max_step_mm"] == 4.0 and got["solver_options"]["theta"] == 0.2
    assert max(np.hypot(*np.diff(np.array(got["probes"])[:, :2], axis=0).T)) <= 4.0 + 1e-9


@pytest.mark.parametrize("argv, text", [
    (["run", "paper_two_rings", "--preset", "nope"], "nope: no such solver preset (known presets: "),
    (["run", "paper_two_rings", "--preset", "lattice", "--solver", "rasec"], "--solver, --preset: give one of them"),
    (["run", "paper_two_rings", "--solver", "nope"], "argument --solver: invalid choice: 'nope'"),
    (["problems", "--problems-dir", "/no/such/folder"], "--problems-dir: expected a folder of .toml files"),
    (["presets", "--presets-dir", "/no/such/folder"], "--presets-dir: expected a folder of .toml files"),
])
def test_preset_and_folder_mistakes_are_one_line_exit_2(argv, text, capsys):
    code, _, err = invoke(argv, capsys)
    assert code == 2 and len(err.splitlines()) == 1 and text in err, err


@pytest.mark.parametrize("kind, paths", [("problems", problem_paths), ("presets", preset_paths)])
def test_listings_show_every_file_with_its_description(kind, paths, capsys):
    code, out, err = invoke([kind, "--json"], capsys)
    assert code == 0, err
    rows = json.loads(out)
    assert [r["name"] for r in rows] == [p.stem for p in paths()]
    import tomllib

    for r in rows:
        desc = tomllib.loads(Path(r["path"]).read_text(encoding="utf-8")).get("description", "")
        assert r["description"] == desc
    code, out, _ = invoke([kind], capsys)
    assert code == 0 and all(r["name"] in out for r in rows)


def test_a_users_folder_comes_first_and_adds_names(tmp_path, capsys, monkeypatch):
    mine = tmp_path / "problems"
    mine.mkdir()
    text = next(p for p in problem_paths() if p.stem == "paper_two_rings").read_text()  # self-contained (no image)
    (mine / "paper_two_rings.toml").write_text(text.replace("n_probes = 60", "n_probes = 7")
                                               if "n_probes = 60" in text else "n_probes = 7\n" + text)
    (mine / "extra.toml").write_text(text)
    with use_dirs(problems=[mine]):
        assert load_problem("paper_two_rings").n_probes == 7
        assert load_problem("extra").source == str(mine / "extra.toml")
    assert load_problem("paper_two_rings").n_probes == 60  # the folder is gone with the block
    monkeypatch.setenv("RASEC_OPT_PATH", str(tmp_path))
    code, out, err = invoke(["problems", "--json"], capsys)
    assert code == 0, err
    rows = {r["name"]: r["path"] for r in json.loads(out)}
    assert rows["paper_two_rings"] == str(mine / "paper_two_rings.toml") and "extra" in rows
    # estimate finds a problem by name in the same folders (--problems-dir, as run and bench do)
    monkeypatch.delenv("RASEC_OPT_PATH")
    readings = tmp_path / "r.csv"
    readings.write_text("x_mm,y_mm,value\n0,12,1.0\n0,0,0.0\n")
    code, out, err = invoke(["estimate", str(readings), "--problem", "extra", "--problems-dir", str(mine)], capsys)
    assert code == 0 and "F1" in out, err
    code, _, err = invoke(["estimate", str(readings), "--problem", "extra"], capsys)
    assert code == 2 and "extra" in err
