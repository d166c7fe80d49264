"""The sensor contract: every sensor model — the shipped ones and a toy defined here, in this
file only — keeps the hard limits, resumes identically, speaks its own units, tells solvers only
whether contacts can fail, and changes nothing on a refused reading.

A new sensor model is a subclass of :class:`rasec_opt.Sensor` with its own ``name`` that returns
its own screen object (the protocol of :class:`rasec_opt.screened.PlainScreen`); add an instance
to ``SENSORS`` and the battery runs on it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from rasec_opt import Planner, PlannerError, Sensor, SessionOptions
from rasec_opt.limits import SLACK
from rasec_opt.screened import PlainScreen
from rasec_opt.solvers import solver_class

WORKSPACE = {"workspace": {"size_mm": [20, 20], "spacing_mm": 2.0}, "model": {"level": "adaptive"},
             "robot": {"model": "planar", "start_mm": [0, 0]},
             "constraints": {"max_step_mm": 4.0, "max_base_rotation_deg": 6.0}}


class ZeroDropScreen(PlainScreen):
    """A toy screen: an exact zero is a lost contact and stays out of the map; the rest goes in."""

    def __init__(self, view):
        super().__init__(view)
        self.status: list[str] = []

    @property
    def left_out(self):
        return np.flatnonzero([s != "map" for s in self.status])

    def tell(self, x, v):
        if v == 0.0:
            self.status.append("zero")
            return "left out: zero"
        self.gp.add(x, v)
        self.status.append("map")
        return ""

    def snapshot(self):
        return list(self.status)

    def restore(self, snap):
        self.status = snap


@dataclass(frozen=True)
class ZeroDropSensor(Sensor):
    """A toy sensor model whose lost contacts read exactly 0."""

    name: ClassVar[str] = "toy_zero_drop"

    @property
    def contacts_can_fail(self) -> bool:
        return True

    def new_screen(self, view):
        return ZeroDropScreen(view)


SENSORS = [Sensor(level="adaptive"), Sensor(level="adaptive", outliers="reprobe"),
           Sensor(level="adaptive", soft_when="low"), ZeroDropSensor(level="adaptive")]
IDS = ["plain", "reprobe", "low", "toy"]


def _reading(sensor, x, k):
    """Softness 1 in a band around y = 4 mm, 0 outside, a little noise; every 7th contact is lost (0)."""
    soft = 1.0 if abs(x[1] - 4.0) < 3.0 else 0.0
    if k % 7 == 6:
        return 0.0
    return sensor.reading(soft + 0.01 * math.sin(3.1 * k + x[0]))


def _run(pl, n=16):
    for k in range(n):
        p = pl.ask()
        pl.tell(p.point_mm, _reading(pl.sensor, p.point_mm, k))
    return pl


@pytest.mark.parametrize("sensor", SENSORS, ids=IDS)
def test_the_hard_limits_hold(sensor):
    pl = _run(Planner(WORKSPACE, "grid_exact", sensor=sensor))
    assert pl.violations()["any"] == 0
    assert all(s.travel_mm <= 4.0 + SLACK and s.rotation_deg <= 6.0 + SLACK for s in pl.steps)


@pytest.mark.parametrize("sensor", SENSORS, ids=IDS)
def test_a_resumed_session_is_identical(sensor, tmp_path):
    pl = _run(Planner(WORKSPACE, "rasec", sensor=sensor, session=SessionOptions(state_path=tmp_path / "s.json")))
    pl.close()
    again = Planner.load(tmp_path / "s.json", sensor=sensor if sensor.name != "default" else None)
    np.testing.assert_array_equal(again.gp.y, pl.gp.y)
    assert again.left_out.tolist() == pl.left_out.tolist()
    np.testing.assert_array_equal(again.ask().point_mm, pl.ask().point_mm)
    np.testing.assert_array_equal(again.estimate().mu, pl.estimate().mu)


@pytest.mark.parametrize("sensor", SENSORS, ids=IDS)
def test_the_sensor_speaks_its_own_units(sensor):
    for v in (-2.5, 0.0, 0.75):
        assert sensor.reading(sensor.softness(v)) == v
    pl = _run(Planner(WORKSPACE, "rasec", sensor=sensor))
    s = pl.sensor
    assert type(s) is type(sensor) and s.model_keys().items() >= sensor.model_keys().items()
    est = pl.estimate()
    y = np.array([st.value for st in pl.steps])
    assert min(y) <= est.level <= max(y) and est.soft_when == s.soft_when == pl.soft_when
    # the soft region is where the readings say soft, in either polarity
    soft = s.softness(est.mu) >= s.softness(est.level)
    np.testing.assert_array_equal(soft, est.mask)


@pytest.mark.parametrize("sensor", SENSORS, ids=IDS)
def test_solvers_see_only_whether_contacts_can_fail(sensor):
    seen = {}

    class Spy(solver_class("rasec")):
        def reset(self, context, rng):
            seen["context"] = context
            super().reset(context, rng)

    Planner(WORKSPACE, Spy(), sensor=sensor)
    ctx = seen["context"]
    assert ctx.contacts_can_fail is sensor.contacts_can_fail
    assert not hasattr(ctx, "outliers")


@pytest.mark.parametrize("sensor", SENSORS, ids=IDS)
def test_a_refused_reading_changes_nothing(sensor):
    pl = _run(Planner(WORKSPACE, "rasec", sensor=sensor), n=9)
    before = (pl.n, pl.gp.y.copy(), pl.left_out.tolist(), pl.to_dict())
    for bad in (float("nan"), "soft", [1.0, 2.0]):
        with pytest.raises(PlannerError):
            pl.tell(pl.position_mm, bad)
    assert (pl.n, pl.left_out.tolist(), pl.to_dict()) == (before[0], before[2], before[3])
    np.testing.assert_array_equal(pl.gp.y, before[1])


def test_the_toy_screen_leaves_lost_contacts_out():
    pl = _run(Planner(WORKSPACE, "rasec", sensor=ZeroDropSensor(level="adaptive")), n=16)
    # the first reading (at the start, outside the band, no noise there) is an exact 0 too
    assert pl.left_out.tolist() == [0, 6, 13] and 0.0 not in pl.gp.y.tolist() and pl.gp.n == 13


def test_a_session_of_another_sensor_model_is_not_resumed_without_it(tmp_path):
    pl = _run(Planner(WORKSPACE, "rasec", sensor=ZeroDropSensor(level="adaptive")), n=8)
    d = pl.to_dict()
    assert d["sensor"] == "toy_zero_drop"
    with pytest.raises(PlannerError, match="sensor model 'toy_zero_drop'"):
        Planner.from_dict(d)
    assert "sensor" not in _run(Planner(WORKSPACE, "rasec"), n=2).to_dict()


def test_a_key_the_sensor_leaves_unset_is_the_problem_s_own():
    pl = Planner({**WORKSPACE, "model": {"level": "adaptive", "noise_std": 0.02, "outliers": "reprobe"}}, "rasec",
                 sensor=Sensor(soft_when="low"))
    assert (pl.sensor.soft_when, pl.sensor.level, pl.sensor.noise_std, pl.sensor.outliers) == \
        ("low", "adaptive", 0.02, "reprobe")
    assert pl.problem.model.soft_when == "low" and pl.sensor.contacts_can_fail


def test_a_sensor_dict_and_the_problem_agree():
    pl = Planner(WORKSPACE, "rasec", sensor={"soft_when": "low", "outliers": "reprobe"})
    assert (pl.problem.model.soft_when, pl.problem.model.outliers) == ("low", "reprobe")
    assert pl.sensor.contacts_can_fail and pl.sensor.sign == -1.0
    with pytest.raises(PlannerError, match="outliers: expected one of"):
        Planner(WORKSPACE, "rasec", sensor={"outliers": "maybe"})


def test_the_keywords_of_earlier_versions_still_work_with_a_future_warning(tmp_path):
    path = tmp_path / "s.json"
    with pytest.warns(FutureWarning, match=r"Planner\(soft_when=, state_path=, total_travel_mm=\): keyword deprecated"):
        old = Planner(WORKSPACE, "rasec", state_path=path, soft_when="low", total_travel_mm=50.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = Planner(WORKSPACE, "rasec", sensor={"soft_when": "low"}, limits={"total_travel_mm": 50.0},
                      session=SessionOptions(state_path=tmp_path / "t.json"))
    assert old.state_path == path and old.soft_when == new.soft_when == "low"
    assert old.limits == new.limits and old.to_dict()["problem"] == new.to_dict()["problem"]
    with pytest.raises(PlannerError, match="given with session="), pytest.warns(FutureWarning):
        Planner(WORKSPACE, "rasec", session=SessionOptions(), start_mm=(0, 0))


def test_the_planner_is_composed_and_declares_its_public_methods():
    assert Planner.__bases__ == (object,)
    declared = set(vars(Planner))
    public = {"ask", "tell", "estimate", "load", "save", "close", "to_dict", "from_dict", "from_readings",
              "n", "position_mm", "probes", "soft_when", "level", "prior_mean", "left_out", "state",
              "region_map", "region_mean", "region_mask", "violations", "travel_left_mm", "rotation_left_deg",
              "state_path"}
    assert public <= declared
    pl = Planner(WORKSPACE, "rasec")
    for part in ("sensor", "screen", "map", "session", "robot"):
        assert getattr(pl, part) is not None


def test_load_takes_its_options_in_session_or_the_old_keywords(tmp_path):
    path = tmp_path / "s.json"
    _run(Planner(WORKSPACE, "rasec", session=SessionOptions(state_path=path)), n=3).close()
    with pytest.warns(FutureWarning, match="state_fsync=: keyword deprecated"):
        old = Planner.load(path, None, state_fsync=False)
    new = Planner.load(path, None, session=SessionOptions(state_fsync=False))
    assert old.n == new.n == 3 and not old.state_fsync and not new.state_fsync
    with pytest.raises(PlannerError, match="session: expected SessionOptions"):
        Planner.load(path, None, False)  # the old positional state_fsync
