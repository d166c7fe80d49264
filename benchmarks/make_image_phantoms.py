"""Write the two image phantoms shipped in problems/ (deterministic; re-run to regenerate).

    python benchmarks/make_image_phantoms.py

- ``problems/oval.npy``: a tilted oval (semi-axes 15 x 6 mm, 25°, centre (3, -4) mm), fractions
  of each 0.5 mm pixel covered (4 x 4 subsamples), float array 100 x 100;
- ``problems/c_groove.png``: a C-shaped groove (arc of radius 13 mm about (-2, 0) mm, opening
  of 100° facing +x, width tapering from 7 to 4 mm along the arc), 8-bit grey, 0.25 mm pixels,
  200 x 200.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent.parent / "problems"


def coverage(inside, n_px: int, pixel_mm: float, sub: int = 4) -> np.ndarray:
    """Fraction of each pixel (row 0 = top) inside the shape, from sub x sub samples."""
    half = n_px * pixel_mm / 2.0
    off = (np.arange(sub) + 0.5) / sub
    cols = (np.arange(n_px)[:, None] + off[None, :]).ravel() * pixel_mm - half   # x of subsamples
    rows = half - (np.arange(n_px)[:, None] + off[None, :]).ravel() * pixel_mm   # y, top row first
    X, Y = np.meshgrid(cols, rows)
    m = inside(X, Y).astype(float)
    return m.reshape(n_px, sub, n_px, sub).mean(axis=(1, 3))


def oval(X, Y):
    a = np.deg2rad(25.0)
    u = np.cos(a) * (X - 3.0) + np.sin(a) * (Y + 4.0)
    v = -np.sin(a) * (X - 3.0) + np.cos(a) * (Y + 4.0)
    return (u / 15.0) ** 2 + (v / 6.0) ** 2 <= 1.0


def c_groove(X, Y):
    dx, dy = X + 2.0, Y
    r = np.hypot(dx, dy)
    ang = np.degrees(np.arctan2(dy, dx)) % 360.0          # 0° = +x
    on_arc = (ang >= 50.0) & (ang <= 310.0)               # opening of 100° facing +x
    s = np.clip((ang - 50.0) / 260.0, 0.0, 1.0)           # 0 .. 1 along the arc
    width = 7.0 - 3.0 * s
    return on_arc & (np.abs(r - 13.0) <= width / 2.0)


def main() -> None:
    from PIL import Image

    np.save(OUT / "oval.npy", coverage(oval, 100, 0.5))
    grey = np.rint(255.0 * coverage(c_groove, 200, 0.25)).astype(np.uint8)
    Image.fromarray(grey, mode="L").save(OUT / "c_groove.png")
    print(f"wrote {OUT / 'oval.npy'} and {OUT / 'c_groove.png'}")


if __name__ == "__main__":
    main()
