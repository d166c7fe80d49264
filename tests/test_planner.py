"""The ask/tell Planner: construction, ask/tell, estimate, hardened input, crash-safe state."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from rasec_opt import Planner, PlannerError, ProblemError, load_problem
from rasec_opt.phantoms import Probe
from rasec_opt.solvers import Proposal

ROOT = Path(__file__).resolve().parent.parent

# a user with a real robot and no phantom: only the workspace
WORKSPACE = {
    "workspace": {"size_mm": [30, 30], "spacing_mm": 1.0},
    "model": {"kernel": "SE-OU", "noise_std": 1e-3, "level": 0.5},
    "robot": {"model": "planar", "base_mm": [0, -50], "start_mm": [0, 0]},
    "constraints": {"max_step_mm": 8.0, "max_base_rotation_deg": 10.0},
}


def ring_probe(point_mm) -> float:
    """A stand-in for the hardware: soft (1) in a band 4 <= y <= 10 mm, else 0."""
    return 1.0 if 4.0 <= point_mm[1] <= 10.0 else 0.0


def workspace(**model):
    d = json.loads(json.dumps(WORKSPACE))
    d["model"].update(model)
    return d


def drive(planner: Planner, n: int, probe=ring_probe) -> list[list[float]]:
    out = []
    for _ in range(n):
        p = planner.ask()
        planner.tell(p.point_mm, probe(p.point_mm))
        out.append([float(a) for a in p.point_mm])
    return out


def snapshot(planner: Planner) -> dict:
    """Everything observable about a planner (to check that a rejected call changed nothing)."""
    g = planner.gp
    return {
        "dict": json.dumps(planner.to_dict()),
        "n": planner.n,
        "gp_n": g.n,
        "X": g.X.copy(), "y": g.y.copy(), "L": g.L.copy(), "mean": g.mean.copy(), "var": g.var.copy(),
        "pos": planner.position_mm, "base": planner._base, "probed": planner._probed.copy(),
        "travel": planner.travel_mm, "rotation": planner.rotation_deg, "asks": planner._asks,
        "pending": planner._pending, "steps": [s.point_mm + [s.value] for s in planner.steps],
    }


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k, v in a.items():
        if isinstance(v, np.ndarray):
            assert np.array_equal(v, b[k]), k
        else:
            assert v == b[k], k


# ------------------------------------------------------------ construction
@pytest.mark.parametrize("level", [0.5, "adaptive"])
def test_phantomless_workspace_end_to_end(level):
    planner = Planner(workspace(level=level), solver="rasec", seed=3)
    drive(planner, 25)
    est = planner.estimate()
    N = len(planner.grid)
    assert est.mu.shape == est.sigma.shape == est.mask.shape == est.p_soft.shape == (N,)
    assert est.shape == (31, 31) and est.image().shape == (31, 31)
    assert np.isfinite(est.mu).all() and (est.sigma >= 0).all()
    assert 0.0 < est.level < 1.0
    best = est.incision.best
    assert best is not None and 0.0 <= best.cut_confidence <= 1.0
    i = planner.problem.workspace.nearest_index(best.cut_mm)
    assert est.mask[i]  # the cut point is inside the estimated region


def test_phantomless_fixed_level_fails_at_construction():
    with pytest.raises(ProblemError, match=r"model\.level.*numeric level or level = 'adaptive'"):
        Planner(workspace(level="fixed"))
    d = workspace()
    del d["model"]["level"]  # the default is "fixed"
    with pytest.raises(ProblemError, match="model.level"):
        Planner(d)


def test_built_from_name_path_problem_and_dict_agree():
    p = load_problem("paper_two_rings")
    a = Planner("paper_two_rings", "grid_exact", seed=1)
    b = Planner(p.source, "grid_exact", seed=1)
    c = Planner(p, "grid_exact", seed=1)
    traces = [drive(x, 6, Probe(p.phantom)) for x in (a, b, c)]
    assert traces[0] == traces[1] == traces[2]


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"start_mm": (100, 0)}, "outside the workspace"),
        ({"start_mm": (0, np.nan)}, "finite"),
        ({"start_mm": "middle"}, "start_mm"),
        ({"state_path": "/no/such/folder/s.json"}, "does not exist"),
    ],
)
def test_bad_constructor_arguments(kwargs, text):
    with pytest.raises(PlannerError, match=text):
        Planner(workspace(), **kwargs)




def test_proposal_fields_planar():
    planner = Planner(workspace(), "grid_exact", seed=0)
    drive(planner, 2)
    p = planner.ask()
    assert isinstance(p, Proposal)
    assert p.point_mm.shape == (2,) and p.index is not None
    assert np.array_equal(planner.grid[p.index], p.point_mm)
    assert p.joints_deg is None  # the planar model has no joints
    assert np.isfinite(p.objective) and p.feasible
    d = p.diagnostics
    assert d["travel_mm"] <= 8.0 + 1e-9 and d["rotation_deg"] <= 10.0 + 1e-9 and d["ask_ms"] >= 0


def test_proposal_has_joints_on_ur5():
    d = workspace()
    d["workspace"]["size_mm"] = [10, 10]
    d["robot"] = {"model": "ur5", "start_mm": [0, 0]}
    planner = Planner(d, "grid_exact", seed=0)
    drive(planner, 2)
    p = planner.ask()
    assert p.joints_deg.shape == (6,)
    assert p.joints_deg[0] == pytest.approx(planner.problem.robot.base_angle_deg(p.point_mm[None])[0])
    planner.tell([0.35, -0.2], 0.3)  # off-grid: solved by IK
    s = planner.steps[-1]
    assert len(s.joints_deg) == 6 and s.base_deg == pytest.approx(s.joints_deg[0])


# ------------------------------------------------------------------- tell
def test_tell_takes_the_point_actually_probed():
    planner = Planner(workspace(), "grid_exact", seed=0)
    drive(planner, 3)
    p = planner.ask()
    actual = p.point_mm + np.array([0.37, -0.21])  # the robot landed off the proposal, off the grid
    before = planner.position_mm
    planner.tell(actual, 0.8)
    assert np.array_equal(planner.gp.X[-1], actual) and planner.gp.y[-1] == 0.8
    assert np.array_equal(planner.position_mm, actual)
    s = planner.steps[-1]
    assert s.point_mm == actual.tolist()
    assert s.travel_mm == pytest.approx(float(np.hypot(*(actual - before))))
    assert s.proposal["proposed_mm"] == p.point_mm.tolist()
    assert planner.probes.shape == (4, 3)
    # an off-grid probe does not mark a grid point as probed
    assert planner._probed.sum() == 3
    # a tell with no ask at all, somewhere else entirely
    planner.tell((-12.5, 14.0), 0.1)
    assert planner.n == 5 and planner.steps[-1].proposal == {}
    # the next proposal is planned from the told point, not the proposal
    q = planner.ask()
    assert np.hypot(*(q.point_mm - np.array([-12.5, 14.0]))) <= 8.0 + 1e-9


def test_duplicate_probes_accepted_even_without_model_noise():
    planner = Planner(workspace(noise_std=0.0), "grid_exact", seed=0)
    for v in (0.2, 0.2, 0.25, 0.2, 0.3):
        planner.tell((1.0, 2.0), v)
    assert planner.n == 5 and planner.gp.n == 5
    assert np.isfinite(planner.gp.mean).all() and (planner.gp.var >= 0).all()
    assert planner.gp.jitter.max() > 0  # the duplicate took the jitter path
    i = planner.problem.workspace.nearest_index((1.0, 2.0))
    assert 0.15 < planner.gp.mean[i] < 0.3


BAD_TELLS = [
    ((0.0, 0.0), np.nan, "finite"),
    ((0.0, 0.0), np.inf, "finite"),
    ((0.0, 0.0), -np.inf, "finite"),
    ((0.0, 0.0), "0.5", "finite number"),
    ((0.0, 0.0), None, "finite number"),
    ((0.0, 0.0), True, "finite number"),
    ((0.0, 0.0), [0.5], "one number"),
    ((0.0, 0.0), 1 + 2j, "finite number"),
    ((16.0, 0.0), 0.5, "outside the workspace"),
    ((0.0, -15.2), 0.5, "outside the workspace"),
    ((np.nan, 0.0), 0.5, "finite coordinates"),
    ((np.inf, 0.0), 0.5, "finite coordinates"),
    ((0.0, 0.0, 0.0), 0.5, r"shape \(2,\)"),
    ([[0.0, 0.0]], 0.5, r"shape \(2,\)"),
    (3.0, 0.5, r"shape \(2,\)"),
    (("a", "b"), 0.5, "two numbers"),
    (("1", "2"), 0.5, "two numbers"),
    ([0.0, [1.0]], 0.5, "two numbers"),
    (None, 0.5, "two numbers"),
]


@pytest.mark.parametrize("point, value, text", BAD_TELLS)
def test_rejected_tell_changes_nothing(tmp_path, point, value, text):
    path = tmp_path / "s.json"
    planner = Planner(workspace(), "lse", seed=0, state_path=path)
    drive(planner, 4)
    planner.ask()  # a pending proposal
    before, file_before = snapshot(planner), path.read_bytes()
    with pytest.raises(PlannerError, match=text):
        planner.tell(point, value)
    assert_same(before, snapshot(planner))
    assert path.read_bytes() == file_before
    assert not list(tmp_path.glob("*.tmp"))
    # and the planner goes on as if nothing happened
    p = planner.ask()
    planner.tell(p.point_mm, 0.0)
    assert planner.n == 5


def test_failed_save_rejects_the_tell_and_changes_nothing(tmp_path, monkeypatch):
    path = tmp_path / "s.json"
    planner = Planner(workspace(), "random", seed=0, state_path=path)
    drive(planner, 3)
    p = planner.ask()
    before, file_before = snapshot(planner), path.read_bytes()

    def disk_full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", disk_full)
    with pytest.raises(PlannerError, match="cannot write the planner state"):
        planner.tell(p.point_mm, 0.5)
    assert_same(before, snapshot(planner))
    assert path.read_bytes() == file_before and not list(tmp_path.glob("*.tmp"))
    monkeypatch.undo()
    planner.tell(p.point_mm, 0.5)  # the retry is the same probe, recorded once
    assert planner.n == 4 and json.loads(path.read_text())["probes"][-1][2] == 0.5


@pytest.mark.parametrize("noise_std", [1e-3, 0.0])
def test_500_probes_stay_numerically_sound(noise_std):
    d = workspace(noise_std=noise_std)
    d["workspace"]["size_mm"] = [20, 20]  # 441 grid points: 500 probes re-probe everything
    planner = Planner(d, "random", seed=0)
    rng = np.random.default_rng(0)
    for _ in range(500):
        p = planner.ask()
        planner.tell(p.point_mm, ring_probe(p.point_mm) + 0.01 * rng.standard_normal())
    g = planner.gp
    assert g.n == 500
    assert np.isfinite(g.mean).all() and np.isfinite(g.var).all()
    assert (g.var >= 0).all() and (g.var <= g.k0 + 1e-12).all()
    assert -1.0 < g.mean.min() and g.mean.max() < 2.0
    # the incremental posterior agrees with a dense solve at the probed points
    mu_p, sd_p = g.predict(g.X[:20])
    assert np.all(np.abs(mu_p - g.y[:20]) < 0.2)
    assert np.isfinite(sd_p).all()


# ------------------------------------------------------------ estimate
def test_estimate_region_and_incision_follow_the_data():
    planner = Planner(workspace(), "rasec", seed=1)
    drive(planner, 40)
    est = planner.estimate()
    ys = planner.grid[:, 1]
    band = (ys >= 5) & (ys <= 9)
    assert est.mask[band].mean() > 0.9 and est.mask[np.abs(ys) > 13].mean() < 0.2
    best = est.incision.best
    assert 4.0 <= best.cut_mm[1] <= 10.0 and best.cut_confidence > 0.75
    sure = est.mu > est.level + 3 * est.sigma
    assert sure.any() and (est.p_soft[sure] >= 0.99865).all()  # Φ(3)
    assert (est.p_soft[est.mu < est.level - 3 * est.sigma] <= 1 - 0.99865).all()


# ------------------------------------------------------- crash-safe state
def test_state_file_is_plain_json_written_at_every_tell(tmp_path):
    path = tmp_path / "s.json"
    planner = Planner(workspace(), "rasec", seed=0, state_path=path)
    assert json.loads(path.read_text())["probes"] == []
    drive(planner, 3)
    d = json.loads(path.read_text())
    assert d["version"] == 1 and d["solver"] == "rasec" and d["seed"] == 0
    assert d["probes"] == planner.probes.tolist() and d["asks"] == [1, 1, 1]
    assert "phantom" not in d["problem"]


def _session(planner: Planner) -> None:
    """3 probes, one probe asked twice before its tell, 3 probes, then an ask left pending."""
    drive(planner, 3)
    planner.ask()
    p = planner.ask()
    planner.tell(p.point_mm, ring_probe(p.point_mm))
    drive(planner, 3)
    planner.ask()


@pytest.mark.parametrize("solver", ["rasec", "grid_exact", "lse", "random"])
def test_resume_gives_the_identical_trace(tmp_path, solver):
    path = tmp_path / "s.json"
    ref = Planner(workspace(), solver, seed=5)
    _session(ref)
    run = Planner(workspace(), solver, seed=5, state_path=path)
    _session(run)
    del run  # the session dies with an ask pending
    res = Planner.load(path)
    assert res.state_path == path and res.n == 7
    assert json.loads(path.read_text())["asks"] == [1, 1, 1, 2, 1, 1, 1]
    # the resumed planner re-asks the lost proposal and goes on as the uninterrupted one
    ref_next = [ref._pending.point_mm.tolist()]
    p = ref._pending
    ref.tell(p.point_mm, ring_probe(p.point_mm))
    ref_next += drive(ref, 8)
    assert drive(res, 9) == ref_next
    assert np.array_equal(res.estimate().mu, ref.estimate().mu)
    assert json.loads(path.read_text())["probes"] == res.probes.tolist()


KILLED_SCRIPT = textwrap.dedent(
    """
    import json, os, signal, sys
    sys.path.insert(0, {root!r})
    from rasec_opt import Planner
    from tests.test_planner import WORKSPACE, ring_probe
    solver, k, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    planner = Planner(WORKSPACE, solver, seed=11, state_path=path)
    for t in range(1000):
        p = planner.ask()
        if t == k:
            os.kill(os.getpid(), signal.SIGKILL)  # dies between an ask and its tell
        planner.tell(p.point_mm, ring_probe(p.point_mm))
    """
)


@pytest.mark.parametrize("solver", ["lse", "random", "grid_exact"])
def test_sigkill_midway_then_resume_to_the_identical_trace(tmp_path, solver):
    script = tmp_path / "robot.py"
    script.write_text(KILLED_SCRIPT.format(root=str(ROOT)))
    path = tmp_path / "state.json"
    k, total = 9, 20
    proc = subprocess.run([sys.executable, str(script), solver, str(k), str(path)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT, check=False)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert len(json.loads(path.read_text())["probes"]) == k  # no told probe lost
    assert not list(tmp_path.glob("*.tmp"))

    ref = Planner(WORKSPACE, solver, seed=11)
    ref_pts = drive(ref, total)
    res = Planner.load(path)
    assert res.probes.tolist() == ref.probes[:k].tolist()
    assert drive(res, total - k) == ref_pts[k:]
    a, b = res.estimate(), ref.estimate()
    assert np.array_equal(a.mu, b.mu) and np.array_equal(a.sigma, b.sigma)
    assert a.incision.to_dict() == b.incision.to_dict()


def _state(tmp_path) -> tuple[Path, dict]:
    path = tmp_path / "s.json"
    planner = Planner(workspace(), "rasec", seed=0, state_path=path)
    drive(planner, 3)
    return path, json.loads(path.read_text())


@pytest.mark.parametrize(
    "mutate, text",
    [
        (lambda d: "{not json", "not a readable planner state"),
        (lambda d: [1, 2], "expected a JSON object"),
        (lambda d: {**d, "version": 99}, "version: expected 1, got 99"),
        (lambda d: {k: v for k, v in d.items() if k != "probes"}, "probes: missing"),
        (lambda d: {k: v for k, v in d.items() if k != "problem"}, "problem: missing"),
        (lambda d: {k: v for k, v in d.items() if k != "seed"}, "seed: missing"),
        (lambda d: {k: v for k, v in d.items() if k != "version"}, "version: missing"),
        (lambda d: {**d, "probes": [[0, 0]]}, r"probes: expected a list of \[x_mm, y_mm, value\]"),
        (lambda d: {**d, "probes": [[0, 0, "x"]], "asks": [1]}, "probes: expected"),
        (lambda d: {**d, "asks": [1]}, "asks: expected 3 integers"),
        (lambda d: {**d, "probes": [[90, 0, 0.5]] * 3}, r"probes\[0\]: tell: point_mm: .* outside"),
        (lambda d: {**d, "solver": "nope"}, "solver: expected one of"),
        (lambda d: {**d, "seed": -3}, "seed: expected an integer"),
        (lambda d: {**d, "problem": {**d["problem"], "bogus": 1}}, "problem: unknown key 'bogus'"),
        (lambda d: {**d, "problem": {**d["problem"], "workspace": {"size_mm": "big"}}},
         r"problem: workspace\.size_mm"),
    ],
)
def test_load_validates_the_file(tmp_path, mutate, text):
    path, d = _state(tmp_path)
    bad = mutate(d)
    path.write_text(bad if isinstance(bad, str) else json.dumps(bad))
    with pytest.raises(PlannerError, match=text) as e:
        Planner.load(path)
    assert str(e.value).startswith(str(path)) and "\n" not in str(e.value)


def test_load_missing_file(tmp_path):
    with pytest.raises(PlannerError, match="not a readable planner state"):
        Planner.load(tmp_path / "absent.json")


def test_load_to_another_path_or_none(tmp_path):
    path, _ = _state(tmp_path)
    other = tmp_path / "copy.json"
    p = Planner.load(path, state_path=other)
    assert json.loads(other.read_text()) == json.loads(path.read_text())
    q = Planner.load(path, state_path=None)
    drive(q, 1)
    assert len(json.loads(path.read_text())["probes"]) == 3 and q.n == 4
    assert p.n == 3


# ------------------------------------------------ incision on hand-made maps
from rasec_opt.metrics import incision_zones

AX = (np.arange(-10.0, 11.0), np.arange(-10.0, 11.0))  # 21 x 21 at 1 mm


def zones_of(m, p_soft_in=0.99, sd=0.2):
    """Zones of a boolean map whose soft points have P(soft) = p_soft_in, the rest 0."""
    from scipy.special import ndtri

    mu = np.where(m, 0.5 + sd * ndtri(p_soft_in), 0.0)
    return incision_zones(m, mu, np.full(m.shape, sd), 0.5, AX)


def inside(zone_mask, cut_mm):
    ix, iy = int(cut_mm[0] + 10), int(cut_mm[1] + 10)
    return bool(zone_mask[iy, ix])


def test_l_shaped_zone_cut_is_inside_though_centroid_is_not():
    m = np.zeros((21, 21), bool)
    m[0:4, 0:21] = True   # the foot: y in [-10, -7]
    m[0:21, 0:4] = True   # the leg: x in [-10, -7]
    z = zones_of(m).best
    cx, cy = z.centroid_mm
    assert not inside(m, (round(cx), round(cy)))   # the centroid lies outside the L
    assert inside(m, z.cut_mm) and z.cut_clearance_mm >= 2.0
    # among the deepest points, the one nearest the centroid (the L's corner)
    assert z.cut_mm[0] <= -7 and z.cut_mm[1] <= -7


def test_zone_touching_the_workspace_edge_keeps_the_cut_off_the_edge():
    m = np.zeros((21, 21), bool)
    m[0:5, 3:18] = True  # band along the bottom edge, y in [-10, -6]
    z = zones_of(m).best
    assert z.extent_mm[2] == -10.0
    assert z.cut_mm[1] == -8.0 and z.cut_clearance_mm == 3.0  # mid-band, not on the edge row
    assert z.cut_mm[0] == 0.0  # the middle of the band, not its end


def test_ties_are_broken_deterministically():
    m = np.zeros((21, 21), bool)
    m[2:7, 2:7] = True      # two identical 5 x 5 squares ...
    m[14:19, 14:19] = True  # ... the lower one (y, then x) ranks first
    inc = zones_of(m)
    a, b = inc.zones
    assert a.score == b.score and a.area_mm2 == b.area_mm2 == 25.0
    assert a.centroid_mm == [-6.0, -6.0] and b.centroid_mm == [6.0, 6.0]
    assert (a.rank, b.rank) == (1, 2)
    assert a.cut_mm == [-6.0, -6.0]
    again = zones_of(m[::-1, ::-1].copy())  # the same map mirrored: same rule, same answer
    assert again.best.centroid_mm == [-6.0, -6.0]


def test_a_sure_narrow_zone_beats_a_wide_unexplored_one():
    m = np.zeros((21, 21), bool)
    m[0:21, 0:12] = True  # wide, but P(soft) = 0.55 (barely above the level: unexplored)
    m[3:7, 15:21] = True  # 4 mm wide band with P(soft) = 0.99 (confirmed by probes)
    sd = 0.2
    from scipy.special import ndtri

    mu = np.zeros((21, 21))
    mu[:, 0:12] = 0.5 + sd * ndtri(0.55)
    mu[3:7, 15:21] = 0.5 + sd * ndtri(0.99)
    inc = incision_zones(m, mu, np.full(m.shape, sd), 0.5, AX)
    wide, band = sorted(inc.zones, key=lambda z: -z.area_mm2)
    assert wide.cut_clearance_mm > 5 * band.cut_clearance_mm / 2
    assert inc.best is band and band.cut_confidence == pytest.approx(0.99)
    assert band.score == pytest.approx(0.99) and wide.score == pytest.approx(0.55)
    # a one-point-wide zone is discounted by its clearance (1 mm of the 2 mm margin)
    thin = np.zeros((21, 21), bool)
    thin[10, 2:19] = True
    t = zones_of(thin).best
    assert t.cut_clearance_mm == 1.0 and t.score == pytest.approx(0.99 * 0.5)


def test_incision_to_dict_documents_the_rule():
    m = np.zeros((21, 21), bool)
    m[2:7, 2:7] = True
    d = zones_of(m).to_dict()
    assert d["recommended"]["zone"] == 1 and d["recommended"]["cut_mm"] == [-6.0, -6.0]
    assert "clearance" in d["ranking"] and d["safe_clearance_mm"] == 2.0
    assert len(d["zones"]) == 1 and d["zones"][0]["score"] == pytest.approx(0.99)
