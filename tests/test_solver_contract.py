"""The contract battery: every registered solver, the same checks.

A small problem (21 x 21 mm at 2 mm: 121 grid points, two bands) keeps it
fast. Each solver runs a few seeded episodes through the ask/tell Planner:

- the same seed gives the same trace (points, values, proposals' objectives);
- every proposal lies inside the workspace;
- ``feasible`` says the truth about M and N;
- a constrained solver never breaks M or N;
- options round-trip through the state file, and the resumed session goes on
  with the identical trace;
- the solver never reads the phantom: two problems with different phantoms,
  told the same values, ask the same points (and ``reset`` gets a context
  without one);
- ``estimate()`` is None or a finite map of the grid's length.
"""

from __future__ import annotations

import numpy as np
import pytest

from rasec_opt.phantoms import Phantom, Rect
from rasec_opt.planner import Planner
from rasec_opt.problem import problem_from_dict
from rasec_opt.solvers import SolverContext, make_solver, solver_class, solver_names

STEPS = 8
#: options that keep the expensive solvers light on 121 points (every other solver: defaults)
LIGHT = {"boundary": {"candidates": 40}, "casadi_joint": {"starts": 1, "max_iter": 15}, "multistep": {"max_nodes": 200}}
M, N = 6.0, 12.0


def _problem(limits: bool, other_phantom: bool = False):
    d = {
        "workspace": {"size_mm": [20, 20], "spacing_mm": 2.0},
        "phantom": {"regions": [{"shape": "rect", "center_mm": [0, -4], "size_mm": [14, 4]},
                                {"shape": "rect", "center_mm": [2, 5], "size_mm": [12, 4], "angle_deg": 10}]},
        "model": {"kernel": "SE", "params": {"l_mm": 3.0}},
        "robot": {"model": "planar", "start_mm": [0, 0]},
    }
    if limits:
        d["constraints"] = {"max_step_mm": M, "max_base_rotation_deg": N}
    p = problem_from_dict(d, source="<contract>")
    if other_phantom:
        p = p.with_overrides(phantom=Phantom((Rect((-4, 3), (3, 8), 30.0),), 1.0, 0.0))
    return p


PROBLEM = {lim: _problem(lim) for lim in (False, True)}
TRUTH = PROBLEM[False].phantom


def _drive(planner: Planner, steps: int = STEPS, truth=TRUTH) -> list[tuple]:
    trace = []
    for _ in range(steps):
        prop = planner.ask()
        x = np.asarray(prop.point_mm, dtype=float)
        v = float(truth.softness(x[None, :])[0])
        trace.append((tuple(x.tolist()), v, float(prop.objective), bool(prop.feasible), prop.fallback,
                      prop.diagnostics["travel_mm"], prop.diagnostics["rotation_deg"]))
        planner.tell(x, v)
    return trace


def _planner(name: str, limits: bool, seed: int = 0, problem=None, **kw) -> Planner:
    return Planner(problem or PROBLEM[limits], name, seed=seed, solver_options=dict(LIGHT.get(name, {})), **kw)


SOLVERS = solver_names()
_TRACES: dict = {}


def _trace(name: str, limits: bool, seed: int = 0) -> list[tuple]:
    key = (name, limits, seed)
    if key not in _TRACES:
        _TRACES[key] = _drive(_planner(name, limits, seed))
    return _TRACES[key]


@pytest.mark.parametrize("name", SOLVERS)
def test_same_seed_same_trace(name):
    assert _drive(_planner(name, True, seed=1)) == _trace(name, True, seed=1)


@pytest.mark.parametrize("name", SOLVERS)
@pytest.mark.parametrize("limits", [False, True], ids=["free", "limits"])
def test_proposals_inside_the_workspace_and_feasible_flag_truthful(name, limits):
    ws = PROBLEM[limits].workspace
    for point, _, objective, feasible, _, travel, rotation in _trace(name, limits):
        assert ws.contains(np.array(point), tol_mm=1e-9)[0], point
        assert np.isfinite(objective)
        assert feasible == (travel <= M + 1e-6 and rotation <= N + 1e-6) or not limits
        if not limits:
            assert feasible


@pytest.mark.parametrize("name", [n for n in SOLVERS if solver_class(n).constrained])
def test_constrained_solvers_never_break_a_limit(name):
    pl = _planner(name, True, seed=2)
    _drive(pl)
    assert pl.violations()["steps"] == 0
    assert all(s.travel_mm <= M + 1e-9 and s.rotation_deg <= N + 1e-9 for s in pl.steps)


@pytest.mark.parametrize("name", SOLVERS)
def test_options_round_trip_and_resume_gives_the_identical_trace(name, tmp_path):
    path = tmp_path / "state.json"
    pl = _planner(name, True, state_path=path)
    first = _drive(pl, STEPS // 2)
    pl.close()  # the session's one writer lets go of the file
    resumed = Planner.load(path)
    assert resumed.solver_name == name
    assert resumed.solver.options() == pl.solver.options() == make_solver(name, **pl.solver.options()).options()
    assert first + _drive(resumed, STEPS - STEPS // 2) == _trace(name, True)


@pytest.mark.parametrize("name", SOLVERS)
def test_never_reads_the_phantom(name, monkeypatch):
    seen = []
    cls = solver_class(name)
    orig = cls.reset

    def spy(self, context, rng):
        seen.append(context)
        return orig(self, context, rng)

    monkeypatch.setattr(cls, "reset", spy)
    other = _planner(name, True, problem=_problem(True, other_phantom=True))
    assert _drive(other) == _trace(name, True)   # told the same values, it asks the same points
    assert len(seen) == 1 and isinstance(seen[0], SolverContext)
    assert not any(isinstance(v, Phantom) for v in vars(seen[0]).values())


@pytest.mark.parametrize("name", SOLVERS)
def test_estimate_shape(name):
    pl = _planner(name, False)
    _drive(pl, 5)
    n = len(pl.grid)
    own = pl.solver.estimate(pl.state())
    assert own is None or (np.shape(own) == (n,) and np.all(np.isfinite(own)))
    est = pl.estimate()
    assert est.mu.shape == est.sigma.shape == est.mask.shape == (n,)
    assert est.mask.dtype == bool and est.shape == pl.problem.workspace.shape


def test_the_battery_sees_a_broken_solver():
    """A solver that reads the truth would fail test_never_reads_the_phantom: the traces differ."""
    assert _drive(_planner("rasec", True, problem=_problem(True, other_phantom=True)),
                  truth=_problem(True, other_phantom=True).phantom) != _trace("rasec", True)
