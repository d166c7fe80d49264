"""The budget front (``reproduce --section budget``): plan, rows, paired comparison, figure."""

import numpy as np

from rasec_opt.bench import EpisodeBatch
from rasec_opt.plots import plot_budget
from rasec_opt.studies.budget import ROTATION_PER_MM, budget_plan, budget_rows, budget_text
from rasec_opt.studies.reproduce import SECTIONS


def _fake(plan, trials=4):
    """Episodes: route's F1 grows with its budget, RASEC's travel falls with K."""
    rng = np.random.default_rng(0)
    res = {}
    for fam, solver, setting, key in plan:
        eps = []
        for t in range(trials):
            if solver == "route":
                f1, d, r = 0.5 + setting / 1000 + 0.01 * rng.standard_normal(), 0.95 * setting, 0.9 * ROTATION_PER_MM * setting
            else:
                f1, d, r = 0.8 + 0.01 * rng.standard_normal(), 1400 - 1100 * setting, 1100 - 900 * setting
            eps.append({"f1": f1, "travel_mm": d, "rotation_deg": r, "violations": 0, "budget_violations": 0,
                        "step_ms": [1.0, 2.0]})
        res[key] = eps
    return res


def test_plan_rows_and_comparison(tmp_path):
    assert "budget" in SECTIONS
    b = EpisodeBatch(4)
    plan = budget_plan(b, families=("paper_two_rings",), budgets=(150.0, 400.0, 600.0), ks=(0.0, 1.0))
    assert len(b.cells) == 5
    route_cells = [b.cells[k] for _, s, _, k in plan if s == "route"]
    assert route_cells[1].problem["total_travel_mm"] == 400.0
    assert route_cells[1].problem["total_base_rotation_deg"] == ROTATION_PER_MM * 400.0
    rows = budget_rows(plan, _fake(plan))
    cmp = [r for r in rows if r["solver"] == "compare"]
    assert [r["K"] for r in cmp] == [0.0, 1.0]
    # K = 0 spends 1400 mm / 1100 deg: route's largest budget (600) is compared; K = 1 spends 300 mm / 200 deg:
    # only the 150 mm budget spends no more
    assert cmp[0]["route_budget_mm"] == 600.0 and cmp[1]["route_budget_mm"] == 150.0
    assert cmp[0]["f1_diff"] > 0 and cmp[1]["f1_diff"] < 0
    text = "\n".join(budget_text(rows, 4))
    assert "Budget front" in text and "K = 0" in text
    files = plot_budget(rows, tmp_path / "budget")
    assert all(f.exists() and f.stat().st_size > 0 for f in files)
