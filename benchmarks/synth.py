"""Deterministic synthetic trajectories for the benchmarks (numpy + scipy only, no vibench).

A *reference* is smooth 3-D motion sampled at 200 Hz: positions are sums of slow sinusoids (a
drone flying in a room a few metres across), orientation is a yaw that wanders plus small roll and
pitch oscillations. Timestamps are integer nanoseconds starting around 1.4e9 s, like EuRoC.

An *estimate* samples the same motion at a subset of the reference stamps (every ``step``-th),
with a few milliseconds of timestamp jitter, expressed in a different world frame (an unknown
rigid transform, which SE(3) alignment removes), plus slow drift and white noise on positions and
orientations -- what a visual-inertial odometry run looks like.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

REF_RATE_HZ = 200
EUROC_START_NS = 1_403_636_579_763_555_584  # MH_01_easy's first ground-truth stamp
_NS = 1_000_000_000


@dataclass
class Poses:
    """Poses at integer-nanosecond stamps: positions ``(N, 3)``, quaternions xyzw ``(N, 4)``."""

    t_ns: np.ndarray
    xyz: np.ndarray
    q: np.ndarray


# ----------------------------------------------------------------------------- motion


def _sinusoids(rng: np.random.Generator, t: np.ndarray, amplitude: float, n_terms: int = 4):
    """Sum of ``n_terms`` sinusoids with periods 10-100 s; returns the signal and its derivative."""
    amps = amplitude * rng.uniform(0.3, 1.0, n_terms) / n_terms
    freqs = rng.uniform(0.01, 0.1, n_terms)
    phases = rng.uniform(0.0, 2.0 * np.pi, n_terms)
    arg = 2.0 * np.pi * freqs[:, None] * t[None, :] + phases[:, None]
    value = np.sum(amps[:, None] * np.sin(arg), axis=0)
    rate = np.sum((amps * 2.0 * np.pi * freqs)[:, None] * np.cos(arg), axis=0)
    return value, rate


def reference_motion(rng: np.random.Generator, n: int, start_ns: int) -> tuple[Poses, np.ndarray]:
    """``n`` smooth poses at 200 Hz from ``start_ns``; also returns the velocities ``(N, 3)``."""
    t_ns = start_ns + np.arange(n, dtype=np.int64) * (_NS // REF_RATE_HZ)
    t = (t_ns - start_ns) / _NS
    axes = [_sinusoids(rng, t, amp) for amp in (4.0, 3.0, 1.0)]
    xyz = np.column_stack([value for value, _ in axes]) + np.array([0.0, 0.0, 1.5])
    vel = np.column_stack([rate for _, rate in axes])
    yaw, _ = _sinusoids(rng, t, np.pi)
    pitch, _ = _sinusoids(rng, t, 0.15)
    roll, _ = _sinusoids(rng, t, 0.15)
    q = Rotation.from_euler("ZYX", np.column_stack((yaw, pitch, roll))).as_quat()
    return Poses(t_ns, xyz, q), vel


# ----------------------------------------------------------------------------- estimate


def _random_walk(rng: np.random.Generator, n: int, final_std: float) -> np.ndarray:
    """``(n, 3)`` random walk whose spread at the end is about ``final_std``."""
    steps = rng.normal(0.0, final_std / np.sqrt(max(n, 1)), (n, 3))
    return np.cumsum(steps, axis=0)


def estimate_of(rng: np.random.Generator, ref: Poses, step: int, offset: int = 0) -> Poses:
    """A drifting, noisy estimate of ``ref`` at every ``step``-th stamp, in another world frame."""
    idx = np.arange(offset, len(ref.t_ns), step)
    n = len(idx)
    spacing_ns = _NS // REF_RATE_HZ
    jitter = rng.integers(-(3 * spacing_ns) // 10, (3 * spacing_ns) // 10 + 1, n)  # +-1.5 ms
    world = Rotation.from_rotvec(rng.normal(0.0, 0.3, 3))  # the estimate's own world frame
    shift = rng.uniform(-2.0, 2.0, 3)
    xyz = ref.xyz[idx] + _random_walk(rng, n, 0.1) + rng.normal(0.0, 0.01, (n, 3))
    rot_noise = Rotation.from_rotvec(
        _random_walk(rng, n, np.radians(1.0)) + rng.normal(0.0, np.radians(0.3), (n, 3))
    )
    rot = world * Rotation.from_quat(ref.q[idx]) * rot_noise
    return Poses(ref.t_ns[idx] + jitter, world.apply(xyz) + shift, rot.as_quat())


# ----------------------------------------------------------------------------- writers


def write_tum(path: Path, poses: Poses) -> None:
    """``t tx ty tz qx qy qz qw`` with exact 9-decimal second stamps."""
    sec, nsec = np.divmod(poses.t_ns, _NS)
    table = np.column_stack((sec, nsec, poses.xyz, poses.q))
    fmt = "%d.%09d " + " ".join(["%.9f"] * 7)
    np.savetxt(path, table, fmt=fmt, header="timestamp tx ty tz qx qy qz qw")


_EUROC_HEADER = (
    "timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
    "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
    "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
    "b_a_RS_S_z [m s^-2]"
)


def write_euroc(path: Path, poses: Poses, vel: np.ndarray) -> None:
    """EuRoC ASL ``state_groundtruth_estimate0/data.csv``: 17 columns, ns stamps, q w-first."""
    n = len(poses.t_ns)
    biases = np.tile([-0.0022, 0.0208, 0.0757, -0.0139, 0.0951, 0.0780], (n, 1))
    q_wxyz = poses.q[:, [3, 0, 1, 2]]
    # Stamps go through float64 in savetxt: exact for 1.4e18 ns only below 2**53, so write them
    # as two integer halves that float64 holds exactly.
    hi, lo = np.divmod(poses.t_ns, _NS)
    table = np.column_stack((hi, lo, poses.xyz, q_wxyz, vel, biases))
    fmt = "%d%09d," + ",".join(["%.6f"] * 16)
    np.savetxt(path, table, fmt=fmt, header=_EUROC_HEADER, comments="#")


# ----------------------------------------------------------------------------- data sets


def long_pair(folder: Path, n_poses: int, seed: int) -> tuple[Path, Path]:
    """A TUM reference and a TUM estimate of ``n_poses`` poses each (200 Hz, jittered stamps)."""
    rng = np.random.default_rng([seed, 0])
    ref, _ = reference_motion(rng, n_poses, EUROC_START_NS)
    est = estimate_of(rng, ref, step=1)
    folder.mkdir(parents=True, exist_ok=True)
    ref_path, est_path = folder / "long_ref.tum", folder / "long_est.tum"
    write_tum(ref_path, ref)
    write_tum(est_path, est)
    return ref_path, est_path


EUROC_REF_POSES = 22_000  # 110 s at 200 Hz, like EuRoC MH_01 (~36k) .. V1_03 (~21k)
EUROC_EST_STEP = 10  # 20 Hz estimates (camera rate)


def euroc_pairs(folder: Path, n_pairs: int, seed: int) -> list[tuple[Path, Path]]:
    """``n_pairs`` (reference, estimate) files; references alternate EuRoC csv and TUM.

    Layout: ``gt/seq_XXX.csv|.txt`` and ``est/seq_XXX.tum``, so ``vibench eval est --gt gt``
    finds each reference by sequence name.
    """
    gt_dir, est_dir = folder / "gt", folder / "est"
    gt_dir.mkdir(parents=True, exist_ok=True)
    est_dir.mkdir(parents=True, exist_ok=True)
    pairs = []
    for k in range(n_pairs):
        rng = np.random.default_rng([seed, 1, k])
        start_ns = EUROC_START_NS + k * 1000 * _NS
        ref, vel = reference_motion(rng, EUROC_REF_POSES, start_ns)
        est = estimate_of(rng, ref, EUROC_EST_STEP, offset=3)
        name = f"seq_{k:03d}"
        if k % 2 == 0:
            ref_path = gt_dir / f"{name}.csv"
            write_euroc(ref_path, ref, vel)
        else:
            ref_path = gt_dir / f"{name}.txt"
            write_tum(ref_path, ref)
        est_path = est_dir / f"{name}.tum"
        write_tum(est_path, est)
        pairs.append((ref_path, est_path))
    return pairs
