"""The "any shape" table (``reproduce --section shapes``), resumable, its cost estimated before it runs.

    python benchmarks/any_shape.py [--trials 10] [--solvers route lattice grid_exact multistep casadi_joint]
                                   [--free-solvers ...] [--free-trials N | SOLVER=N ...] [--noise-solvers ...] [--families ...] [-j 2]
                                   [--out benchmarks/results/any_shape] [--estimate] [--no-pilot] [--no-cache]
                                   [--stop-after MINUTES [--partial]]

Random families run layouts 0..5·trials−1, fixed problems seeds 0..trials−1 (the
targets' setting is the default, 10); see :mod:`rasec_opt.studies.shapes`. Every
finished episode is kept in ``OUT.cells/`` (one file per cell, valid for the same
code of its solver and settings: :mod:`rasec_opt.studies.code_digest`), so a run stopped with Ctrl-C or ``--stop-after``, or split by
``--families``, is resumed by running the same command again. Before it runs, the script prints the
episodes still to run per solver and condition and their measured cost (a pilot
measures what the cache cannot tell yet); ``--estimate`` stops there.

Writes ``OUT.json`` (every row, per-trial F1 included, the targets) and ``OUT.md``
(the tables, the machine, wall and CPU time).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rasec_opt.bench_report import machine_line
from rasec_opt.config import json_text
from rasec_opt.studies.cells import CellCache
from rasec_opt.studies.code_digest import solver_digest
from rasec_opt.studies.shapes import SHAPE_FAMILIES, SHAPE_SOLVERS
from rasec_opt.studies.shapes_report import shapes_targets, shapes_text
from rasec_opt.studies.shapes_run import (
    ShapesRun,
    estimate_text,
    run_shapes,
    shapes_estimate,
    shapes_pilot,
)


def _args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--solvers", nargs="+", default=list(SHAPE_SOLVERS))
    ap.add_argument("--free-solvers", nargs="*", default=None,
                    help="the solvers of the freedom check (default: --solvers; none: give the flag alone)")
    ap.add_argument("--free-trials", nargs="+", default=None, metavar="N|SOLVER=N",
                    help="trials of the freedom check, the first of the run's, for every solver or per solver "
                         "(default: --trials)")
    ap.add_argument("--noise-solvers", nargs="*", default=None,
                    help="the solvers of the σ = 0.1 variant (default: --solvers; none: give the flag alone)")
    ap.add_argument("--families", nargs="+", default=None, help="problem names (default: every family)")
    ap.add_argument("-j", "--jobs", type=int, default=1)
    ap.add_argument("--out", default="benchmarks/results/any_shape")
    ap.add_argument("--estimate", action="store_true", help="print the cost estimate (after the pilot) and stop")
    ap.add_argument("--no-pilot", action="store_true", help="estimate from the cache only")
    ap.add_argument("--no-cache", action="store_true", help="neither read nor write OUT.cells/")
    ap.add_argument("--stop-after", type=float, default=None, metavar="MINUTES",
                    help="stop after this many minutes, every finished episode kept (run again to resume)")
    ap.add_argument("--partial", action="store_true",
                    help="with episodes left (--stop-after), write the tables of the finished ones, labelled so")
    a = ap.parse_args(argv)
    if a.trials < 1:
        ap.error(f"--trials: expected a positive integer, got {a.trials}")
    if a.free_trials is not None:
        a.free_trials = _free_trials(ap, a.free_trials, a.trials, a.solvers)
    if a.stop_after is not None and not a.stop_after > 0:
        ap.error(f"--stop-after: expected a positive number of minutes, got {a.stop_after}")
    known = {f[0] for f in SHAPE_FAMILIES}
    bad = [f for f in a.families or [] if f not in known]
    if bad:
        ap.error(f"--families: unknown {', '.join(bad)}; expected some of {', '.join(sorted(known))}")
    return a


def _free_trials(ap, given: list[str], trials: int, solvers: list[str]):
    """``N`` (every solver) or ``SOLVER=N`` pairs, each N in 1..trials."""
    pairs = []
    for g in given:
        name, _, n = g.rpartition("=")
        if not n.isdigit() or not 1 <= int(n) <= trials or (name and name not in solvers) or (not name and len(given) > 1):
            ap.error(f"--free-trials: expected N or SOLVER=N with N in 1..{trials} (--trials) and SOLVER one of "
                     f"--solvers, got {g!r}")
        pairs.append((name, int(n)))
    return pairs[0][1] if not pairs[0][0] else tuple(pairs)


def main(argv=None) -> None:
    a = _args(argv)
    fams = tuple(f for f in SHAPE_FAMILIES if a.families is None or f[0] in a.families)
    run = ShapesRun(trials=a.trials, solvers=tuple(a.solvers), families=fams, jobs=a.jobs, free_trials=a.free_trials,
                    free_solvers=None if a.free_solvers is None else tuple(a.free_solvers),
                    noise_solvers=None if a.noise_solvers is None else tuple(a.noise_solvers))
    out = Path(a.out)
    digest = {s: solver_digest(s) for s in ("rasec", *a.solvers)}
    cache = None if a.no_cache else CellCache(out.parent / (out.name + ".cells"))
    if cache is not None and not a.no_pilot:
        shapes_pilot(run, cache)
    print("\n".join(estimate_text(shapes_estimate(run, cache), a.jobs)), flush=True)
    if a.estimate:
        return
    rows, info = run_shapes(run, cache, stop_after_s=None if a.stop_after is None else 60 * a.stop_after,
                            partial=a.partial)
    if rows is None:
        print(f"{a.out}.md and .json are not written: {info['episodes_left']} episodes left"
              + (f", the code of {', '.join(info['code_changed'])} changed" if info["code_changed"] else "") + ".")
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = "python benchmarks/any_shape.py " + " ".join(sys.argv[1:] if argv is None else argv)
    out.with_suffix(".json").write_text(json_text({
        "trials": a.trials, "solvers": a.solvers, "command": cmd, "code_digests": digest, **info,
        "machine": machine_line(), "rows": rows, "targets": shapes_targets(rows)}, indent=1))
    text = shapes_text(rows, a.trials)
    if info["episodes_left"]:
        done = info["episodes_run"] + info["episodes_reused"]
        n = sorted({(r["problem"], r["robot"], r["trials"]) for r in rows if r["shape_class"] is None})
        text = [text[0], "", (f"**A partial run**: {done} of {done + info['episodes_left']} episodes finished; every "
                              "row of a family is cut to the seeds all of its cells have (RASEC's too): "
                              + ", ".join(f"{f}{'' if r == 'planar' else ' ' + r} {t}" for f, r, t in n)
                              + ". The same command resumes it; the ranges in the next line are the full run's."),
                *text[1:]]
    text += ["", (f"`{cmd}`: {info['wall_s']:.0f} s wall, {info['cpu_s']:.0f} s CPU for the "
                  f"{info['episodes_run']} episodes run in this call ({info['episodes_reused']} more read back from "
                  f"the cache); all {info['episodes_run'] + info['episodes_reused']} episodes took "
                  f"{info['episode_s_sum']:.0f} s in their workers; code digests "
                  + ", ".join(f"{k} {v}" for k, v in digest.items()) + f"; {machine_line()}."), ""]
    out.with_suffix(".md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
