"""Figures of the energy front: final F1 against total travel and total base rotation.

One point per solver preset (bench rows) or per setting of a form (the Pareto
and budget studies), each with its own colour, marker and direct label; the
non-dominated front drawn as a staircase; RASEC and the paper's reported F1
marked. PNG, or the format the path's suffix names, like every figure of :mod:`rasec_opt.plots`.
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from .inert import inert, shown
from .targets import TargetError, check_target

__all__ = ["AS_WRITTEN", "figure_files", "pareto_figure", "pareto_front", "plot_budget", "plot_pareto", "preset_styles",
           "write_figure"]

#: Every figure function draws under these settings: a preset's name is its file's stem, and
#: text between two ``$`` would be read as mathtext (``r$\\foo$`` failed the whole figure,
#: ``m$x^2$`` was typeset), or sent to LaTeX with ``text.usetex``; the figures use neither.
AS_WRITTEN = {"text.parse_math": False, "text.usetex": False}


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
_TRAVEL = ("travel_mm", "total probe travel per episode (mm)", "travel", None)


def _panels(robots: set[str]) -> list[tuple[str, str, str, str | None]]:
    """The panels of a problem's row: (cost key, x label, title, which robot's points; None: all).
    Travel for every point; the rotation once per robot model present, default model first:
    each model's rotated joint is its own quantity (the UR5's shoulder pan is not the planar
    base bearing), so it gets its own axis and front."""
    from .robots import default_robot, robot_model, robot_names

    order = sorted(robots, key=lambda n: (n != default_robot(), robot_names().index(n) if n in robot_names() else 99))
    out = [_TRAVEL]
    for name in order:
        m = robot_model(name)
        joint = m.n_joint.removesuffix("_joint").replace("_", " ")
        out.append(("rotation_deg", f"total {joint} rotation per episode (deg, {m.label})",
                    f"{joint} rotation ({m.label})", name))
    return out


def _pareto_points(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Study rows (``form``, ``f1``, ...) or bench rows (``solver``, ``f1_mean``, ...) as points,
    each with its robot model (the row's ``robot``, else its preset file's)."""
    from .families import robot_of

    out = []
    for r in rows:
        if "f1" in r:
            p = {"problem": r["problem"], "form": r.get("form", r.get("solver")), "K": r.get("K"),
                 "f1": r["f1"], "travel_mm": r["travel_mm"], "rotation_deg": r["rotation_deg"]}
        else:
            p = {"problem": r["problem"], "form": r["solver"], "K": None, "f1": r["f1_mean"],
                 "travel_mm": r["travel_mm_mean"], "rotation_deg": r["rotation_deg_mean"]}
        p["robot"] = r.get("robot") or robot_of(str(p["form"]))
        for key, top in (("f1", 1.0), ("travel_mm", MAX_COST), ("rotation_deg", MAX_COST)):
            v = p[key]  # NaN left the front empty (an IndexError), 1e308 broke the axis ticks
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= top:
                raise ValueError(f"row {len(out) + 1} ({inert(p['problem'])}, {inert(p['form'])}): {key}: "
                                 f"expected a number in [0, {top:g}], got {shown(v)}")
        out.append(p)
    return out


#: the largest travel (mm) or rotation (deg) a results row may carry: far past any episode's
MAX_COST = 1e9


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


def _marker_boxes(ax, xy: list[tuple[float, float]], half: float = 5.0) -> list[tuple[float, float, float, float]]:
    """The pixel boxes of markers at data points ``xy`` (``half`` px each way)."""
    out = []
    for x, y in xy:
        px, py = ax.transData.transform((x, y))
        out.append((px - half, py - half, px + half, py + half))
    return out


def _place_labels(ax, items: list[tuple[float, float, str, dict]],
                  fixed: list[tuple[float, float, float, float]] = ()) -> None:
    """Direct labels beside their points: the first free spot among a few offsets (no overlaps kept
    when avoidable); a far spot gets a thin leader line. ``items``: (x, y, text, text kwargs);
    ``fixed``: pixel boxes already taken (another label, a marker without a label)."""
    renderer = ax.figure.canvas.get_renderer()  # no draw: the layout is final, the transforms are current
    frame = ax.get_window_extent(renderer)
    taken = list(fixed) + _marker_boxes(ax, [(x, y) for x, y, _, _ in items])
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


