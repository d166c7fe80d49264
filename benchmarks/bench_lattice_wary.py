"""``lattice``'s step time with ``wary`` on (the outlier screen on), this checkout against another.

    python benchmarks/bench_lattice_wary.py --against PATH [--rounds 5] [--layouts 3] [--probes 60] [--final-map] [--clean]

``PATH`` is another checkout of the project (e.g. ``git archive <commit> | tar -x -C PATH``).
Each round runs the same episodes once with each checkout, each in a fresh process, the order
alternating between rounds, so a shared machine's load falls on both alike: ``random_rings``
layouts 1000.. (``--layouts``), noise σ = 0.05, 10 % wrong readings of the ``mixed`` and
``uniform`` kinds, ``outliers = "reprobe"`` (the screen and lattice's wary box model on), one
``run_episode`` each (a map after every probe, as the benchmarks record F1; ``--final-map``: only
after the last, as a caller that only asks and tells; ``--clean``: no wrong readings, outliers off,
so ``wary`` is off too). Per planned step
(not the first probe, not the screen's re-probes) it takes the planner's ``ask()`` time; per
round, each checkout's total episode time (wall clock and CPU). Printed: medians per checkout,
the ratios other / this (the median ask time over all rounds' steps, and the median of the
rounds' paired episode-time ratios), and whether both checkouts probed the same points.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def worker(tree: str, layouts: int, probes: int, every_step: bool, clean: bool) -> dict:
    """Run the episodes with the project at ``tree``; ask ms per planned step, totals, a digest."""
    sys.path.insert(0, tree)
    import numpy as np

    import rasec_opt
    from rasec_opt import run_episode
    from rasec_opt.problem import load_problem

    ask, wall, cpu = [], 0.0, 0.0
    h = hashlib.sha256()
    for layout in range(1000, 1000 + layouts):
        for kind in ("off",) if clean else ("mixed", "uniform"):
            over = {"outlier_rate": 0.0, "outliers": "off"} if clean else {
                "outlier_rate": 0.1, "outlier_kind": kind, "outliers": "reprobe"}
            p = load_problem("random_rings").with_layout(layout).with_overrides(noise_std=0.05, **over)
            t0, c0 = time.perf_counter(), time.process_time()
            r = run_episode(p, "lattice", seed=layout, n_probes=probes, record_every_step=every_step)
            wall += time.perf_counter() - t0
            cpu += time.process_time() - c0
            for ms, d in zip(r.step_ms, r.diagnostics):
                if not (d.get("initial") or d.get("reprobe")):
                    ask.append(float(ms))
            h.update(np.array([s.point_mm for s in r.planner.steps]).tobytes())
            h.update(r.f1.tobytes())
    return {"module": rasec_opt.__file__, "ask_ms": ask, "wall_s": wall, "cpu_s": cpu,
            "digest": h.hexdigest()[:16]}


def run(tree: Path, layouts: int, probes: int, final_map: bool, clean: bool) -> dict:
    cmd = [sys.executable, __file__, "--worker", str(tree), "--layouts", str(layouts), "--probes", str(probes)]
    cmd += ["--final-map"] * final_map + ["--clean"] * clean
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd="/")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", type=Path, help="another checkout of the project (the 'other' code)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--layouts", type=int, default=3)
    ap.add_argument("--probes", type=int, default=60)
    ap.add_argument("--final-map", action="store_true", help="the map only after the last probe")
    ap.add_argument("--clean", action="store_true", help="no wrong readings, outliers off (wary off)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        print(json.dumps(worker(a.worker, a.layouts, a.probes, not a.final_map, a.clean)))
        return 0
    if a.against is None or not (a.against / "rasec_opt").is_dir():
        print(f"--against: {a.against}: expected a checkout of the project (a directory with rasec_opt/)",
              file=sys.stderr)
        return 2
    import numpy as np

    sys.path.insert(0, str(HERE))
    from rasec_opt.bench_report import machine_line

    trees = {"other": a.against.resolve(), "this": HERE}
    res: dict[str, list[dict]] = {"other": [], "this": []}
    for k in range(a.rounds):
        for name in (("other", "this") if k % 2 == 0 else ("this", "other")):
            res[name].append(run(trees[name], a.layouts, a.probes, a.final_map, a.clean))
    maps = "the map after the last probe only" if a.final_map else "a map after every probe"
    what = "clean readings, wary off" if a.clean else "10 % wrong readings, screen and wary on"
    print(f"# lattice step time, {what}: {a.layouts * (1 if a.clean else 2)} episodes x {a.probes} probes per round ({maps}), "
          f"{a.rounds} rounds")
    print(f"# {machine_line()}")
    med = {}
    for name in ("other", "this"):
        ask = np.concatenate([r["ask_ms"] for r in res[name]])
        wall = np.array([r["wall_s"] for r in res[name]])
        cpu = np.array([r["cpu_s"] for r in res[name]])
        med[name] = float(np.median(ask))
        print(f"{name:5s} {trees[name]}: ask median {med[name]:.2f} ms, p90 {np.percentile(ask, 90):.2f} ms "
              f"({len(ask)} steps); episodes per round {np.median(wall):.2f} s wall, {np.median(cpu):.2f} s CPU "
              f"(median); digest {res[name][0]['digest']} ({res[name][0]['module']})")
    pair = lambda key: float(np.median([o[key] / t[key] for o, t in zip(res["other"], res["this"])]))
    print(f"ratio other / this: ask median {med['other'] / med['this']:.2f}x; episodes per round "
          f"{pair('wall_s'):.2f}x wall, {pair('cpu_s'):.2f}x CPU (median of paired rounds)")
    same = len({r["digest"] for r in res["other"] + res["this"]}) == 1
    print(f"same probes and F1 curves in every run: {'yes' if same else 'NO'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
