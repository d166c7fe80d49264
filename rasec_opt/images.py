"""Image phantoms: a user's own softness field as a picture or an array.

In a problem file::

    [phantom]
    image = "my_phantom.png"     # or .npy; relative to the problem file
    pixel_mm = 0.5               # the side of one (square) pixel
    origin_mm = [-25, -25]       # optional: (x, y) of the image's lower-left corner;
                                 # default: the image centred on the patch
    softness_inside = 1.0        # the reading where the image is 1 (λ)
    softness_outside = 0.0       # the reading where the image is 0 (γ)

Each pixel holds a fraction t in [0, 1]: the reading there is γ + (λ − γ)·t
and the true region is {t ≥ 1/2} (the level (λ + γ)/2, as for drawn
regions; t = 1/2 exactly is the boundary). A PNG is read as grey levels
(8 or 16 bit; grey stored as RGB or RGBA is accepted when the channels are
equal and opaque), t = level / maximum; a ``.npy`` array holds t itself.
Row 0 is the image's top edge (largest y), column 0 its left edge, as the
image is viewed. The field between pixel centres is bilinear (exact for a
field linear in x and y), held constant beyond the outermost centres.

Refused at load, naming the key: a missing or unreadable file, a ``.png``
holding another format, more than :data:`MAX_IMAGE_PIXELS` pixels (checked
before decoding), NaN or out-of-range pixels, colour or extra channels, and
an image whose extent
(pixels x ``pixel_mm``) does not cover the patch or overshoots it by more
than one pixel on a side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .inert import shown
from .phantoms import PhantomReadings

__all__ = ["MAX_IMAGE_PIXELS", "ImagePhantom", "load_image"]


#: most pixels of an image phantom (4000 x 4000): far finer than any patch's grid needs
MAX_IMAGE_PIXELS = 16_000_000


class ImageError(ValueError):
    """A bad image; the message names the key (raised as ProblemError by the loader)."""


def load_image(path: Path, key: str) -> np.ndarray:
    """The fractions t (ny x nx, row 0 = top) of a PNG or .npy file, validated."""
    if not path.is_file():
        what = "no such file" if not path.exists() else "is a folder" if path.is_dir() else \
            "not a regular file (a FIFO, device or socket)"
        raise ImageError(f"{key}: {path}: {what}; expected a .png or .npy file")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        shape, _ = _npy_header(path, key)
        try:
            a = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:
            raise ImageError(f"{key}: {path}: not a readable .npy array: {exc}") from None
        if not isinstance(a, np.ndarray) or a.shape != shape:  # changed between the header and the load
            raise ImageError(f"{key}: {path}: not a readable .npy array (its header says shape {shape})")
        t = (a[:, :, 0] if a.ndim == 3 else a).astype(float)
    elif suffix == ".png":
        t = _png(path, key)
    else:
        raise ImageError(f"{key}: {path}: expected a .png or .npy file")
    if t.shape[0] < 2 or t.shape[1] < 2:
        raise ImageError(f"{key}: {path}: expected at least 2 x 2 pixels, got {t.shape[1]} x {t.shape[0]}")
    bad = ~np.isfinite(t)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ImageError(f"{key}: {path}: {int(bad.sum())} NaN or infinite pixel(s) (first at row {r}, column {c})")
    if t.min() < 0 or t.max() > 1:
        raise ImageError(f"{key}: {path}: expected fractions in [0, 1], got values in [{t.min():g}, {t.max():g}]")
    return t


def _too_big(shape: tuple[int, ...], key: str, path: Path) -> None:
    if math.prod(shape) > MAX_IMAGE_PIXELS:
        what = " x ".join(str(n) for n in shape[::-1]) if len(shape) == 2 else f"shape {shape}, {math.prod(shape):g} values"
        raise ImageError(f"{key}: {path}: {what} pixels; expected at most {MAX_IMAGE_PIXELS:g} "
                         "(a coarser image: the patch's grid has at most 1e6 points)")


def _npy_header(path: Path, key: str) -> tuple[tuple[int, ...], np.dtype]:
    """The shape and dtype from a ``.npy`` header, checked before a pixel is read: a 2-D
    array (or one channel), numbers, at most :data:`MAX_IMAGE_PIXELS` values in all."""
    from numpy.lib import format as npy

    try:
        with path.open("rb") as fh:
            version = npy.read_magic(fh)
            read = {(1, 0): npy.read_array_header_1_0, (2, 0): npy.read_array_header_2_0}.get(version)
            if read is None:
                raise ValueError(f"format version {version}: expected 1.0 or 2.0")
            shape, _, dtype = read(fh, max_header_size=10_000)
    except (OSError, ValueError, EOFError, SyntaxError) as exc:
        first = " ".join(str(exc).split())[:120]
        raise ImageError(f"{key}: {path}: not a readable .npy array (an .npz or another file renamed?): "
                         f"{first}") from None
    if len(shape) not in (2, 3) or (len(shape) == 3 and shape[2] != 1):
        raise ImageError(f"{key}: {path}: expected a 2-D array of fractions in [0, 1] (one channel), "
                         f"got shape {shape}")
    _too_big(shape, key, path)
    if dtype.kind not in "iuf" or dtype.hasobject:
        raise ImageError(f"{key}: {path}: expected numbers, got dtype {dtype}")
    return shape, dtype


def _png(path: Path, key: str) -> np.ndarray:
    import struct
    import warnings
    import zlib

    from PIL import Image, UnidentifiedImageError

    try:
        with warnings.catch_warnings():  # the size is checked here, before decoding, in one line
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(path)
        with im:
            if im.format != "PNG":  # e.g. a JPEG renamed: its grey levels are lossy
                raise ImageError(f"{key}: {path}: expected a PNG file, got {im.format or 'an unknown'} data")
            _too_big(im.size[::-1], key, path)
            im.load()
            mode = im.mode
            if mode == "P":
                im = im.convert("RGBA")
                mode = "RGBA"
            a = np.asarray(im)
    except Image.DecompressionBombError:
        raise ImageError(f"{key}: {path}: more than {Image.MAX_IMAGE_PIXELS * 2:g} pixels; expected at most "
                         f"{MAX_IMAGE_PIXELS:g}") from None
    except ImageError:
        raise
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError, EOFError, zlib.error, struct.error) as exc:
        # a corrupted chunk: PIL says so with any of these (e.g. ValueError "Truncated pHYs chunk")
        raise ImageError(f"{key}: {path}: not a readable PNG: {' '.join(str(exc).split())[:160]}") from None
    if mode in ("L", "1"):
        return a.astype(float) / (1.0 if mode == "1" else 255.0)
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        return a.astype(float) / 65535.0  # a PNG holds at most 16 bits per grey level
    if mode in ("LA", "RGB", "RGBA"):
        a = a.astype(float)
        colour = a[..., :1] if mode == "LA" else a[..., :3]
        alpha = a[..., -1] if mode in ("LA", "RGBA") else None
        if alpha is not None and np.any(alpha != 255):
            raise ImageError(f"{key}: {path}: expected an opaque grey image, got transparent pixels ({mode})")
        if np.any(colour != colour[..., :1]):
            raise ImageError(f"{key}: {path}: expected a grey image (one channel), got {mode} with colour; "
                             "save it as greyscale")
        return colour[..., 0] / 255.0
    raise ImageError(f"{key}: {path}: expected a greyscale PNG, got mode {mode!r}")


@dataclass(frozen=True, eq=False)
class ImagePhantom(PhantomReadings):
    """Readings γ + (λ − γ)·t(x) from an image of fractions t (module docstring).

    Quacks like :class:`~rasec_opt.phantoms.Phantom` (``classify``,
    ``softness``, ``level``, ``softness_inside``/``softness_outside``, and the
    probe's noise and outliers); it has no drawn ``regions`` and no ``random``
    layout.
    """

    t: np.ndarray
    pixel_mm: float
    origin_mm: tuple[float, float]
    softness_inside: float = 1.0
    softness_outside: float = 0.0
    path: str = ""
    regions: tuple = field(default=())
    random: None = None

    @property
    def level(self) -> float:
        """The level h = (λ + γ)/2 between the soft and the hard reading."""
        return 0.5 * (self.softness_inside + self.softness_outside)

    @property
    def extent_mm(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the image's outer edges."""
        ny, nx = self.t.shape
        x0, y0 = self.origin_mm
        return x0, x0 + nx * self.pixel_mm, y0, y0 + ny * self.pixel_mm

    def fraction(self, points_mm: np.ndarray) -> np.ndarray:
        """t at points (m x 2, mm): bilinear between pixel centres, constant beyond them."""
        from scipy.ndimage import map_coordinates

        P = np.atleast_2d(np.asarray(points_mm, dtype=float))
        x0, y0 = self.origin_mm
        u = (P[:, 0] - x0) / self.pixel_mm - 0.5      # column, from the left
        v = (P[:, 1] - y0) / self.pixel_mm - 0.5      # row, from the bottom
        return map_coordinates(self.t[::-1], [v, u], order=1, mode="nearest")

    def classify(self, points_mm: np.ndarray) -> np.ndarray:
        """+1 inside the soft region, -1 outside, 0 on its boundary, at points (N x 2, mm)."""
        t = self.fraction(points_mm)
        return np.where(t > 0.5, 1, np.where(t < 0.5, -1, 0))

    def softness(self, points_mm: np.ndarray) -> np.ndarray:
        """True softness at points (N x 2, mm): γ + (λ − γ) × the image's soft fraction there."""
        lam, gam = self.softness_inside, self.softness_outside
        return gam + (lam - gam) * self.fraction(points_mm)


def image_phantom(ph: dict, where: str, base_dir: Path, size_mm: tuple[float, float], lam: float,
                  gam: float) -> ImagePhantom:
    """Build and check an image phantom from a ``[phantom]`` table (``where`` names it in errors)."""
    raw = ph["image"]
    if not isinstance(raw, str) or not raw:
        raise ImageError(f"{where}.image: expected a file name (.png or .npy), got {shown(raw)}")
    path = Path(raw)
    if not path.is_absolute():
        path = base_dir / path
    t = load_image(path, f"{where}.image")
    px = ph.get("pixel_mm")
    if isinstance(px, bool) or not isinstance(px, (int, float)) or not (math.isfinite(px) and px > 0):
        raise ImageError(f"{where}.pixel_mm: expected a positive number (mm per pixel) with image, got {shown(px)}")
    ny, nx = t.shape
    w, h = nx * px, ny * px
    if "origin_mm" in ph:
        o = ph["origin_mm"]
        if (not isinstance(o, list) or len(o) != 2
                or not all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in o)):
            raise ImageError(f"{where}.origin_mm: expected [x, y] (the image's lower-left corner, mm), got {shown(o)}")
        origin = (float(o[0]), float(o[1]))
    else:
        origin = (-w / 2.0, -h / 2.0)
    hx, hy = size_mm[0] / 2.0, size_mm[1] / 2.0
    x0, y0 = origin
    tol = 1e-9
    covers = x0 <= -hx + tol and x0 + w >= hx - tol and y0 <= -hy + tol and y0 + h >= hy - tol
    snug = (-hx - x0 <= px + tol and x0 + w - hx <= px + tol and -hy - y0 <= px + tol and y0 + h - hy <= px + tol)
    if not (covers and snug):
        raise ImageError(
            f"{where}.pixel_mm: the image ({nx} x {ny} px x {px:g} mm = {w:g} x {h:g} mm, lower-left corner "
            f"({x0:g}, {y0:g}) mm) does not match the patch ±({hx:g}, {hy:g}) mm: it must cover it and "
            "overshoot by at most one pixel per side")
    return ImagePhantom(t, float(px), origin, lam, gam, str(path.resolve()))
