"""The F1-against-energy figure is readable: its elements, not its pixels, are checked."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pytest

from rasec_opt.plots import pareto_figure, pareto_front

FORMS = ["rasec", "ras", "grid_exact", "grid_exact_ur5", "grid_exact_hybrid", "random", "edge", "unc", "bands",
         "bands_energy", "lattice", "lattice_energy", "route", "route_ur5", "ei", "ils-ucb", "lse"]


def bench_rows(problem="paper_two_rings"):
    return [{"problem": problem, "solver": f, "f1_mean": 0.6 + 0.02 * i, "travel_mm_mean": 400 + 97 * ((i * 7) % 17),
             "rotation_deg_mean": 200 + 61 * ((i * 5) % 17)} for i, f in enumerate(FORMS)]


@pytest.fixture
def fig():
    f = pareto_figure(bench_rows())
    yield f
    plt.close(f)


def test_every_preset_has_its_own_look_and_a_direct_label(fig):
    for ax in fig.axes:
        looks = {}
        for line in ax.get_lines():
            if line.get_marker() not in ("None", "", None) and line.get_xdata().size:
                looks.setdefault((line.get_color(), line.get_marker()), 0)
                looks[(line.get_color(), line.get_marker())] += 1
        assert len(looks) == len(FORMS) and set(looks.values()) == {1}
        texts = {t.get_text() for t in ax.texts}
        assert {"RASEC"} | set(FORMS[1:]) <= texts


def test_short_legend_front_line_and_the_papers_point(fig):
    assert len(fig.legends) == 1
    names = [t.get_text() for t in fig.legends[0].get_texts()]
    assert len(names) == 3 and any("front" in n for n in names) and any("paper" in n for n in names)
    rows = [{"problem": r["problem"], "form": r["solver"], "f1": r["f1_mean"], "travel_mm": r["travel_mm_mean"],
             "rotation_deg": r["rotation_deg_mean"]} for r in bench_rows()]
    for ax, cost in zip(fig.axes, ("travel_mm", "rotation_deg")):
        steps = [ln for ln in ax.get_lines() if ln.get_drawstyle() == "steps-post"]
        assert len(steps) == 1
        front = pareto_front(rows, cost)
        assert list(steps[0].get_ydata())[:-1] == [r["f1"] for r in front]
        assert any(abs(ln.get_ydata()[0] - 0.952) < 1e-12 for ln in ax.get_lines() if ln.get_linestyle() == ":")
        assert "(mm)" in ax.get_xlabel() or "(deg)" in ax.get_xlabel()
        assert "F1" in ax.get_ylabel()


def test_no_paper_line_where_the_paper_reports_nothing():
    f = pareto_figure(bench_rows("random_rings"))
    try:
        assert not [ln for ax in f.axes for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    finally:
        plt.close(f)


def test_direct_labels_do_not_overlap(fig):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in fig.axes:
        boxes = [t.get_window_extent(r) for t in ax.texts if t.get_text() and not t.get_text().startswith("paper")]
        clashes = sum(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
        assert clashes == 0
