"""The sections of a Problem mirror the tables of a problem file, key for key."""

import dataclasses
import math

import pytest

from rasec_opt import (
    ImagePhantom,
    Limits,
    ModelConfig,
    Phantom,
    RandomLayout,
    RobotConfig,
    Workspace,
)
from rasec_opt.problem import (
    _SECTIONS,
    _TOP,
    ProblemError,
    load_problem,
    problem_from_dict,
    problem_paths,
    problem_to_dict,
)
from rasec_opt.problem_model import FLAT_OVERRIDES, SECTIONS

SRC = "t.toml"
BASE = {"phantom": {"regions": [{"shape": "rect", "center_mm": [0, 0], "size_mm": [20, 8]}]}}
#: a value for every key, none of them the default
FULL = {
    "name": "full", "description": "every key", "n_probes": 12,
    "workspace": {"size_mm": [40, 30], "spacing_mm": 2.0},
    "phantom": {"softness_inside": 2.0, "softness_outside": 0.5, "noise_std": 0.03, "outlier_rate": 0.1,
                "outlier_kind": "spike", "regions": BASE["phantom"]["regions"]},
    "model": {"kernel": "SE", "params": {"l_mm": 3.0}, "noise_std": 0.02, "prior_mean": 0.7, "level": "adaptive",
              "soft_when": "high", "outliers": "reprobe"},
    "robot": {"model": "ur5", "base_mm": [1.0, -40.0], "start_mm": [2.0, 4.0], "tissue_center_mm": [400, 0.0, 0.0],
              "tcp_offset_mm": [0.0, 0.0, 100]},
    "constraints": {"max_step_mm": 8.0, "max_base_rotation_deg": 4.0, "total_travel_mm": 300.0,
                    "total_base_rotation_deg": 90.0},
}
SECTION_TYPES = {"workspace": Workspace, "model": ModelConfig, "robot": RobotConfig, "constraints": Limits}


