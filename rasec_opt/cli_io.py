"""The command line's streams: output cut by a closed pipe ends quietly; warnings shown once, one line each."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

__all__ = ["pipe_guard", "warnings_shown_once"]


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
