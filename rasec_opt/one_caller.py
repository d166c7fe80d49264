"""One caller at a time: a planner refuses a second thread instead of interleaving two.

A :class:`~rasec_opt.planner.Planner` changes several records in one ``tell``
(the readings, the map, the robot's pose, the state file) and a stateful
solver's stream in one ``ask``; two threads inside at once would leave them
out of step (steps without their readings in the map, a saved map that is not
the live one). So :meth:`OneCaller.enter` is not a lock that waits: a second
thread that enters while another is inside gets :class:`PlannerError` at once,
and nothing has changed. The same thread may enter again (``tell`` saves the
state, ``from_dict`` replays asks and tells).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from .session import PlannerError

__all__ = ["OneCaller"]


class OneCaller:
    """Admits one thread at a time into a planner's methods; a second one is refused, not queued."""

    def __init__(self) -> None:
        self._lock = threading.RLock()

    @contextlib.contextmanager
    def enter(self, name: str) -> Iterator[None]:
        """Run the body as the planner's one caller, or raise :class:`PlannerError` naming ``name``."""
        if not self._lock.acquire(blocking=False):
            raise PlannerError(
                f"{name}: another thread is inside this planner (ask, tell, estimate or save); a Planner "
                "takes one caller at a time: use one planner per thread, or hold a lock of your own around it")
        try:
            yield
        finally:
            self._lock.release()
