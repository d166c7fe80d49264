"""A study's episodes kept on disk, one file per cell, so that a long study can be
stopped, split over several sittings and resumed without losing an episode.

A *cell* is one :class:`~rasec_opt.bench.EpisodeBatch` entry: a problem, a solver,
its options, the preset's problem overrides (limits in mm and degrees, budgets),
the problem changes (noise) and whether F1 curves are kept. Its seeds are
independent episodes, so the file holds one JSON line per finished episode and is
appended to as each one ends; the number of seeds asked for is not part of the
cell (a cell of 10 seeds reuses the 4 a smaller run left). The file name is a hash
of the cell and of the *code digest* of its solver (:mod:`.code_digest`: the bytes of
the shared library, the problem files, the presets and the solver's own modules), so
a cell is reused only by the same code on the same settings; any change to them
starts the cell afresh (the old file stays).
A line cut short by a stop mid-write is skipped on reading (the next episode starts a line of
its own), and so is any line that is not one episode summary (every kept field, each of its
kind, at most :data:`MAX_LINE_CHARS`): a cell file is data, whoever wrote it. A cell path that
holds something other than a regular file of this cell (a symbolic link, a hard link, a FIFO,
a device, a folder, a file without the cell's header) is never read and never written.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..bench import EpisodeBatch, run_tasks
from ..bench_task import Task
from ..config import json_text
from ..problem import load_problem, resolve_problem_path
from ..targets import TargetError
from .code_digest import solver_digest

__all__ = ["MAX_LINE_CHARS", "CellCache", "run_cells"]

#: the longest line a cell file may hold (an episode's summary is about 5 kB: the step lists)
MAX_LINE_CHARS = 200_000

#: the episode summary's fields a study keeps (the region mask and the curves are left out)
KEPT = ("seed", "problem", "solver", "shape_class", "iterations", "precision", "recall", "f1", "travel_mm",
        "rotation_deg", "violations", "budget_violations", "fallbacks", "total_travel_mm", "total_base_rotation_deg",
        "max_step_mm", "max_base_rotation_deg", "robot", "step_ms", "step_travel_mm", "episode_s")
def _cell_id(key: tuple) -> str:
    """The cell without its number of seeds (key[4]); repr keeps inf and float bits exact."""
    return repr(key[:4] + key[5:])


def _slim(ep: dict[str, Any]) -> dict[str, Any]:
    return {k: ep[k] for k in KEPT if k in ep}


@dataclass(frozen=True)
class CellCache:
    """Episode files under ``folder``, valid for the code with ``digest``: one for every cell, or a
    function of the cell's solver (default: :func:`~.code_digest.solver_digest`)."""

    folder: Path
    digest: str | Callable[[str], str] = solver_digest

    def digest_of(self, key: tuple) -> str:
        """The code digest the cell's episodes are kept under (key[1]: its solver)."""
        return self.digest if isinstance(self.digest, str) else self.digest(key[1])

    def path(self, key: tuple) -> Path:
        name = hashlib.sha256((_cell_id(key) + "\0" + self.digest_of(key)).encode()).hexdigest()[:20]
        return Path(self.folder) / f"{name}.jsonl"

    def load(self, key: tuple) -> dict[int, dict[str, Any]]:
        """Seed → episode of every finished episode of the cell (none when the file is missing or not this cell's)."""
        p = self.path(key)
        try:
            fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
        except OSError:  # missing, or a symbolic link
            return {}
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # a folder, a FIFO, a device
            os.close(fd)
            return {}
        out: dict[int, dict[str, Any]] = {}
        with open(fd, encoding="utf-8", errors="replace") as f:
            if _episode_line(f.readline(MAX_LINE_CHARS + 1)) != self._head(key):
                return {}
            while line := f.readline(MAX_LINE_CHARS + 1):
                ep = _episode_line(line)
                if _is_episode(ep):  # a list's None was a NaN (JSON has none): NaN again, as in the worker
                    out[ep["seed"]] = {k: [math.nan if x is None else x for x in v] if _FIELDS[k] == "numbers" else v
                                       for k, v in ep.items()}
                elif not line.endswith("\n"):  # the rest of a line over MAX_LINE_CHARS
                    while (more := f.readline(MAX_LINE_CHARS + 1)) and not more.endswith("\n"):
                        pass
        return out

    def _head(self, key: tuple) -> dict[str, str]:
        return {"cell": _cell_id(key), "digest": self.digest_of(key)}

    def append(self, key: tuple, ep: dict[str, Any]) -> None:
        """Add one finished episode to the cell's file (written and flushed at once).

        Written only into a file of the folder's own: a symbolic link, FIFO, device or folder
        at the path, a file with other names (a hard link) or another cell's file is refused
        (:class:`~rasec_opt.targets.TargetError`), never followed or written into. After a line
        cut short by a stop mid-write the episode starts a line of its own."""
        p = self.path(key)
        p.parent.mkdir(parents=True, exist_ok=True)
        flags = os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0)
        refuse = lambda why: TargetError(f"study cell file: {p}: {why}; expected a regular file of this "
                                         "study's cells or a new path")
        try:
            fd = os.open(p, flags, 0o644)
        except OSError as exc:
            raise refuse(exc.strerror or str(exc)) from None
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
            os.close(fd)
            raise refuse("not a regular file" if not stat.S_ISREG(st.st_mode)
                         else f"a file with {st.st_nlink} names (a hard link)")
        with open(fd, "a+b") as f:
            head = (json_text(self._head(key)) + "\n").encode()
            text = b""
            if st.st_size == 0:
                text = head
            else:
                f.seek(0)
                if _episode_line(f.readline(MAX_LINE_CHARS + 1).decode("utf-8", "replace")) != self._head(key):
                    raise refuse("not this cell's file (its first line is not the cell's header)")
                f.seek(st.st_size - 1)
                if f.read(1) != b"\n":
                    text = b"\n"  # the line a stop cut short ends here; the episode gets its own
            f.write(text + (json_text(_clean(_slim(ep))) + "\n").encode())