def _names(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def test_every_table_is_one_section_and_every_key_one_field():
    assert _TOP == {"name", "description", "n_probes", *SECTIONS}
    for table, cls in SECTION_TYPES.items():
        if table == "robot":  # model and start_mm; the robot models declare the rest (rasec_opt.robots)
            assert _names(cls) - {"settings"} == _SECTIONS[table]
            continue
        assert _names(cls) == _SECTIONS[table], table
    # [phantom]: a drawn phantom's fields, plus an image phantom's (its ``path`` is the file's ``image``);
    # a [phantom.shapes] generator is held in ``random``, like [phantom.random]'s
    image_keys = {"image", "pixel_mm", "origin_mm"}
    assert _SECTIONS["phantom"] - image_keys - {"shapes"} == _names(Phantom)
    assert _names(ImagePhantom) - {"t", "path"} | {"image"} <= _SECTIONS["phantom"]


def test_every_key_lands_in_its_field():
    p = problem_from_dict(FULL, source=SRC)
    assert (p.name, p.description, p.n_probes) == ("full", "every key", 12)
    assert p.workspace == Workspace((40.0, 30.0), 2.0)
    assert p.model == ModelConfig("SE", {"l_mm": 3.0}, 0.02, 0.7, "adaptive", "high", "reprobe")
    assert p.robot_config == RobotConfig.make("ur5", (2.0, 4.0), base_mm=(1.0, -40.0), tissue_center_mm=(400.0, 0.0, 0.0),
                                              tcp_offset_mm=(0.0, 0.0, 100.0))
    assert p.constraints == Limits(8.0, 4.0, 300.0, 90.0)
    ph = p.phantom
    assert (ph.softness_inside, ph.softness_outside, ph.noise_std, ph.outlier_rate, ph.outlier_kind) == (
        2.0, 0.5, 0.03, 0.1, "spike")
    assert ph.random is None and len(ph.regions) == 1


def test_defaults_are_the_section_defaults():
    p = problem_from_dict(BASE, source=SRC)
    assert (p.workspace, p.model, p.robot_config, p.constraints) == (Workspace(), ModelConfig(), RobotConfig(),
                                                                     Limits())
    assert all(math.isinf(v) for v in dataclasses.astuple(p.constraints))


def test_random_layout_is_its_own_table():
    p = problem_from_dict({"phantom": {"random": {"seed": 4, "count": [2, 2], "gap_mm": 3.0}}}, source=SRC)
    assert p.phantom.random == RandomLayout(count=(2, 2), gap_mm=3.0, seed=4)
    assert p.phantom.random.given() == {"count": (2, 2), "gap_mm": 3.0}
    q = p.with_layout(9)
    assert q.phantom.random.seed == 9 and q.phantom.regions == RandomLayout(count=(2, 2), gap_mm=3.0).draw(
        p.workspace.size_mm, 9)
    assert q.with_layout(4).phantom == p.phantom


@pytest.mark.parametrize("path", problem_paths(), ids=lambda p: p.stem)
def test_sections_round_trip_through_the_file_schema(path):
    p = load_problem(path)
    q = problem_from_dict(problem_to_dict(p), source=p.source)
    for attr in ("name", "description", "n_probes", "workspace", "model", "robot_config", "constraints"):
        assert getattr(q, attr) == getattr(p, attr), attr
    for key in ("softness_inside", "softness_outside", "noise_std", "outlier_rate", "outlier_kind", "regions"):
        assert getattr(q.phantom, key) == getattr(p.phantom, key), key


def test_sections_are_frozen():
    p = problem_from_dict(BASE, source=SRC)
    for section in (p.workspace, p.phantom, p.model, p.robot_config, p.constraints):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(section, dataclasses.fields(section)[0].name, None)


BAD = [
    ("workspace", "spacing_mm", 0, "workspace.spacing_mm: expected a positive number"),
    ("workspace", "size_mm", [50], "workspace.size_mm: expected [x, y]"),
    ("phantom", "noise_std", -1, "phantom.noise_std: expected a number >= 0"),
    ("phantom", "outlier_rate", 1.0, "phantom.outlier_rate: expected a number in [0, 1)"),
    ("phantom", "outlier_kind", "often", "phantom.outlier_kind: expected one of"),
    ("model", "prior_mean", "mean", "model.prior_mean: expected 'level' or a number"),
    ("model", "level", True, "model.level: expected 'fixed', 'adaptive' or a number"),
    ("model", "soft_when", 1, "model.soft_when: expected 'high' or 'low'"),
    ("model", "outliers", "on", "model.outliers: expected 'reprobe' or 'off'"),
    ("model", "params", 3, "model.params: expected a table"),
    ("robot", "model", "scara", "robot.model: expected 'planar' or 'ur5'"),
    ("robot", "start_mm", [99, 0], "robot.start_mm: [99.0, 0.0] is outside the workspace"),
    ("robot", "tcp_offset_mm", [0, 1], "robot.tcp_offset_mm: expected [x, y, z]"),
    ("constraints", "max_step_mm", -2, "constraints.max_step_mm: expected a positive number"),
    ("constraints", "total_travel_mm", "far", "constraints.total_travel_mm: expected a finite number"),
    ("constraints", "unknown_mm", 1, "constraints: unknown key 'unknown_mm'"),
]


def test_random_layout_angle_beyond_a_quarter_turn_is_refused():
    data = {**BASE, "phantom": {"random": {"max_angle_deg": 120}}}
    with pytest.raises(ProblemError, match=r"phantom\.random\.max_angle_deg: expected a number in \[0, 90\]"):
        problem_from_dict(data, source=SRC)
    assert problem_from_dict({**BASE, "phantom": {"random": {"max_angle_deg": 90}}}, source=SRC)


@pytest.mark.parametrize("table, key, value, message", BAD, ids=[f"{t}.{k}" for t, k, _, _ in BAD])
def test_bad_keys_are_one_line_errors_naming_file_and_key(table, key, value, message):
    data = {**BASE, table: {**BASE.get(table, {}), key: value}}
    with pytest.raises(ProblemError) as exc:
        problem_from_dict(data, source=SRC)
    text = str(exc.value)
    assert text.startswith(f"{SRC}: {message}") and "\n" not in text


def test_an_unregistered_robot_model_is_named_before_its_own_keys():
    """A robot model of the user's own code that was not registered (the import forgotten) is the
    error, not the keys only that model declares."""
    data = {**BASE, "robot": {"model": "turntable", "pivot_mm": [-60, 0]}}
    with pytest.raises(ProblemError, match=r"^t\.toml: robot\.model: expected 'planar' or 'ur5', got 'turntable'$"):
        problem_from_dict(data, source=SRC)


def test_bad_top_level_keys():
    for data, message in (({"description": 5}, "description: expected a string"),
                          ({"n_probes": 0}, "n_probes: expected an integer"),
                          ({"phantom": 3}, "phantom: expected a table")):
        with pytest.raises(ProblemError, match=f"^{SRC}: {message}"):
            problem_from_dict({**BASE, **data}, source=SRC)


def test_overrides_flat_and_nested_agree():
    p = problem_from_dict(BASE, source=SRC)
    for flat, (sec, key) in FLAT_OVERRIDES.items():
        value = {"outlier_kind": "zero", "kernel_name": "SE", "kernel_params": {"l1_mm": 2.0}, "prior_mean": 0.2,
                 "level": "adaptive", "soft_when": "high", "outliers": "reprobe", "robot_model": "planar",
                 "base_mm": (1.0, -60.0), "start_mm": (0.0, 1.0), "tissue_center_mm": (400.0, 0.0, 0.0),
                 "tcp_offset_mm": (0.0, 0.0, 120.0)}.get(flat, 0.05 if "rate" in flat or "noise" in flat else 9.0)
        a = p.with_overrides(**{flat: value})
        b = p.with_overrides(**{sec: {key: value}})
        whole = (getattr(p, sec).with_keys(**{key: value}) if sec == "robot_config"
                 else dataclasses.replace(getattr(p, sec), **{key: value}))
        c = p.with_overrides(**{sec: whole})
        assert getattr(getattr(a, sec), key) == value, flat
        assert getattr(a, sec) == getattr(b, sec) == getattr(c, sec), flat
    assert p.with_overrides(n_probes=7).n_probes == 7


def test_bad_overrides():
    p = problem_from_dict(BASE, source=SRC)
    with pytest.raises(ProblemError, match=f"^{SRC}: constraints.total_travel_mm: expected a positive number"):
        p.with_overrides(constraints={"total_travel_mm": 0.0})
    with pytest.raises(ProblemError, match=f"^{SRC}: constraints.max_step_mm: expected a positive number"):
        p.with_overrides(max_step_mm="10")
    with pytest.raises(ProblemError, match=f"^{SRC}: model.soft_when"):
        p.with_overrides(soft_when="sideways")
    with pytest.raises(TypeError, match="unknown key 'max_step'"):
        p.with_overrides(max_step=3.0)
    with pytest.raises(TypeError, match="model has no key 'kernel_name'"):
        p.with_overrides(model={"kernel_name": "SE"})
    bare = problem_from_dict({"model": {"level": 0.5}}, source=SRC)
    with pytest.raises(ProblemError, match=f"^{SRC}: phantom.noise_std: the problem has no phantom"):
        bare.with_overrides(noise_std=0.1)


def test_one_spelling_to_read_a_key():
    """The flat override names are not attributes: a key is read only from its section."""
    p = problem_from_dict(BASE, source=SRC)
    for name in [*FLAT_OVERRIDES, "random_layout", "layout_seed"]:
        assert not hasattr(p, name), name
