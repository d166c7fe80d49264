"""The budget front (``reproduce --section budget``): plan, rows, paired comparison, figure."""

import numpy as np

from rasec_opt.bench import EpisodeBatch
from rasec_opt.plots import plot_budget
from rasec_opt.studies.budget import (
    ROTATION_PER_MM,
    budget_followup,
    budget_plan,
    budget_rows,
    budget_text,
)
from rasec_opt.studies.reproduce import SECTIONS, section_trials


def _fake(plan, trials=4):
    """Episodes: route's F1 grows with its budget, RASEC's travel falls with K."""
    rng = np.random.default_rng(0)
    res = {}
    for fam, solver, setting, key in plan:
        eps = []
        for t in range(trials):
            if solver != "rasec":
                B = dict(key[3])["total_travel_mm"]
                f1, d, r = 0.5 + B / 1000 + 0.01 * rng.standard_normal(), 0.95 * B, 0.9 * ROTATION_PER_MM * B
            else:
                f1, d, r = 0.8 + 0.01 * rng.standard_normal(), 1400 - 1100 * setting, 1100 - 900 * setting
            eps.append({"f1": f1, "travel_mm": d, "rotation_deg": r, "violations": 0, "budget_violations": 0,
                        "step_ms": [1.0, 2.0]})
        res[key] = eps
    return res


def test_plan_rows_and_comparison(tmp_path):
    assert "budget" in SECTIONS and section_trials("budget") == 20 and section_trials("budget", 3) == 3
    b = EpisodeBatch(4)
    plan = budget_plan(b, families=("paper_two_rings",), budgets=(150.0, 400.0, 600.0), ks=(0.0, 1.0))
    assert len(b.cells) == 5
    route_cells = [b.cells[k] for _, s, _, k in plan if s == "route"]
    assert route_cells[1].problem["total_travel_mm"] == 400.0
    assert route_cells[1].problem["total_base_rotation_deg"] == ROTATION_PER_MM * 400.0
    res = _fake(plan)
    # the second stage: route with each RASEC setting's mean travel and rotation as its budgets
    later = EpisodeBatch(4)
    plan2 = budget_followup(plan, res, later)
    assert len(later.cells) == 2
    k0 = next(k for f, s, K, k in plan2 if s == "route_at" and K == 0.0)
    assert dict(k0[3])["total_travel_mm"] == np.mean([e["travel_mm"] for e in res[plan[3][3]]])
    res.update(_fake([c for c in plan2 if c[1] == "route_at"]))
    rows = budget_rows(plan2, res)
    cmp = [r for r in rows if r["solver"] == "compare"]
    assert [r["K"] for r in cmp] == [0.0, 1.0]
    # K = 0 spends 1400 mm: route at 1400 mm has F1 ~1.9 > 0.8; K = 1 spends 300 mm: route ~0.8
    assert cmp[0]["verdict"] == "higher" and cmp[0]["f1_diff"] > 1.0
    assert abs(cmp[1]["f1_diff"]) < 0.05
    text = "\n".join(budget_text(rows, 4))
    assert "Budget front" in text and "K = 0" in text and "two rings 1 of 2" in text
    files = plot_budget(rows, tmp_path / "budget")
    assert all(f.exists() and f.stat().st_size > 0 for f in files)


def test_batch_cell_trials_and_curves():
    b = EpisodeBatch(3)
    k1 = b.add("paper_two_rings", "rasec", None)
    k2 = b.add("paper_two_rings", "rasec", None, trials=1, curves=False)
    assert k1 != k2 and k1[4:] == (3, True) and k2[4:] == (1, False)
