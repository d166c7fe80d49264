"""Recorded probe readings: the CSV format read by ``rasec-opt estimate`` and
:meth:`Planner.from_readings <rasec_opt.planner.Planner.from_readings>`.

One probe per row, in the order they were made (or with a ``timestamp``
column, sorted by it)::

    x_mm,y_mm,value,timestamp
    -12.0,3.5,0.12,0.0
    -10.0,3.5,0.95,1.7

- columns ``x_mm``, ``y_mm`` (mm, the workspace frame: origin at the patch
  centre) and ``value`` (the sensor's reading, in its own units), in any
  order; ``timestamp`` optional (seconds, or ISO 8601 date-times); other
  columns are ignored. ``x``, ``y``, ``reading`` are accepted as names, and a
  unit in the header (``x (mm)``, ``x [mm]``) is read when it is mm;
- separator ``,``, ``;`` or a tab (detected from the header line); a UTF-8 BOM
  is skipped; blank lines and lines starting with ``#`` are ignored;
- a second header row holding units only (``mm,mm,kPa``) is skipped when the
  coordinates are in mm;
- at most :data:`MAX_READINGS` readings.

Every problem is refused with one line naming the file and the line: a
missing or duplicate column, a row with too few fields or more non-empty
fields than the header names (a decimal comma would shift the columns), a
value that is not a plain finite decimal number (NaN, inf, a decimal comma,
``1_000``, hex), a timestamp column that mixes seconds and date-times (or
date-times with and without a UTC offset), coordinates not in mm.
"""

from __future__ import annotations

import csv
import math
import os
import re
import stat
import unicodedata
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from .inert import shown

__all__ = ["MAX_COLUMNS", "MAX_READINGS", "MAX_READINGS_BYTES", "Readings", "ReadingsError", "read_readings"]

_ALIASES = {"x_mm": "x_mm", "x": "x_mm", "y_mm": "y_mm", "y": "y_mm", "value": "value", "reading": "value",
            "timestamp": "timestamp", "time": "timestamp", "t": "timestamp", "time_s": "timestamp"}
_UNIT = re.compile(r"^(?P<name>[^\(\[]*?)\s*[\(\[]\s*(?P<unit>[^\)\]]*?)\s*[\)\]]$")
_LENGTH_UNITS = {"mm", "cm", "m", "um", "µm", "in", "inch"}


_KIND = {"seconds": "in seconds", "local": "a date-time without a UTC offset", "utc": "a date-time with a UTC offset"}


#: most readings of one file: what ``rasec-opt estimate`` maps within a minute on two cores
#: (the map's cost grows faster than the square of the count: 10,000 readings ran for over 15
#: minutes; ``benchmarks/bench_bounds.py`` measures the cap)
MAX_READINGS = 1_500


#: largest readings file read (it is read whole: the rows and columns caps with room to spare)
MAX_READINGS_BYTES = 50_000_000
#: most columns of a readings file (the header is checked before any row is read)
MAX_COLUMNS = 1000


class ReadingsError(ValueError):
    """A readings file that cannot be read; the message names the file and the line."""


@dataclass
class Readings:
    """Probes as recorded: ``points_mm`` (n x 2), ``values`` (n,), ``lines`` (n,) their line
    numbers in the file (1-based), ``timestamps`` (n,) seconds or None."""

    points_mm: np.ndarray
    values: np.ndarray
    lines: list[int]
    timestamps: np.ndarray | None = None
    source: str = "<readings>"


def _column(raw: str, where: str) -> tuple[str, str | None]:
    """Canonical column name and its unit (or None) from a header cell."""
    cell = raw.strip().strip('"').strip()
    unit = None
    m = _UNIT.match(cell)
    if m:
        cell, unit = m.group("name").strip(), m.group("unit").strip().lower()
    # as a reader sees it: 'ｘ_mm' (full width) or 'x_mm' with a zero-width space is x_mm, so a
    # second such column is a duplicate, not a column silently left unread
    cell = "".join(ch for ch in unicodedata.normalize("NFKC", cell) if unicodedata.category(ch) != "Cf").strip()
    key = cell.casefold().replace(" ", "_")
    for suffix in ("_mm", "_cm", "_m"):
        if key.endswith(suffix) and key[: -len(suffix)] in ("x", "y") and suffix != "_mm":
            raise ReadingsError(f"{where}: column {raw.strip()!r}: coordinates must be in mm")
    name = _ALIASES.get(key, key)
    if unit is not None and name in ("x_mm", "y_mm") and unit != "mm":
        raise ReadingsError(f"{where}: column {raw.strip()!r}: coordinates must be in mm, got {shown(unit)}")
    return name, unit


