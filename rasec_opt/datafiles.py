"""Where problem files and solver presets are found.

A name (``paper_two_rings``, ``lattice_energy``) is looked up, first match wins, in

1. the folders given on the command line (``--problems-dir``, ``--presets-dir``)
   or with :func:`use_dirs`;
2. the folders listed in the ``RASEC_OPT_PATH`` environment variable
   (separated like ``PATH``), each holding a ``problems/`` and/or ``solvers/``
   folder, like the repository does;
3. ``./problems/`` and ``./solvers/`` in the current directory;
4. the files shipped with the package (package data found with
   :mod:`importlib.resources`; in a source checkout, the repository's
   top-level ``problems/`` and ``solvers/``).

A path to a ``.toml`` file is always taken as it is.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import Literal

from .inert import shown

__all__ = ["ENV_VAR", "Kind", "data_files", "find_data_file", "search_dirs", "shipped_dir", "use_dirs"]

ENV_VAR = "RASEC_OPT_PATH"
Kind = Literal["problems", "solvers"]
_KINDS = ("problems", "solvers")
_extra: dict[str, list[Path]] = {"problems": [], "solvers": []}


def _check(kind: str) -> None:
    if kind not in _KINDS:
        raise ValueError(f"kind: expected one of {_KINDS}, got {shown(kind)}")


def shipped_dir(kind: Kind) -> Path:
    """The folder of ``kind`` files that comes with the package.

    A wheel carries them as ``rasec_opt/_data/<kind>/`` (mapped from the
    repository's top-level folders at build time); a source checkout (editable
    install or ``PYTHONPATH``) reads the top-level folder itself.
    """
    _check(kind)
    packaged = resources.files("rasec_opt").joinpath("_data", kind)
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parent.parent / kind


def _env_dirs(kind: str) -> list[Path]:
    raw = os.environ.get(ENV_VAR, "")
    return [Path(d).expanduser() / kind for d in raw.split(os.pathsep) if d.strip()]


def search_dirs(kind: Kind) -> list[Path]:
    """The folders searched for ``kind`` files, in order (existing ones only, no duplicates)."""
    _check(kind)
    out: list[Path] = []
    seen: set[Path] = set()
    for d in [*_extra[kind], *_env_dirs(kind), Path.cwd() / kind, shipped_dir(kind)]:
        try:  # a name the system cannot look up (too long, say) is skipped like a missing folder
            key, is_dir = d.resolve(), d.is_dir()
        except OSError:
            continue
        if key not in seen and is_dir:
            seen.add(key)
            out.append(d)
    return out


def find_data_file(name_or_path: str | Path, kind: Kind, as_path: bool = True) -> Path | None:
    """A ``.toml`` file by path (when ``as_path``) or by name in :func:`search_dirs`; ``None`` if absent.

    A path with a folder in it (``dir/x.toml``, ``./x.toml``), or an ``x.toml`` that is there but
    no regular file (a FIFO, a device), is taken as it is: ``None`` when it is no file, never
    another folder's file of the same name (a typo in the folder ran the shipped one)."""
    p = Path(name_or_path)
    if as_path and p.is_file():
        return p
    if as_path and (_has_folder(name_or_path) or (p.suffix == ".toml" and os.path.lexists(p) and not p.is_dir())):
        return None
    stem = p.name.removesuffix(".toml")
    for d in search_dirs(kind):
        cand = d / f"{stem}.toml"
        if cand.is_file():
            return cand
    return None


def _has_folder(name_or_path: str | Path) -> bool:
    """The name holds a folder part (``a/b.toml``, ``./b.toml``): it is a path, not a name."""
    text = str(name_or_path)
    return any(sep in text for sep in {os.sep, os.altsep or os.sep, "/"})


def data_files(kind: Kind, directory: Path | None = None) -> list[Path]:
    """Every ``kind`` file, sorted by name; a name found in several folders counts once (first wins).

    With ``directory``, only the files in that folder.
    """
    if directory is not None:
        return sorted(f for f in Path(directory).glob("*.toml") if f.is_file())
    found: dict[str, Path] = {}
    for d in search_dirs(kind):
        for f in sorted(d.glob("*.toml")):
            if f.is_file():  # a folder named x.toml is not a file to list or load
                found.setdefault(f.stem, f)
    return [found[k] for k in sorted(found)]


@contextmanager
def use_dirs(problems: Sequence[str | Path] = (), solvers: Sequence[str | Path] = ()) -> Iterator[None]:
    """Search these folders first while the block runs (what ``--problems-dir`` does).

    A folder that does not exist raises :class:`FileNotFoundError` naming it.
    """
    added = {"problems": [Path(d) for d in problems], "solvers": [Path(d) for d in solvers]}
    for kind, dirs in added.items():
        for d in dirs:
            if not d.is_dir():
                raise FileNotFoundError(2, f"no such folder of {kind} files", str(d))
    old = {k: list(v) for k, v in _extra.items()}
    try:
        for kind, dirs in added.items():
            _extra[kind][:0] = dirs
        yield
    finally:
        _extra.update(old)
