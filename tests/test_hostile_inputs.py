"""Hostile values through every way of building a problem, and hostile readings files.

A problem built in code or changed by ``Problem.with_overrides`` is held to
the rules of a problem file: every key of every section, with a one-line
:class:`ProblemError` naming it. Readings cells are plain decimal numbers; a
row with more non-empty fields than the header, or a timestamp column that
mixes kinds, is refused rather than misread.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rasec_opt import Planner, PlannerError
from rasec_opt.problem import ProblemError, load_problem, problem_from_dict
from rasec_opt.problem_model import FLAT_OVERRIDES, MAX_PROBES, MAX_SENSOR_UNITS, Workspace
from rasec_opt.readings import MAX_READINGS, ReadingsError, read_readings

BASE = load_problem("phantom_a")
#: values no key of a section accepts (kernel_params is a table: {} is fine there)
NEVER = [object(), 1j, [math.nan, 1.0], (1, 2, 3, 4), b"x"]


def _one_line(exc: BaseException, *names: str) -> str:
    msg = str(exc)
    assert "\n" not in msg and BASE.source in msg and all(n in msg for n in names), msg
    return msg


@pytest.mark.parametrize("key", sorted(FLAT_OVERRIDES))
@pytest.mark.parametrize("value", NEVER, ids=repr)
def test_every_override_key_refuses_a_bad_value_in_one_line(key, value):
    with pytest.raises(ProblemError) as ei:
        BASE.with_overrides(**{key: value})
    _one_line(ei.value, FLAT_OVERRIDES[key][1].replace("model", ""))


@pytest.mark.parametrize("key, value, names", [
    ("noise_std", "0.1", ("phantom.noise_std",)),
    ("model_noise_std", -1.0, ("model.noise_std", ">= 0")),
    ("prior_mean", "mean", ("model.prior_mean",)),
    ("level", True, ("model.level",)),
    ("base_mm", [0.0], ("robot.base_mm",)),
    ("start_mm", "centre", ("robot.start_mm",)),
    ("tissue_center_mm", [0.0, 300], ("robot.tissue_center_mm",)),
    ("kernel_name", ["SE"], ("model.kernel",)),
    ("kernel_params", 3, ("model.params",)),
    ("outlier_rate", "0.1", ("phantom.outlier_rate",)),
    ("model_noise_std", 1e308, ("model.noise_std", "magnitude")),
    ("level", 1e300, ("model.level", "magnitude")),
])
def test_overrides_are_checked_as_in_a_file(key, value, names):
    with pytest.raises(ProblemError) as ei:
        BASE.with_overrides(**{key: value})
    _one_line(ei.value, *names)


def test_sections_built_in_code_are_checked():
    for changes, name in [({"workspace": {"spacing_mm": 0.0}}, "workspace.spacing_mm"),
                          ({"workspace": Workspace((50.0, 50.0), 1e-300)}, "grid points"),
                          ({"model": "SE"}, "model: expected a ModelConfig"),
                          ({"phantom": {"regions": ("rect",)}}, "phantom.regions"),
                          ({"name": 7}, "name: expected a string")]:
        with pytest.raises(ProblemError) as ei:
            BASE.with_overrides(**changes)
        _one_line(ei.value, name)


def test_numpy_scalars_are_numbers():
    p = BASE.with_overrides(max_step_mm=np.float64(8.0), noise_std=np.float32(0.1), base_mm=np.array([0.0, -50.0]),
                            n_probes=5)
    assert p.constraints.max_step_mm == 8.0 and p.n_probes == 5


def test_sensor_range_keeps_phantom_readings_below_the_planners_limit():
    from rasec_opt.planner_map import MAX_ABS_VALUE

    # λ, γ, noise at the bound; a spike adds up to 6|λ − γ|, noise a few σ
    assert MAX_SENSOR_UNITS * (1 + 6 * 2 + 50) < MAX_ABS_VALUE


def test_the_clis_and_the_readings_bounds_are_the_problems():
    from rasec_opt.cli_args import MAX_PROBES as CLI_MAX

    assert CLI_MAX == MAX_PROBES >= MAX_READINGS  # a recorded session fits in an episode


def _ring_file(**random):
    return {"phantom": {"random": random}}


@pytest.mark.parametrize("random, name", [
    ({"margin_mm": 100.0}, "the smallest band"),
    ({"length_mm": [60, 70]}, "the smallest band"),
    ({"gap_mm": 100.0}, "phantom.random.gap_mm"),
    ({"count": [2, 2], "gap_mm": 1e6}, "phantom.random.gap_mm"),
])
def test_a_random_layout_no_draw_can_satisfy_is_refused_at_once(random, name):
    with pytest.raises(ProblemError) as ei:
        problem_from_dict(_ring_file(**random), source="r.toml")
    assert name in str(ei.value) and "r.toml" in str(ei.value)


def test_a_tight_random_layout_that_fits_still_loads():
    p = problem_from_dict(_ring_file(count=[1, 1], length_mm=[40, 40], width_mm=[5, 5], max_angle_deg=0.0,
                                     margin_mm=2.0), source="r.toml")
    assert len(p.phantom.regions) == 1


@pytest.mark.parametrize("bad", [[1, 2], {}, ["SE"], None])
def test_a_kernel_that_is_not_a_name_is_refused(bad):
    d = {"model": {"level": 0.5}}
    d["model"]["kernel"] = bad
    with pytest.raises(ProblemError, match=r"k\.toml: model\.kernel"):
        problem_from_dict(d, source="k.toml")


def _csv(tmp_path, text, name="r.csv"):
    f = tmp_path / name
    f.write_text(text, encoding="utf-8", newline="")
    return f


@pytest.mark.parametrize("cell", ["1_0", "0x1", "١٢", "1e", ".", "--1", "1.2.3", " 1 2", "Infinity", "1,5"])
def test_a_cell_that_is_not_a_plain_decimal_number_is_refused(tmp_path, cell):
    f = _csv(tmp_path, f'x_mm,y_mm,value\n0,0,"{cell}"\n')
    with pytest.raises(ReadingsError, match=r"line 2: value"):
        read_readings(f)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.text(alphabet="0123456789+-.eE_ xinfa", min_size=1, max_size=8))
def test_a_cell_is_read_exactly_or_refused(cell):
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "r.csv"
        f.write_text(f'x_mm,y_mm,value\n0,0,"{cell}"\n', encoding="utf-8")
        try:
            r = read_readings(f)
        except ReadingsError as exc:
            assert "\n" not in str(exc) and "line 2" in str(exc)
            return
    assert "_" not in cell and r.values[0] == float(cell) and math.isfinite(r.values[0])


def test_a_row_with_more_fields_than_the_header_is_refused(tmp_path):
    # decimal commas in a comma file: "0,5" would shift the columns
    f = _csv(tmp_path, "x_mm,y_mm,value\n0,5,1,5,0,3\n")
    with pytest.raises(ReadingsError, match=r"line 2: expected 3 fields"):
        read_readings(f)
    ok = _csv(tmp_path, "x_mm,y_mm,value\n0,5,1,\n1,1,0,,\n", "trailing.csv")
    assert read_readings(ok).values.tolist() == [1.0, 0.0]


@pytest.mark.parametrize("a, b", [("2024-01-01T00:00:01", "5"), ("5", "2024-01-01T00:00:00"),
                                  ("2024-01-01T00:00:01+00:00", "2024-01-01T00:00:00")])
def test_a_timestamp_column_mixing_kinds_is_refused(tmp_path, a, b):
    f = _csv(tmp_path, f"x_mm,y_mm,value,timestamp\n0,0,1,{a}\n1,1,0,{b}\n")
    with pytest.raises(ReadingsError, match=r"line 3: timestamp: .*expected one kind"):
        read_readings(f)


def test_a_huge_cell_is_shortened_in_the_error(tmp_path):
    f = _csv(tmp_path, "x_mm,y_mm,value\n0,0," + "1" * 100_000 + "\n")
    with pytest.raises(ReadingsError) as ei:
        read_readings(f)
    assert len(str(ei.value)) < 300 and "100000 characters" in str(ei.value)


def test_a_missing_file_or_a_folder_is_a_readings_error(tmp_path):
    with pytest.raises(PlannerError, match=r"no\.csv: cannot read it"):
        Planner.from_readings(BASE, tmp_path / "no.csv")
    with pytest.raises(PlannerError, match=r"is a folder"):
        Planner.from_readings(BASE, tmp_path)


def test_more_readings_than_one_session_holds_are_refused(tmp_path):
    rows = [f"{i % 50 - 25},{i // 50 % 50 - 25},0.5\n" for i in range(MAX_READINGS + 1)]
    f = _csv(tmp_path, "x_mm,y_mm,value\n" + "".join(rows))
    with pytest.raises(ReadingsError, match=rf"line {MAX_READINGS + 2}: more than {MAX_READINGS} readings"):
        read_readings(f)
    ok = _csv(tmp_path, "x_mm,y_mm,value\n" + "".join(rows[:MAX_READINGS]), "ok.csv")
    assert len(read_readings(ok).values) == MAX_READINGS


def _record():
    from rasec_opt.region_record import region_record

    m = np.zeros(15, bool)
    m[3:7] = True
    return region_record(m, (np.linspace(-2, 2, 5), np.linspace(-1, 1, 3)), 0.5, "gp_mean", truth=m)


@pytest.mark.parametrize("edit, key", [
    (lambda r: r.update(mask_rle=None), "mask_rle"),
    (lambda r: r.update(mask_rle=1.5), "mask_rle"),
    (lambda r: r.update(mask_rle=[2**70]), "mask_rle"),
    (lambda r: r.update(mask_rle=[3, True, 11]), "mask_rle"),
    (lambda r: r.update(mask_rle=[3, 4, 9]), "mask_rle: runs cover 16"),
    (lambda r: r.update(truth_rle=None), "truth_rle: null"),
    (lambda r: r.pop("truth_rle"), "truth_rle: missing"),
    (lambda r: r.update(grid=[1, 2]), "grid"),
    (lambda r: r["grid"].update(x_mm=[-2, 2]), "grid.x_mm"),
    (lambda r: r["grid"].update(y_mm=[-1, 1, 2.5]), "grid.y_mm"),
])
def test_a_malformed_region_record_names_the_key(edit, key):
    from rasec_opt.region_record import RegionRecordError, f1_from_record

    rec = _record()
    assert f1_from_record(rec) == (1.0, 1.0, 1.0)
    edit(rec)
    with pytest.raises(RegionRecordError, match=key.replace("[", r"\[")):
        f1_from_record(rec)


def test_a_folder_named_like_a_problem_file_is_not_listed(tmp_path):
    from rasec_opt.datafiles import data_files, use_dirs

    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "real.toml").write_text('[model]\nlevel = 0.5\n')
    assert [f.name for f in data_files("problems", tmp_path)] == ["real.toml"]
    with use_dirs([tmp_path]):
        names = [f.stem for f in data_files("problems")]
    assert "real" in names and "folder" not in names


def test_a_long_digit_run_with_a_trailing_letter_is_refused(tmp_path):
    # the decimal pattern is unambiguous, so refusing this does not backtrack over the digits
    f = _csv(tmp_path, "x_mm,y_mm,value\n0,0," + "1" * 20_000 + "x\n")
    with pytest.raises(ReadingsError, match=r"line 2: value: expected a number"):
        read_readings(f)


def test_two_bands_that_cannot_keep_the_gap_are_refused_at_once():
    d = {"workspace": {"size_mm": [32, 32]},
         "phantom": {"random": {"count": [2, 2], "length_mm": [25, 25], "width_mm": [6, 6], "max_angle_deg": 0.0,
                                "gap_mm": 20.0, "margin_mm": 1.0}}}
    with pytest.raises(ProblemError, match=r"g\.toml: phantom\.random\.gap_mm: two bands"):
        problem_from_dict(d, source="g.toml")
    d["phantom"]["random"]["gap_mm"] = 16.0  # 6 + 16 + 6 mm fit in the 30 mm inside the margins
    assert len(problem_from_dict(d, source="g.toml").phantom.regions) == 2


def test_numpy_values_are_kept_as_the_built_in_values_a_file_gives(tmp_path):
    p = BASE.with_overrides(noise_std=np.float32(0.25), level=np.float32(0.375), start_mm=np.array([0.0, 3.0]),
                            n_probes=np.int64(5))
    assert type(p.phantom.noise_std) is float and type(p.model.level) is float and p.robot_config.start_mm == (0.0, 3.0)
    assert p.fixed_level() == 0.375 and p.n_probes == 5
    state = tmp_path / "s.json"
    with Planner(p, "rasec", seed=0, state_path=state) as planner:
        planner.tell(planner.ask().point_mm, 0.3)
        assert planner.level() == 0.375
    with Planner.load(state, state_path=None) as back:
        assert back.level() == 0.375 and back.n == 1


def test_a_grid_of_exactly_the_most_points_loads():
    # 64 x 15625 points = MAX_GRID_POINTS, whose unrounded float product is 1000000.0000000001
    sp = 0.007
    ws = {"size_mm": [63 * sp, 15624 * sp], "spacing_mm": sp}
    p = problem_from_dict({"workspace": ws, "model": {"level": 0.5, "params": {"l1_mm": 1.0, "l2_mm": 1.0}}},
                          source="g.toml")
    assert p.workspace.shape == (15625, 64)


@pytest.mark.parametrize("kw, key", [
    ({"soft_when": np.array(["low"])}, "soft_when"),
    ({"outliers": ["reprobe"]}, "outliers"),
    ({"state_path": True}, "state_path"),
    ({"state_path": 3}, "state_path"),
    ({"overwrite": "yes"}, "overwrite"),
    ({"first_probe_at_start": 1}, "first_probe_at_start"),
    ({"state_fsync": None}, "state_fsync"),
])
def test_planner_arguments_of_the_wrong_type_are_one_line_errors(kw, key):
    with pytest.raises(PlannerError, match=rf"^{key}: expected") as e:
        Planner("paper_two_rings", "rasec", **kw)
    assert "\n" not in str(e.value)


def test_a_preset_kernel_that_is_not_a_name_is_a_one_line_error():
    from rasec_opt.kernels import kernel_from_spec

    with pytest.raises(ValueError, match=r"^preset x: kernel: expected one of") as e:
        kernel_from_spec(["SE"], where="preset x")
    assert "\n" not in str(e.value)
