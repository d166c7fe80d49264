"""One Planner, one caller at a time: a second thread inside ask, tell, estimate or save is refused
with PlannerError and changes nothing; hammered by four threads, the records stay in step."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from rasec_opt import Planner, PlannerError
from rasec_opt.solvers import solver_class

WORKSPACE = {"workspace": {"size_mm": [20, 20], "spacing_mm": 2.0}, "model": {"level": 0.5},
             "robot": {"model": "planar", "start_mm": [0, 0]}}


class _Blocking(solver_class("rasec")):
    """rasec that waits inside propose until told to go on (to hold a thread inside ask)."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.inside, self.go = threading.Event(), threading.Event()

    def propose(self, state):
        self.inside.set()
        assert self.go.wait(10)
        return super().propose(state)


def test_a_second_thread_is_refused_while_one_is_inside_ask():
    solver = _Blocking()
    pl = Planner(WORKSPACE, solver)
    pl.tell(pl.ask().point_mm, 0.2)    # the first ask proposes the start without the solver
    before = (pl.n, pl.gp.y.copy(), pl.position_mm.copy())
    out = {}
    t = threading.Thread(target=lambda: out.setdefault("p", pl.ask()))
    t.start()
    assert solver.inside.wait(10)
    for call in (lambda: pl.tell((2.0, 0.0), 0.9), pl.ask, pl.estimate):
        with pytest.raises(PlannerError, match="another thread is inside this planner"):
            call()
    solver.go.set()
    t.join(10)
    assert (pl.n, pl.position_mm.tolist()) == (before[0], before[2].tolist())
    np.testing.assert_array_equal(pl.gp.y, before[1])
    pl.tell(out["p"].point_mm, 0.7)    # the caller inside finishes its step as usual
    assert pl.n == 2 and pl.gp.n == 2


def test_four_threads_never_leave_steps_and_readings_out_of_step(tmp_path):
    pl = Planner(WORKSPACE, "rasec")
    refused = []

    def work(k):
        rng = np.random.default_rng(k)
        for _ in range(25):
            try:
                p = pl.ask()
                pl.tell(p.point_mm, float(rng.random()))
            except PlannerError as exc:
                assert "another thread is inside this planner" in str(exc)
                refused.append(k)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert pl.n == pl.gp.n == len(pl.steps) and pl.n + len(refused) >= 25
    np.testing.assert_array_equal(pl.gp.y, [s.value for s in pl.steps])
    again = Planner.from_dict(pl.to_dict())
    np.testing.assert_array_equal(again.estimate().mu, pl.estimate().mu)
