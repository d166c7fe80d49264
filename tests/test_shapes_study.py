"""The "any shape" study (``reproduce --section shapes``): plan, RASEC's budgets, rows per class, text."""

import math

import numpy as np

from rasec_opt.bench import EpisodeBatch
from rasec_opt.studies.reproduce import SECTIONS
from rasec_opt.studies.shapes import NOISE_STD, shapes_followup, shapes_plan, shapes_rows
from rasec_opt.studies.shapes_report import shapes_text

FAMS = (("random_shapes", "planar", True), ("paper_two_rings", "ur5", False))


def _fake(plan):
    """RASEC travels 400 mm / 180° (UR5 18°); every solver gets F1 0.9 under limits, 0.95 free (route: 0.85)."""
    res = {}
    for fam, robot, variant, solver, cond, key in plan:
        eps = []
        for t in range(key[4]):
            rot = 18.0 if robot == "ur5" else 180.0
            f1 = {"rasec": 0.8, "limits": 0.9, "free": 0.95 if solver != "route" else 0.85}[cond] + 0.001 * t
            eps.append({"seed": t, "f1": f1, "travel_mm": 400.0, "rotation_deg": rot, "violations": 20 * (cond == "rasec"),
                        "budget_violations": 0, "step_travel_mm": [0.0, 3.0, 0.0, 2.0], "step_ms": [1.0],
                        "shape_class": ("tilted", "disc")[t % 2] if fam == "random_shapes" else None})
        res[key] = eps
    return res


def test_plan_budgets_rows_and_text():
    assert "shapes" in SECTIONS and len(SECTIONS["shapes"]) == 3
    b = EpisodeBatch(2)
    plan = shapes_plan(b, FAMS, ("route", "grid_exact"))
    # per family: RASEC clean and noisy, and each solver free
    assert len(plan) == 2 * (2 + 2)
    rand = [k for f, _, _, s, c, k in plan if f == "random_shapes"]
    assert {k[4] for k in rand} == {10}  # random layouts: 5 per trial
    free = [b.cells[k] for *_, c, k in plan if c == "free"]
    assert all(math.isinf(v) for p in free for v in p.problem.values() if not isinstance(v, str))
    res = _fake(plan)
    later = EpisodeBatch(2)
    every = shapes_followup(plan, res, EpisodeBatch(2), ("route", "grid_exact"))
    assert sorted((v, s) for f, r, v, s, c, k in every if c == "limits" and f == "random_shapes") == [
        ("clean", "grid_exact"), ("clean", "route"), ("noise", "grid_exact"), ("noise", "route")]  # default: all
    plan2 = shapes_followup(plan, res, later, ("route", "grid_exact"), noise_solvers=("route",))
    lim = [(f, r, v, s, k) for f, r, v, s, c, k in plan2 if c == "limits"]
    # clean: both solvers; the noise variant: route only, as asked
    assert sorted((f, r, v, s) for f, r, v, s, _ in lim) == sorted(
        [(f, r, "clean", s) for f, r, _ in FAMS for s in ("route", "grid_exact")] + [(f, r, "noise", "route") for f, r, _ in FAMS])
    for f, r, v, s, k in lim:
        over = later.cells[k].problem
        assert over["total_travel_mm"] == 400.0 and over["max_step_mm"] == 10.0
        assert over["max_base_rotation_deg"] == (0.5 if r == "ur5" else 5.0)
        assert over["total_base_rotation_deg"] == (18.0 if r == "ur5" else 180.0)
        assert over.get("robot") == ("ur5" if r == "ur5" else None)  # a preset's [problem] key
        assert later.changes[k] == ({"noise_std": NOISE_STD, "model_noise_std": NOISE_STD} if v == "noise" else {})
    res.update(_fake(plan2[len(plan):]))
    rows = shapes_rows(plan2, res)
    classes = {r["shape_class"] for r in rows if r["problem"] == "random_shapes"}
    assert classes == {None, "tilted", "disc"}
    assert {r["shape_class"] for r in rows if r["problem"] == "paper_two_rings"} == {None}
    one = next(r for r in rows if r["solver"] == "grid_exact" and r["condition"] == "limits" and r["shape_class"] == "disc")
    assert one["trials"] == 5 and one["reprobes_in_place"] == 5  # the in-place probe between the start and the last
    text = "\n".join(shapes_text(rows, 2))
    assert "### Any shape" in text and "| random_shapes (400 mm / 180°) | 0.804 ± 0.001 (20) | 0.905" in text
    assert "| disc | 5 |" in text and "two rings, UR5" in text
    # the freedom check: route is worse free (0.85 < 0.9 - 0.01) on both families, grid_exact is not
    assert "Freedom check fails: route on random_shapes; route on two rings, UR5." in text
    assert "σ = 0.1" in text


