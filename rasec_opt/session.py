"""A planner's state file: one live writer, atomic writes, nothing erased, checked on load.

- **One writer.** A planner that keeps a state file holds an OS-level lock
  (:mod:`filelock`, ``<file>.lock`` beside the file the path resolves to) for
  as long as it lives or until :meth:`StateFile.release`, and an ``flock`` on
  the file itself (its inode, taken on the temp file before each rename). A
  second planner on the same file — in this process or another, through the
  same path, a symbolic link or a hard link — is refused; a killed process
  releases its locks.
- **Regular files only.** A device node, a FIFO, a socket or a link to
  nothing as the path is refused before anything is written
  (:func:`~rasec_opt.targets.check_target`).
- **Atomic.** Every write goes to a temp file in the same folder, is fsynced
  and renamed over the state, so a crash leaves the old state or the new one.
- **Nothing erased.** Opening a session on an existing file is refused unless
  the caller asks to overwrite it (see :class:`~rasec_opt.planner.Planner`).
- **Leftovers.** Temp files left by a crash (``<file>.*.tmp``) are removed on
  the next save or load by the lock holder.
- **Checked.** :func:`check_state` validates a loaded state before anything is
  replayed: known keys only, numbers that are not booleans, and at most
  :data:`MAX_ASKS_PER_PROBE` asks before each probe and at most
  :data:`MAX_SESSION_PROBES` probes (a replay is bounded).
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .config import json_loads
from .inert import shown
from .problem_model import MAX_PROBES
from .targets import TargetError, check_target

try:
    import fcntl
except ImportError:  # not POSIX: the path lock alone
    fcntl = None  # type: ignore[assignment]

__all__ = ["MAX_ASKS_PER_PROBE", "MAX_SEED", "MAX_SESSION_PROBES", "STATE_KEYS", "STATE_VERSION", "PlannerError", "StateFile", "check_state"]

STATE_VERSION = 1

#: The keys of a state file (required ones first).
STATE_KEYS = ("version", "problem", "solver", "seed", "start_mm", "probes",
              "solver_options", "first_probe_at_start", "asks", "flushed", "sensor")
_REQUIRED = STATE_KEYS[:6]

#: Most ``ask()`` calls recorded before one probe: a robot loop re-asks a few
#: times at most; a state file claiming more is refused instead of replayed.
MAX_ASKS_PER_PROBE = 1000
#: Most probes one session records (an episode's most, ``MAX_PROBES``): the map's cost grows with
#: the cube of the count (3000 probes replay in about 70 s), so a state file claiming more is
#: refused before any replay, and the tell past it changes nothing (the file stays loadable).
MAX_SESSION_PROBES = MAX_PROBES
#: the largest seed (128 bits): a state file must hold it, and JSON's reader refuses an integer of
#: more than 4300 digits (a seed of 10**5000 made every tell fail with Python's own ValueError)
MAX_SEED = 2**128 - 1


class PlannerError(ValueError):
    """A bad argument to the planner or a bad state file; the planner is left unchanged."""


class StateFile:
    """The state file at ``path``: its lock, atomic writes, temp-file cleanup, reading."""

    def __init__(self, path: str | Path, fsync: bool = True, what: str = "state_path"):
        self._lock: Any = None  # first: __del__ runs even when a check below raises
        self._held: int | None = None  # the open, flock-ed state file (its inode)
        if not isinstance(path, (str, os.PathLike)) or not str(path):
            raise PlannerError(f"{what}: expected a file path (str or Path), got {shown(path)}")
        path = Path(path)
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise PlannerError(f"{what}: {path}: folder {parent} does not exist")
        if path.is_dir():
            raise PlannerError(f"{what}: {path}: is a folder, expected a file path")
        try:
            check_target(path, what)
        except TargetError as exc:
            raise PlannerError(str(exc)) from None
        self.path = path
        #: the file the path resolves to (symbolic links followed): locks and writes go there
        self.real = Path(os.path.realpath(path))
        self.fsync = bool(fsync)

    @property
    def lock_path(self) -> Path:
        return self.real.with_name(self.real.name + ".lock")

    @property
    def locked(self) -> bool:
        return self._lock is not None and self._lock.is_locked

    def same_file(self, other: StateFile) -> bool:
        """Whether ``other`` names this very file (same resolved path, or a hard link to it)."""
        if self.real == other.real:
            return True
        try:
            return os.path.samefile(self.real, other.real)
        except OSError:
            return False

    def acquire(self) -> None:
        """Take the lock now, or raise :class:`PlannerError` if another live planner holds it."""
        if self.locked:
            return
        from filelock import FileLock, Timeout

        lock = FileLock(str(self.lock_path), timeout=0, thread_local=False)
        try:
            lock.acquire(timeout=0)
        except Timeout:
            raise PlannerError(
                f"{self.path}: another live planner holds this state file (lock {self.lock_path}); "
                "close it (Planner.close) or let it end first") from None
        except OSError as exc:
            raise PlannerError(f"{self.path}: cannot lock the state file: {exc}") from None
        self._lock = lock
        try:
            self._hold_inode()
        except BaseException:
            self.release()
            raise

    def _hold_inode(self) -> None:
        """``flock`` the file the path names now (a hard link under another name shares it)."""
        if fcntl is None:
            return
        for _ in range(100):  # the holder renames a new file in: lock the one the path names after
            try:
                fd = os.open(self.real, os.O_RDONLY | os.O_NONBLOCK)
            except FileNotFoundError:
                return  # a new session: its first write creates the file, locked
            except OSError as exc:
                raise PlannerError(f"{self.path}: cannot lock the state file: {exc}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise PlannerError(
                    f"{self.path}: another live planner holds this state file (under another name: a "
                    "hard link or a symbolic link to it); close it (Planner.close) or let it end first") from None
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.real))
            except OSError:
                same = False
            if same:
                self._held = fd
                return
            os.close(fd)
        raise PlannerError(f"{self.path}: cannot lock the state file: it keeps being replaced")

    def release(self) -> None:
        if self._held is not None:
            with contextlib.suppress(OSError):
                os.close(self._held)
            self._held = None
        if self._lock is not None:
            with contextlib.suppress(Exception):
                self._lock.release(force=True)
            self._lock = None

    def clean_temps(self) -> list[Path]:
        """Remove temp files a crashed writer left beside the state (only while holding the lock)."""
        if not self.locked:
            return []
        removed = []
        pattern = os.path.join(glob.escape(str(self.real.parent)), glob.escape(self.real.name) + ".*.tmp")
        for name in glob.glob(pattern):
            with contextlib.suppress(OSError):
                os.unlink(name)
                removed.append(Path(name))
        return removed

    def write(self, state: dict[str, Any]) -> None:
        """Write ``state`` atomically (temp file in the same folder, fsync, rename).

        The lock holder ``flock``-s the temp file before the rename, so the file
        the path names is locked at every moment.
        """
        path, real = self.path, self.real
        data = json.dumps(state, separators=(",", ":"), allow_nan=False)
        try:
            check_target(real, "state_path")  # a FIFO or device put there since: refused, not replaced
            fd, tmp = tempfile.mkstemp(prefix=real.name + ".", suffix=".tmp", dir=real.parent)
        except TargetError as exc:
            raise PlannerError(str(exc)) from None
        except OSError as exc:
            raise PlannerError(f"{path}: cannot write the planner state: {exc}") from None
        hold = self.locked and fcntl is not None
        try:
            with os.fdopen(fd, "w", closefd=False) as fh:
                fh.write(data)
                fh.flush()
                if self.fsync:
                    os.fsync(fh.fileno())
            if hold:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            os.replace(tmp, real)
        except BaseException as exc:
            os.close(fd)
            if os.path.exists(tmp):
                os.unlink(tmp)
            if isinstance(exc, OSError):
                raise PlannerError(f"{path}: cannot write the planner state: {exc}") from None
            raise
        if hold:
            old, self._held = self._held, fd
            if old is not None:
                os.close(old)
        else:
            os.close(fd)

    def read(self) -> Any:
        """The parsed JSON; any unreadable, undecodable or too deeply nested file is one PlannerError."""
        try:
            return json_loads(self.path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, ValueError) as exc:
            raise PlannerError(f"{self.path}: not a readable planner state: {_one_line(exc)}") from None
        except RecursionError:
            raise PlannerError(f"{self.path}: not a readable planner state: nested too deeply") from None

    def __del__(self):
        self.release()


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_state(d: Any, source: str) -> None:
    """Validate a state's structure (not its problem, which the problem loader checks)."""
    if not isinstance(d, dict):
        raise PlannerError(f"{source}: expected a JSON object (a planner state), got {type(d).__name__}")
    unknown = sorted(set(d) - set(STATE_KEYS), key=str)
    if unknown:
        raise PlannerError(f"{source}: unknown key {shown(str(unknown[0]))}; expected some of {list(STATE_KEYS)}")
    for key in _REQUIRED:
        if key not in d:
            raise PlannerError(f"{source}: {key}: missing (required)")
    v = d["version"]
    if isinstance(v, bool) or v != STATE_VERSION:
        raise PlannerError(f"{source}: version: expected {STATE_VERSION}, got {shown(v)}")
    if not isinstance(d["problem"], dict):
        raise PlannerError(f"{source}: problem: expected an object, got {type(d['problem']).__name__}")
    if not isinstance(d["solver"], str):
        raise PlannerError(f"{source}: solver: expected a solver name, got {shown(d['solver'])}")
    seed = d["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise PlannerError(f"{source}: seed: expected an integer in 0..2**128 - 1, got {shown(seed)}")
    start = d["start_mm"]
    if not (start == "random" or (isinstance(start, list) and len(start) == 2 and all(map(_is_number, start)))):
        raise PlannerError(f"{source}: start_mm: expected [x_mm, y_mm], got {shown(start)}")
    opts = d.get("solver_options", {})
    if not isinstance(opts, dict):
        raise PlannerError(f"{source}: solver_options: expected an object, got {shown(opts)}")
    probes = d["probes"]
    if isinstance(probes, list) and len(probes) > MAX_SESSION_PROBES:
        raise PlannerError(f"{source}: probes: {len(probes)} probes; expected at most {MAX_SESSION_PROBES} "
                           "(the most one session records)")
    if not isinstance(probes, list) or not all(
            isinstance(q, list) and len(q) == 3 and all(map(_is_number, q)) for q in probes):
        raise PlannerError(f"{source}: probes: expected a list of [x_mm, y_mm, value] (numbers)")
    asks = d.get("asks", [1] * len(probes))
    if (not isinstance(asks, list) or len(asks) != len(probes)
            or not all(isinstance(a, int) and not isinstance(a, bool) and 0 <= a <= MAX_ASKS_PER_PROBE
                       for a in asks)):
        raise PlannerError(f"{source}: asks: expected {len(probes)} integers in 0..{MAX_ASKS_PER_PROBE} "
                           "(the ask() calls before each probe)")
    fpas = d.get("first_probe_at_start", True)
    if not isinstance(fpas, bool):
        raise PlannerError(f"{source}: first_probe_at_start: expected true or false, got {shown(fpas)}")
    sensor = d.get("sensor", "default")
    if not isinstance(sensor, str):
        raise PlannerError(f"{source}: sensor: expected the name of a sensor model, got {shown(sensor)}")
    flushed = d.get("flushed")
    if flushed is not None and (isinstance(flushed, bool) or not isinstance(flushed, int)
                                or not 1 <= flushed <= len(probes)):
        raise PlannerError(f"{source}: flushed: expected an integer in 1..{len(probes)} "
                           f"(the probes told before a suspect reading was used), got {shown(flushed)}")


def check_probe_count(n: int) -> None:
    """Refuse the probe past :data:`MAX_SESSION_PROBES` (``n`` told so far), before anything changes."""
    if n >= MAX_SESSION_PROBES:
        raise PlannerError(f"tell: {n} probes told, the most a session records; start a new session")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())
