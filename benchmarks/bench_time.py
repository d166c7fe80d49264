"""How long the README's main job takes: `rasec-opt bench -j 2` (every problem, every non-slow
preset, 10 seeded trials), with the episode sweep and the output + figure step timed apart.

Run:  python benchmarks/bench_time.py [--out DIR] [--trials N] [--jobs J]

It runs what ``rasec-opt bench`` runs (``run_bench`` then ``write_outputs``, figures
included) and prints, for each step, the wall time and the CPU time of this process and
its worker processes together, with the load average before and after. On a shared
machine the wall time measures the other users as much as the bench; the CPU time over
the worker count is what the sweep needs of cores of its own (an upper bound: CPU time
itself grows when the cores are contended).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def main() -> None:
    from rasec_opt.bench import resolve_problems, run_bench, write_outputs
    from rasec_opt.bench_report import machine_line
    from rasec_opt.presets import load_presets

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench_time"), help="the bench's output folder")
    ap.add_argument("--trials", type=int, default=10, help="seeded trials (default 10, as the README's command)")
    ap.add_argument("--jobs", "-j", type=int, default=2, help="worker processes (default 2)")
    args = ap.parse_args()
    print("before:", machine_line(), flush=True)
    presets = load_presets(None)
    refs = resolve_problems(None)
    w0, c0 = time.perf_counter(), _cpu()
    res = run_bench(refs, presets, trials=args.trials, jobs=args.jobs)
    w1, c1 = time.perf_counter(), _cpu()
    print(f"sweep: {res.machine['episodes']} episodes, wall {w1 - w0:.1f} s, cpu {c1 - c0:.1f} s "
          f"({(c1 - c0) / args.jobs:.1f} s per worker)", flush=True)
    written = write_outputs(res, args.out, figures=True, presets=presets)
    w2, c2 = time.perf_counter(), _cpu()
    print(f"outputs + figures: {len(written)} files, wall {w2 - w1:.1f} s, cpu {c2 - c1:.1f} s", flush=True)
    print(f"total: wall {w2 - w0:.1f} s, cpu {c2 - c0:.1f} s", flush=True)
    print("after:", machine_line(f"load 1-min {os.getloadavg()[0]:.2f}"), flush=True)


if __name__ == "__main__":
    main()
