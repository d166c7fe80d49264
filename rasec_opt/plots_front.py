"""Figures of the energy front: final F1 against total travel and total base rotation.

One point per solver preset (bench rows) or per setting of a form (the Pareto
and budget studies), each with its own colour, marker and direct label; the
non-dominated front drawn as a staircase; RASEC and the paper's reported F1
marked. PNG and SVG by the path's suffix, like every figure of :mod:`rasec_opt.plots`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from .targets import check_target

__all__ = ["figure_files", "pareto_figure", "pareto_front", "plot_budget", "plot_pareto", "preset_styles"]


def pareto_front(R: list[dict[str, Any]], cost: str) -> list[dict[str, Any]]:
    """The non-dominated rows of ``R``: each has a higher ``f1`` than every row costing
    as much or less in ``cost`` (a key such as ``travel_mm``), cheapest first."""
    pts = sorted(R, key=lambda r: (r[cost], -r["f1"]))
    front, best = [], -math.inf
    for r in pts:
        if r["f1"] > best:
            front.append(r)
            best = r["f1"]
    return front


#: 13 markers against 14 colours: no two of the first 182 forms look alike
_MARKERS = ("s", "D", "^", "v", "P", "X", "<", ">", "p", "h", "*", "d", "H")
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:gray",
            "tab:olive", "tab:cyan", "navy", "darkgoldenrod", "teal", "indigo", "sienna")
_COSTS = (("travel_mm", "total probe travel per episode (mm)", "travel"),
          ("rotation_deg", "total base rotation per episode (deg)", "base rotation"))


def _pareto_points(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Study rows (``form``, ``f1``, ...) or bench rows (``solver``, ``f1_mean``, ...) as points."""
    out = []
    for r in rows:
        if "f1" in r:
            out.append({"problem": r["problem"], "form": r.get("form", r.get("solver")), "K": r.get("K"),
                        "f1": r["f1"], "travel_mm": r["travel_mm"], "rotation_deg": r["rotation_deg"]})
        else:
            out.append({"problem": r["problem"], "form": r["solver"], "K": None, "f1": r["f1_mean"],
                        "travel_mm": r["travel_mm_mean"], "rotation_deg": r["rotation_deg_mean"]})
    return out


def preset_styles(forms: list[str]) -> dict[str, tuple[str, str]]:
    """A colour and marker per form, RASEC always red circles; stable in the order given."""
    out, i = {}, 0
    for f in forms:
        if f == "rasec":
            out[f] = ("tab:red", "o")
        else:
            out[f] = (_COLOURS[i % len(_COLOURS)], _MARKERS[i % len(_MARKERS)])
            i += 1
    return out


def _place_labels(ax, items: list[tuple[float, float, str, dict]]) -> None:
    """Direct labels beside their points: the first free spot among a few offsets (no overlaps kept
    when avoidable); a far spot gets a thin leader line. ``items``: (x, y, text, text kwargs)."""
    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    taken = []
    for x, y, _, _ in items:  # the markers themselves
        px, py = ax.transData.transform((x, y))
        taken.append((px - 5, py - 5, px + 5, py + 5))
    offsets = [(7, 3), (7, -11), (-7, 3), (-7, -11), (0, 9), (0, -16), (14, 14), (14, -22), (-14, 14),
               (-14, -22), (28, 4), (-28, 4), (0, 24), (0, -30), (30, 22), (-30, 22), (30, -30), (-30, -30),
               (50, 34), (-50, 34), (50, -44), (-50, -44), (64, 0), (-64, 0), (0, 46), (0, -52)]

    def overlap(b):
        return sum(max(0, min(b[2], t[2]) - max(b[0], t[0])) * max(0, min(b[3], t[3]) - max(b[1], t[1]))
                   for t in taken)

    for x, y, text, kw in items:
        best = None
        for dx, dy in offsets:
            ha = "left" if dx > 0 else "right" if dx < 0 else "center"
            t = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", ha=ha, va="bottom", **kw)
            e = t.get_window_extent(renderer)
            box = (e.x0 - 1, e.y0 - 1, e.x1 + 1, e.y1 + 1)
            outside = (e.x0 < frame.x0) or (e.x1 > frame.x1) or (e.y0 < frame.y0) or (e.y1 > frame.y1)
            score = overlap(box) + (1e6 if outside else 0)
            if best is None or score < best[0]:
                if best is not None:
                    best[1].remove()
                best = (score, t, box, (dx, dy))
            else:
                t.remove()
            if score == 0:
                break
        _, t, box, (dx, dy) = best
        if abs(dx) + abs(dy) > 25:  # far from its point: a thin leader line
            t.remove()
            ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", ha=t.get_ha(), va="bottom",
                        arrowprops={"arrowstyle": "-", "lw": 0.5, "color": kw.get("color", "0.3"),
                                    "shrinkA": 0, "shrinkB": 3}, **kw)
        taken.append(box)


