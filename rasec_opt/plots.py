"""Matplotlib figures (Agg backend; PNG, or the format the path's suffix names)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .plots_front import (
    AS_WRITTEN,
    pareto_figure,
    pareto_front,
    plot_budget,
    plot_pareto,
    write_figure,
)
from .stats import std

if TYPE_CHECKING:
    from .bench_task import MapView
    from .episode import EpisodeResult

__all__ = [
    "KERNEL_PANELS",
    "bench_figures",
    "draw_map",
    "pareto_figure",
    "pareto_front",
    "plot_budget",
    "plot_curves",
    "plot_joints",
    "plot_kernels",
    "plot_map",
    "plot_maps",
    "plot_pareto",
    "save_figure",
]


def save_figure(fig, path: str | Path, dpi: int = 110, tight: bool = True) -> list[Path]:
    """Save ``fig`` at ``path`` and close it; a path without suffix is written as .png.

    PNG at ``dpi`` (256 colours, :func:`~rasec_opt.plots_front.write_figure`) by
    default: a bench figure is a few hundred kB and takes well under a second to
    write, where the SVG of a map or a kernel matrix (one element per cell) is
    megabytes and seconds. Name a ``.svg`` (or ``.pdf``) path for vector output.
    ``tight``: crop to the drawn artists (one more draw; a figure laid out with
    fixed margins passes False).
    """
    return write_figure(fig, path, dpi, tight)


def _margins(fig, left: float, right: float, bottom: float, top: float, **space) -> None:
    """Fixed margins in inches (no tight-layout pass: it measures every tick label of every
    panel, most of a small-multiples figure's drawing time)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h, **space)


@matplotlib.rc_context(AS_WRITTEN)
def draw_map(ax, result: EpisodeResult | MapView, title: str | None = None, legend: bool = True,
             colorbar: bool = True, vlim: tuple[float, float] | None = None):
    """Estimated map in the sensor's units, true boundaries, probe path and recommended cut.

    ``result``: an episode's result, or its :class:`~rasec_opt.bench_task.MapView` (what a
    bench worker hands back). The colour scale follows the sensor's polarity: soft tissue is bright
    either way, and the colour bar says "softness" or "hardness". With
    ``legend`` the key sits below the map (not over it); :func:`plot_maps`
    draws one key and one colour bar for all panels instead (``legend`` and
    ``colorbar`` False, ``vlim`` the shared colour range). Returns the image.
    """
    from .bench_task import map_view  # lazy: a figure worker drawing curves needs no solvers

    view = map_view(result)
    xs, ys = view.axes
    est = view.estimate
    extent = (xs[0], xs[-1], ys[0], ys[-1])
    hardness = est.soft_when == "low"
    lo, hi = vlim if vlim is not None else (None, None)
    im = ax.imshow(est.image(), origin="lower", extent=extent, cmap="viridis_r" if hardness else "viridis",
                   aspect="equal", vmin=lo, vmax=hi, interpolation="nearest")
    ax.contour(xs, ys, est.image(), levels=[est.level], colors="w", linewidths=1.0, linestyles="--")
    ax.plot([], [], color="0.45", ls="--", lw=1.0, label="estimated boundary (μ = h, white dashed)")
    if view.truth_image is not None:  # an image phantom: the true boundary is its level set
        ax.contour(xs, ys, view.truth_image, levels=[0.5], colors="tab:red", linewidths=1.2)
    if view.outlines or view.truth_image is not None:
        for v in view.outlines:
            ax.plot(v[:, 0], v[:, 1], color="tab:red", lw=1.2)
        ax.plot([], [], color="tab:red", lw=1.2, label="true boundary")
    P = view.probes
    ax.plot(P[:, 0], P[:, 1], "-", color="0.85", lw=0.6, alpha=0.8)
    ax.scatter(P[:, 0], P[:, 1], s=9, c="k", edgecolors="w", linewidths=0.3, zorder=3, label="probes, in order")
    ax.scatter(P[:1, 0], P[:1, 1], s=30, marker="s", c="tab:orange", zorder=4, label="start")
    best = est.incision.best
    if best is not None:
        x0, x1, y0, y1 = best.extent_mm
        ax.add_patch(plt.Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False,
                                   ec="tab:pink", lw=1.5, ls=":"))
        ax.plot(*best.cut_mm, marker="X", ms=10, color="tab:pink", mec="k", zorder=5, ls="",
                label="recommended cut (zone dotted)")
    ax.set_xlim(extent[0], extent[1])  # a zone's outline may reach past the patch
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    f = view.final
    quality = f"F1 {f['f1']:.3f}" if math.isfinite(f["f1"]) else f"{len(P)} recorded probes"
    cut = f", cut P(soft) {best.cut_confidence:.2f}" if best is not None else ", no cut"
    ax.set_title((title or f"{view.solver} on {view.problem}: {quality}, "
                  f"{f['travel_mm']:.0f} mm, {f['rotation_deg']:.0f}°") + ("" if title else cut), fontsize=9)
    if legend:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=7, frameon=False)
    if colorbar:
        plt.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=map_scale_label(est.soft_when))
    return im


