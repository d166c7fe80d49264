"""Every cost bounded before it is paid, and the hostile inputs that were tracebacks: one line,
exit code 2, before any large allocation."""

from __future__ import annotations

import json
import struct
import tracemalloc
import zlib

import numpy as np
import pytest
from numpy.lib import format as npy

from rasec_opt.cli import main
from rasec_opt.images import ImageError, load_image


def invoke(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own errors
        code = e.code
    err = capsys.readouterr().err.strip()
    return code, err


def _one_line(code, err, text):
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert text in err, err


# ------------------------------------------------------------------ image files
def test_npz_renamed_npy_is_one_line(tmp_path):
    np.savez(tmp_path / "a.npz", t=np.zeros((4, 4)))
    (tmp_path / "a.npz").rename(tmp_path / "a.npy")
    with pytest.raises(ImageError, match=r"a\.npy: not a readable \.npy array"):
        load_image(tmp_path / "a.npy", "phantom.image")


def test_npy_header_shape_is_checked_whole_before_any_pixel_is_read(tmp_path):
    # (2, 2, 5e6) float64: 160 MB on disk (sparse here); the first two dimensions alone look tiny
    path = tmp_path / "deep.npy"
    with path.open("wb") as fh:
        npy.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (2, 2, 5_000_000)})
        fh.truncate(fh.tell() + 8 * 2 * 2 * 5_000_000)
    tracemalloc.start()
    try:
        with pytest.raises(ImageError, match=r"shape \(2, 2, 5000000\)"):
            load_image(path, "phantom.image")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000  # refused from the header: nothing of the 160 MB was read


def test_npy_header_product_over_the_pixel_cap_is_refused(tmp_path):
    path = tmp_path / "wide.npy"
    with path.open("wb") as fh:
        npy.write_array_header_1_0(fh, {"descr": "<f4", "fortran_order": False, "shape": (5000, 4000, 1)})
    with pytest.raises(ImageError, match="expected at most"):
        load_image(path, "phantom.image")


def _png_with_chunk(path, kind: bytes, data: bytes):
    from PIL import Image

    Image.fromarray(np.full((40, 40), 128, dtype=np.uint8), "L").save(path)
    raw = path.read_bytes()
    chunk = struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    path.write_bytes(raw[:33] + chunk + raw[33:])  # after the 8-byte signature and the IHDR chunk


@pytest.mark.parametrize("kind", [b"pHYs", b"gAMA", b"cHRM"])
def test_png_with_a_corrupted_chunk_is_one_line_naming_the_file(tmp_path, kind):
    path = tmp_path / "bad.png"
    _png_with_chunk(path, kind, b"\x00")  # shorter than the chunk's fixed size
    with pytest.raises(ImageError, match=r"bad\.png: not a readable PNG"):
        load_image(path, "phantom.image")


def test_corrupted_png_phantom_on_the_command_line(tmp_path, capsys):
    _png_with_chunk(tmp_path / "bad.png", b"pHYs", b"\x00")
    (tmp_path / "p.toml").write_text('[phantom]\nimage = "bad.png"\npixel_mm = 1.25\n')
    _one_line(*invoke(["run", str(tmp_path / "p.toml"), "--probes", "2"], capsys), "bad.png: not a readable PNG")


# ------------------------------------------------------------------ arguments and result files
@pytest.mark.parametrize("argv", [
    ["run", "paper_two_rings", "--json", "a" * 5000 + ".json"],
    ["run", "paper_two_rings", "--plot", "b" * 5000],
    ["estimate", "r.csv", "--plot", "c" * 5000 + ".png"],
])
def test_a_too_long_output_name_is_one_line(argv, capsys):
    code, err = invoke(argv, capsys)
    _one_line(code, err, "File name too long")
    assert len(err) < 400  # the name is shown cut


