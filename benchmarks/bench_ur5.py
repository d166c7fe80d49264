"""Benchmark of rasec_opt.ur5: IK cache build, off-grid IK, CasADi FK.

Run:  python benchmarks/bench_ur5.py
"""

from __future__ import annotations

import os
import pathlib
import platform
import statistics
import sys
import time

import numpy as np

try:
    import rasec_opt  # noqa: F401
except ImportError:  # running from a checkout without installation
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import casadi as ca
import pinocchio as pin

from rasec_opt.ur5 import (
    UR5Robot,
    casadi_fk,
    casadi_tip_in_plane_mm,
    load_ur5_model,
    shoulder_offset_m,
    ur5_urdf_path,
)


def cpu_name() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def grid(n: int, half_mm: float = 25.0) -> np.ndarray:
    g = np.linspace(-half_mm, half_mm, n)
    X, Y = np.meshgrid(g, g, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


def timeit(fn, repeat: int = 5):
    ts = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), statistics.median(ts), out


def main() -> None:
    print("== machine ==")
    print(f"platform : {platform.platform()}")
    print(f"python   : {platform.python_version()}")
    print(f"cpu      : {cpu_name()} ({os.cpu_count()} logical)")
    print(f"numpy {np.__version__}, casadi {ca.__version__}, pinocchio {pin.__version__}")
    print(f"urdf     : {ur5_urdf_path()}")

    t0 = time.perf_counter()
    model = load_ur5_model()
    print(f"\nload_ur5_model (first call): {1e3 * (time.perf_counter() - t0):.1f} ms")

    print("\n== IK cache build ==")
    robots = {}
    for n in (51, 101):
        P = grid(n)
        tmin, tmed, r = timeit(lambda P=P: UR5Robot(P), repeat=3 if n == 51 else 2)
        robots[n] = r
        print(
            f"{n}x{n} ({len(P)} pts): min {tmin:.3f} s, median {tmed:.3f} s "
            f"({1e6 * tmin / len(P):.0f} us/pt)"
        )

    r = robots[51]
    targets = r.plane_to_base_m(r.grid_points_mm)
    errs, axs = [], []
    for q, t in zip(np.deg2rad(r.grid_joints_deg), targets):
        p, a = r.fk_tip_m(q)
        errs.append(np.linalg.norm(p - t))
        n = -r.tissue_frame[:3, 2]
        axs.append(np.arctan2(np.linalg.norm(np.cross(a, n)), a @ n))  # robust near 0
    print(f"max IK error over 51x51: position {max(errs):.2e} m, axis {max(axs):.2e} rad")

    Q = r.grid_joints_deg.reshape(51, 51, 6)
    jump = max(np.abs(np.diff(Q, axis=0)).max(), np.abs(np.diff(Q, axis=1)).max())
    print(f"max joint jump between 1 mm grid neighbours: {jump:.4f} deg")
    b = Q[..., 0]
    dbdx = np.gradient(b, 1.0, axis=0)
    dbdy = np.gradient(b, 1.0, axis=1)
    c = 25
    print(
        f"shoulder pan over patch: {b.min():.3f} .. {b.max():.3f} deg "
        f"(span {b.max() - b.min():.3f} deg)"
    )
    print(
        f"shoulder pan rate at centre: d/dx {dbdx[c, c]:.4f} deg/mm, d/dy {dbdy[c, c]:.4f} deg/mm, "
        f"|grad| max over patch {np.hypot(dbdx, dbdy).max():.4f} deg/mm"
    )
    print(f"inner-cylinder radius (shoulder offset d4): {1e3 * shoulder_offset_m():.3f} mm")
    print("joint ranges over the 51x51 patch [deg]:")
    for k, nm in enumerate(r.joint_names):
        print(f"  {nm:20s} {Q[..., k].min():9.3f} .. {Q[..., k].max():9.3f}")

    print("\n== off-grid IK ==")
    rng = np.random.default_rng(0)
    pts = rng.uniform(-25, 25, (1000, 2))
    tmin, tmed, _ = timeit(lambda: r.joints_deg(pts), repeat=3)
    print(f"joints_deg, 1000 random off-grid points: {1e6 * tmin / len(pts):.1f} us/pt")
    tmin, _, _ = timeit(lambda: r.joints_deg(r.grid_points_mm), repeat=3)
    print(
        f"joints_deg, {len(r.grid_points_mm)} cached grid points: {1e6 * tmin / len(r.grid_points_mm):.2f} us/pt"
    )

    print("\n== FK ==")
    f = casadi_fk()
    g = casadi_tip_in_plane_mm()
    q = np.deg2rad(r.grid_joints_deg[1300])
    N = 2000
    tmin, _, _ = timeit(lambda: [f(q) for _ in range(N)], repeat=3)
    print(f"casadi_fk single call (Python overhead incl.): {1e6 * tmin / N:.1f} us")
    Qb = np.deg2rad(r.grid_joints_deg).T.copy()
    fm = f.map(Qb.shape[1])
    tmin, _, _ = timeit(lambda: fm(Qb), repeat=5)
    print(f"casadi_fk mapped over {Qb.shape[1]} configs: {1e6 * tmin / Qb.shape[1]:.2f} us/config")
    qs = ca.SX.sym("q", 6)
    Jf = ca.Function("Jtip", [qs], [ca.jacobian(g(qs)[0], qs)])
    tmin, _, _ = timeit(lambda: [Jf(q) for _ in range(N)], repeat=3)
    print(f"casadi tip-in-plane Jacobian (3x6) single call: {1e6 * tmin / N:.1f} us")
    data = model.createData()

    def pin_fk():
        for _ in range(N):
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)

    tmin, _, _ = timeit(pin_fk, repeat=3)
    print(f"pinocchio forwardKinematics + updateFramePlacements: {1e6 * tmin / N:.1f} us")


if __name__ == "__main__":
    main()