def write_figure(fig, path: str | Path, dpi: int, tight: bool = True) -> list[Path]:
    """Save and close ``fig`` at :func:`figure_files` ``(path)`` (a PNG unless ``path`` names
    another image format); returns the file.

    A PNG is written with a palette of 256 colours (Pillow's octree quantizer): a
    third of the size of the full-colour file, with its flat colours and text kept
    and a smooth colour map shown in a few dozen steps. Any other suffix is
    matplotlib's own writer.
    """
    try:
        (out,) = figure_files(path)  # a device, FIFO or socket there is refused, not written into
    except TargetError:
        plt.close(fig)
        raise
    out.parent.mkdir(parents=True, exist_ok=True)
    # a file beside it, then one rename: written whole or not at all, and a link at ``out`` is
    # replaced (as --json and bench's files are), never written through into the file it names
    tmp = out.with_name(f".{out.name}.{os.getpid()}.{secrets.token_hex(4)}{out.suffix}")
    try:
        if out.suffix.lower() == ".png":
            from PIL import Image

            with _pixels(fig, dpi, tight) as im:
                im.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE).save(tmp, optimize=True)
        else:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight" if tight else None)
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    finally:
        plt.close(fig)
    return [out]


def _pixels(fig, dpi: int, tight: bool):
    """The figure drawn at ``dpi``, as a Pillow image. Without ``tight`` its size is known, so
    the renderer's RGBA pixels are taken as they are (a full-colour PNG written and read back
    holds the same pixels and costs a third of the figure's time); a cropped figure goes
    through an in-memory PNG."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    if not tight:
        fig.savefig(buf, format="rgba", dpi=dpi)
        w, h = (int(v * dpi) for v in fig.get_size_inches())
        raw = buf.getvalue()
        if len(raw) == 4 * w * h:
            return Image.frombuffer("RGBA", (w, h), raw, "raw", "RGBA", 0, 1)
        buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None)
    buf.seek(0)
    return Image.open(buf)


@matplotlib.rc_context(AS_WRITTEN)
def plot_pareto(rows: list[dict[str, Any]], path: str | Path, problems: list[str] | None = None) -> list[Path]:
    """:func:`pareto_figure` saved at ``path`` (.png when it has no suffix); the files."""
    figure_files(path)  # refused before the figure is drawn
    return write_figure(pareto_figure(rows, problems), path, dpi=110, tight=False)


def figure_files(path: str | Path) -> list[Path]:
    """The file a figure at ``path`` is saved as: ``path`` as named when its suffix is an image
    format (.png, .svg, .pdf ...), else ``path`` + ".png" (``pareto_a.b`` -> ``pareto_a.b.png``);
    checked to be a regular file or a new path (:func:`~rasec_opt.targets.check_target`): a
    FIFO would block the save, a device take it. Call it before drawing, to fail early."""
    from matplotlib.backend_bases import FigureCanvasBase

    p = Path(path)
    known = p.suffix[1:].lower() in FigureCanvasBase.get_supported_filetypes()
    out = p if known else p.with_name(p.name + ".png")
    check_target(out, "figure")
    return [out]


@matplotlib.rc_context(AS_WRITTEN)
def plot_budget(rows: list[dict[str, Any]], path: str | Path) -> list[Path]:
    """The budget front (``reproduce --section budget``): final F1 against the travel (top row)
    and the rotation (bottom row), one column per problem family, log-scaled cost axes.

    ``route``'s front: its F1 at each hard budget, drawn at the budget (it spends at most
    that); RASEC: one point per K at its mean consumption; ``route`` re-run with each RASEC
    point's own travel and rotation as budgets: the open diamond beside it, joined by a thin
    line. Error bars: ± one standard error over the paired seeds. ``path`` without suffix
    writes a PNG; returns the files."""
    from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter
    from matplotlib.transforms import offset_copy

    figure_files(path)  # refused before the figure is drawn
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
    return write_figure(fig, path, dpi=130, tight=False)


def _paper_label(ax, paper: float, markers: list[tuple[float, float, float, float]]):
    """The paper's F1 line's label, at the end of the line (left or right, above or below) that
    covers no marker; returns its pixel box and the line's, for the direct labels to keep clear of."""
    renderer = ax.figure.canvas.get_renderer()
    best = None
    for xa, ha in ((0.995, "right"), (0.005, "left")):
        for dy, va in ((2, "bottom"), (-2, "top")):
            t = ax.annotate(f"paper: {paper:.3f}", (xa, paper), xycoords=("axes fraction", "data"), xytext=(0, dy),
                            textcoords="offset points", fontsize=7, color="tab:red", ha=ha, va=va)
            e = t.get_window_extent(renderer)
            box = (e.x0 - 1, e.y0 - 1, e.x1 + 1, e.y1 + 1)
            hit = sum(max(0, min(box[2], m[2]) - max(box[0], m[0])) * max(0, min(box[3], m[3]) - max(box[1], m[1]))
                      for m in markers)
            if best is None or hit < best[0]:
                if best is not None:
                    best[1].remove()
                best = (hit, t, box)
            else:
                t.remove()
    frame = ax.get_window_extent(renderer)
    _, py = ax.transData.transform((0.0, paper))
    return [best[2], (frame.x0, py - 1.5, frame.x1, py + 1.5)]


