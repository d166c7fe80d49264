"""Per-step GP update time: GridGP.add vs a dense refit vs scikit-learn, same run.

For each grid (51 x 51, 201 x 201 over the 50 x 50 mm patch) and each number of
probes already in the GP (60, 300), times the next ``REPS`` one-probe updates of
:class:`rasec_opt.gp.GridGP` (grid mean and variance kept current) and, for the
same data, two references that recompute the same grid posterior from scratch:

- dense refit: ``scipy.linalg.cho_factor`` of K(X, X) + σ²I over all probes, then
  the grid mean and variance (K(X, G), one triangular solve);
- scikit-learn ``GaussianProcessRegressor`` with the same fixed kernel
  (``C * RBF * Matern(nu=0.5)``, ``optimizer=None``), fit + predict(return_std).

Prints the machine, medians in ms and the ratios; ``--json PATH`` writes them.
Targets (issue 2 item 10): 51 x 51 at n = 60 <= 0.2 ms and >= 10x faster than
the dense refit; 201 x 201 at n = 300 <= 6 ms.

    python benchmarks/bench_gp.py [--quick] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.linalg import cho_factor, solve_triangular

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rasec_opt.bench import machine_info
from rasec_opt.gp import GridGP
from rasec_opt.kernels import SEOU
from rasec_opt.problem import Workspace

NOISE = 1e-3
TARGETS = {("51x51", 60): 0.2, ("201x201", 300): 6.0}


def _data(grid: np.ndarray, n: int, rng: np.random.Generator):
    idx = rng.choice(len(grid), size=n, replace=False)
    X = grid[idx]
    y = (np.abs(X[:, 1]) < 5).astype(float) + 0.01 * rng.standard_normal(n)
    return X, y


def time_gridgp(kernel, grid, X, y, reps: int, storage: str = "float64") -> float:
    """Median ms of one ``GridGP.add`` with len(X) - reps probes already in."""
    n0 = len(X) - reps
    gp = GridGP(kernel, grid, noise_std=NOISE, prior_mean=0.5, capacity=len(X) + 1, storage=storage)
    for x, v in zip(X[:n0], y[:n0]):
        gp.add(x, v)
    ts = []
    for x, v in zip(X[n0:], y[n0:]):
        t0 = time.perf_counter()
        gp.add(x, v)
        _ = gp.mean, gp.var  # what a solver reads next
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def dense_refit(kernel, grid, X, y, m0=0.5):
    c, _ = cho_factor(kernel(X, X) + NOISE**2 * np.eye(len(X)), lower=True)
    L = np.tril(c)
    V = solve_triangular(L, kernel(X, grid), lower=True, check_finite=False)
    a = solve_triangular(L, y - m0, lower=True, check_finite=False)
    mu = m0 + V.T @ a
    var = np.maximum(kernel.variance - np.einsum("ij,ij->j", V, V), 0.0)
    return mu, var


def time_call(fn, reps: int) -> float:
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def sklearn_gp(kernel: SEOU):
    try:
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern
    except ImportError:
        return None
    k = (ConstantKernel(kernel.sigma_f**2, "fixed") * RBF(kernel.l1_mm / np.sqrt(kernel.alpha), "fixed")
         * Matern(kernel.l2_mm / kernel.beta, "fixed", nu=0.5))
    return lambda: GaussianProcessRegressor(k, alpha=NOISE**2, optimizer=None)


def run(quick: bool = False) -> dict:
    kernel = SEOU()
    rng = np.random.default_rng(0)
    make_sk = sklearn_gp(kernel)
    rows = []
    grids = {"51x51": Workspace((50.0, 50.0), 1.0).grid, "201x201": Workspace((50.0, 50.0), 0.25).grid}
    for gname, grid in grids.items():
        for n in (60, 300):
            reps = 5 if quick else 20
            X, y = _data(grid, n + reps, rng)
            t_add = time_gridgp(kernel, grid, X, y, reps)
            t_add32 = time_gridgp(kernel, grid, X, y, reps, storage="float32")
            Xn, yn = X[: n + 1], y[: n + 1]
            ref_reps = 2 if (quick or gname == "201x201") else 10
            t_dense = time_call(lambda grid=grid, Xn=Xn, yn=yn: dense_refit(kernel, grid, Xn, yn), ref_reps)
            # check: the incremental posterior equals the dense one
            gp = GridGP(kernel, grid, noise_std=NOISE, prior_mean=0.5, capacity=n + 2)
            for x, v in zip(Xn, yn):
                gp.add(x, v)
            mu, var = dense_refit(kernel, grid, Xn, yn)
            err = float(max(np.abs(gp.mean - mu).max(), np.abs(gp.var - var).max()))
            t_sk = None
            if make_sk is not None:
                def sk(grid=grid, Xn=Xn, yn=yn):
                    m = make_sk().fit(Xn, yn - 0.5)
                    m.predict(grid, return_std=True)
                t_sk = time_call(sk, ref_reps)
            target = TARGETS.get((gname, n))
            rows.append({
                "grid": gname, "grid_points": len(grid), "probes": n,
                "gridgp_add_ms": t_add, "gridgp_add_float32_ms": t_add32, "dense_refit_ms": t_dense, "sklearn_ms": t_sk,
                "dense_over_add": t_dense / t_add, "sklearn_over_add": (t_sk / t_add) if t_sk else None,
                "max_abs_diff_vs_dense": err,
                "target_ms": target, "meets_target": None if target is None else bool(t_add <= target),
                "meets_target_float32": None if target is None else bool(t_add32 <= target),
            })
    return {"benchmark": "gp_update", "machine": machine_info(), "rows": rows}


def format_rows(rep: dict) -> str:
    lines = ["| grid | probes | GridGP.add (ms) | add, float32 V (ms) | dense refit (ms) | sklearn (ms) | dense / add | sklearn / add | target | max |diff| |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rep["rows"]:
        sk = f"{r['sklearn_ms']:.2f}" if r["sklearn_ms"] is not None else "—"
        skr = f"{r['sklearn_over_add']:.0f}x" if r["sklearn_over_add"] else "—"
        tgt = "—" if r["target_ms"] is None else (
            f"<= {r['target_ms']:g} ms: {'yes' if r['meets_target'] else 'NO'}"
            f" (float32: {'yes' if r['meets_target_float32'] else 'NO'})")
        lines.append(f"| {r['grid']} | {r['probes']} | {r['gridgp_add_ms']:.3f} | {r['gridgp_add_float32_ms']:.3f} | {r['dense_refit_ms']:.2f} | {sk} | "
                     f"{r['dense_over_add']:.0f}x | {skr} | {tgt} | {r['max_abs_diff_vs_dense']:.1e} |")
    return "\n".join(lines)


def limit_blas(threads: int | None) -> None:
    """Cap BLAS threads (OpenBLAS with 2 threads on a busy 2-core box is many times slower)."""
    if threads:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            return
        threadpool_limits(int(threads))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--json", default=None, metavar="PATH")
    ap.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (default 1; 0: library default)")
    args = ap.parse_args(argv)
    limit_blas(args.blas_threads)
    rep = run(quick=args.quick)
    rep["machine"]["blas_threads"] = args.blas_threads or "default"
    m = rep["machine"]
    print(f"GP update benchmark on {m['host']} · {m['cpu']} · {m['cores']} cores · numpy {m['numpy']}")
    print(format_rows(rep))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rep, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