def plot_pareto(rows: list[dict[str, Any]], path: str | Path, problems: list[str] | None = None) -> list[Path]:
    """:func:`pareto_figure` saved as PNG + SVG (``path`` without suffix, or .png/.svg); the files."""
    files = figure_files(path)  # a device, FIFO or socket there is refused before the figure is drawn
    fig = pareto_figure(rows, problems)
    files[0].parent.mkdir(parents=True, exist_ok=True)
    for f in files:
        fig.savefig(f, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return files


def figure_files(path: str | Path) -> list[Path]:
    """The PNG and SVG a front figure at ``path`` is saved as (``path`` without suffix, or
    .png/.svg), each checked to be a regular file or a new path
    (:func:`~rasec_opt.targets.check_target`): a FIFO would block the save, a device take it."""
    p = Path(path)
    base = p.with_suffix("") if p.suffix in (".png", ".svg") else p
    files = [base.with_suffix(".png"), base.with_suffix(".svg")]
    for f in files:
        check_target(f, "figure")
    return files


def plot_budget(rows: list[dict[str, Any]], path: str | Path) -> list[Path]:
    """The budget front (``reproduce --section budget``): final F1 against the travel (top row)
    and the rotation (bottom row), one column per problem family, log-scaled cost axes.

    ``route``'s front: its F1 at each hard budget, drawn at the budget (it spends at most
    that); RASEC: one point per K at its mean consumption; ``route`` re-run with each RASEC
    point's own travel and rotation as budgets: the open diamond beside it, joined by a thin
    line. Error bars: ± one standard error over the paired seeds. ``path`` without suffix (or
    .png/.svg) writes PNG and SVG; returns the files."""
    from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter
    from matplotlib.transforms import offset_copy

    pts = [r for r in rows if r["solver"] != "compare"]
    probs = list(dict.fromkeys(r["problem"] for r in pts))
    labels = {"paper_two_rings": "two rings", "paper_three_rings": "three rings", "random_rings": "random layouts"}
    fig, axes = plt.subplots(2, len(probs), figsize=(4.4 * len(probs) + 0.6, 8.0), squeeze=False)
    costs = (("travel_budget_mm", "travel_mm", "total travel per episode (mm)", (150, 200, 300, 400, 600, 1000, 1500)),
             ("rotation_budget_deg", "rotation_deg", "total base rotation per episode (deg)",
              (50, 70, 100, 150, 200, 300, 500, 1000)))
    for j, prob in enumerate(probs):
        R = [r for r in pts if r["problem"] == prob]
        front = sorted((r for r in R if r["solver"] == "route" and r.get("at_rasec_K") is None),
                       key=lambda r: r["travel_budget_mm"])
        at = {r["at_rasec_K"]: r for r in R if r["solver"] == "route" and r.get("at_rasec_K") is not None}
        rasec = sorted((r for r in R if r["solver"] == "rasec"), key=lambda r: r["travel_mm"])
        n = max(r.get("trials", len(r["f1_trials"])) for r in R)
        for i, (bkey, ckey, xlabel, ticks) in enumerate(costs):
            ax = axes[i, j]
            se = lambda rr: [r.get("f1_se", float("nan")) for r in rr]
            ax.errorbar([r[bkey] for r in front], [r["f1"] for r in front], yerr=se(front), color="tab:blue",
                        marker="o", ms=6, lw=1.6, capsize=3, zorder=3,
                        label="route, hard budgets (at the budget: B mm, 0.475·B deg)")
            ax.errorbar([r[ckey] for r in rasec], [r["f1"] for r in rasec], yerr=se(rasec), color="tab:red",
                        marker="s", ms=6, lw=0, elinewidth=1.2, capsize=3, zorder=3,
                        label="RASEC, K_d = K_β = K (at its mean use; unbudgeted)")
            shift = offset_copy(ax.transData, fig=fig, x=6, y=0, units="points")
            for r in rasec:
                q = at.get(r["K"])
                if q is None:
                    continue
                ax.plot([r[ckey], q[bkey]], [r["f1"], q["f1"]], color="0.55", lw=0.8, ls=":", zorder=2,
                        transform=shift)
                ax.errorbar([q[bkey]], [q["f1"]], yerr=[q.get("f1_se", float("nan"))], color="tab:blue",
                            marker="D", mfc="white", ms=6, lw=0, elinewidth=1.0, capsize=2, zorder=4,
                            transform=shift, label="route with that RASEC setting's travel and rotation as budgets"
                            if r is rasec[0] else None)
            ax.set_xscale("log")
            lo = min([r[bkey] for r in front] + [r[ckey] for r in rasec])
            hi = max([r[bkey] for r in front] + [r[ckey] for r in rasec])
            ax.set_xlim(lo / 1.15, hi * 1.15)
            ax.xaxis.set_major_locator(FixedLocator([t for t in ticks if lo / 1.15 <= t <= hi * 1.15]))
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_locator(NullLocator())
            ax.set_xlabel(xlabel + ", log scale", fontsize=9)
            ax.set_ylabel("final F1 (60 probes)", fontsize=9)
            ax.set_title(f"{labels.get(prob, prob)}" + (f" 0–{n - 1}" if prob == "random_rings" else "")
                         + f" ({n} paired seeds)", fontsize=10)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=8)
            _place_labels(ax, [(r[ckey], r["f1"], f"K={r['K']:g}", {"fontsize": 8, "color": "tab:red"})
                               for r in rasec])
    fig.suptitle("F1 against the episode budget, hard per-step limits M = 10 mm, N = 5° (error bars: ± 1 SE)",
                 fontsize=11)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.legend(handles, names, loc="lower center", ncol=min(3, len(names)), fontsize=8, frameon=False)
    try:
        files = figure_files(path)
    except ValueError:
        plt.close(fig)
        raise
    files[0].parent.mkdir(parents=True, exist_ok=True)
    for f in files:
        fig.savefig(f, dpi=130)
    plt.close(fig)
    return files