@pytest.mark.parametrize("argv", [
    ["run", "x" * 5000 + ".toml"],
    ["estimate", "y" * 5000 + ".csv"],
    ["run", "paper_two_rings", "--preset", "z" * 5000 + ".toml"],
])
def test_a_too_long_input_name_is_one_short_line(argv, capsys):
    code, err = invoke(argv, capsys)
    _one_line(code, err, "characters")
    assert len(err) < 400


@pytest.mark.parametrize("value", [["paper_two_rings"], None, 3])
@pytest.mark.parametrize("problem", [[], ["paper_two_rings"]])
def test_plot_pareto_with_a_mangled_problem_field_is_one_line(tmp_path, capsys, value, problem):
    row = {"problem": value, "solver": "rasec", "f1_mean": 0.5, "travel_mm_mean": 10.0}
    (tmp_path / "r.json").write_text(json.dumps([row]))
    code, err = invoke(["plot", "pareto", *problem, "--results", str(tmp_path / "r.json"),
                        "--out", str(tmp_path / "o")], capsys)
    _one_line(code, err, "row 1: problem: expected a name")


@pytest.mark.parametrize("key, text", [("f1_mean", "NaN"), ("f1_mean", "1.5"), ("travel_mm_mean", "Infinity"),
                                       ("travel_mm_mean", "1e308"), ("rotation_deg_mean", "-1"),
                                       ("rotation_deg_mean", "true")])
def test_plot_pareto_with_a_number_out_of_range_is_one_line(tmp_path, capsys, key, text):
    """NaN left the front empty (an IndexError traceback); 1e308 failed numpy's axis ticks."""
    row = {"problem": "p", "solver": "rasec", "f1_mean": 0.5, "travel_mm_mean": 10.0, "rotation_deg_mean": 4.0}
    (tmp_path / "r.json").write_text(json.dumps([row]).replace(json.dumps(key) + ": " + json.dumps(row[key]),
                                                               json.dumps(key) + ": " + text))
    code, err = invoke(["plot", "pareto", "--results", str(tmp_path / "r.json"), "--out", str(tmp_path / "o")],
                       capsys)
    _one_line(code, err, f"row 1 (p, rasec): {key.removesuffix('_mean')}: expected a number in [0, ")


# ------------------------------------------------------------------ what a run would allocate
from rasec_opt import bench
from rasec_opt.bounds import MAX_REGIONS, BoundError, check_problem_run
from rasec_opt.planner import Planner, PlannerError
from rasec_opt.problem import ProblemError, problem_from_dict
from rasec_opt.readings import MAX_COLUMNS, MAX_READINGS, ReadingsError, read_readings
from rasec_opt.robots import model_grid_cost, robot_model, robot_names
from rasec_opt.solvers import SolverError, make_solver, solver_class, solver_names

RECT = {"regions": [{"shape": "rect", "center_mm": [0, 0], "size_mm": [20, 10]}]}


def _problem(size=50.0, spacing=1.0, robot="planar", **extra):
    return problem_from_dict({"name": "b", "n_probes": 3, "workspace": {"size_mm": [size, size], "spacing_mm": spacing},
                              "phantom": RECT, "robot": {"model": robot}, **extra})


@pytest.mark.parametrize("name", solver_names())
def test_every_solver_declares_what_it_needs_per_grid_point(name):
    cls = solver_class(name)
    assert "grid_cost" in vars(cls), f"{name}: declare grid_cost (bytes and us per grid point)"
    cost = cls.grid_cost_for(_problem().workspace, _problem().constraints, {})
    assert cost.bytes_per_point > 0 and cost.us_per_point > 0


@pytest.mark.parametrize("name", robot_names())
def test_every_robot_model_declares_what_it_needs_per_grid_point(name):
    assert "grid_us_per_point" in vars(robot_model(name)), f"{name}: declare its cost per grid point"
    assert model_grid_cost(name).us_per_point > 0


def test_the_ur5_declares_its_ik_cache():
    assert model_grid_cost("ur5").us_per_point > 100 * model_grid_cost("planar").us_per_point


