"""Matplotlib figures (Agg backend; PNG and SVG by the path's suffix)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .plots_front import pareto_figure, pareto_front, plot_budget, plot_pareto, preset_styles
from .stats import std
from .targets import TargetError, check_target

if TYPE_CHECKING:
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


def save_figure(fig, path: str | Path) -> list[Path]:
    """Save ``fig`` at ``path``; a path without suffix is written as both .png and .svg."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    outs = [path] if path.suffix else [path.with_suffix(".png"), path.with_suffix(".svg")]
    try:
        for p in outs:
            check_target(p, "figure")  # a device, FIFO or socket there is refused, not written into
    except TargetError:
        plt.close(fig)
        raise
    for p in outs:
        fig.savefig(p, dpi=150, bbox_inches="tight")
    plt.close(fig)
    return outs


def draw_map(ax, result: EpisodeResult, title: str | None = None, legend: bool = True) -> None:
    """Estimated map in the sensor's units, true boundaries, probe path and recommended cut.

    The colour scale follows the sensor's polarity: soft tissue is bright
    either way, and the colour bar says "softness" or "hardness". With
    ``legend`` the key sits below the map (not over it); :func:`plot_maps`
    draws one key for all panels instead.
    """
    planner = result.planner
    ws = planner.problem.workspace
    xs, ys = ws.axes
    est = result.estimate
    extent = (xs[0], xs[-1], ys[0], ys[-1])
    hardness = est.soft_when == "low"
    im = ax.imshow(est.image(), origin="lower", extent=extent, cmap="viridis_r" if hardness else "viridis",
                   aspect="equal")
    ax.contour(xs, ys, est.image(), levels=[est.level], colors="w", linewidths=1.0, linestyles="--")
    ax.plot([], [], color="0.45", ls="--", lw=1.0, label="estimated boundary (μ = h, white dashed)")
    ph = planner.problem.phantom
    if ph is not None and not ph.regions:  # an image phantom: the true boundary is its level set
        truth = planner.problem.truth_mask.reshape(ws.shape).astype(float)
        ax.contour(xs, ys, truth, levels=[0.5], colors="tab:red", linewidths=1.2)
    if ph is not None:
        for region in ph.regions:
            v = np.vstack([region.vertices(), region.vertices()[:1]])
            ax.plot(v[:, 0], v[:, 1], color="tab:red", lw=1.2)
        ax.plot([], [], color="tab:red", lw=1.2, label="true boundary")
    P = result.probes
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
    f = result.final
    quality = f"F1 {f['f1']:.3f}" if math.isfinite(f["f1"]) else f"{len(P)} recorded probes"
    cut = f", cut P(soft) {best.cut_confidence:.2f}" if best is not None else ", no cut"
    ax.set_title((title or f"{result.solver} on {result.problem}: {quality}, "
                  f"{f['travel_mm']:.0f} mm, {f['rotation_deg']:.0f}°") + cut, fontsize=8.5)
    if legend:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=7, frameon=False)
    what = "hardness" if hardness else "softness"
    long = f"estimated {what} μ (sensor units; soft reads {'low' if hardness else 'high'})"
    plt.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=long if legend else f"{what} μ (sensor units)")


def plot_map(result: EpisodeResult, path: str | Path) -> list[Path]:
    """One episode's hardness map with probes, true boundaries and the cut (paper Fig. 3)."""
    fig, ax = plt.subplots(figsize=(5.4, 5.2))
    draw_map(ax, result)
    return save_figure(fig, path)


def plot_maps(results: list[EpisodeResult], path: str | Path, ncols: int = 5,
              titles: list[str] | None = None) -> list[Path]:
    """One hardness-map panel per run (paper Fig. 3): e.g. one per solver preset,
    same problem and seed. ``titles`` defaults to solver, F1, travel, rotation."""
    n = len(results)
    if n == 0:
        raise ValueError("plot_maps: no results to draw")
    ncols = max(1, min(ncols, n))
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.8 * nrows), squeeze=False)
    for i, ax in enumerate(axes.flat):
        if i >= n:
            ax.set_axis_off()
            continue
        r = results[i]
        f = r.final
        title = titles[i] if titles else (f"{r.solver}: F1 {f['f1']:.3f}, {f['travel_mm']:.0f} mm, "
                                          f"{f['rotation_deg']:.0f}°")
        draw_map(ax, r, title=title, legend=False)
    fig.suptitle(f"{results[0].problem}, seed {results[0].seed}, {len(results[0].f1)} probes: the estimated map "
                 "of each solver preset (panel title: F1, total travel, total base rotation)", fontsize=11)
    handles, names = axes.flat[0].get_legend_handles_labels()
    fig.tight_layout(rect=(0, 0.04 / nrows, 1, 1 - 0.09 / nrows))
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=9, frameon=False)
    return save_figure(fig, path)


