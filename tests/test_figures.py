"""The figures are readable: their elements, not their pixels, are checked (and their file sizes)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

from rasec_opt.plots import pareto_figure, pareto_front, plot_curves, plot_kernels

FORMS = ["rasec", "ras", "grid_exact", "grid_exact_ur5", "grid_exact_hybrid", "random", "edge", "unc", "bands",
         "bands_energy", "lattice", "lattice_energy", "route", "route_ur5", "ei", "ils-ucb", "lse"]
UR5 = {"grid_exact_ur5", "route_ur5"}


def bench_rows(problem="paper_two_rings"):
    return [{"problem": problem, "solver": f, "f1_mean": 0.6 + 0.02 * i, "travel_mm_mean": 400 + 97 * ((i * 7) % 17),
             "rotation_deg_mean": (200 + 61 * ((i * 5) % 17)) / (10 if f in UR5 else 1),
             "robot": "ur5" if f in UR5 else "planar"} for i, f in enumerate(FORMS)]


@pytest.fixture(scope="module")
def fig():
    f = pareto_figure(bench_rows())
    yield f
    plt.close(f)


def _looks(ax):
    looks = {}
    for line in ax.get_lines():
        if line.get_marker() not in ("None", "", None) and line.get_xdata().size:
            looks[(line.get_color(), line.get_marker())] = looks.get((line.get_color(), line.get_marker()), 0) + 1
    return looks


def test_every_preset_has_its_own_look_and_a_direct_label(fig):
    travel, planar, ur5 = fig.axes
    for ax, forms in ((travel, FORMS), (planar, [f for f in FORMS if f not in UR5]), (ur5, sorted(UR5))):
        looks = _looks(ax)
        assert len(looks) == len(forms) and set(looks.values()) == {1}
        texts = {t.get_text().removesuffix(" (UR5)") for t in ax.texts}
        assert {"RASEC" if f == "rasec" else f for f in forms} <= texts


def test_the_ur5_has_its_own_rotation_panel_and_front(fig):
    """Shoulder-pan degrees are not planar base-bearing degrees: never on one axis or one front."""
    travel, planar, ur5 = fig.axes
    assert "UR5" in ur5.get_xlabel() and "planar" in planar.get_xlabel()
    assert {t.get_text() for t in travel.texts} >= {"route_ur5 (UR5)", "grid_exact_ur5 (UR5)"}
    rows = [{"f1": r["f1_mean"], "rotation_deg": r["rotation_deg_mean"], "robot": r["robot"]} for r in bench_rows()]
    for ax, robot in ((planar, "planar"), (ur5, "ur5")):
        (steps,) = [ln for ln in ax.get_lines() if ln.get_drawstyle() == "steps-post"]
        front = pareto_front([r for r in rows if r["robot"] == robot], "rotation_deg")
        assert list(steps.get_ydata())[:-1] == [r["f1"] for r in front]


def test_short_legend_front_line_and_the_papers_point(fig):
    assert len(fig.legends) == 1
    names = [t.get_text() for t in fig.legends[0].get_texts()]
    assert len(names) == 3 and any("front" in n for n in names) and any("paper" in n for n in names)
    rows = [{"problem": r["problem"], "form": r["solver"], "f1": r["f1_mean"], "travel_mm": r["travel_mm_mean"]}
            for r in bench_rows()]
    travel = fig.axes[0]
    (steps,) = [ln for ln in travel.get_lines() if ln.get_drawstyle() == "steps-post"]
    assert list(steps.get_ydata())[:-1] == [r["f1"] for r in pareto_front(rows, "travel_mm")]
    for ax in fig.axes:
        assert any(abs(ln.get_ydata()[0] - 0.952) < 1e-12 for ln in ax.get_lines() if ln.get_linestyle() == ":")
        assert "(mm)" in ax.get_xlabel() or "(deg" in ax.get_xlabel()
        assert "F1" in ax.get_ylabel()


def test_no_paper_line_where_the_paper_reports_nothing():
    f = pareto_figure(bench_rows("random_rings"))
    try:
        assert not [ln for ax in f.axes for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    finally:
        plt.close(f)


def test_no_label_covers_another_label_or_a_marker(fig):
    """The paper's label too: it once sat on a marker."""
    r = fig.canvas.get_renderer()
    for ax in fig.axes:
        boxes = [t.get_window_extent(r) for t in ax.texts if t.get_text()]
        assert any(t.get_text().startswith("paper") for t in ax.texts)
        clashes = sum(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
        assert clashes == 0
        marks = [ax.transData.transform((x, y)) for ln in ax.get_lines() if ln.get_marker() not in ("None", "", None)
                 for x, y in zip(ln.get_xdata(), ln.get_ydata())]
        for b in boxes:
            assert not [m for m in marks if b.x0 + 1 < m[0] < b.x1 - 1 and b.y0 + 1 < m[1] < b.y1 - 1]


def _episodes():
    rng = np.random.default_rng(0)
    out = []
    for i, s in enumerate(FORMS):
        for seed in range(2):
            f1 = np.clip(np.linspace(0.2, 0.6 + 0.02 * i, 12) + 0.02 * rng.standard_normal(12), 0, 1)
            out.append({"problem": "paper_two_rings", "solver": s, "seed": seed, "f1_curve": list(f1),
                        "travel_curve_mm": list(np.arange(12.0) * (5 + i)),
                        "rotation_curve_deg": list(np.arange(12.0) * (2 + i))})
    return out


def test_curves_are_small_multiples_one_column_per_family(tmp_path, monkeypatch):
    """No panel holds more than one family, and no two lines of a panel look alike; RASEC is in every panel."""
    from rasec_opt import plots

    seen = []
    monkeypatch.setattr(plots, "save_figure", lambda f, path, **kw: seen.append(f) or [path])
    plot_curves(_episodes(), tmp_path / "curves")
    (f,) = seen
    panels = [ax for ax in f.axes if ax.get_lines()]
    assert len(panels) == 3 * 4  # F1, travel, rotation x baselines, grid, region models, route
    for ax in panels:
        lines = [ln for ln in ax.get_lines() if ln.get_label() and not ln.get_label().startswith("_")]
        assert len(lines) <= 8 and "RASEC" in {ln.get_label() for ln in lines}
        assert len({ln.get_color() for ln in lines}) == len(lines)
    plt.close(f)


def test_kernels_png_is_small_one_colour_bar_and_no_contours(tmp_path, monkeypatch):
    import matplotlib.contour

    from rasec_opt import plots

    seen = []
    real = plots.save_figure
    monkeypatch.setattr(plots, "save_figure", lambda f, path, **kw: seen.append(f) or real(f, path, **kw))
    (png,) = plot_kernels(tmp_path / "kernels")
    (f,) = seen
    assert png.suffix == ".png" and 1000 < png.stat().st_size < 300_000
    assert not [c for ax in f.axes for c in ax.get_children() if isinstance(c, matplotlib.contour.ContourSet)]
    images = [im for ax in f.axes for im in ax.images]
    assert len(images) == 8 and sum(im.colorbar is not None for im in images) == 1
    assert len({im.get_clim() for im in images}) == 1  # one colour scale for every matrix


def test_maps_share_one_colour_scale_one_colour_bar_and_readable_titles(tmp_path, monkeypatch):
    from rasec_opt import plots
    from rasec_opt.episode import run_episode
    from rasec_opt.problem import load_problem

    p = load_problem("paper_two_rings")
    res = [run_episode(p, s, seed=0, n_probes=6) for s in ("rasec", "random", "unc")]
    seen = []
    real = plots.save_figure
    monkeypatch.setattr(plots, "save_figure", lambda f, path, **kw: seen.append(f) or real(f, path, **kw))
    (png,) = plots.plot_maps(res, tmp_path / "maps")
    (f,) = seen
    images = [im for ax in f.axes for im in ax.images]
    assert len(images) == 3 and sum(im.colorbar is not None for im in images) == 1
    assert len({im.get_clim() for im in images}) == 1
    (cbar,) = [im.colorbar for im in images if im.colorbar is not None]
    assert "sensor units" in cbar.ax.get_ylabel()
    assert all(ax.title.get_fontsize() >= 9 for ax in f.axes if ax.images)
    assert png.stat().st_size < 500_000


def test_every_committed_figure_is_a_small_png():
    """A reader's page loads: no committed figure over 500 kB, the kernels under 300 kB, no SVG."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    figures = [p for d in ("benchmarks/results", "docs") for p in (root / d).rglob("*") if p.suffix in (".png", ".svg")]
    assert figures
    assert not [p for p in figures if p.suffix == ".svg"]
    assert not [(p.name, p.stat().st_size) for p in figures if p.stat().st_size > 500_000]
    assert (root / "benchmarks/results/figures/kernels.png").stat().st_size < 300_000
