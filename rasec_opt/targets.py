"""Where the library writes: regular files, or new files at the path named.

A path the user names for an output (a state file, ``--json``, ``--plot``,
``--out``'s files) may already hold something. A regular file is replaced
(where the caller allows it); a device node, a FIFO or a socket is refused
before any work, so that writing never blocks on a pipe nobody reads, never
replaces ``/dev/null`` with a regular file, and never writes into a device. A
symbolic link that points nowhere is refused too: the file would land where
the link points, not where the user said.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["TargetError", "check_target"]


class TargetError(ValueError):
    """An output path that holds something other than a regular file."""


def _kind(mode: int) -> str | None:
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def check_target(path: str | Path, what: str) -> None:
    """Refuse ``path`` (:class:`TargetError` naming ``what`` and the path) unless it is a
    regular file or nothing yet; a symlink counts as what it points to."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            raise TargetError(f"{what}: {path}: a symbolic link to a missing file; expected a regular "
                              "file or a new path") from None
        return
    except OSError as exc:
        raise TargetError(f"{what}: {path}: {exc.strerror or exc}") from None
    kind = _kind(st.st_mode)
    if kind is not None:
        raise TargetError(f"{what}: {path}: is {kind}; expected a regular file or a new path")