#: a plain decimal number (what ``float`` reads, less ``1_000``, non-ASCII digits, hex and words)
_DECIMAL = re.compile(r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?", re.ASCII)  # unambiguous: linear
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_NONFINITE = re.compile(r"[-+]?(nan|inf|infinity)", re.IGNORECASE)


def _shown(s: str, most: int = 40) -> str:
    """``s`` quoted for an error line, cut to ``most`` characters."""
    return repr(s) if len(s) <= most else repr(s[:most]) + f"… ({len(s)} characters)"


def _number(cell: str, what: str, where: str) -> float:
    s = cell.strip()
    if _NONFINITE.fullmatch(s):
        raise ReadingsError(f"{where}: {what}: expected a finite number, got {_shown(s)}")
    if not _DECIMAL.fullmatch(s):
        hint = " (a decimal comma? use a point)" if re.fullmatch(r"[-+]?\d+,\d+", s) else ""
        raise ReadingsError(f"{where}: {what}: expected a number, got {_shown(s)}{hint}")
    v = float(s)
    if not math.isfinite(v):
        raise ReadingsError(f"{where}: {what}: expected a finite number, got {_shown(s)}")
    return v


def _time(cell: str, where: str) -> tuple[float, str]:
    """Seconds, and the kind of the cell: ``"seconds"``, ``"local"`` or ``"utc"`` (a date-time
    with or without a UTC offset), so that a column mixing kinds can be refused."""
    s = cell.strip()
    if _DECIMAL.fullmatch(s) or _NONFINITE.fullmatch(s):
        v = float(s)
        if not math.isfinite(v):
            raise ReadingsError(f"{where}: timestamp: expected a finite number, got {_shown(s)}")
        return v, "seconds"
    try:
        t = datetime.fromisoformat(s)
    except ValueError:
        raise ReadingsError(f"{where}: timestamp: expected seconds or an ISO 8601 date-time, "
                            f"got {_shown(s)}") from None
    try:
        seconds = t.timestamp()  # a local time is converted by the platform: year 1 fails there
    except (OverflowError, ValueError, OSError) as exc:
        raise ReadingsError(f"{where}: timestamp: {_shown(s)} cannot be converted to seconds "
                            f"({' '.join(str(exc).split())}); expected a date-time in years 2..9998 "
                            "or seconds") from None
    return seconds, "local" if t.tzinfo is None else "utc"


def _fields(line: str, delim: str, where: str) -> list[str]:
    """One line's cells; a cell past the ``csv`` module's field limit is refused, naming the line."""
    try:
        return next(csv.reader([line], delimiter=delim))
    except csv.Error as exc:
        raise ReadingsError(f"{where}: a line of {len(line)} characters the CSV reader cannot split "
                            f"({' '.join(str(exc).split())}); expected short cells") from None


def read_readings(path: str | Path) -> Readings:
    """Read a readings CSV (module docstring); raises :class:`ReadingsError` naming the line."""
    path = Path(path)
    if path.is_dir():
        raise ReadingsError(f"{path}: is a folder; expected a readings CSV file")
    try:
        # non-blocking: a FIFO there would block the read until a writer came, forever
        with os.fdopen(os.open(path, os.O_RDONLY | os.O_NONBLOCK), "rb") as fh:
            st = os.fstat(fh.fileno())
            if not stat.S_ISREG(st.st_mode):
                raise ReadingsError(f"{path}: not a regular file (a FIFO, device or socket); expected a readings "
                                    "CSV file")
            size = st.st_size
            if size > MAX_READINGS_BYTES:  # read whole before the rows are counted
                raise ReadingsError(f"{path}: {size / 1e6:.0f} MB; expected a readings file of at most "
                                    f"{MAX_READINGS_BYTES / 1e6:g} MB ({MAX_READINGS} rows)")
            text = fh.read(MAX_READINGS_BYTES + 1).decode("utf-8-sig")
    except OSError as exc:
        raise ReadingsError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ReadingsError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    # lines end at \n, \r\n or \r only (as an editor counts them): str.splitlines also breaks at a
    # form feed or U+2028, which put errors on the wrong line and cut a row in two
    rows = [(i + 1, line) for i, line in enumerate(_LINE_BREAK.split(text))
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise ReadingsError(f"{path}: no header: expected a first row naming x_mm, y_mm, value")
    hline, header = rows[0]
    delim = max((";", "\t", ","), key=header.count) if any(d in header for d in ";\t,") else ","
    where = f"{path}: line {hline}"
    cells = _fields(header, delim, where)
    if len(cells) > MAX_COLUMNS:
        raise ReadingsError(f"{where}: {len(cells)} columns; expected at most {MAX_COLUMNS} "
                            "(x_mm, y_mm, value[, timestamp] and a few others)")
    names: list[str] = []
    units: list[str | None] = []
    seen: set[str] = set()
    for c in cells:
        n, u = _column(c, where)
        if n in seen:
            raise ReadingsError(f"{where}: duplicate column {_shown(n)}")
        seen.add(n)
        names.append(n)
        units.append(u)
    missing = [k for k in ("x_mm", "y_mm", "value") if k not in names]
    if missing:
        raise ReadingsError(f"{where}: missing column {missing[0]!r} (expected x_mm, y_mm, value[, timestamp]; "
                            f"got {_shown(', '.join(c.strip() for c in cells), 80)})")
    col = {k: names.index(k) for k in ("x_mm", "y_mm", "value", "timestamp") if k in names}
    body = rows[1:]
    if body:  # a units row under the header
        first = [c.strip().lower() for c in _fields(body[0][1], delim, f"{path}: line {body[0][0]}")]
        xu = first[col["x_mm"]] if len(first) > col["x_mm"] else ""
        if xu and not re.match(r"^[-+]?[\d.]", xu):
            yu = first[col["y_mm"]] if len(first) > col["y_mm"] else ""
            if xu.strip("()[]") in _LENGTH_UNITS and yu.strip("()[]") in _LENGTH_UNITS:
                if xu.strip("()[]") != "mm" or yu.strip("()[]") != "mm":
                    raise ReadingsError(f"{path}: line {body[0][0]}: units row: coordinates must be in mm, "
                                        f"got {shown(xu)}, {yu!r}")
                body = body[1:]
    pts, vals, lines, ts, kinds = [], [], [], [], []
    need = max(col.values()) + 1
    for lineno, line in body:
        where = f"{path}: line {lineno}"
        if len(pts) == MAX_READINGS:
            raise ReadingsError(f"{where}: more than {MAX_READINGS} readings; expected at most {MAX_READINGS} "
                                "(one session)")
        f = _fields(line, delim, where)
        if len(f) < need or any(c.strip() for c in f[len(names):]):
            # more fields than the header names: a decimal comma or a shifted row would be misread
            raise ReadingsError(f"{where}: expected {len(names)} fields ({delim!r}-separated), got {len(f)}")
        pts.append((_number(f[col["x_mm"]], "x_mm", where), _number(f[col["y_mm"]], "y_mm", where)))
        vals.append(_number(f[col["value"]], "value", where))
        if "timestamp" in col:
            t, kind = _time(f[col["timestamp"]], where)
            if kinds and kind != kinds[0]:
                raise ReadingsError(f"{where}: timestamp: {_shown(f[col['timestamp']].strip())} is {_KIND[kind]}, "
                                    f"the first row's is {_KIND[kinds[0]]}; expected one kind in the column")
            ts.append(t)
            kinds.append(kind)
        lines.append(lineno)
    if not pts:
        raise ReadingsError(f"{path}: no readings below the header")
    P, v = np.array(pts, dtype=float), np.array(vals, dtype=float)
    t = None
    if ts:
        t = np.array(ts, dtype=float)
        order = np.argsort(t, kind="stable")
        P, v, t = P[order], v[order], t[order]
        lines = [lines[i] for i in order]
    return Readings(P, v, lines, t, str(path))