FINE = 0.0625  # 801 x 801 = 641,601 grid points: under the grid-point cap, too much for these


@pytest.mark.parametrize("solver, text", [("boundary", "GiB"), ("route", "a step would take")])
def test_a_fine_grid_is_refused_for_a_solver_that_needs_much_per_point(solver, text):
    tracemalloc.start()
    try:
        with pytest.raises(PlannerError, match=text):
            Planner(_problem(spacing=FINE), solver=solver)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 300e6  # the grid itself, not the solver's tables


def test_the_same_grid_is_fine_for_a_light_solver():
    Planner(_problem(spacing=FINE), solver="rasec")  # 641k points x ~1 kB: well under the cap


def test_a_fine_grid_on_the_ur5_is_refused_before_its_ik_cache_is_built():
    p = _problem(spacing=FINE, robot="ur5")
    with pytest.raises(BoundError, match="ur5 robot"):
        check_problem_run(p, solver_class("rasec"), {}, 3, model_grid_cost("ur5"))
    assert "robot" not in p.__dict__  # the robot (its IK over 641k points) was never built


def test_multistep_with_no_step_limit_on_a_large_patch_is_refused_not_allocated(capsys):
    # uncapped, its neighbour table holds every grid offset for every point: 10,201 x 41,209 x 56 B
    with pytest.raises(PlannerError, match=r"GiB .*multistep"):
        Planner(_problem(size=100.0), solver="multistep", solver_options={"reach_points": None})
    Planner(_problem(size=100.0), solver="multistep")  # a later planned step within ~3000 points: fine
    Planner(_problem(size=100.0, constraints={"max_step_mm": 3.0}), solver="multistep")  # a small window: fine


def test_a_huge_horizon_is_refused_by_the_option_itself():
    with pytest.raises(SolverError, match=r"horizon: expected an integer in \[1, 200\]"):
        make_solver("multistep", horizon=1_000_000)


def test_more_readings_than_the_problem_plans_are_costed_too():
    p = _problem(spacing=0.125)  # 160,801 points
    with pytest.raises(BoundError, match="at 2000 probes"):
        check_problem_run(p, solver_class("rasec"), {}, 2000, model_grid_cost("planar"))


# ------------------------------------------------------------------ sweeps
def _never_run(*a, **k):
    raise AssertionError("the sweep started")


def test_bench_trials_times_iterations_is_checked_before_the_task_list(monkeypatch):
    monkeypatch.setattr(bench, "run_tasks", _never_run)
    with pytest.raises(BoundError, match="episodes; expected at most"):
        bench.run_bench(["paper_two_rings"], ["random"], trials=300_000)
    with pytest.raises(BoundError, match="probe records"):
        bench.run_bench(["paper_two_rings"], ["random"], trials=100_000, iterations=100)


def test_bench_trials_on_the_command_line_is_one_line(capsys, monkeypatch):
    monkeypatch.setattr(bench, "run_tasks", _never_run)
    _one_line(*invoke(["bench", "paper_two_rings", "--solver", "random", "--trials", "100000000", "-q"], capsys),
              "episodes; expected at most")


def test_jobs_are_capped_at_the_episodes_and_the_cores(monkeypatch):
    seen = {}

    def fake_pool(tasks, jobs, progress, mp_context):
        seen["jobs"] = jobs
        return [bench.run_task(t) for t in tasks]

    monkeypatch.setattr(bench, "_run_pool", fake_pool)
    tasks = bench.make_tasks(["paper_two_rings"], [bench.load_presets(["random"])[0]], 2, iterations=2)
    bench.run_tasks(tasks, jobs=10_000)
    assert seen["jobs"] == 2  # two episodes: two workers, not 10,000


# ------------------------------------------------------------------ problem files and readings
def test_too_many_regions_are_refused_before_each_is_parsed():
    regs = [{"shape": "rect", "center_mm": [0, 0], "size_mm": [1, 1]}] * (MAX_REGIONS + 1)
    with pytest.raises(ProblemError, match=f"{MAX_REGIONS + 1} regions; expected at most {MAX_REGIONS}"):
        problem_from_dict({"phantom": {"regions": regs}})