@matplotlib.rc_context(AS_WRITTEN)
def pareto_figure(rows: list[dict[str, Any]], problems: list[str] | None = None):
    """Final F1 against total travel and against total base rotation, one row of panels per problem.

    One point per preset (bench rows) or per setting of each form (the Pareto
    study's rows, joined by a thin line per form); every preset or form has
    its own colour and marker and a direct label. The non-dominated front
    (highest F1 for its cost or less) is the black staircase; RASEC is the red
    circle; the paper's reported RASEC F1 is the dotted line (the paper gives no
    absolute travel or rotation). The UR5's rotation is its shoulder-pan
    joint's, not the planar base bearing's: UR5 presets get their own rotation
    panel and front, and are marked "(UR5)" in the travel panel, whose
    millimetres are the probe's on both models. ``problems``: only these (default all).
    """
    from .paper import reported_f1

    pts = _pareto_points(rows)
    probs = [p for p in dict.fromkeys(r["problem"] for r in pts) if problems is None or p in problems]
    styles = preset_styles(list(dict.fromkeys(r["form"] for r in pts)))
    robots = {r["robot"] for r in pts if r["problem"] in probs}
    from .robots import default_robot, robot_model

    panels = _panels(robots)
    widths = [1.0 if pn[3] in (None, default_robot()) else 0.6 for pn in panels]
    fig, axes = plt.subplots(len(probs), len(panels), figsize=(6.4 * sum(widths) + 0.4, 5.2 * len(probs)),
                             squeeze=False, gridspec_kw={"width_ratios": widths})
    todo = []
    for i, prob in enumerate(probs):
        for j, (cost, xlabel, what, robot) in enumerate(panels):
            ax = axes[i, j]
            R = [r for r in pts if r["problem"] == prob and (robot is None or r["robot"] == robot)]
            if not R:
                ax.set_axis_off()
                continue
            front = pareto_front(R, cost)
            xs = [r[cost] for r in R]
            span = max(xs) - min(xs) or max(1.0, 0.2 * max(xs))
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
                if robot is None and last["robot"] != default_robot():
                    name += f" ({robot_model(last['robot']).label})"
                if is_rasec and len(F) > 1:
                    for r in F:
                        if r.get("K") is not None:
                            labels.append((r[cost], r["f1"], f"K={r['K']:g}", {"fontsize": 7, "color": col}))
                labels.append((last[cost], last["f1"], name,
                               {"fontsize": 8, "color": col, "fontweight": "bold" if is_rasec else "normal"}))
            paper = reported_f1(prob)
            lo = min(r["f1"] for r in R)
            hi = max([r["f1"] for r in R] + ([paper] if paper else []))
            ax.set_xlim(min(xs) - 0.08 * span, max(xs) + 0.12 * span)
            ax.set_ylim(lo - 0.08 * (hi - lo + 1e-3), hi + 0.1 * (hi - lo + 1e-3))
            ax.set_xlabel(f"{xlabel}\n(less is better)", fontsize=9)
            ax.set_ylabel("final F1  (higher is better)", fontsize=9)
            ax.set_title(f"{prob}: F1 against {what}" if j == 0 else f"F1 against {what}", fontsize=10.5)
            ax.grid(alpha=0.3)
            if paper is not None:
                ax.axhline(paper, color="tab:red", ls=":", lw=1.2, zorder=1,
                           label="the paper's reported RASEC F1 (its own sample; it reports no travel or rotation)")
            todo.append((ax, labels, paper, [(r[cost], r["f1"]) for r in R]))
    fig.suptitle("Each marker: one solver preset or setting (mean over seeded trials). Up and to the left is better.",
                 fontsize=10, y=1 - 0.1 / (5.2 * len(probs)))
    handles, names = axes[0, 0].get_legend_handles_labels()
    w, h = fig.get_size_inches()  # fixed margins in inches: no tight-layout pass over every tick label
    fig.subplots_adjust(left=0.7 / w, right=1 - 0.2 / w, bottom=1.0 / h, top=1 - 0.75 / h, wspace=0.22,
                        hspace=0.3)
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=8, frameon=False)
    for ax, labels, paper, xy in todo:  # placed in the final layout's pixels
        fixed = [] if paper is None else _paper_label(ax, paper, _marker_boxes(ax, xy, 6.0))
        _place_labels(ax, sorted(labels, key=lambda t: (t[2] != "RASEC", -t[1])), fixed)
    return fig
