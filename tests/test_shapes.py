"""The random_shapes family: seeded layouts of shape classes, recorded per episode, bad settings refused."""

import math

import numpy as np
import pytest

from rasec_opt.episode import run_episode
from rasec_opt.problem import ProblemError, load_problem, problem_from_dict
from rasec_opt.shapes import SHAPE_CLASSES, ShapeLayout, layout_class

SRC = "shapes.toml"
SIZE = (50.0, 50.0)


def _grid(n=101):
    xs = np.linspace(-25, 25, n)
    X, Y = np.meshgrid(xs, xs)
    return np.column_stack([X.ravel(), Y.ravel()])


def test_same_seed_same_layout_and_seeds_differ():
    g = ShapeLayout()
    for seed in (0, 3, 12):
        assert g.draw(SIZE, seed) == g.draw(SIZE, seed) == ShapeLayout(seed=seed).draw(SIZE)
    assert len({g.draw(SIZE, s) for s in range(9)}) == 9


def test_every_class_is_drawn_in_the_patch_and_apart():
    """Layouts 0..20 cycle through every class three times; each shape lies inside the margins, the
    shapes of a layout keep gap_mm apart (no grid point within 1 mm of two shapes), and each class has
    the sizes and counts its name promises."""
    g = ShapeLayout()
    P = _grid()
    seen = {}
    for seed in range(3 * len(SHAPE_CLASSES)):
        cls = g.shape_class(seed)
        regions = g.draw(SIZE, seed)
        seen.setdefault(cls, []).append(regions)
        for r in regions:
            lo, hi = r.bounds()
            assert np.all(lo >= -24.0 - 1e-9) and np.all(hi <= 24.0 + 1e-9)
        inside = sum((r.classify(P) >= 0).astype(int) for r in regions)
        assert inside.max() == 1, (seed, cls)  # the shapes do not overlap
    assert set(seen) == set(SHAPE_CLASSES)
    assert all(4 <= len(rs) <= 5 for rs in seen["many"])
    assert all(2 <= len(rs) <= 4 for rs in seen["small"])
    for rs in seen["small"]:
        for r in rs:
            lo, hi = r.bounds()
            assert max(hi - lo) < 8.0 * math.sqrt(2) + 1e-9  # under 8 mm across its axes
    # curved classes are curves (many vertices); unions are one polygon of 6 (L) or 8 (T) corners
    assert all(len(r.vertices_mm) >= 40 for rs in seen["disc"] for r in rs)
    assert all(len(r.vertices_mm) >= 10 for rs in seen["arc"] for r in rs)
    assert {len(r.vertices_mm) for rs in seen["union"] for r in rs} <= {6, 8}


def test_the_problem_file_loads_and_records_the_class():
    p = load_problem("random_shapes")
    assert isinstance(p.phantom.random, ShapeLayout) and p.phantom.random.seed == 0
    q = p.with_layout(9)
    assert q.name == "random_shapes[9]" and q.phantom.random.shape_class() == SHAPE_CLASSES[9 % 7]
    assert q.phantom.regions == ShapeLayout().draw(SIZE, 9)
    assert layout_class(q.phantom.random) == "disc"
    assert layout_class(load_problem("random_rings").phantom.random) == "bands"
    assert layout_class(load_problem("paper_two_rings").phantom.random) is None
    res = run_episode(q, "random", seed=9, n_probes=3)
    assert res.shape_class == "disc"


def test_bench_episodes_carry_the_shape_class():
    from rasec_opt.bench import Task, run_task
    from rasec_opt.presets import Preset

    p = load_problem("random_shapes")
    out = run_task(Task(p, Preset("random", "random"), seed=3, iterations=2, curves=False))
    assert out["shape_class"] == "arc"


BASE = {"workspace": {"size_mm": [50, 50]}}

