import csv
import json

import pytest

from rasec_opt.bench import ROW_KEYS, TIMING_KEYS, Task, run_bench, task_problem
from rasec_opt.cli import main
from rasec_opt.presets import PresetError, default_presets, load_preset, preset_paths
from rasec_opt.problem import load_problem

REQUIRED_ROW_KEYS = {"problem", "solver", "trials", "precision_mean", "recall_mean", "f1_mean", "f1_std",
                     "travel_mm_mean", "rotation_deg_mean", "violations", "step_ms_median", "fallbacks"}
EPISODE_TIMINGS = ("step_ms", "episode_s")


def _numbers(res):
    """Everything that must not depend on how the sweep ran (timings left out)."""
    rows = [{k: v for k, v in r.items() if k not in TIMING_KEYS} for r in res.rows]
    eps = [{k: v for k, v in e.items() if k not in EPISODE_TIMINGS} for e in res.episodes]
    return rows, eps


@pytest.fixture(scope="module")
def tiny_serial():
    return run_bench(["paper_two_rings"], ["rasec", "grid_exact_hybrid"], trials=2, iterations=8, jobs=1)


# ------------------------------------------------------------------ presets
def test_every_shipped_preset_loads_and_default_set_is_ordered():
    names = [p.stem for p in preset_paths()]
    for n in ("rasec", "ras", "random", "unc", "evr", "ei", "ils-ucb", "lse", "grid_exact", "grid_exact_hybrid"):
        assert n in names
    pre = {p.name: p for p in default_presets(include_slow=True)}
    assert pre["grid_exact"].options == {"theta": 0.5, "K_d": 0.0, "K_beta": 0.0}
    assert pre["grid_exact_hybrid"].options["K_d"] == 0.1 and pre["grid_exact_hybrid"].options["K_beta"] == 0.1
    assert pre["grid_exact"].problem == {"max_step_mm": 10.0, "max_base_rotation_deg": 5.0}
    assert [p.name for p in default_presets()][:2] == ["rasec", "ras"]
    p = pre["grid_exact"].apply(load_problem("paper_two_rings"))
    assert p.constraints.max_step_mm == 10.0 and p.constraints.max_base_rotation_deg == 5.0


@pytest.mark.parametrize(
    "text, key",
    [
        ('solver = "rasec"\ncolour = 1\n', "colour"),
        ('solver = "no_such_solver"\n', "solver"),
        ('solver = 3\n', "solver"),
        ('description = "x"\n', "solver"),
        ('solver = "rasec"\nslow = "yes"\n', "slow"),
        ('solver = "rasec"\n[options]\ngamma = 1.0\n', "gamma"),
        ('solver = "rasec"\n[options]\ntheta = 2.0\n', "options.theta"),
        ('solver = "rasec"\n[problem]\nmax_step_mm = -1\n', "problem.max_step_mm"),
        ('solver = "rasec"\n[problem]\nmax_base_rotation_deg = "a"\n', "problem.max_base_rotation_deg"),
        ('solver = "rasec"\n[problem]\nrobot = "kuka"\n', "problem.robot"),
        ('solver = "rasec"\n[problem]\nlimits = 3\n', "problem.limits"),
        ('solver = "rasec"\n[problem]\nkernel = "Matern"\n', "kernel"),
        ('solver = "rasec"\n[problem]\nkernel = "SE"\nkernel_params = { l1_mm = 3 }\n', "l1_mm"),
        ('solver = "rasec"\norder = 1.5\n', "order"),
        ('solver = "rasec"\n[options\n', "not valid TOML"),
    ],
)
def test_preset_errors_name_file_and_key(tmp_path, text, key):
    path = tmp_path / "bad_preset.toml"
    path.write_text(text)
    with pytest.raises(PresetError) as e:
        load_preset(path)
    msg = str(e.value)
    assert str(path) in msg and key in msg


def test_preset_that_cannot_apply_names_the_preset(tmp_path):
    path = tmp_path / "tight.toml"
    path.write_text('solver = "grid_exact"\n[problem]\nmax_step_mm = 0.5\n')
    pre = load_preset(path)
    with pytest.raises(PresetError, match="tight.toml.*max_step_mm"):
        run_bench(["paper_two_rings"], [pre], trials=1, iterations=2)