def map_scale_label(soft_when: str) -> str:
    """The colour bar's label of a map: what μ is, in the sensor's units, and which end is soft."""
    what = "hardness" if soft_when == "low" else "softness"
    return f"estimated {what} μ (sensor units; soft reads {'low' if soft_when == 'low' else 'high'})"


@matplotlib.rc_context(AS_WRITTEN)
def plot_map(result: EpisodeResult, path: str | Path) -> list[Path]:
    """One episode's map (softness, or hardness for soft_when = "low") with probes, true boundaries and the cut (paper Fig. 3)."""
    fig, ax = plt.subplots(figsize=(5.4, 5.2))
    draw_map(ax, result)
    return save_figure(fig, path, dpi=130)


@matplotlib.rc_context(AS_WRITTEN)
def plot_maps(results: list[EpisodeResult] | list[MapView], path: str | Path, ncols: int = 6,
              titles: list[str] | None = None) -> list[Path]:
    """One hardness-map panel per run (paper Fig. 3): e.g. one per solver preset,
    same problem and seed, on one colour scale with one colour bar and one key.
    ``results``: episode results, or the :class:`~rasec_opt.bench_task.MapView` of each.
    ``titles`` defaults to the preset, its F1, travel and rotation."""
    from .bench_task import map_view

    results = [map_view(r) for r in results]
    n = len(results)
    if n == 0:
        raise ValueError("plot_maps: no results to draw")
    ncols = max(1, min(ncols, n))
    nrows = -(-n // ncols)
    images = [r.estimate.image() for r in results]
    vlim = (min(float(np.nanmin(a)) for a in images), max(float(np.nanmax(a)) for a in images))
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.7 * ncols + 1.0, 3.15 * nrows + 1.0), squeeze=False,
                             sharex=True, sharey=True)
    im = None
    for i, ax in enumerate(axes.flat):
        if i >= n:
            ax.set_axis_off()
            continue
        r = results[i]
        f = r.final
        title = titles[i] if titles else (f"{r.solver}\nF1 {f['f1']:.3f} · {f['travel_mm']:.0f} mm · "
                                          f"{f['rotation_deg']:.0f}°")
        im = draw_map(ax, r, title=title, legend=False, colorbar=False, vlim=vlim)
        ax.tick_params(labelsize=7)
        if i % ncols:
            ax.set_ylabel("")
        if i < n - ncols:
            ax.set_xlabel("")
    fig.suptitle(f"{results[0].problem}, seed {results[0].seed}, {results[0].n_probes} probes: the map each preset "
                 "estimates (title: F1 · total travel · total base rotation)", fontsize=12)
    handles, names = axes.flat[0].get_legend_handles_labels()
    _margins(fig, 0.7, 1.3, 0.85, 0.75, wspace=0.08, hspace=0.32)
    w, h = fig.get_size_inches()
    cax = fig.add_axes((1 - 1.05 / w, 0.85 / h, 0.15 / w, 1 - 1.6 / h))
    fig.colorbar(im, cax=cax, label=map_scale_label(results[0].estimate.soft_when))
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=9, frameon=False)
    return save_figure(fig, path, dpi=100, tight=False)


