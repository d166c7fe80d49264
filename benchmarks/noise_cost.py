"""Where the "any shape" table's noise cost comes from: the noise itself, or the budgets it changes.

    python benchmarks/noise_cost.py [--solvers route] [--families paper_two_rings ...] [--robots planar ur5]
                                    [--from benchmarks/results/any_shape.json] [-j 2]
                                    [--out benchmarks/results/noise_cost]

The table's noise row compares a solver with probe noise σ = 0.1 at RASEC's consumption *with that
noise* against the solver without noise at RASEC's consumption without it: two things change at
once, the readings and the budgets. This runs, on the table's own seeds and layouts (random
families: layouts 0..49, fixed problems: seeds 0..9, as many as the results file's RASEC rows
hold), each solver in the four pairings of {clean, noisy} readings and {clean, noisy} budgets, the
budgets read from the results file's RASEC rows (so the clean/clean and noisy/noisy cells are the
table's own episodes, to the last digit), and splits the table's difference (noisy/noisy less
clean/clean, paired by seed) into

- the budgets alone: clean readings at the noisy budgets, less clean/clean;
- the noise alone: noisy readings at the clean budgets, less clean/clean.

M = 10 mm, N = 5° (a robot's ``study_rotation_scale`` scales N), 60 probes, as in the table.
Writes ``OUT.md`` and ``OUT.json``. Measurement only: nothing here is tuned.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.bench import EpisodeBatch
from rasec_opt.bench_report import machine_line
from rasec_opt.config import json_text
from rasec_opt.stats import mean_se, paired_diff
from rasec_opt.studies.shapes import LABELS, NOISE_STD, step_limits

READINGS = {"clean": {}, "noisy": {"noise_std": NOISE_STD, "model_noise_std": NOISE_STD}}


def _budgets(rows: list[dict], problem: str, robot: str) -> tuple[dict, dict, int]:
    """RASEC's mean travel and rotation (clean, noisy) on the family, and its trials."""
    got = {}
    for r in rows:
        if r["solver"] == "rasec" and r["problem"] == problem and r["robot"] == robot and r["shape_class"] is None:
            got[r["variant"]] = r
    if set(got) != {"clean", "noise"}:
        raise SystemExit(f"--from: no clean and noise RASEC rows for {problem} on {robot}")
    b = {v: {"total_travel_mm": got[v]["travel_mm"], "total_base_rotation_deg": got[v]["rotation_deg"]}
         for v in ("clean", "noise")}
    return b["clean"], b["noise"], int(got["clean"]["trials"])


def _fmt(d: tuple[float, float]) -> str:
    return f"{d[0]:+.3f} ± {d[1]:.3f}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solvers", nargs="+", default=["route"])
    ap.add_argument("--families", nargs="+", default=None, help="problem names (default: every family of the file)")
    ap.add_argument("--robots", nargs="+", default=None, help="robot names (default: every robot of the file)")
    ap.add_argument("--from", dest="source", default="benchmarks/results/any_shape.json",
                    help="the any-shape results whose RASEC rows give the budgets and trials")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--out", default="benchmarks/results/noise_cost")
    a = ap.parse_args(argv)
    try:
        rows = json.loads(Path(a.source).read_text(encoding="utf-8"))["rows"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        ap.error(f"--from: expected the any-shape study's JSON with its rows ({type(e).__name__}: {e})")
    fams = []
    for r in rows:
        f = (r["problem"], r["robot"])
        wanted = (a.families is None or f[0] in a.families) and (a.robots is None or f[1] in a.robots)
        if r["solver"] == "rasec" and r["shape_class"] is None and f not in fams and wanted:
            fams.append(f)
    if not fams:
        ap.error("--families/--robots: none of them is in the results file")
    b = EpisodeBatch(1)
    cells = {}
    for problem, robot in fams:
        clean_b, noisy_b, trials = _budgets(rows, problem, robot)
        M, N = step_limits(robot)
        extra = {} if robot == "planar" else {"robot": robot}
        for s in a.solvers:
            for reads, changes in READINGS.items():
                for budget, bud in (("clean", clean_b), ("noisy", noisy_b)):
                    cells[(problem, robot, s, reads, budget)] = b.add(
                        problem, s, None, trials=trials, curves=False, changes=changes,
                        max_step_mm=M, max_base_rotation_deg=N, **bud, **extra)
    t0 = time.time()
    res = b.run(jobs=a.jobs)
    wall = time.time() - t0
    out, lines = [], []
    head = ("| family | solver | clean F1 | the table's noise cost (noisy readings and budgets) | budgets alone "
            "| noise alone | noisy F1 at the clean budgets |")
    lines += [head, "|" + "---|" * 7]
    for problem, robot in fams:
        for s in a.solvers:
            f1 = {(r, bu): [float(e["f1"]) for e in res[cells[(problem, robot, s, r, bu)]]]
                  for r in READINGS for bu in ("clean", "noisy")}
            base = f1[("clean", "clean")]
            row = {"problem": problem, "robot": robot, "solver": s, "trials": len(base),
                   "f1": {f"{r}/{bu}": mean_se(v)[0] for (r, bu), v in f1.items()},
                   "table": paired_diff(f1[("noisy", "noisy")], base),
                   "budgets": paired_diff(f1[("clean", "noisy")], base),
                   "noise": paired_diff(f1[("noisy", "clean")], base),
                   "violations": int(sum(e["violations"] + e.get("budget_violations", 0)
                                         for k in f1 for e in res[cells[(problem, robot, s) + k]]))}
            out.append(row)
            name = LABELS.get(problem, problem) + ("" if robot == "planar" else f", {robot.upper()}")
            lines.append(f"| {name} | {s} | {row['f1']['clean/clean']:.3f} | {_fmt(row['table'])} | "
                         f"{_fmt(row['budgets'])} | {_fmt(row['noise'])} | {row['f1']['noisy/clean']:.3f} |")
    viol = sum(r["violations"] for r in out)
    foot = (f"\nDifferences paired by seed, mean ± standard error. Steps past M, N or a budget: {viol}.\n"
            f"{len(b.cells)} cells, {sum(len(v) for v in res.values())} episodes, {wall:.0f} s wall, "
            f"{sum(sum(e.get('episode_s', 0.0) for e in v) for v in res.values()):.0f} s "
            f"CPU (episodes summed), -j {a.jobs}; {machine_line()}\n")
    cmd = "python benchmarks/noise_cost.py " + " ".join(argv if argv is not None else sys.argv[1:])
    text = "# Probe noise: the noise itself against the budgets it changes\n\n`" + cmd.strip() + "`\n\n"
    text += "\n".join(lines) + "\n" + foot
    print(text)
    Path(a.out + ".md").write_text(text, encoding="utf-8")
    Path(a.out + ".json").write_text(json_text({"command": cmd.strip(), "rows": out, "wall_s": wall}), encoding="utf-8")


if __name__ == "__main__":
    main()
