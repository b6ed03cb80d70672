"""A small, realistic example for trying the evaluator on a fresh machine (no datasets needed).

``write_example(folder)`` writes ground truth for two sequences (200 Hz, EuRoC-like motion, as
EuRoC ASL csv) and, per sequence, the 20 Hz estimates of three "methods" with three seeds each:
an absolute-pose regressor (noisy, unbiased), a visual-inertial odometry (drifting), and a
monocular odometry (drifting, wrong scale). The files carry ``# method:``, ``# sequence:`` and
``# seed:`` header lines, so ``vibench eval`` and ``vibench table`` group them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vibench import geometry
from vibench.files.atomic import write_text_atomic
from vibench.trajectory import Trajectory, write_tum

SEQUENCES = {"MH_02": 1403636859.0, "MH_04": 1403638129.0}
METHODS = ("apr", "vio", "mono-vo")


def _rotvec_to_quat(rv: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    axis = np.divide(rv, angle, out=np.zeros_like(rv), where=angle > 0)
    return np.concatenate([axis * np.sin(angle / 2), np.cos(angle / 2)], axis=-1)


def ground_truth(t0: float, seconds: float = 60.0, rate: float = 200.0, seed: int = 0) -> Trajectory:
    rng = np.random.default_rng(seed)
    n = int(seconds * rate)
    s = np.arange(n) / rate
    f = rng.uniform(0.02, 0.08, 3)
    ph = rng.uniform(0, 2 * np.pi, 3)
    xyz = np.stack(
        [
            4 * np.sin(2 * np.pi * f[0] * s + ph[0]),
            3 * np.sin(2 * np.pi * f[1] * s + ph[1]),
            1.0 + 0.5 * np.sin(2 * np.pi * f[2] * s + ph[2]),
        ],
        axis=1,
    )
    yaw = np.unwrap(np.arctan2(np.gradient(xyz[:, 1]), np.gradient(xyz[:, 0])))
    rv = np.stack([0.05 * np.sin(0.3 * s), 0.05 * np.cos(0.2 * s), yaw], axis=1)
    q = geometry.mul(
        _rotvec_to_quat(np.stack([0 * s, 0 * s, yaw], 1)),
        _rotvec_to_quat(np.stack([rv[:, 0], rv[:, 1], 0 * s], 1)),
    )
    t_ns = np.int64(round(t0 * 1e9)) + np.round(s * 1e9).astype(np.int64)
    return Trajectory(t_ns / 1e9, xyz, geometry.canonical(q), t_ns)


def _estimate(gt: Trajectory, method: str, seed: int, sequence: int) -> Trajectory:
    rng = np.random.default_rng([sequence, seed, METHODS.index(method)])
    sub = gt.subset(np.arange(7, len(gt), 10))  # 20 Hz, offset from the gt stamps
    n = len(sub)
    if method == "apr":
        xyz = sub.xyz + rng.normal(0, 0.25 + 0.03 * seed, (n, 3))
        dq = _rotvec_to_quat(rng.normal(0, np.radians(3.0), (n, 3)))
        return sub.with_poses(xyz, geometry.mul(sub.q, dq))
    drift = np.cumsum(rng.normal(0, 0.004 + 0.001 * seed, (n, 3)), axis=0)
    yaw_drift = np.cumsum(rng.normal(0, np.radians(0.02), n))
    dq = _rotvec_to_quat(np.stack([0 * yaw_drift, 0 * yaw_drift, yaw_drift], 1))
    xyz = sub.xyz + drift
    if method == "mono-vo":
        xyz = 0.6 * (xyz - xyz[0])  # arbitrary scale and frame
    return sub.with_poses(xyz, geometry.mul(dq, sub.q))


def write_example(folder: str | Path) -> list[Path]:
    """Write the example into ``folder``/gt and ``folder``/predictions; return the estimates."""
    folder = Path(folder)
    written = []
    for k, (seq, t0) in enumerate(SEQUENCES.items()):
        gt = ground_truth(t0, seed=k)
        assert gt.t_ns is not None  # ground_truth's stamps are exact nanoseconds
        header = (
            "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []"
        )
        rows = [
            f"{ns},{p[0]!r},{p[1]!r},{p[2]!r},{q[3]!r},{q[0]!r},{q[1]!r},{q[2]!r}"
            for ns, p, q in zip(gt.t_ns.tolist(), gt.xyz.tolist(), gt.q.tolist(), strict=False)
        ]
        write_text_atomic(folder / "gt" / f"{seq}.csv", "\n".join([header, *rows]) + "\n")
        for method in METHODS:
            for seed in range(3):
                path = folder / "predictions" / method / f"seed-{seed}" / f"{seq}.tum"
                meta = {
                    "dataset": "example",
                    "sequence": seq,
                    "method": method,
                    "seed": seed,
                    "kind": "absolute" if method == "apr" else "odometry",
                }
                write_tum(path, _estimate(gt, method, seed, k), meta)
                written.append(path)
    return written
