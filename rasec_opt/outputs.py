"""A set of output files replaced together, or not at all.

``rasec-opt bench`` writes tables and figures of one run into a folder. Were
they written in place, a run interrupted half-way (Ctrl-C, a full disk, a
failing figure) would leave the new tables beside the previous run's figures.
:func:`replace_together` writes the whole set into a staging folder inside the
output folder (the same file system, so every move is a rename), and only
once every file is written moves them in, with Ctrl-C held off for those few
renames. The set it replaced is remembered in a small manifest
(:data:`MANIFEST`), so files of the previous run that this run does not write
(figures, after ``--no-figures``) are removed with it: the folder holds one
run's set, never a mix. Only names the caller owns (``owns``) are ever removed:
a manifest is a file in a folder that may be shared, so one naming ``notes.txt``
removes nothing. Other files in the folder are left alone. A device node, FIFO or
socket at the manifest's or an output's name is refused
(:func:`~rasec_opt.targets.check_target`) before anything is swapped in.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from .config import json_text
from .targets import check_target

__all__ = ["MANIFEST", "held_interrupts", "replace_together"]

#: the file (in the output folder) naming the files of the set last written there
MANIFEST = ".rasec-opt-files.json"


@contextmanager
def held_interrupts() -> Iterator[None]:
    """A Ctrl-C meanwhile is held, not lost: it arrives (as KeyboardInterrupt) once the block ends.

    Processes started meanwhile inherit SIGINT blocked: worker processes that leave Ctrl-C to
    their parent. Python runs its signal handlers in the main thread whichever thread the signal
    reached, so the handler is deferred too, not only this thread's signal mask.
    """
    held: list[int] = []
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum)) if in_main else None
    can_mask = hasattr(signal, "pthread_sigmask")
    if can_mask:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        if can_mask:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        if in_main:
            signal.signal(signal.SIGINT, previous)
            if held and callable(previous):
                previous(signal.SIGINT, None)  # Python's own handler raises KeyboardInterrupt here


def _previous(out: Path, owns: Callable[[str], bool]) -> list[str]:
    try:
        fd = os.open(out / MANIFEST, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return []
    try:
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                return []
            names = json.loads(fh.read(1 << 20).decode("utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(names, list):
        return []
    # only plain names of files in this folder that the caller writes: a hand-edited
    # manifest cannot reach elsewhere, nor remove a file the caller never wrote
    return [n for n in names if isinstance(n, str) and n and Path(n).name == n and n not in (".", "..")
            and owns(n)]


def replace_together(out_dir: str | Path, write: Callable[[Path], list[Path]],
                     owns: Callable[[str], bool] = lambda name: False) -> list[Path]:
    """Call ``write(stage)`` to write the set into a staging folder, then swap it into ``out_dir``.

    ``write`` returns the paths it wrote (files directly in ``stage``). If it
    raises (or is interrupted), ``out_dir`` is as it was. A file the previous set
    had and this one lacks is removed if ``owns(name)``. Returns the final paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    check_target(out / MANIFEST, "output manifest")
    for entry in out.iterdir():  # before any work: a node where the set would land
        if owns(entry.name):
            check_target(entry, "output")
    stage = Path(tempfile.mkdtemp(prefix=".rasec-opt-new-", dir=out))
    try:
        written = [Path(p) for p in write(stage)]
        names = list(dict.fromkeys(p.name for p in written))
        for p in written:
            if p.parent.resolve() != stage.resolve():
                raise ValueError(f"{p}: expected a file in the staging folder {stage}")
        for n in names:  # one put there meanwhile
            check_target(out / n, "output")
        manifest = stage / MANIFEST
        manifest.write_text(json_text(names), encoding="utf-8")
        with held_interrupts():
            for old in _previous(out, owns):
                if old not in names and (out / old).is_file():
                    (out / old).unlink()
            for n in names:
                os.replace(stage / n, out / n)
            os.replace(manifest, out / MANIFEST)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return [out / n for n in names]
