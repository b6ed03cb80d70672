"""The :class:`Alignment` of one trajectory onto another: the Sim(3) transform an alignment mode
estimated (:mod:`vibench.evaluation.align` estimates it) and how it moves a trajectory. Plain data
below the contracts: a metric receives it in :class:`vibench.api.AlignedPair`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibench import geometry
from vibench.trajectory.core import Trajectory


@dataclass(frozen=True)
class Alignment:
    mode: str
    rotation: np.ndarray  # 3x3
    translation: np.ndarray  # (3,)
    scale: float
    frames: int | None  # pairs the transform was estimated from (None: all)

    def matrix(self) -> np.ndarray:
        """4x4 Sim(3) matrix ``[[sR, t], [0, 1]]`` (evo's ``alignment_transformation_sim3``)."""
        return geometry.se3_matrix(self.rotation, self.translation, self.scale)

    def apply(self, traj: Trajectory) -> Trajectory:
        if self.mode == "none":
            return traj
        xyz = self.scale * (traj.xyz @ self.rotation.T) + self.translation
        q_align = geometry.from_matrix(self.rotation)
        q = geometry.mul(q_align[None, :], traj.q) if self.mode != "scale" else traj.q
        return traj.with_poses(xyz, q)