def test_unknown_preset_name_lists_known(capsys):
    assert main(["bench", "paper_two_rings", "--solver", "nope", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "nope" in err and "rasec" in err and len(err.splitlines()) == 1


# ------------------------------------------------------------ execution
def test_violations_against_the_reference_do_not_depend_on_the_presets_own_limits():
    """RASEC with its preset's M, N and without any: its own-limit count differs (none: 0),
    the count against the reference M = 10 mm, N = 5 deg is the same, as is the episode."""
    from dataclasses import replace

    from rasec_opt.bench import run_task

    rasec = load_preset("rasec")
    bare = replace(rasec, name="rasec", problem={})
    a, b = (run_task(Task("paper_two_rings", pr, 0, 20)) for pr in (rasec, bare))
    assert a["travel_curve_mm"] == b["travel_curve_mm"]
    assert a["max_step_mm"] == 10.0 and b["max_step_mm"] is None and b["violations"] == 0
    assert a["reference_violations"] == b["reference_violations"] == a["violations"] > 0
    ur5 = run_task(Task("paper_two_rings", load_preset("grid_exact_ur5"), 0, 8))
    assert ur5["robot"] == "ur5" and ur5["max_base_rotation_deg"] == 0.5 and ur5["reference_violations"] == 0


def test_sweep_is_paired_and_seeded(tiny_serial):
    rows, eps = _numbers(tiny_serial)
    assert [(r["problem"], r["solver"]) for r in rows] == [("paper_two_rings", "rasec"),
                                                           ("paper_two_rings", "grid_exact_hybrid")]
    assert all(r["trials"] == 2 and r["iterations"] == 8 for r in rows)
    # the hybrid preset obeys its hard limits; the penalty form is only checked against them
    assert rows[1]["violations"] == 0.0
    # paired seeds: the first probe (the start point) is the same for both presets
    starts = {(e["seed"], tuple(e["start_mm"])) for e in eps}
    assert len(starts) == 2 and len({s for _, s in starts}) == 2
    again = run_bench(["paper_two_rings"], ["rasec", "grid_exact_hybrid"], trials=2, iterations=8)
    assert _numbers(again) == (rows, eps)


def test_jobs_2_equals_jobs_1(tiny_serial):
    par = run_bench(["paper_two_rings"], ["rasec", "grid_exact_hybrid"], trials=2, iterations=8, jobs=2)
    assert "2 processes" in par.machine["execution"]
    assert _numbers(par) == _numbers(tiny_serial)


def test_dask_equals_jobs_1(tiny_serial):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed (extra 'dask')")
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=2,
                                  dashboard_address=None) as cluster:
        res = run_bench(["paper_two_rings"], ["rasec", "grid_exact_hybrid"], trials=2, iterations=8,
                        dask=cluster.scheduler_address)
    assert res.machine["execution"].startswith("dask")
    assert _numbers(res) == _numbers(tiny_serial)


def test_the_map_figure_draws_the_sweeps_own_episodes_in_worker_processes_alike(tiny_serial, tmp_path, monkeypatch):
    from rasec_opt import bench

    maps = tiny_serial.maps
    assert [(m.solver, m.seed, m.n_probes) for m in maps] == [("rasec", 0, 8), ("grid_exact_hybrid", 0, 8)]
    assert all("map_view" not in e for e in tiny_serial.episodes)
    again = bench.map_results("paper_two_rings", tiny_serial.presets, seed=0, iterations=8)
    for m, r in zip(maps, again):  # what the figure would have run: the same episodes
        assert (m.probes == r.probes).all() and (m.estimate.mu == r.estimate.mu).all() and m.final == r.final
    monkeypatch.setattr(bench, "map_results", lambda *a, **k: pytest.fail("the map episodes were run again"))
    one = bench.write_figures(tiny_serial, tmp_path / "one", presets=tiny_serial.presets)
    tiny_serial.jobs = 2
    try:
        two = bench.write_figures(tiny_serial, tmp_path / "two", presets=tiny_serial.presets)
    finally:
        tiny_serial.jobs = 1
    assert [f.name for f in one] == [f.name for f in two] == ["curves_paper_two_rings.png", "maps_paper_two_rings.png",
                                                              "pareto.png"]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(one, two))