def test_the_freedom_check_says_which_solvers_it_did_not_run():
    b = EpisodeBatch(1)
    plan = shapes_plan(b, FAMS[1:], ("route", "multistep"), noise=False, free_solvers=("route",))
    assert [(s, c) for *_, s, c, _ in plan] == [("rasec", "rasec"), ("route", "free")]
    res = _fake(plan)
    later = EpisodeBatch(1)
    plan = shapes_followup(plan, res, later, ("route", "multistep"))
    res.update(_fake(plan[2:]))
    text = "\n".join(shapes_text(shapes_rows(plan, res), 1))
    assert "Not checked (not run without limits): multistep." in text


def test_a_tiny_real_run_keeps_every_limit_at_rasecs_budgets():
    b = EpisodeBatch(1)
    fams = (("paper_two_rings", "planar", False),)
    plan = shapes_plan(b, fams, ("grid_exact",), noise=False)
    res = b.run()
    later = EpisodeBatch(1)
    plan = shapes_followup(plan, res, later, ("grid_exact",))
    res.update(later.run())
    rows = shapes_rows(plan, res)
    ra = next(r for r in rows if r["solver"] == "rasec")
    lim = next(r for r in rows if r["condition"] == "limits")
    assert lim["total_travel_mm"] == ra["travel_mm"] and lim["total_base_rotation_deg"] == ra["rotation_deg"]
    assert lim["travel_mm"] <= ra["travel_mm"] + 1e-6 and lim["rotation_deg"] <= ra["rotation_deg"] + 1e-6
    assert lim["violations"] == lim["budget_violations"] == 0
    assert ra["violations"] > 0  # RASEC is counted, not stopped
    assert np.isfinite(lim["f1"])


def test_the_freedom_check_on_fewer_seeds_pairs_on_those():
    b = EpisodeBatch(2)
    plan = shapes_plan(b, FAMS, ("route",), noise=False, free_trials=1)
    assert {(f, c): k[4] for f, _, _, s, c, k in plan} == {("random_shapes", "rasec"): 10, ("random_shapes", "free"): 5,
                                                          ("paper_two_rings", "rasec"): 2, ("paper_two_rings", "free"): 1}
    res = _fake(plan)
    later = EpisodeBatch(2)
    plan = shapes_followup(plan, res, later, ("route",))
    res.update(_fake(plan[len(res):]))
    text = "\n".join(shapes_text(shapes_rows(plan, res), 2))
    assert "on the first 1 of 2 / 5 of 10 seeds or layouts" in text
    # free 0.85 + 0.001 t against limited 0.9 + 0.001 t on the same seeds: −0.050 ± 0.000 on random_shapes
    assert "| random_shapes | 0.852 (-0.050 ± 0.000) **fails** |" in text


def test_the_freedom_check_trials_per_solver():
    b = EpisodeBatch(2)
    plan = shapes_plan(b, FAMS[:1], ("route", "grid_exact"), noise=False, free_trials={"route": 1})
    assert {s: k[4] for _, _, _, s, c, k in plan if c == "free"} == {"route": 5, "grid_exact": 10}