def _band(curves: list[list[float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    T = min(len(c) for c in curves)
    A = np.array([c[:T] for c in curves], dtype=float)
    m = A.mean(axis=0)
    s = std(A, axis=0)
    return np.arange(1, T + 1), m, m - s, m + s


def plot_curves(episodes: list[dict], path: str | Path, title: str | None = None) -> list[Path]:
    """F1, cumulative travel and cumulative rotation vs iteration (paper Fig. 4).

    ``episodes``: the benchmark's episode summaries (keys ``solver``,
    ``f1_curve``, ``travel_curve_mm``, ``rotation_curve_deg``) for one
    problem; one line per solver, mean over trials, band = ±1 std.
    """
    if not episodes:
        raise ValueError("plot_curves: no episodes to draw")
    solvers = list(dict.fromkeys(e["solver"] for e in episodes))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    panels = (("f1_curve", "F1 of the estimated region"), ("travel_curve_mm", "cumulative probe travel (mm)"),
              ("rotation_curve_deg", "cumulative base rotation (deg)"))
    styles = preset_styles(solvers)
    for s in solvers:
        eps = [e for e in episodes if e["solver"] == s]
        col, mk = styles[s]
        for ax, (key, _) in zip(axes, panels):
            x, m, lo, hi = _band([e[key] for e in eps])
            if key == "f1_curve":
                lo, hi = np.clip(lo, 0, 1), np.clip(hi, 0, 1)
            is_rasec = s == "rasec"
            ax.plot(x, m, color=col, lw=2.2 if is_rasec else 1.3, marker=mk, ms=4.5, markevery=max(1, len(x) // 6),
                    label="RASEC" if is_rasec else s, zorder=3 if is_rasec else 2)
            ax.fill_between(x, lo, hi, color=col, alpha=0.10, lw=0)
    for ax, (_, label) in zip(axes, panels):
        ax.set_xlabel("probes so far")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(0, 1.02)
    handles, names = axes[0].get_legend_handles_labels()
    n = len({e["seed"] for e in episodes})
    fig.suptitle(title or f"{episodes[0]['problem']}: mean over {n} seeded trials per preset, band ±1 std",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.86, 1))
    fig.legend(handles, names, loc="center left", bbox_to_anchor=(0.86, 0.5), fontsize=8, frameon=False,
               title="solver preset", title_fontsize=8)
    return save_figure(fig, path)


def _kernel_panels():
    from .kernels import OU, SE, SEOU, TP

    return (("SE, l = 4 mm", SE(l_mm=4.0)), ("TP, R = 50√2 mm", TP()),
            ("OU, l = 4 mm", OU(l_mm=4.0)), ("SE-OU (paper σ_f, l₁, l₂)", SEOU()))


#: The kernels of paper Fig. 2, in its order (built lazily by :func:`plot_kernels`).
KERNEL_PANELS = ("SE", "TP", "OU", "SE-OU")


def plot_kernels(path: str | Path, line_points: int = 51, grid_side: int = 10,
                 spacing_mm: float = 1.0) -> list[Path]:
    """Covariance matrices as contour plots, one column per kernel (paper Fig. 2).

    Top row: K over ``line_points`` points on a line at ``spacing_mm``
    (index i = position along the line). Bottom row: K over a
    ``grid_side`` x ``grid_side`` grid in row-major order (the block bands are
    the grid's rows).
    """
    kernels = _kernel_panels()
    xs = (np.arange(line_points) - (line_points - 1) / 2) * spacing_mm
    line = np.column_stack([xs, np.zeros_like(xs)])
    g = (np.arange(grid_side) - (grid_side - 1) / 2) * spacing_mm
    GX, GY = np.meshgrid(g, g)
    grid = np.column_stack([GX.ravel(), GY.ravel()])
    fig, axes = plt.subplots(2, len(kernels), figsize=(3.6 * len(kernels), 6.6), squeeze=False)
    for j, (label, k) in enumerate(kernels):
        for i, (P, what) in enumerate(((line, f"{line_points} points on a line"),
                                       (grid, f"{grid_side}×{grid_side} grid, row-major"))):
            K = k(P, P)
            ax = axes[i, j]
            cs = ax.contourf(K, levels=12, cmap="viridis")
            if i == 0:
                ax.contour(K, levels=6, colors="k", linewidths=0.3)
            ax.invert_yaxis()
            ax.set_aspect("equal")
            ax.set_title(f"{label}\n{what}", fontsize=8)
            ax.set_xlabel(f"point j ({spacing_mm:g} mm apart)" if i == 0 else "grid point j (row-major)")
            ax.set_ylabel(f"point i ({spacing_mm:g} mm apart)" if i == 0 else "grid point i (row-major)")
            plt.colorbar(cs, ax=ax, fraction=0.046, pad=0.04, label="covariance k(xᵢ, xⱼ) (softness²)")
    fig.tight_layout()
    return save_figure(fig, path)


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


def bench_figures(episodes: list[dict], rows: list[dict[str, Any]], out: str | Path,
                  maps: list[EpisodeResult] | None = None) -> list[Path]:
    """The bench's figures into ``out``: F1 / travel / rotation curves per problem
    (Fig. 4), the maps of ``maps`` (Fig. 3; one episode per preset), and F1
    against energy (one point per preset, from the table ``rows``)."""
    out = Path(out)
    written: list[Path] = []
    for prob in dict.fromkeys(e["problem"] for e in episodes):
        eps = [e for e in episodes if e["problem"] == prob]
        written += plot_curves(eps, out / f"curves_{_slug(prob)}")
    if maps:
        written += plot_maps(maps, out / f"maps_{_slug(maps[0].problem)}")
    if rows:  # every preset is one point: F1 against total travel and rotation
        written += plot_pareto(rows, out / "pareto")
    return written


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
