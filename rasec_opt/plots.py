"""Matplotlib figures (Agg backend; PNG and SVG by the path's suffix)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from .episode import EpisodeResult

__all__ = ["plot_map", "save_figure"]


def save_figure(fig, path: str | Path) -> list[Path]:
    """Save ``fig`` at ``path``; a path without suffix is written as both .png and .svg."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    outs = [path] if path.suffix else [path.with_suffix(".png"), path.with_suffix(".svg")]
    for p in outs:
        fig.savefig(p, dpi=150, bbox_inches="tight")
    plt.close(fig)
    return outs


def draw_map(ax, result: EpisodeResult, title: str | None = None) -> None:
    """Estimated hardness map, true boundaries, probe path and recommended cut."""
    planner = result.planner
    ws = planner.problem.workspace
    xs, ys = ws.axes
    est = result.estimate
    extent = (xs[0], xs[-1], ys[0], ys[-1])
    im = ax.imshow(est.image(), origin="lower", extent=extent, cmap="viridis", aspect="equal")
    ax.contour(xs, ys, est.image(), levels=[est.level], colors="w", linewidths=1.0, linestyles="--")
    ph = planner.problem.phantom
    if ph is not None:
        for region in ph.regions:
            v = np.vstack([region.vertices(), region.vertices()[:1]])
            ax.plot(v[:, 0], v[:, 1], color="tab:red", lw=1.2)
    P = result.probes
    ax.plot(P[:, 0], P[:, 1], "-", color="0.85", lw=0.6, alpha=0.8)
    ax.scatter(P[:, 0], P[:, 1], s=9, c="k", edgecolors="w", linewidths=0.3, zorder=3)
    ax.scatter(P[:1, 0], P[:1, 1], s=30, marker="s", c="tab:orange", zorder=4, label="start")
    best = est.incision.best
    if best is not None:
        x0, x1, y0, y1 = best.extent_mm
        ax.add_patch(plt.Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False,
                                   ec="tab:pink", lw=1.5, ls=":"))
        ax.plot(*best.cut_mm, marker="X", ms=10, color="tab:pink", mec="k", zorder=5,
                label=f"cut (P={best.cut_confidence:.2f})")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    f = result.final
    ax.set_title(title or f"{result.solver} on {result.problem}: F1 {f['f1']:.3f}, "
                 f"{f['travel_mm']:.0f} mm, {f['rotation_deg']:.0f}°", fontsize=8)
    ax.legend(loc="upper right", fontsize=6, framealpha=0.6)
    plt.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="softness μ")


def plot_map(result: EpisodeResult, path: str | Path) -> list[Path]:
    """One episode's hardness map with probes, true boundaries and the cut (paper Fig. 3)."""
    fig, ax = plt.subplots(figsize=(5, 4.4))
    draw_map(ax, result)
    return save_figure(fig, path)
