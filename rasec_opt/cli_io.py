"""The command line's streams and files: output cut by a closed pipe ends quietly; warnings
shown once, one line each; a file the user named is written whole or not at all."""

from __future__ import annotations

import contextlib
import os
import secrets
import sys
from collections.abc import Iterator
from pathlib import Path

__all__ = ["pipe_guard", "warnings_shown_once", "write_whole"]


def write_whole(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (Ctrl-C, a full disk): a file beside it, then one rename.

    An interrupted write leaves ``path`` as it was (absent, or the previous run's file) and
    no stray file behind; the new file gets the permissions of any file created here.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.part")
    try:
        with open(tmp, "x", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class _CutPipe:
    """stdout that, once its reader has gone (EPIPE), sends the rest to the null device.

    Python's recipe for a closed pipe: point the file descriptor at ``os.devnull`` so
    that neither later writes nor the interpreter's last flush raise.
    """

    def __init__(self, stream) -> None:
        self._stream = stream

    def _cut(self) -> None:
        import os

        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, self._stream.fileno())
        finally:
            os.close(null)

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._cut()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._cut()
            with contextlib.suppress(BrokenPipeError, ValueError):
                self._stream.flush()

    def __getattr__(self, name: str):  # isatty, fileno, encoding, ...: the real stream's
        return getattr(self._stream, name)


@contextlib.contextmanager
def pipe_guard() -> Iterator[None]:
    """Wrap the real stdout (one with a file descriptor) in :class:`_CutPipe` while the command runs."""
    stream = sys.stdout
    try:
        stream.fileno()
    except (AttributeError, OSError, ValueError):  # captured or closed: nothing to guard
        yield
        return
    sys.stdout = _CutPipe(stream)
    try:
        yield
        sys.stdout.flush()
    finally:
        sys.stdout = stream


@contextlib.contextmanager
def warnings_shown_once() -> Iterator[None]:
    """Show the library's warnings on stderr, one line each, each message once.

    The library logs its warnings on ``logging.getLogger("rasec_opt")``; a Python
    warning (``warnings.warn``, e.g. a renamed key's ``FutureWarning``) raised while
    the command runs goes the same way, as its message alone.
    """
    import logging
    import warnings

    class _Once(logging.Filter):
        def __init__(self) -> None:
            super().__init__()
            self.seen: set[str] = set()

        def filter(self, record: logging.LogRecord) -> bool:
            from .inert import inert

            msg = inert(record.getMessage())
            if msg in self.seen:
                return False
            self.seen.add(msg)
            record.msg, record.args = msg, None
            return True

    log = logging.getLogger("rasec_opt")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("rasec-opt: warning: %(message)s"))
    handler.addFilter(_Once())
    handler.setLevel(logging.WARNING)
    log.addHandler(handler)

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        log.warning(str(message))

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = show
            yield
    finally:
        log.removeHandler(handler)
