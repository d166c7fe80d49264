"""The robot contract battery: checks every robot model must pass, by its registered name.

``tests/test_robot_contract.py`` runs each check over every registered robot
model (a new module in ``rasec_opt/robots/`` is picked up by itself); a test
module with a robot of its own registers it and calls :data:`CHECKS` on it
(``tests/test_robot_toy.py``). Problems are small (8 x 8 mm), so a UR5 IK
table is 81 points.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt.limits import SLACK
from rasec_opt.planner import Planner, PlannerError
from rasec_opt.problem import ProblemError, problem_from_dict
from rasec_opt.robots import robot_model, rotation_deg, travel_mm

SIZE = 8.0
SOFT_BAND = 1.5   # |y| <= 1.5 mm reads soft


def problem_dict(name: str, **constraints: float) -> dict:
    """A small problem on robot ``name`` (its keys at their defaults), the planner starting at the centre."""
    return {"workspace": {"size_mm": [SIZE, SIZE], "spacing_mm": 1.0},
            "model": {"level": 0.5, "kernel": "SE", "params": {"l_mm": 2.0}},
            "robot": {"model": name, "start_mm": [0.0, 0.0]},
            "constraints": dict(constraints)}


def reading(x) -> float:
    return 1.0 if abs(float(x[1])) <= SOFT_BAND else 0.0


def _file(v):
    """A key's value as a file writes it: a list for a pair or triple, a number as itself."""
    return list(v) if isinstance(v, tuple) else v


def check_keys(name: str) -> None:
    """Every declared key has its unit in its name, a default that passes its own check, and
    loads from a file; a renamed key reads as the new one with a FutureWarning; both is an error."""
    model = robot_model(name)
    assert model.n_joint and isinstance(model.n_joint, str)
    base = problem_from_dict(problem_dict(name), source="<battery>")
    for key in model.keys:
        assert key.name.endswith(("_mm", "_deg")), f"{name}: key {key.name} has no unit in its name"
        assert key.check(key.default, "<battery>", ProblemError) == key.default
        if key.default is not None:
            d = problem_dict(name)
            d["robot"][key.name] = _file(key.default)
            assert problem_from_dict(d, source="<battery>").robot_config == base.robot_config
        if key.renamed_from is not None:
            value = key.default if key.default is not None else 1.0 if key.kind == "number" else (1.0,) * (
                2 if key.kind == "pair" else 3)
            old = value / key.renamed_scale if key.kind == "number" else [v / key.renamed_scale for v in value]
            new_d, old_d = problem_dict(name), problem_dict(name)
            new_d["robot"][key.name], old_d["robot"][key.renamed_from] = _file(value), old
            with pytest.warns(FutureWarning, match=rf"{key.renamed_from}.*{key.name}"):
                q = problem_from_dict(old_d, source="<battery>")
            assert q.robot_config == problem_from_dict(new_d, source="<battery>").robot_config
            both = problem_dict(name)
            both["robot"].update({key.name: _file(value), key.renamed_from: old})
            with pytest.raises(ProblemError) as exc:
                problem_from_dict(both, source="<battery>")
            assert "\n" not in str(exc.value) and key.name in str(exc.value) and key.renamed_from in str(exc.value)


def check_metric(name: str) -> None:
    """Travel and rotation are symmetric, zero for a stay, rotation within [0, 180] deg; the angle is finite
    at every grid point and the same for a second build."""
    p = problem_from_dict(problem_dict(name), source="<battery>")
    robot = p.robot
    grid = p.grid
    beta = np.asarray(robot.base_angle_deg(grid), dtype=float)
    assert beta.shape == (len(grid),) and np.all(np.isfinite(beta))
    again = problem_from_dict(problem_dict(name), source="<battery>").robot.base_angle_deg(grid)
    assert np.array_equal(beta, np.asarray(again, dtype=float))
    joints = robot.joints_deg(grid[:3])
    assert (joints is not None) == robot_model(name).has_joints

    @settings(max_examples=25, deadline=None)
    @given(i=st.integers(0, len(grid) - 1), j=st.integers(0, len(grid) - 1))
    def pairs(i, j):
        a, b = grid[i], grid[j]
        assert travel_mm(a, b) == travel_mm(b, a) and travel_mm(a, a) == 0.0
        r = float(rotation_deg(beta[i], beta[j]))
        assert r == float(rotation_deg(beta[j], beta[i])) and 0.0 <= r <= 180.0
        assert float(rotation_deg(beta[i], beta[i])) == 0.0

    pairs()


def check_limits_hold(name: str, examples: int = 6) -> None:
    """A constrained solver's steps stay within M and N on this robot (hypothesis over M, N, solver)."""

    @settings(max_examples=examples, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(M=st.sampled_from([1.0, 1.5, 3.0]), N=st.sampled_from([0.05, 0.3, 2.0, 10.0]),
           solver=st.sampled_from(["grid_exact", "lattice"]), seed=st.integers(0, 3))
    def episode(M, N, solver, seed):
        pl = Planner(problem_dict(name, max_step_mm=M, max_base_rotation_deg=N), solver, seed=seed)
        for _ in range(6):
            prop = pl.ask()
            assert prop.fallback != "guard", f"{name}/{solver}: a move over a limit: {prop.diagnostics}"
            pl.tell(prop.point_mm, reading(prop.point_mm))
        for s in pl.steps[1:]:
            assert s.travel_mm <= M + SLACK and s.rotation_deg <= N + SLACK, (name, solver, s)

    episode()


def check_resume(name: str, tmp_path) -> None:
    """A saved session loads as the planner that saved it and proposes the same next probes."""
    f = tmp_path / f"{name}.json"
    a = Planner(problem_dict(name, max_step_mm=3.0, max_base_rotation_deg=5.0), "grid_exact")
    for _ in range(4):
        prop = a.ask()
        a.tell(prop.point_mm, reading(prop.point_mm))
    a.save(f)
    b = Planner.load(f, state_path=None)
    assert b.problem.robot_config == a.problem.robot_config
    assert b.probes.tolist() == a.probes.tolist()
    assert [s.rotation_deg for s in b.steps] == [s.rotation_deg for s in a.steps]
    for _ in range(2):
        p, q = a.ask(), b.ask()
        assert q.point_mm.tolist() == p.point_mm.tolist()
        a.tell(p.point_mm, 0.3)
        b.tell(q.point_mm, 0.3)
    assert [s.base_deg for s in b.steps] == [s.base_deg for s in a.steps]


def check_unreachable(name: str) -> None:
    """A point off the patch is refused in one line naming it; a placement the model declares out of
    reach is a one-line problem error naming the key."""
    pl = Planner(problem_dict(name), "grid_exact")
    with pytest.raises(PlannerError) as exc:
        pl.tell((SIZE * 10, 0.0), 0.5)
    assert "\n" not in str(exc.value) and "point_mm" in str(exc.value)
    assert len(pl.steps) == 0
    model = robot_model(name)
    if model.unreachable_example is None:
        return
    d = problem_dict(name)
    d["robot"].update({k: _file(v) for k, v in model.unreachable_example.items()})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = problem_from_dict(d, source="far.toml")
    with pytest.raises(ProblemError) as exc:
        _ = p.robot
    text, key = str(exc.value), f"robot.{model.reach_key}" if model.reach_key else "robot"
    assert "\n" not in text and text.startswith(f"far.toml: {key}: ") and "cannot reach" in text


#: name -> check(robot name[, tmp_path])
CHECKS = {"keys": check_keys, "metric": check_metric, "limits": check_limits_hold, "resume": check_resume,
          "unreachable": check_unreachable}