BAD_SHAPES = [
    ("length_mm", [30, 20], "phantom.shapes.length_mm: the range is empty"),
    ("many_count", [5, 4], "phantom.shapes.many_count: the range is empty"),
    ("diameter_mm", [-4, 10], "phantom.shapes.diameter_mm: expected positive sizes"),
    ("small_mm", [0, 5], "phantom.shapes.small_mm: expected positive sizes"),
    ("width_mm", [6, math.inf], r"phantom.shapes.width_mm: expected \[low, high\] \(two finite numbers\)"),
    ("arc_span_deg", [math.nan, 90], r"phantom.shapes.arc_span_deg: expected \[low, high\] \(two finite"),
    ("angle_deg", [-100, 90], "phantom.shapes.angle_deg: the range is 190° wide; expected at most 180°"),
    ("arc_span_deg", [90, 400], r"phantom.shapes.arc_span_deg: expected values in \(0, 360\]"),
    ("arc_span_deg", [90, 1e308], r"phantom.shapes.arc_span_deg: expected values in \(0, 360\]"),
    ("gap_mm", -1.0, "phantom.shapes.gap_mm: expected a number >= 0"),
    ("margin_mm", math.inf, "phantom.shapes.margin_mm: expected a finite number"),
    ("count", [1.5, 3], "phantom.shapes.count: expected integers"),
    ("count", [1, 9], "phantom.shapes.count: expected integers 1 <= low <= high <= 6"),
    ("classes", ["disc", "blob"], "phantom.shapes.classes: expected a non-empty list of"),
    ("classes", [], "phantom.shapes.classes: expected a non-empty list of"),
    ("length_mm", 20, r"phantom.shapes.length_mm: expected \[low, high\]"),
    ("colour", "red", "phantom.shapes: unknown key 'colour'"),
]


@pytest.mark.parametrize("key, value, message", BAD_SHAPES, ids=[f"{k}={v}" for k, v, _ in BAD_SHAPES])
def test_bad_generator_settings_are_load_time_errors_naming_file_and_key(key, value, message):
    data = {**BASE, "phantom": {"shapes": {key: value}}}
    with pytest.raises(ProblemError, match=f"^{SRC}: {message}"):
        problem_from_dict(data, source=SRC)


def test_an_angle_range_of_exactly_180_and_a_single_class_are_fine():
    p = problem_from_dict({**BASE, "phantom": {"shapes": {"angle_deg": [0, 180], "classes": ["arc"], "seed": 5}}},
                          source=SRC)
    assert p.phantom.random.shape_class() == "arc" and p.phantom.random.classes == ("arc",)


def test_shapes_and_another_source_of_regions_clash():
    for other in ({"random": {}}, {"regions": [{"shape": "rect", "center_mm": [0, 0], "size_mm": [5, 5]}]}):
        with pytest.raises(ProblemError, match="give one of regions, random and shapes"):
            problem_from_dict({**BASE, "phantom": {"shapes": {}, **other}}, source=SRC)


def test_a_layout_that_cannot_be_placed_names_the_table():
    crowded = {**BASE, "phantom": {"shapes": {"classes": ["tilted", "disc"], "diameter_mm": [40, 45],
                                              "count": [3, 3]}}}
    with pytest.raises(ProblemError, match=f"^{SRC}: phantom.shapes: the smallest 'disc' layout covers 3770 mm²"):
        problem_from_dict(crowded, source=SRC)
    too_big = {**BASE, "phantom": {"shapes": {"classes": ["disc"], "diameter_mm": [49, 49], "count": [1, 1]}}}
    with pytest.raises(ProblemError, match=f"^{SRC}: phantom.shapes: cannot draw this layout: .*could not place"):
        problem_from_dict(too_big, source=SRC)


def test_a_seed_whose_layout_cannot_be_placed_is_a_problem_error(tmp_path, capsys):
    """Layout 0 (a band) loads; layout 1 (a disc wider than the room inside the margins) cannot be
    placed: ``with_layout``, ``run --seed 1`` and ``bench`` name the file, the table and the seed."""
    from cli_invoke import invoke

    data = {**BASE, "n_probes": 3, "phantom": {"shapes": {"classes": ["tilted", "disc"], "diameter_mm": [49, 49],
                                                          "count": [1, 1]}}}
    p = problem_from_dict(data, source=SRC)
    with pytest.raises(ProblemError, match=f"^{SRC}: phantom.shapes: cannot draw layout 1: .*could not place"):
        p.with_layout(1)
    f = tmp_path / "crowded.toml"
    f.write_text('n_probes = 3\n[workspace]\nsize_mm = [50, 50]\n[phantom.shapes]\nclasses = ["tilted", "disc"]\n'
                 'diameter_mm = [49, 49]\ncount = [1, 1]\n')
    code, _, err = invoke(["run", str(f), "--solver", "random", "--seed", "1"], capsys)
    assert code == 2 and err.count("\n") == 0 and "phantom.shapes: cannot draw layout 1" in err, err


@pytest.mark.parametrize("table", [{"shapes": {"classes": ["disc"]}}, {"random": {"count": [1, 2]}}])
@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_a_layouts_seed_is_an_integer_at_least_zero(table, seed):
    name = next(iter(table))
    data = {**BASE, "phantom": {name: {**table[name], "seed": seed}}}
    with pytest.raises(ProblemError, match=rf"^{SRC}: phantom\.{name}\.seed: expected an integer( >= 0)?, got"):
        problem_from_dict(data, source=SRC)
