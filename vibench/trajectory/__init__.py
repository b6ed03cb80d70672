"""Trajectories: the :class:`Trajectory` type (``core``), its file formats (``readers``, ``writer``,
on top of ``text``'s numeric parsing) and association of two trajectories (``sync``) -- evo's
``core/trajectory``, ``tools/file_interface`` and ``core/sync`` in one package.

Everything public is importable from ``vibench.trajectory``.
"""

from vibench.trajectory.core import Trajectory, TrajectoryWarning
from vibench.trajectory.readers import (
    DUPLICATE_POLICIES,
    FORMATS,
    detect_format,
    find_times_file,
    read_euroc,
    read_kitti,
    read_penncosyvio,
    read_trajectory,
    read_tum,
)
from vibench.trajectory.sync import SYNC_MODES, Association, associate, interpolate
from vibench.trajectory.writer import format_tum, write_tum

__all__ = [
    "DUPLICATE_POLICIES",
    "FORMATS",
    "SYNC_MODES",
    "Association",
    "Trajectory",
    "TrajectoryWarning",
    "associate",
    "detect_format",
    "find_times_file",
    "format_tum",
    "interpolate",
    "read_euroc",
    "read_kitti",
    "read_penncosyvio",
    "read_trajectory",
    "read_tum",
    "write_tum",
]