def pareto_figure(rows: list[dict[str, Any]], problems: list[str] | None = None):
    """Final F1 against total travel and against total base rotation, one row of panels per problem.

    One point per preset (bench rows) or per setting of each form (the Pareto
    study's rows, joined by a thin line per form); every preset or form has
    its own colour and marker and a direct label. The non-dominated front
    (highest F1 for its cost or less) is the black staircase; RASEC is the red
    circle; the paper's reported RASEC F1 is the dotted line (the paper gives no
    absolute travel or rotation). ``problems``: only these (default all).
    """
    from .paper import reported_f1

    pts = _pareto_points(rows)
    probs = [p for p in dict.fromkeys(r["problem"] for r in pts) if problems is None or p in problems]
    styles = preset_styles(list(dict.fromkeys(r["form"] for r in pts)))
    fig, axes = plt.subplots(len(probs), 2, figsize=(13, 5.2 * len(probs)), squeeze=False)
    for i, prob in enumerate(probs):
        R = [r for r in pts if r["problem"] == prob]
        for j, (cost, xlabel, what) in enumerate(_COSTS):
            ax = axes[i, j]
            front = pareto_front(R, cost)
            xs = [r[cost] for r in R]
            span = max(xs) - min(xs) or 1.0
            fx = [r[cost] for r in front] + [max(xs) + 0.04 * span]
            ax.plot(fx, [r["f1"] for r in front] + [front[-1]["f1"]], drawstyle="steps-post", color="k",
                    lw=1.4, alpha=0.75, zorder=1, label="non-dominated front (no preset has higher F1 for less)")
            labels = []
            for form in dict.fromkeys(r["form"] for r in R):
                F = sorted((r for r in R if r["form"] == form), key=lambda r: r[cost])
                col, mk = styles[form]
                is_rasec = form == "rasec"
                ax.plot([r[cost] for r in F], [r["f1"] for r in F], marker=mk, color=col, ls="-" if len(F) > 1 else "",
                        lw=0.8, ms=9 if is_rasec else 6.5, mec="k" if is_rasec else col, mew=1.0, alpha=0.9,
                        zorder=3 if is_rasec else 2, label="RASEC (the paper's method)" if is_rasec else None)
                last = F[-1]
                name = "RASEC" if is_rasec else form
                if is_rasec and len(F) > 1:
                    for r in F:
                        if r.get("K") is not None:
                            labels.append((r[cost], r["f1"], f"K={r['K']:g}", {"fontsize": 7, "color": col}))
                labels.append((last[cost], last["f1"], name,
                               {"fontsize": 8, "color": col, "fontweight": "bold" if is_rasec else "normal"}))
            paper = reported_f1(prob)
            lo = min(r["f1"] for r in R)
            hi = max([r["f1"] for r in R] + ([paper] if paper else []))
            if paper is not None:
                ax.axhline(paper, color="tab:red", ls=":", lw=1.2, zorder=1,
                           label="the paper's reported RASEC F1 (its own sample; it reports no travel or rotation)")
                ax.annotate(f"paper: {paper:.3f}", (0.005, paper), xycoords=("axes fraction", "data"),
                            xytext=(0, 2), textcoords="offset points", fontsize=7, color="tab:red")
            ax.set_xlim(min(xs) - 0.08 * span, max(xs) + 0.12 * span)
            ax.set_ylim(lo - 0.08 * (hi - lo + 1e-3), hi + 0.1 * (hi - lo + 1e-3))
            ax.set_xlabel(f"{xlabel}  (less is better)")
            ax.set_ylabel("final F1  (higher is better)")
            ax.set_title(f"{prob}: F1 against {what}", fontsize=11)
            ax.grid(alpha=0.3)
            _place_labels(ax, sorted(labels, key=lambda t: (t[2] != "RASEC", -t[1])))
    fig.suptitle("Each marker: one solver preset or setting (mean over seeded trials). Up and to the left is better.",
                 fontsize=10, y=1.0)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.tight_layout(rect=(0, 0.045 / len(probs), 1, 1))
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=8, frameon=False)
    return fig
