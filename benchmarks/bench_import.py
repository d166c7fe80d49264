"""Start-up cost: ``import rasec_opt`` and ``rasec-opt --help``, in fresh interpreters.

Run:  python benchmarks/bench_import.py [--root DIR] [--repeat N]

``--root`` points at the checkout to measure (default: this one), so two
versions can be compared in one run on one machine. Each measurement starts a
new Python process (``python -X importtime``-free wall clock around the import,
measured inside the child) and reports the median of ``--repeat`` runs, and
which heavy libraries the import pulled in.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path

HEAVY = ("numpy", "scipy", "scipy.linalg", "scipy.ndimage", "matplotlib", "casadi", "cvxpy", "pinocchio",
         "rich", "threadpoolctl")

IMPORT = """
import sys, time, json
t = time.perf_counter()
import rasec_opt
dt = time.perf_counter() - t
print(json.dumps({"s": dt, "loaded": [m for m in HEAVY if m in sys.modules]}))
"""

PLANNER = """
import sys, time, json
t = time.perf_counter()
from rasec_opt import Planner
dt = time.perf_counter() - t
print(json.dumps({"s": dt, "loaded": [m for m in HEAVY if m in sys.modules]}))
"""

HELP = """
import sys, time, json, io, contextlib
t = time.perf_counter()
from rasec_opt.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        main(["--help"])
    except SystemExit:
        pass
dt = time.perf_counter() - t
print(json.dumps({"s": dt, "loaded": [m for m in HEAVY if m in sys.modules]}))
"""


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def once(code: str, root: Path) -> tuple[float, list[str]]:
    env = {**os.environ, "PYTHONPATH": str(root)}
    prog = f"HEAVY = {HEAVY!r}\n" + code
    out = subprocess.run([sys.executable, "-c", prog], env=env, cwd=root, capture_output=True,
                         text=True, check=True).stdout
    d = json.loads(out.strip().splitlines()[-1])
    return d["s"], d["loaded"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, action="append", default=None,
                    help="checkout(s) to measure (default: this one); repeat to compare")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    roots = args.root or [Path(__file__).resolve().parents[1]]
    print(f"machine: {cpu_name()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"median of {args.repeat} fresh processes; load average {os.getloadavg()[0]:.2f}")
    print("| checkout | `import rasec_opt` (s) | `from rasec_opt import Planner` (s) | `rasec-opt --help` (s) "
          "| heavy modules after import | after Planner | after --help |")
    print("|---|---|---|---|---|---|---|")
    kinds = (("import", IMPORT), ("planner", PLANNER), ("help", HELP))
    times = {(r, k): [] for r in roots for k, _ in kinds}
    mods = {}
    for _ in range(args.repeat):  # interleaved, so a busy moment hits every checkout alike
        for root in roots:
            for kind, code in kinds:
                t, loaded = once(code, root)
                times[root, kind].append(t)
                mods[root, kind] = loaded
    for root in roots:
        med = [f"{statistics.median(times[root, k]):.3f}" for k, _ in kinds]
        loaded = [", ".join(mods[root, k]) or "-" for k, _ in kinds]
        print(f"| {root} | " + " | ".join(med + loaded) + " |")
    if len(roots) == 2:
        a, b = roots
        for k, _ in kinds:
            print(f"{k}: {b} / {a} = {statistics.median(times[b, k]) / statistics.median(times[a, k]):.2f}")


if __name__ == "__main__":
    main()
