"""CPU time of the bench's episodes in two checkouts, interleaved task by task, and whether they agree.

    python benchmarks/sweep_ab.py --before OLD_ROOT --after NEW_ROOT [--seed 1 | --seeds 1000 1001 ...]
        [--presets route route_ur5] [--problems random_shapes ...]

One worker process per checkout (its own PYTHONPATH) runs one seed of every (problem,
non-slow preset) pair of the default bench; the two take turns, task by task, alternating
which goes first, so a shared machine's load falls on both alike. For each episode it
compares the F1, travel and rotation curves and the final region record (a digest), and
prints the CPU time per preset in each checkout and their ratio, and the final F1 and the mean F1
over the episode's probes (the area under the curve) in each, with the mean paired difference
(after − before) ± its standard error over the episodes. A random problem's layout is the seed
(as in the bench), so ``--seeds 1000 1001 ...`` runs layouts that were never tuned on. A checkout is a folder
holding ``rasec_opt/`` (e.g. ``git archive <commit> | tar -x -C OLD_ROOT``).
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import os
import subprocess
import sys
import time


def _worker() -> None:
    from rasec_opt.bench_task import Task, run_task
    from rasec_opt.numerics import blas_threads
    from rasec_opt.presets import load_presets
    from rasec_opt.problem import resolve_problem_path

    blas_threads(1, user_api=None).__enter__()
    presets = {p.name: p for p in load_presets(None, include_slow=True)}
    for line in sys.stdin:
        prob, name, seed = line.split()
        t = time.process_time()
        e = run_task(Task(str(resolve_problem_path(prob)), presets[name], int(seed)))
        cpu = time.process_time() - t
        sig = hashlib.sha256(json.dumps([e["f1_curve"], e["travel_curve_mm"], e["rotation_curve_deg"], e["region"]],
                                        sort_keys=True).encode()).hexdigest()
        f1 = [float(v) for v in e["f1_curve"]]
        print(json.dumps({"cpu": cpu, "sig": sig, "f1": f1[-1], "auc": sum(f1) / len(f1)}), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="the checkout to compare against (a folder holding rasec_opt/)")
    ap.add_argument("--after", required=True, help="the checkout measured (a folder holding rasec_opt/)")
    seed = ap.add_mutually_exclusive_group()
    seed.add_argument("--seed", type=int, default=None, help="the seed of every episode (default 1)")
    seed.add_argument("--seeds", type=int, nargs="+", default=None, help="several seeds (instead of --seed)")
    ap.add_argument("--presets", nargs="+", default=None, help="preset names (default: every non-slow preset)")
    ap.add_argument("--problems", nargs="+", default=None, help="problem names (default: the bench's)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    roots = {"before": os.path.abspath(args.before), "after": os.path.abspath(args.after)}
    sys.path.insert(0, roots["after"])
    from rasec_opt.problem import resolve_problem_path

    for name in args.problems or ():
        try:
            resolve_problem_path(name)
        except (OSError, ValueError) as exc:
            ap.error(f"--problems: {name!r} is not a problem ({exc})")
    procs = {k: subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", "--before", r, "--after", r],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=r,
                                 env={**os.environ, "PYTHONPATH": r, "MPLBACKEND": "Agg"})
             for k, r in roots.items()}
    from rasec_opt.bench import resolve_problems
    from rasec_opt.bench_report import machine_line
    from rasec_opt.bench_task import cached_problem
    from rasec_opt.presets import load_presets

    print("before:", machine_line(), flush=True)
    problems = args.problems or [cached_problem(r).name for r in resolve_problems(None)]
    names = [p.name for p in load_presets(args.presets)]
    seeds = args.seeds or [1 if args.seed is None else args.seed]
    diffs: dict[str, dict[str, list]] = collections.defaultdict(lambda: collections.defaultdict(list))
    total: collections.Counter = collections.Counter()
    by: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    same = n = 0
    tasks = [(prob, name, seed) for seed in seeds for prob in problems for name in names]
    for i, (prob, name, seed) in enumerate(tasks):
        out = {}
        for k in (("before", "after") if i % 2 == 0 else ("after", "before")):
            procs[k].stdin.write(f"{prob} {name} {seed}\n")
            procs[k].stdin.flush()
            out[k] = json.loads(procs[k].stdout.readline())
        n += 1
        same += out["before"]["sig"] == out["after"]["sig"]
        for k, r in out.items():
            total[k] += r["cpu"]
            by[name][k] += r["cpu"]
        for m in ("f1", "auc"):
            diffs[name][m].append((out["before"][m], out["after"][m]))
    for p in procs.values():
        p.stdin.close()
        p.wait()
    print(f"episodes {n} (seeds {' '.join(map(str, seeds))}), identical curves and region: {same}/{n}")
    print(f"CPU before {total['before']:.1f} s, after {total['after']:.1f} s, ratio {total['before'] / total['after']:.3f}")
    for name in names:
        b, a = by[name]["before"], by[name]["after"]
        print(f"  {name:18s} {b:6.2f} s -> {a:6.2f} s  {b / a:.2f}x")
    for name in names:
        for m, what in (("f1", "final F1"), ("auc", "mean F1 over the probes")):
            pairs = diffs[name][m]
            d = [a - b for b, a in pairs]
            mean = sum(d) / len(d)
            se = (sum((x - mean) ** 2 for x in d) / (len(d) - 1) / len(d)) ** 0.5 if len(d) > 1 else float("nan")
            nb, na = (sum(x[i] for x in pairs) / len(pairs) for i in (0, 1))
            print(f"  {name:18s} {what}: {nb:.4f} -> {na:.4f}, after - before {mean:+.4f} ± {se:.4f} (SE, "
                  f"{len(d)} episodes, {sum(x != 0 for x in d)} differ)")
    print("after:", machine_line(f"load 1-min {os.getloadavg()[0]:.2f}"))


if __name__ == "__main__":
    if "--worker" in sys.argv:
        _worker()
    else:
        main()
