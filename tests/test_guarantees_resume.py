"""A saved session resumes as the very planner that saved it, however it was built.

Every way of building a planner that keeps or saves a state file is followed by
:meth:`Planner.load`, and the loaded planner must hold the same readings, the
same map, the same readings left out, and propose the same next probes.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt.planner import Planner, PlannerError

WS = {"workspace": {"size_mm": [8, 8], "spacing_mm": 1.0}, "model": {"level": 0.5, "outliers": "reprobe"},
      "robot": {"start_mm": [0, 0]}, "constraints": {"max_step_mm": 2.0, "max_base_rotation_deg": 5.0}}

reading = st.tuples(st.integers(-4, 4), st.integers(-4, 4),
                    st.one_of(st.floats(-0.1, 0.1), st.floats(0.9, 1.1), st.sampled_from([7.5, -6.0, 0.5])))


def _same(a: Planner, b: Planner, steps: int = 3) -> None:
    assert b.probes.tolist() == a.probes.tolist()
    assert b.gp.y.tolist() == a.gp.y.tolist() and b.left_out.tolist() == a.left_out.tolist()
    for _ in range(steps):
        p, q = a.ask(), b.ask()
        assert q.point_mm.tolist() == p.point_mm.tolist()
        assert bool(q.diagnostics.get("reprobe")) == bool(p.diagnostics.get("reprobe"))
        a.tell(p.point_mm, 0.2)
        b.tell(q.point_mm, 0.2)
    assert b.gp.y.tolist() == a.gp.y.tolist() and b.left_out.tolist() == a.left_out.tolist()


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.lists(reading, min_size=5, max_size=9), solver=st.sampled_from(["grid_exact", "lattice"]),
       how=st.sampled_from(["state_path", "save"]))
def test_a_recorded_session_resumes_as_the_planner_built_from_it(tmp_path_factory, rows, solver, how):
    """from_readings uses a suspect last reading (its re-probe will not come): the file says so."""
    f = tmp_path_factory.mktemp("rec") / "s.json"
    a = np.asarray(rows, dtype=float)
    if how == "state_path":
        live = Planner.from_readings(WS, a, solver=solver, state_path=f)  # a copy is read below
    else:
        live = Planner.from_readings(WS, a, solver=solver)
        live.save(f)
    _same(live, Planner.load(f, state_path=None))


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.lists(reading, min_size=2, max_size=6), at=st.integers(0, 6),
       bad=st.sampled_from([(99.0, 0.0, 0.5), (0.0, 0.0, float("nan")), (4.5, -4.0, 0.5)]))
def test_a_bad_row_leaves_no_half_session_behind(tmp_path_factory, rows, at, bad):
    """A recorded session with a bad row is refused whole: no state file is left that a retry
    with the row fixed would have to overwrite, and the retry resumes as itself."""
    f = tmp_path_factory.mktemp("bad") / "s.json"
    at = min(at, len(rows)) or 1          # the first row is the start: any later one can be bad
    with pytest.raises(PlannerError, match=rf"readings\[{at}\]: "):
        Planner.from_readings(WS, np.asarray([*rows[:at], bad, *rows[at:]], dtype=float), state_path=f)
    assert not f.exists()
    live = Planner.from_readings(WS, np.asarray(rows, dtype=float), state_path=f)
    _same(live, Planner.load(f, state_path=None), steps=1)