def test_regions_times_grid_points_is_bounded():
    regs = [{"shape": "rect", "center_mm": [i % 20 - 10, i // 20 - 10], "size_mm": [0.5, 0.5]} for i in range(400)]
    problem_from_dict({"phantom": {"regions": regs}})  # 2601 points x 1600 vertices: fine
    with pytest.raises(ProblemError, match="point tests; expected at most"):
        problem_from_dict({"workspace": {"spacing_mm": 0.25}, "phantom": {"regions": regs}})  # 40,401 points


def test_a_readings_header_with_too_many_columns_is_refused(tmp_path):
    extra = ",".join(f"c{i}" for i in range(MAX_COLUMNS + 10))
    (tmp_path / "wide.csv").write_text(f"x_mm,y_mm,value,{extra}\n0,0,1\n")
    with pytest.raises(ReadingsError, match=rf"wide\.csv: line 1: {MAX_COLUMNS + 13} columns; expected at most"):
        read_readings(tmp_path / "wide.csv")
    few = ",".join(f"c{i}" for i in range(MAX_COLUMNS - 10))  # under the cap: read (a set, not a list scan)
    (tmp_path / "ok.csv").write_text(f"x_mm,y_mm,value,{few}\n0,0,1\n")
    assert len(read_readings(tmp_path / "ok.csv").values) == 1


def test_the_row_cap_is_what_estimate_finishes_in_a_minute():
    # measured by benchmarks/bench_bounds.py (docs/guarantees.md); 10,000 rows took over 15 minutes
    assert MAX_READINGS <= 1500


@pytest.mark.parametrize("stamp", ["0001-01-01T00:00:00", "0001-01-01"])
def test_a_timestamp_the_platform_cannot_convert_names_the_file_and_the_row(tmp_path, stamp):
    (tmp_path / "t.csv").write_text(f"x_mm,y_mm,value,timestamp\n0,0,1,5\n1,1,0,{stamp}\n")
    with pytest.raises(ReadingsError, match=rf"t\.csv: line 3: timestamp: '{stamp}' cannot be converted"):
        read_readings(tmp_path / "t.csv")


# ------------------------------------------------------------------ the API's errors are named
from rasec_opt.episode import run_episode
from rasec_opt.presets import PresetError


@pytest.mark.parametrize("bad", [5, None, True, ["a.json"], 1.5])
def test_a_path_that_is_not_a_path_is_a_planner_error(tmp_path, bad):
    pl = Planner("paper_two_rings")
    with pytest.raises(PlannerError, match="expected a file path"):
        pl.save(bad)
    with pytest.raises(PlannerError, match="expected a file path"):
        Planner.load(bad)
    if bad is not None:
        with pytest.raises(PlannerError, match="expected a file path"):
            Planner("paper_two_rings", state_path=bad)
        with pytest.raises(PresetError, match="expected a preset name"):
            Planner("paper_two_rings", preset=bad)


@pytest.mark.parametrize("n", [10**9, -1, 0, "x", 2.5, True])
def test_run_episode_checks_its_probe_count_before_allocating(n):
    with pytest.raises(PlannerError, match="n_probes: expected an integer in 1..10000"):
        run_episode("paper_two_rings", "random", n_probes=n)


def test_errors_of_the_api_are_value_errors_with_names():
    assert issubclass(PlannerError, ValueError) and issubclass(BoundError, ValueError)
    res = run_episode("paper_two_rings", "random", n_probes=2)  # a problem by name, as the Planner takes it
    assert len(res.f1) == 2


def test_a_problem_file_too_large_to_parse_quickly_is_refused_before_parsing(tmp_path):
    from rasec_opt.bounds import MAX_CONFIG_BYTES
    from rasec_opt.problem import load_problem

    path = tmp_path / "big.toml"
    with path.open("w") as fh:
        fh.write("# " + "x" * 100 + "\n")
        fh.truncate(MAX_CONFIG_BYTES + 1)  # sparse: parsing it would take seconds, reading it nothing
    with pytest.raises(ProblemError, match=r"big\.toml: 2\.0 MB; expected a problem file of at most 2 MB"):
        load_problem(str(path))


def test_a_readings_file_too_large_is_refused_before_it_is_read(tmp_path):
    from rasec_opt.readings import MAX_READINGS_BYTES

    path = tmp_path / "huge.csv"
    with path.open("w") as fh:
        fh.write("x_mm,y_mm,value\n")
        fh.truncate(MAX_READINGS_BYTES + 1)
    with pytest.raises(ReadingsError, match=r"huge\.csv: 50 MB; expected a readings file of at most"):
        read_readings(path)


def _lattice_as_written(half, dx, dy, ox, oy, spacing):
    """The lattice by its definition (rows dy apart, points dx apart, odd rows shifted by dx / 2)."""
    pts = set()
    for k, yy in enumerate(np.arange(-half[1] + oy, half[1] + 1e-9, dy)):
        for xx in np.arange(-half[0] + ox + 0.5 * dx * (k % 2), half[0] + 1e-9, dx):
            if abs(xx) <= half[0]:
                pts.add((spacing * round(xx / spacing), spacing * round(yy / spacing)))
    return np.array(sorted(pts), dtype=float).reshape(-1, 2)


def test_the_lattice_is_bounded_by_the_grid_whatever_its_options():
    """Steps below the grid spacing (0.01 mm ran for minutes, 1e-300 and an offset of 1e308 failed in
    numpy with no key named) give the lattice of a one-spacing step; an offset past the patch, none."""
    from rasec_opt.solvers.lattice import staggered_lattice

    for dx, dy, ox, oy in [(15.0, 6.0, 7.5, 3.0), (10.0, 5.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0), (1e308, 1e308, 0.0, 0.0)]:
        assert np.array_equal(staggered_lattice((25, 20), dx, dy, ox, oy, 1.0),
                              _lattice_as_written((25, 20), dx, dy, ox, oy, 1.0))
    fine = staggered_lattice((25, 20), 1e-300, 1e-300, 0.0, 0.0, 1.0)
    assert np.array_equal(fine, staggered_lattice((25, 20), 1.0, 1.0, 0.0, 0.0, 1.0)) and len(fine) <= 51 * 41
    assert len(staggered_lattice((25, 20), 15.0, 6.0, 1e308, 0.0, 1.0)) == 0
    assert len(staggered_lattice((25, 20), 15.0, 6.0, 0.0, 1e308, 1.0)) == 0
    p = problem_from_dict({"n_probes": 4, "workspace": {"size_mm": [20, 10]},
                           "phantom": {"regions": [{"shape": "rect", "center_mm": [0, 0], "size_mm": [10, 4]}]},
                           "constraints": {"max_step_mm": 3.0}})
    for opts in ({"dx_mm": 1e-12, "dy_mm": 1e-12}, {"ox_mm": 1e9}):  # the options' extremes (kit.OPTION_*)
        res = run_episode(p, "lattice", seed=1, solver_options=opts)
        assert len(res.probes) == 4 and res.violations["any"] == 0
    for opts in ({"dx_mm": 1e-300}, {"ox_mm": 1e308}):
        with pytest.raises(SolverError, match=f"option {next(iter(opts))}: expected"):
            make_solver("lattice", **opts)


@pytest.mark.parametrize("solver, option, value, allowed", [
    ("bands", "angle_step_deg", 1e-300, r"\[0.01, 10\]"),     # np.arange(-90, 90, 1e-300): the box model dropped silently
    ("lattice", "angle_step_deg", 1e-4, r"\[0.01, 10\]"),
    ("casadi_joint", "n_max", 10**8, r"\[1, 2048\] or none"),  # std::bad_alloc traceback; 4096 held 1.4 GB, 19 s
])
def test_options_that_would_blow_up_are_refused_naming_the_option(solver, option, value, allowed):
    with pytest.raises(SolverError, match=f"option {option}: expected .*{allowed}"):
        make_solver(solver, **{option: value})


def test_hopeless_band_sizes_are_rejected_before_a_band_is_built(monkeypatch):
    """``length_mm = [20, 1e308]`` loaded for minutes (each rejected draw built its polygon, ~0.2 ms):
    a draw that cannot fit is rejected from its bounding box, and the polygons built are the few that may."""
    from rasec_opt import phantoms
    from rasec_opt.band_family import BandFamily

    built = []
    real = phantoms.Rect
    monkeypatch.setattr(phantoms, "Rect", lambda *a, **k: built.append(a) or real(*a, **k))
    with pytest.raises(RuntimeError, match="could not place"):
        phantoms.random_rings(0, family=BandFamily(length_mm=(20.0, 1e308)), max_tries=3)
    assert len(built) <= 3, len(built)
    built.clear()
    layout = phantoms.random_rings(7)   # an ordinary draw: what is built is what is tested exactly
    assert 0 < len(layout) <= len(built)


@pytest.mark.parametrize("size, spacing", [((0.004, 0.002), 0.001), ((2e5, 1e5), 1e4)], ids=["tiny", "huge"])
def test_route_on_a_patch_far_from_the_band_sizes_is_bounded_by_its_grid(size, spacing):
    """route sized its tables by the band family in mm over the spacing, not by the grid: on a
    4 x 2 µm patch a 20 mm band's hypothesis kernel was 20,847² (3.2 GiB, the process killed), and on
    a 200 x 100 m patch (21 x 11 points) its tour designs probed every 6 mm (billions of points)."""
    from rasec_opt.solvers.route_cover import Hypotheses
    from rasec_opt.solvers.route_design import designs

    p = problem_from_dict({"n_probes": 6, "workspace": {"size_mm": list(size), "spacing_mm": spacing},
                           "model": {"kernel": "SE", "params": {"l_mm": 4 * spacing}},
                           "phantom": {"regions": [{"shape": "rect", "center_mm": [0, 0],
                                                    "size_mm": [size[0] * 0.6, size[1] * 0.2]}]},
                           "robot": {"base_mm": [0, -2 * size[0]]}, "constraints": {"max_step_mm": 3 * spacing}})
    g, shape = p.workspace.grid, p.workspace.shape
    hyp = Hypotheses(g, shape, spacing)
    assert all(k.shape[0] <= 2 * max(shape) + 1 for k in hyp.kernels)
    lines = designs(g, shape, spacing, p.grid_base_angle_deg)
    assert sum(len(line) for d in lines.values() for line in d) <= 20 * len(g)
    res = run_episode(p, "route", seed=1)
    assert len(res.probes) == 6 and res.violations["any"] == 0


def test_the_guarantees_table_shows_every_cap_as_the_code_has_it():
    """docs/guarantees.md's resource-bounds table names each cap's constant and its value: they agree."""
    import importlib
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "guarantees.md").read_text()
    units = {"GiB": 2**30, "MB": 10**6, "s": 1, "rows": 1, "values": 1}
    rows = re.findall(r"^\| [^|]*\(`(\w+)\.(\w+)`\) \| ([^|,]+(?:,\d{3})*)(?:, estimated)? \|", text, flags=re.MULTILINE)
    assert len(rows) >= 14, rows
    for module, name, shown in rows:
        m = re.fullmatch(r"([\d,]+)(?: × 10(\S+))?(?: (\w+))?", shown.strip())
        assert m, shown
        power = int(m.group(2).translate(str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹", "0123456789"))) if m.group(2) else 0
        value = int(m.group(1).replace(",", "")) * 10**power * units.get(m.group(3) or "s", 0)
        assert getattr(importlib.import_module(f"rasec_opt.{module}"), name) == value, (module, name, shown)