def test_random_layout_problem_draws_one_layout_per_trial(tmp_path):
    path = tmp_path / "rnd.toml"
    path.write_text('name = "rnd"\nn_probes = 5\n[phantom]\nrandom = { count = [2, 3] }\n')
    pre = load_preset("rasec")
    a, b = (task_problem(Task(str(path), pre, s)) for s in (0, 1))
    assert a.name == "rnd[0]" and b.name == "rnd[1]"
    assert (a.truth_mask != b.truth_mask).any()
    res = run_bench([path], [pre], trials=2)
    assert res.rows[0]["problem"] == "rnd" and res.rows[0]["trials"] == 2


# ------------------------------------------------------------------ CLI
def test_bench_cli_writes_files_with_schema(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["bench", "paper_two_rings", "phantom_a", "--solver", "rasec", "ras", "--trials", "2",
                 "--iterations", "6", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "rasec" in text and "F1" in text and "±" in text
    rows = json.loads((out / "results.json").read_text())
    assert isinstance(rows, list) and len(rows) == 4
    for r in rows:
        assert REQUIRED_ROW_KEYS <= set(r)
        assert 0.0 <= r["f1_mean"] <= 1.0 and r["trials"] == 2
    with (out / "results.csv").open() as fh:
        csv_rows = list(csv.DictReader(fh))
    assert list(csv_rows[0]) == list(ROW_KEYS) and len(csv_rows) == 4
    assert float(csv_rows[0]["f1_mean"]) == pytest.approx(rows[0]["f1_mean"])
    md = (out / "results.md").read_text()
    assert md.startswith("| problem | solver |") and md.count("\n| paper_two_rings |") == 2
    machine = json.loads((out / "machine.json").read_text())
    assert {"host", "cpu", "cores", "python", "numpy", "seconds", "execution"} <= set(machine)
    for name in ("curves_paper_two_rings", "curves_phantom_a", "maps_paper_two_rings"):
        assert 1000 < (out / (name + ".png")).stat().st_size < 500_000
        assert not (out / (name + ".svg")).exists()  # PNG only: an SVG map is megabytes



def test_plot_kernels_cli(tmp_path, capsys):
    assert main(["plot", "kernels", "--out", str(tmp_path)]) == 0
    assert 1000 < (tmp_path / "kernels.png").stat().st_size < 300_000


def test_plot_needs_problem(capsys):
    assert main(["plot", "curves"]) == 2
    assert "PROBLEM" in capsys.readouterr().err


def test_two_problems_or_presets_of_one_name_are_refused(tmp_path):
    """Rows are keyed by name: two problem files named "same" (or two presets x.toml from two
    folders, random and grid_exact) came out as one row of 2 trials mixing both, and a problem
    given twice counted each trial twice."""
    from rasec_opt.presets import PresetError
    from rasec_opt.problem import ProblemError

    body = 'name = "same"\nn_probes = 2\n[phantom]\nregions = [{ shape = "rect", center_mm = [0, 0], size_mm = [%s] }]\n'
    (tmp_path / "a.toml").write_text(body % "10, 4")
    (tmp_path / "b.toml").write_text(body % "20, 8")
    with pytest.raises(ProblemError, match=r"b.toml: problem 'same' has the name of .*a.toml"):
        run_bench([tmp_path / "a.toml", tmp_path / "b.toml"], ["random"], trials=1)
    with pytest.raises(ProblemError, match="problem 'paper_two_rings' is given twice"):
        run_bench(["paper_two_rings", "paper_two_rings"], ["random"], trials=1)
    for d, solver in (("p", "random"), ("q", "grid_exact")):
        (tmp_path / d).mkdir()
        (tmp_path / d / "x.toml").write_text(f'solver = "{solver}"\n')
    with pytest.raises(PresetError, match=r"q/x.toml: preset 'x' has the name of .*p/x.toml"):
        run_bench(["paper_two_rings"], [str(tmp_path / "p" / "x.toml"), str(tmp_path / "q" / "x.toml")], trials=1)