def _band(curves: list[list[float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    T = min(len(c) for c in curves)
    A = np.array([c[:T] for c in curves], dtype=float)
    m = A.mean(axis=0)
    s = std(A, axis=0)
    return np.arange(1, T + 1), m, m - s, m + s


#: colours inside one family's panels (red is RASEC's, drawn in every panel)
_FAMILY_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:gray",
                   "tab:olive", "tab:cyan")
_FAMILY_MARKERS = ("s", "D", "^", "v", "P", "X", "<", ">", "h")


@matplotlib.rc_context(AS_WRITTEN)
def plot_curves(episodes: list[dict], path: str | Path, title: str | None = None) -> list[Path]:
    """F1, cumulative travel and cumulative rotation vs iteration (paper Fig. 4), small multiples.

    ``episodes``: the benchmark's episode summaries (keys ``solver``,
    ``f1_curve``, ``travel_curve_mm``, ``rotation_curve_deg``) for one
    problem. One column per solver family (:mod:`rasec_opt.families`), a row
    per quantity on a shared scale; RASEC, the paper's method, is the red
    reference line in every panel. Lines: mean over trials, band = ±1 std.
    """
    from .families import family_of, group_by_family, is_ur5

    if not episodes:
        raise ValueError("plot_curves: no episodes to draw")
    solvers = list(dict.fromkeys(e["solver"] for e in episodes))
    groups = group_by_family(solvers)
    ref = "rasec" if "rasec" in solvers else None
    cols = {f: ps for f, ps in groups.items() if ps != [ref]} or groups
    panels = (("f1_curve", "F1 of the estimated region"), ("travel_curve_mm", "cumulative travel (mm)"),
              ("rotation_curve_deg", "cumulative base rotation (deg)"))
    nc = len(cols)
    fig, axes = plt.subplots(3, nc, figsize=(3.4 * nc + 0.6, 8.4), squeeze=False, sharex=True, sharey="row")

    def draw(ax, s, key, col, mk, lw, z):
        eps = [e for e in episodes if e["solver"] == s and e.get(key) is not None]
        if not eps:
            return
        x, m, lo, hi = _band([e[key] for e in eps])
        if key == "f1_curve":
            lo, hi = np.clip(lo, 0, 1), np.clip(hi, 0, 1)
        ur5 = " (UR5: shoulder pan)" if key == "rotation_curve_deg" and is_ur5(s) else ""
        ax.plot(x, m, color=col, lw=lw, marker=mk, ms=4, markevery=max(1, len(x) // 6), zorder=z,
                label=("RASEC" if s == "rasec" else s) + (" (UR5)" if is_ur5(s) and not ur5 else ur5))
        ax.fill_between(x, lo, hi, color=col, alpha=0.12, lw=0)

    for j, (fam, members) in enumerate(cols.items()):
        for i, (key, label) in enumerate(panels):
            ax = axes[i, j]
            if ref is not None and ref not in members:
                draw(ax, ref, key, "tab:red", None, 2.4, 4)
            for k, s in enumerate(members):
                col, mk = ("tab:red", "o") if s == "rasec" else (_FAMILY_COLOURS[k % len(_FAMILY_COLOURS)],
                                                                  _FAMILY_MARKERS[k % len(_FAMILY_MARKERS)])
                draw(ax, s, key, col, mk, 1.5, 3)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=8)
            if j == 0:
                ax.set_ylabel(label, fontsize=9)
            if i == 2:
                ax.set_xlabel("probes so far", fontsize=9)
            if i == 0:
                ax.set_title(fam if fam != family_of("rasec") else "RASEC", fontsize=9.5)
            if i == 2:
                ax.legend(fontsize=7.5, frameon=False, loc="upper left")
    axes[0, 0].set_ylim(0, 1.02)
    n = len({e["seed"] for e in episodes})
    what = "RASEC in red in every column" if ref is not None and len(cols) > 1 else "one column per family"
    fig.suptitle(title or f"{episodes[0]['problem']}: mean over {n} seeded trials per preset, band ±1 std; "
                 f"one column per solver family, {what}", fontsize=11)
    _margins(fig, 0.75, 0.15, 0.55, 0.6, wspace=0.08, hspace=0.12)
    return save_figure(fig, path, tight=False)


def _kernel_panels():
    from .kernels import OU, SE, SEOU, TP

    return (("SE, l = 4 mm", SE(l_mm=4.0)), ("TP, R = 50√2 mm", TP()),
            ("OU, l = 4 mm", OU(l_mm=4.0)), ("SE-OU (paper σ_f, l₁, l₂)", SEOU()))


#: The kernels of paper Fig. 2, in its order (built lazily by :func:`plot_kernels`).
KERNEL_PANELS = ("SE", "TP", "OU", "SE-OU")


@matplotlib.rc_context(AS_WRITTEN)
def plot_kernels(path: str | Path, line_points: int = 51, grid_side: int = 10,
                 spacing_mm: float = 1.0) -> list[Path]:
    """Covariance matrices, one column per kernel (paper Fig. 2), and k(r) against distance.

    Top row: K over ``line_points`` points on a line at ``spacing_mm``
    (index i = position along the line). Middle row: K over a
    ``grid_side`` x ``grid_side`` grid in row-major order (the block bands are
    the grid's rows). Each matrix is drawn cell by cell (no contouring: the OU
    kernel has a kink at r = 0 that contour lines would smear along the
    diagonal), all on one colour scale. Bottom: k(r) of every kernel against
    the distance r in mm, where the kink shows as a corner at r = 0.
    """
    kernels = _kernel_panels()
    xs = (np.arange(line_points) - (line_points - 1) / 2) * spacing_mm
    line = np.column_stack([xs, np.zeros_like(xs)])
    g = (np.arange(grid_side) - (grid_side - 1) / 2) * spacing_mm
    GX, GY = np.meshgrid(g, g)
    grid = np.column_stack([GX.ravel(), GY.ravel()])
    mats = [[k(P, P) for P in (line, grid)] for _, k in kernels]
    vmax = max(float(K.max()) for pair in mats for K in pair)
    n = len(kernels)
    fig = plt.figure(figsize=(2.9 * n + 1.0, 9.2))
    gs = fig.add_gridspec(3, n + 1, width_ratios=[1] * n + [0.06], height_ratios=[1, 1, 0.85],
                          hspace=0.45, wspace=0.35)
    im = None
    for j, (label, _) in enumerate(kernels):
        for i, what in enumerate((f"{line_points} points on a line, {spacing_mm:g} mm apart",
                                  f"{grid_side}×{grid_side} grid, row-major")):
            ax = fig.add_subplot(gs[i, j])
            im = ax.imshow(mats[j][i], cmap="viridis", vmin=0.0, vmax=vmax, interpolation="nearest")
            ax.set_title(f"{label}\n{what}", fontsize=9)
            ax.set_xlabel("point j" if i == 0 else "grid point j", fontsize=8)
            ax.set_ylabel("point i" if i == 0 else "grid point i", fontsize=8)
            ax.tick_params(labelsize=7)
    cax = fig.add_subplot(gs[0:2, n])
    fig.colorbar(im, cax=cax, label="covariance k(xᵢ, xⱼ) (softness²)")
    ax = fig.add_subplot(gs[2, :n])
    r = np.linspace(0.0, 25.0, 501)
    pts = np.column_stack([r, np.zeros_like(r)])
    origin = np.zeros((1, 2))
    for label, k in kernels:
        ax.plot(r, k(origin, pts)[0], lw=1.6, label=label)
    ax.set_xlabel("distance r between two points (mm)")
    ax.set_ylabel("k(r) (softness²)")
    ax.set_title("the same kernels against distance: OU (and SE-OU, through its OU part) has a corner at r = 0",
                 fontsize=9)
    ax.set_xlim(0, 25)
    ax.set_ylim(0, vmax * 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, frameon=False, ncol=len(kernels), loc="center right")
    return save_figure(fig, path)


@matplotlib.rc_context(AS_WRITTEN)
def plot_joints(result: EpisodeResult, path: str | Path) -> list[Path]:
    """The base (shoulder-pan) angle per probe and each step's rotation.

    With the UR5 model the angle is the IK solution's shoulder-pan joint
    (``result.joints_deg[:, 0]``); with the planar model, the base bearing.
    """
    planner = result.planner
    if result.joints_deg is not None:
        beta = np.asarray(result.joints_deg, dtype=float)[:, 0]
        label = "UR5 shoulder-pan q₀ (deg)"
    else:
        beta = np.asarray(planner.problem.robot.base_angle_deg(result.probes[:, :2]), dtype=float)
        label = "base angle β (deg, planar model)"
    t = np.arange(1, len(beta) + 1)
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a0.plot(t, beta, "-o", ms=3, lw=1.2)
    a0.set_ylabel(label)
    a0.grid(alpha=0.3)
    N = planner.problem.constraints.max_base_rotation_deg
    a1.bar(t, result.step_rotation_deg, width=0.8, color="tab:orange")
    if np.isfinite(N):
        a1.axhline(N, color="tab:red", ls="--", lw=1, label=f"N = {N:g}°")
        a1.legend(fontsize=7)
    a1.set_ylabel("step rotation (deg)")
    a1.set_xlabel("probe")
    a1.grid(alpha=0.3)
    f = result.final
    a0.set_title(f"{result.solver} on {result.problem} ({planner.problem.robot_config.model}): "
                 f"total rotation {f['rotation_deg']:.2f}°, travel {f['travel_mm']:.0f} mm", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


#: the keys of an episode summary that :func:`plot_curves` reads
_CURVE_KEYS = ("problem", "solver", "seed", "f1_curve", "travel_curve_mm", "rotation_curve_deg")


@matplotlib.rc_context(AS_WRITTEN)
def bench_figures(episodes: list[dict], rows: list[dict[str, Any]], out: str | Path,
                  maps: list[EpisodeResult] | list[MapView] | None = None, jobs: int = 1) -> list[Path]:
    """The bench's figures into ``out``: F1 / travel / rotation curves per problem
    (Fig. 4), the maps of ``maps`` (Fig. 3; one episode per preset), and F1
    against energy (one point per preset, from the table ``rows``).

    With ``jobs`` > 1 the figures are drawn in that many worker processes at once (each
    figure is drawn whole by one process, so the files are the same either way).
    """
    out = Path(out)
    work: list[tuple[Any, tuple]] = []  # in the order the files are listed
    for prob in dict.fromkeys(e["problem"] for e in episodes):
        eps = [{k: e.get(k) for k in _CURVE_KEYS} for e in episodes if e["problem"] == prob]
        work.append((plot_curves, (eps, out / f"curves_{_slug(prob)}")))
    if maps:
        from .bench_task import map_view

        views = [map_view(r) for r in maps]
        work.append((plot_maps, (views, out / f"maps_{_slug(views[0].problem)}")))
    if rows:  # every preset is one point: F1 against total travel and rotation
        work.append((plot_pareto, (rows, out / "pareto")))
    jobs = max(1, min(int(jobs), len(work)))
    done = [f(*a) for f, a in work] if jobs == 1 else _draw_in_processes(work, jobs)
    return [p for files in done for p in files]


def _draw_in_processes(work: list[tuple[Any, tuple]], jobs: int) -> list[list[Path]]:
    """Call each ``(function, args)`` of ``work`` in this process and ``jobs`` − 1 fresh ones, the
    results in the order of ``work``: the workers take figures from the front (the map figure,
    the largest, first), this process from the back, until none is left."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from .mplrc import matplotlib_without_working_dir_rc
    from .outputs import held_interrupts

    first = sorted(range(len(work)), key=lambda i: work[i][0] is not plot_maps)
    ex = ProcessPoolExecutor(jobs - 1, mp.get_context("spawn"), matplotlib_without_working_dir_rc)
    done: dict[int, list[Path]] = {}
    try:
        with held_interrupts():  # the workers leave Ctrl-C to this process, as the sweep's do
            futs = {i: ex.submit(work[i][0], *work[i][1]) for i in first}
        for i in reversed(first):
            if futs[i].cancel():  # not started by a worker: drawn here
                done[i] = work[i][0](*work[i][1])
        for i in first:
            if i not in done:
                done[i] = futs[i].result()
    except BaseException:  # Ctrl-C or a failed figure: stop the workers now
        for proc in list((getattr(ex, "_processes", None) or {}).values()):
            proc.terminate()
        ex.shutdown(wait=True, cancel_futures=True)
        raise
    ex.shutdown(wait=True)
    return [done[i] for i in range(len(work))]


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
