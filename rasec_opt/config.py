"""The validated config layer shared by problem files and solver presets.

Both are TOML files found by name (:mod:`rasec_opt.datafiles`) or path, and
every key is checked with one-line errors that name the file and the key:
:func:`read_toml` finds and parses a file, :func:`table` and
:func:`check_keys` check tables, :func:`number`, :func:`pair`,
:func:`choice` and :func:`word_or_number` check values. Each
takes the error class of its caller (``ProblemError``, ``PresetError``).
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any

from .bounds import MAX_CONFIG_BYTES
from .datafiles import data_files, find_data_file
from .inert import shown

__all__ = ["ConfigError", "DuplicateKeyError", "check_keys", "choice", "find_or_raise", "is_number", "json_loads",
           "json_text", "number", "pair", "plain", "read_toml", "table", "word_or_number"]


class ConfigError(ValueError):
    """A bad config file or value (callers pass their own subclass of ValueError)."""


def read_toml(name_or_path: str | Path, folder: str, what: str, plural: str, error: type[Exception] = ConfigError,
              as_path: bool = True) -> tuple[Path, dict[str, Any]]:
    """Find ``name_or_path`` (a name in the ``folder`` data folders, or a path) and parse it.

    An unknown name lists the known ones; invalid TOML names the file.
    """
    path = find_or_raise(name_or_path, folder, what, plural, error, as_path)
    try:
        size = path.stat().st_size
        if size > MAX_CONFIG_BYTES:  # parsing is ~2 us a byte: a 7 MB file took 15 s before any check
            raise error(f"{path}: {size / 1e6:.1f} MB; expected a {what} of at most {MAX_CONFIG_BYTES / 1e6:g} MB")
        return path, tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid TOML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise error(f"{path}: not valid TOML: nested too deeply") from None


def find_or_raise(name_or_path: str | Path, folder: str, what: str, plural: str,
                  error: type[Exception] = ConfigError, as_path: bool = True) -> Path:
    """The file for a name or path; ``error`` listing the known names if there is none."""
    if not str(name_or_path).strip():  # '' is the current folder to pathlib, and '  ' no name at all
        noun = plural.removesuffix("s")  # problem, preset
        raise error(f"{noun}: expected a {noun} name or a .toml path, got {shown(str(name_or_path))}")
    path = find_data_file(name_or_path, folder, as_path=as_path)
    if path is None and as_path and Path(name_or_path).is_dir():
        raise error(f"{name_or_path}: is a folder; expected a {what} (.toml) or a {what.split()[0]} name")
    if path is None and as_path and os.path.lexists(name_or_path):
        raise error(f"{name_or_path}: not a regular file (a FIFO, device, socket or broken link); expected a {what}")
    if path is None and as_path and ("/" in str(name_or_path) or os.sep in str(name_or_path)):
        raise error(f"{name_or_path}: no such file; expected a {what} (a name without a folder is looked up: "
                    f"{', '.join(q.stem for q in data_files(folder))})")
    if path is None:
        known = ", ".join(q.stem for q in data_files(folder))
        raise error(f"{name_or_path}: no such {what} (known {plural}: {known})")
    return path


def is_number(v: Any) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def plain(v: Any) -> Any:
    """NumPy scalars and 1-D arrays as the built-in float/int/tuple a problem file gives (others as they are)."""
    if type(v).__module__ == "numpy":
        if getattr(v, "ndim", None) == 0 and hasattr(v, "item"):
            return v.item()
        if getattr(v, "ndim", None) == 1:
            return tuple(v.tolist())
    return v


def _strict(v: Any) -> Any:
    """``v`` with NumPy values made plain and every non-finite float made None (JSON ``null``)."""
    v = plain(v)
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _strict(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_strict(x) for x in v]
    return v


class DuplicateKeyError(ValueError):
    """A JSON object that gives one key twice (JSON readers disagree on which one wins)."""


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise DuplicateKeyError(f"key {shown(k)} appears twice in one object")
        out[k] = v
    return out


def json_loads(text: str) -> Any:
    """Parse JSON, refusing an object with a key given twice (:class:`DuplicateKeyError`).

    Python keeps the last of duplicated keys, other readers the first: a state
    file with two ``"probes"`` would mean different sessions to different
    tools, so it is refused, not guessed.
    """
    return json.loads(text, object_pairs_hook=_unique_pairs)


def json_text(obj: Any, **kwargs: Any) -> str:
    """Standard JSON of ``obj``: NaN and infinities (a mean over nothing, a limit that is not
    set) are ``null``, which every JSON reader accepts; ``kwargs`` go to :func:`json.dumps`."""
    return json.dumps(_strict(obj), allow_nan=False, **kwargs)


def _seq(v: Any) -> list | None:
    """``v`` as a list when it is a list or a tuple (sections hold tuples), else None."""
    return list(v) if isinstance(v, (list, tuple)) else None


def check_keys(d: Any, allowed: set[str], where: str, error: type[Exception] = ConfigError) -> None:
    """``d`` is a table with only ``allowed`` keys, else ``error`` naming ``where`` and the first unknown key."""
    if not isinstance(d, dict):
        raise error(f"{where}: expected a table, got {type(d).__name__}")
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise error(f"{where}: unknown key {shown(unknown[0])}; expected one of {sorted(allowed)}")


def table(d: dict, key: str, allowed: set[str], where: str, error: type[Exception] = ConfigError) -> dict[str, Any]:
    """The sub-table ``d[key]`` (empty when absent) with only ``allowed`` keys; ``where`` names it in errors."""
    sub = d.get(key, {})
    check_keys(sub, allowed, where, error)
    return sub


def choice(d: dict, key: str, where: str, allowed: tuple[str, ...], default: str,
           error: type[Exception] = ConfigError) -> str:
    """``d[key]`` (or ``default``), one of the words ``allowed``."""
    v = d.get(key, default)
    if not isinstance(v, str) or v not in allowed:
        words = f"{allowed[0]!r} or {allowed[1]!r}" if len(allowed) == 2 else f"one of {list(allowed)}"
        raise error(f"{where}.{key}: expected {words}, got {shown(v)}")
    return v


def word_or_number(d: dict, key: str, where: str, words: tuple[str, ...], default: str,
                   error: type[Exception] = ConfigError) -> float | str:
    """``d[key]`` (or ``default``): one of the ``words`` or a finite number (kept as given)."""
    v = d.get(key, default)
    if not ((isinstance(v, str) and v in words) or is_number(v)):
        said = " or ".join([", ".join(repr(w) for w in words), "a number"])
        raise error(f"{where}.{key}: expected {said}, got {shown(v)}")
    return v


def number(d: dict, key: str, where: str, default=None, positive=False, nonneg=False, integer=False,
           error: type[Exception] = ConfigError):
    """``d[key]`` as a finite number (or ``default`` when absent; required when ``default`` is None)."""
    if key not in d:
        if default is None:
            raise error(f"{where}.{key}: missing (required)")
        return default
    v = d[key]
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or not math.isfinite(v):
        kind = "an integer" if integer else "a finite number"
        raise error(f"{where}.{key}: expected {kind}, got {shown(v)}")
    if positive and not v > 0:
        raise error(f"{where}.{key}: expected a positive number, got {shown(v)}")
    if nonneg and not v >= 0:
        raise error(f"{where}.{key}: expected {'an integer' if integer else 'a number'} >= 0, got {shown(v)}")
    return v


def pair(d: dict, key: str, where: str, default=None, positive=False,
         error: type[Exception] = ConfigError) -> tuple[float, ...]:
    """``d[key]`` as [x, y] (two finite numbers; positive sizes when asked)."""
    if key not in d:
        if default is None:
            raise error(f"{where}.{key}: missing (required)")
        return tuple(default)
    v = _seq(d[key])
    if v is None or len(v) != 2 or not all(is_number(a) for a in v):
        raise error(f"{where}.{key}: expected [x, y] (two finite numbers), got {shown(d[key])}")
    if positive and not all(a > 0 for a in v):
        raise error(f"{where}.{key}: expected positive sizes, got {shown(v)}")
    return tuple(float(a) for a in v)
