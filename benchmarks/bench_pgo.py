"""Pose graph optimisation: speed of vibench.pgo, and gtsam as the reference on the same graph.

    python benchmarks/bench_pgo.py                 # 10,000-pose chain, window 7
    python benchmarks/bench_pgo.py --poses 2000 --repeats 3

The graph: a smooth 6-DoF trajectory (vibench.testing.smooth_trajectory, 20 Hz), absolute poses
with white noise (0.3 m, 0.05 rad: APR-like) as unary factors on every node, relative poses of
consecutive frames with white noise (1 cm, 0.005 rad: odometry-like) as binary factors; vibench's
default sigmas for both (1 m / 0.1 rad absolute, 5 cm / 0.02 rad relative). Rows:

- whole trajectory: ``vibench.pgo.optimize`` on the chain (target < 1 s);
- sliding window: ``vibench.pgo.optimize_windows`` (MapNet inference, one PGO per frame;
  target < 5 s);
- gtsam: the same chain with PriorFactorPose3 / BetweenFactorPose3 and the same isotropic sigmas
  (Diagonal.Sigmas, rotation first as gtsam orders Pose3's tangent), LevenbergMarquardtOptimizer
  with default parameters (graph building not timed). Target: vibench at most 3x gtsam's time.
  gtsam is a dev-only dependency (``pip install gtsam``); without it the row says unavailable.
- agreement: the largest position / rotation difference between the two optima. gtsam's residuals
  are SE(3) logarithms (translation coupled to rotation), vibench's are [p, Log R] separately, so
  the optima differ slightly, at second order in the noise; the row also evaluates vibench's cost at
  gtsam's optimum (it must not be below vibench's own optimum).

Times are the median of ``--repeats`` runs after one warm-up run, in this process; generation is not
timed. Progress goes to stderr, the Markdown table to stdout.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np

from vibench import geometry, pgo
from vibench.testing import smooth_trajectory

SIGMA = {
    "abs_t": pgo.SIGMA_ABS_T,
    "abs_r": pgo.SIGMA_ABS_R,
    "rel_t": pgo.SIGMA_REL_T,
    "rel_r": pgo.SIGMA_REL_R,
}


def make_graph(n: int, seed: int):
    rng = np.random.default_rng(seed)
    tr = smooth_trajectory(n, seed=seed, scale=30.0)
    p, q = tr.xyz, geometry.normalize(tr.q)

    def rot_noise(qq, s):
        return geometry.normalize(geometry.mul(qq, pgo.so3_exp(rng.normal(0, s, (len(qq), 3)))))

    ap = p + rng.normal(0, 0.3, p.shape)
    aq = rot_noise(q, 0.05)
    dp, dq = geometry.relative(p[:-1], q[:-1], p[1:], q[1:])
    dp = dp + rng.normal(0, 0.01, dp.shape)
    dq = rot_noise(dq, 0.005)
    return p, q, ap, aq, dp, dq


def timed(fn, repeats: int):
    fn()  # warm-up
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def gtsam_solver(ap, aq, dp, dq):
    import gtsam

    def pose(pp, qq):
        return gtsam.Pose3(gtsam.Rot3.Quaternion(qq[3], qq[0], qq[1], qq[2]), gtsam.Point3(*pp))

    graph = gtsam.NonlinearFactorGraph()
    init = gtsam.Values()
    prior = gtsam.noiseModel.Diagonal.Sigmas(np.array([SIGMA["abs_r"]] * 3 + [SIGMA["abs_t"]] * 3))
    between = gtsam.noiseModel.Diagonal.Sigmas(np.array([SIGMA["rel_r"]] * 3 + [SIGMA["rel_t"]] * 3))
    for i in range(len(ap)):
        graph.add(gtsam.PriorFactorPose3(i, pose(ap[i], aq[i]), prior))
        init.insert(i, pose(ap[i], aq[i]))
    for i in range(len(dp)):
        graph.add(gtsam.BetweenFactorPose3(i, i + 1, pose(dp[i], dq[i]), between))

    def solve():
        params = gtsam.LevenbergMarquardtParams()
        opt = gtsam.LevenbergMarquardtOptimizer(graph, init, params)
        values = opt.optimize()
        return values, opt.iterations()

    def to_arrays(values):
        n = len(ap)
        gp = np.array([values.atPose3(i).translation() for i in range(n)])
        gq = np.array([values.atPose3(i).rotation().toQuaternion().coeffs() for i in range(n)])
        return gp, gq  # Eigen coeffs() are x, y, z, w

    from importlib.metadata import version

    return solve, to_arrays, version("gtsam")


def main(argv: list[str] | None = None) -> int:
    ap_ = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap_.add_argument("--poses", type=int, default=10_000)
    ap_.add_argument("--window", type=int, default=7)
    ap_.add_argument("--repeats", type=int, default=5)
    ap_.add_argument("--seed", type=int, default=0)
    args = ap_.parse_args(argv)
    n = args.poses
    p, q, ap, aq, dp, dq = make_graph(n, args.seed)
    kw = {
        "sigma_abs_t": SIGMA["abs_t"],
        "sigma_abs_r": SIGMA["abs_r"],
        "sigma_rel_t": SIGMA["rel_t"],
        "sigma_rel_r": SIGMA["rel_r"],
    }
    rows: list[tuple[str, str, str, str, str, str]] = []

    print(f"whole trajectory, {n} poses ...", file=sys.stderr)
    t_whole, res = timed(lambda: pgo.optimize(ap, aq, None, dp, dq, **kw), args.repeats)
    rows.append(
        (
            f"whole trajectory, {n:,} poses ({res.iterations} iterations)",
            f"{t_whole:.3f} s",
            "",
            "",
            "< 1 s",
            "yes" if t_whole < 1.0 else "NO",
        )
    )
    print(f"sliding window {args.window} ...", file=sys.stderr)
    t_win, wres = timed(
        lambda: pgo.optimize_windows(ap, aq, None, dp, dq, window=args.window, **kw),
        max(1, args.repeats // 2),
    )
    rows.append(
        (
            f"sliding window {args.window}, {n:,} frames ({wres.iterations} iterations)",
            f"{t_win:.3f} s",
            "",
            "",
            "< 5 s",
            "yes" if t_win < 5.0 else "NO",
        )
    )

    def err(pp, qq):
        return (
            np.median(np.linalg.norm(pp - p, axis=1)),
            np.degrees(np.median(geometry.angle_between(qq, q))),
        )

    for name, (pp, qq) in (
        ("input (absolute poses)", (ap, aq)),
        ("whole trajectory", (res.p, res.q)),
        (f"sliding window {args.window}", (wres.p, wres.q)),
    ):
        e_p, e_q = err(pp, qq)
        rows.append((f"median error, {name}", f"{e_p:.4f} m, {e_q:.3f} deg", "", "", "", ""))

    try:
        solve, to_arrays, version = gtsam_solver(ap, aq, dp, dq)
    except ImportError as exc:
        rows.append(("gtsam LevenbergMarquardt, same chain", "", f"unavailable ({exc})", "", "", ""))
    else:
        print("gtsam ...", file=sys.stderr)
        t_g, (values, g_iters) = timed(solve, args.repeats)
        ratio = t_whole / t_g
        rows.append(
            (
                f"gtsam {version} LevenbergMarquardt, same chain ({g_iters} iterations)",
                f"{t_whole:.3f} s",
                f"{t_g:.3f} s",
                f"{ratio:.2f}x",
                "<= 3x gtsam",
                "yes" if ratio <= 3.0 else "NO",
            )
        )
        gp, gq = to_arrays(values)
        dpos = np.abs(gp - res.p).max()
        drot = np.degrees(geometry.angle_between(gq, res.q).max())
        at_g = pgo.optimize(ap, aq, None, dp, dq, init_p=gp, init_q=gq, max_iter=0, **kw)
        ok = at_g.cost_initial >= res.cost_final * (1 - 1e-12) and dpos < 1e-3 and drot < 0.01
        case = (
            "agreement with gtsam: max position diff, max rotation diff; vibench cost at "
            "gtsam's / own optimum"
        )
        rows.append(
            (
                case,
                f"{dpos:.2e} m, {drot:.2e} deg",
                f"{at_g.cost_initial:.6f} / {res.cost_final:.6f}",
                "",
                "< 1 mm, < 0.01 deg, own <= gtsam's",
                "yes" if ok else "NO",
            )
        )

    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    print()
    print("| case | vibench | reference (gtsam) | ratio | target | met? |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