def _episode_line(line: str) -> Any:
    """One line's JSON value; None for a line cut short, too long or not JSON."""
    if len(line) > MAX_LINE_CHARS or not line.endswith("\n"):
        return None
    try:
        return json.loads(line)
    except (ValueError, RecursionError):  # cut short by a stop mid-write, not JSON, or nested too deep
        return None


#: what each kept field holds: text (None: a layout with no shape class), a whole count, a
#: number, a limit (None: none), or a list of numbers (None: not measured)
_FIELDS = {**dict.fromkeys(("problem", "solver", "robot"), "text"), "shape_class": "text?",
           **dict.fromkeys(("seed", "iterations", "violations", "budget_violations", "fallbacks"), "count"),
           **dict.fromkeys(("precision", "recall", "f1", "travel_mm", "rotation_deg", "episode_s"), "number"),
           **dict.fromkeys(("total_travel_mm", "total_base_rotation_deg", "max_step_mm", "max_base_rotation_deg"),
                           "number?"),
           **dict.fromkeys(("step_ms", "step_travel_mm"), "numbers")}


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_KIND = {
    "text": lambda v: isinstance(v, str),
    "text?": lambda v: v is None or isinstance(v, str),
    "count": lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
    "number": _num,
    "number?": lambda v: v is None or _num(v),
    "numbers": lambda v: isinstance(v, list) and all(x is None or _num(x) for x in v),
}


def _is_episode(ep: Any) -> bool:
    """An episode summary as :meth:`CellCache.append` writes it: every kept field (:data:`KEPT`)
    and no other, each holding what :data:`_FIELDS` says."""
    return (isinstance(ep, dict) and set(ep) == set(KEPT)
            and all(_KIND[_FIELDS[k]](v) for k, v in ep.items()))


def _clean(v: Any) -> Any:
    """JSON has no inf or NaN: write them as None (the summaries' own convention for no budget)."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [_clean(x) for x in v]
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    return v


def missing(batch: EpisodeBatch, cache: CellCache | None, seeds: dict[tuple, int] | None = None) -> dict[tuple, list[int]]:
    """Per cell, the seeds still to run (of 0..n−1, n = ``seeds[key]`` or the cell's own trials)."""
    out = {}
    for key in batch.cells:
        have = cache.load(key) if cache is not None else {}
        out[key] = [s for s in range((seeds or {}).get(key, key[4])) if s not in have]
    return out


class _Deadline(Exception):
    """Raised from the progress hook to stop a sweep at its deadline (the pool's workers are stopped)."""


def run_cells(batch: EpisodeBatch, cache: CellCache | None, jobs: int = 1, seeds: dict[tuple, int] | None = None,
              progress: Callable[[dict], None] | None = None,
              deadline: float | None = None) -> dict[tuple, list[dict[str, Any]]]:
    """Every cell's episodes, seed order: the cached ones read, the others run (``jobs`` processes)
    and each written to the cache as it ends. ``seeds``: run only seeds 0..n−1 of the cells named.
    ``deadline`` (a :func:`time.time`): the sweep stops when the first episode ends after it; the
    episodes running then are stopped and lost, the finished ones kept, and the cells come back
    short (see :func:`missing`)."""
    todo = missing(batch, cache, seeds)
    tasks: list[Task] = []
    owner: list[tuple] = []
    order = []
    for c, (key, preset) in enumerate(batch.cells.items()):
        if not todo[key]:
            continue
        path: Any = str(resolve_problem_path(key[0]))
        if batch.changes.get(key):
            path = load_problem(path).with_overrides(**batch.changes[key])
        n = (seeds or {}).get(key, key[4])
        order += [(seed / n, c, seed, key, path, preset) for seed in todo[key]]
    # every cell's seeds in step (a cell of 50 layouts runs 5 a cell of 10 seeds runs 1): stopped at
    # any time, every cell has its first seeds
    for _, _, seed, key, path, preset in sorted(order, key=lambda o: o[:3]):
        tasks.append(Task(path, preset, seed, None, len(tasks), key[5]))
        owner.append(key)
    fresh: dict[tuple, dict[int, dict[str, Any]]] = {k: {} for k in batch.cells}

    def done(ep: dict[str, Any]) -> None:
        key = owner[ep["index"]]
        fresh[key][int(ep["seed"])] = _clean(_slim(ep))  # as it reads back from the file
        if cache is not None:
            cache.append(key, ep)
        if progress:
            progress(ep)
        if deadline is not None and time.time() >= deadline:
            raise _Deadline

    if tasks and (deadline is None or time.time() < deadline):
        try:
            run_tasks(tasks, jobs=jobs, progress=done)
        except _Deadline:
            pass
    out = {}
    for key in batch.cells:
        have = {**(cache.load(key) if cache is not None else {}), **fresh[key]}
        out[key] = [have[s] for s in range((seeds or {}).get(key, key[4])) if s in have]
    return out


def episode_seconds(episodes: Iterable[dict[str, Any]]) -> float:
    """Mean seconds per episode (``episode_s``, wall time in the worker), NaN for none."""
    s = [float(e["episode_s"]) for e in episodes if e.get("episode_s") is not None]
    return sum(s) / len(s) if s else math.nan
