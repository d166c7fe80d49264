"""Is a documented cap reachable in reasonable time? ``rasec-opt estimate`` at its row cap.

Writes a readings CSV of ``rows`` probes (default: ``rasec_opt.readings.MAX_READINGS``) on the
default 50 x 50 mm patch (two soft rows in a hard field, noise 0.05) and times the whole command,
``rasec-opt estimate`` in a fresh process, as a user runs it. The target: within 60 s on the
2-core reference machine. Run from the repository root::

    python benchmarks/bench_bounds.py            # at the cap
    python benchmarks/bench_bounds.py 1000 2000  # other row counts

Prints one line per count: rows, seconds, peak memory.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rasec_opt.readings import MAX_READINGS


def readings_csv(path: Path, rows: int, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    P = rng.uniform(-25, 25, size=(rows, 2))
    soft = (np.abs(P[:, 0]) < 10) & (np.abs(np.abs(P[:, 1]) - 12) < 5)
    v = soft.astype(float) + rng.normal(0, 0.05, rows)
    with path.open("w") as fh:
        fh.write("x_mm,y_mm,value\n")
        fh.writelines(f"{x:.3f},{y:.3f},{val:.4f}\n" for (x, y), val in zip(P, v))


def time_estimate(rows: int) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as d:
        csv = Path(d) / f"r{rows}.csv"
        readings_csv(csv, rows)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "rasec_opt.cli", "estimate", str(csv)], check=True,
                       stdout=subprocess.DEVNULL, env={**os.environ, "MPLBACKEND": "Agg"})
        seconds = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return seconds, peak_mb


def main(argv: list[str]) -> None:
    counts = [int(a) for a in argv] or [MAX_READINGS]
    print(f"{os.cpu_count()} cores · Python {sys.version.split()[0]} · numpy {np.__version__}")
    for n in counts:
        s, mb = time_estimate(n)
        print(f"estimate, {n} rows: {s:.1f} s, peak {mb:.0f} MB" + ("  (the row cap)" if n == MAX_READINGS else ""))


if __name__ == "__main__":
    main(sys.argv[1:])
