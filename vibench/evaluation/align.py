"""Trajectory alignment: none, origin, se3, sim3, scale, posyaw (optionally from the first N pairs).

All modes estimate ``x -> s R x + t`` mapping estimate positions onto reference positions and apply
it to the whole estimate (positions and orientations), as evo does:

``none``    identity.
``origin``  the first estimate pose is moved onto the first reference pose: ``T = T_ref0 T_est0^-1``
            (evo ``--align_origin``).
``se3``     Umeyama / Horn least squares rigid motion (evo ``-a``).
``sim3``    Umeyama with scale (evo ``-a -s``; monocular estimates).
``scale``   only the Sim(3) scale is applied to the positions (evo ``-s`` without ``-a``).
``posyaw``  4-DoF: translation and a rotation about the gravity (z) axis, closed form (rpg
            ``posyaw``; the usual choice for visual-inertial estimates, whose roll and pitch are
            observable from gravity).

``frames=N`` estimates the transform from the first N matched pairs only (evo ``--n_to_align``,
rpg ``align_num_frames``); it is then applied to all poses.
"""

from __future__ import annotations

import numpy as np

from vibench import geometry
from vibench.errors import UnknownNameError, VibenchError
from vibench.trajectory import Association
from vibench.trajectory.alignment import Alignment as Alignment  # plain data, with trajectories

ALIGN_MODES = ("none", "origin", "se3", "sim3", "scale", "posyaw")


class AlignmentError(VibenchError):
    """The matched poses cannot determine the requested alignment."""


def _identity(mode: str, frames: int | None = None, scale: float = 1.0) -> Alignment:
    return Alignment(mode, np.eye(3), np.zeros(3), scale, frames)


def umeyama(x: np.ndarray, y: np.ndarray, with_scale: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares ``y ~ c R x + t`` for ``(n, 3)`` point sets (Umeyama 1991), as evo computes it.

    Raises :class:`AlignmentError` when the cross-covariance has rank < 2 (static or collinear).
    """
    n = len(x)
    mean_x = x.mean(axis=0)
    mean_y = y.mean(axis=0)
    xc = x - mean_x
    yc = y - mean_y
    sigma_x = float(np.sum(xc * xc)) / n
    cov = (yc.T @ xc) / n
    u, d, vt = np.linalg.svd(cov)
    if np.count_nonzero(d > np.finfo(d.dtype).eps) < 2:
        raise AlignmentError(
            "degenerate alignment: the matched positions are static or collinear "
            f"(singular values {d[0]:.3g}, {d[1]:.3g}, {d[2]:.3g}); use `align` none/origin "
            "or more/different poses"
        )
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0.0:
        s[2, 2] = -1.0
    r = u @ s @ vt
    c = float(np.trace(np.diag(d) @ s)) / sigma_x if with_scale else 1.0
    t = mean_y - c * (r @ mean_x)
    return r, t, c


def posyaw(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form yaw + translation minimising ``sum |y - (Rz(yaw) x + t)|^2``.

    With centred points, the objective is ``trace(Rz M)`` with ``M = sum x_c y_c^T``, which is
    ``cos(yaw)(M00 + M11) + sin(yaw)(M01 - M10) + const``, maximised at
    ``yaw = atan2(M01 - M10, M00 + M11)``.
    """
    mean_x = x.mean(axis=0)
    mean_y = y.mean(axis=0)
    m = (x - mean_x).T @ (y - mean_y)
    a = m[0, 1] - m[1, 0]
    b = m[0, 0] + m[1, 1]
    scale = max(float(np.abs(m).max()), 1e-300)
    if np.hypot(a, b) <= 1e-12 * scale or np.hypot(a, b) < 1e-24:
        raise AlignmentError(
            "degenerate posyaw alignment: the matched positions do not move horizontally, so the "
            "yaw is undetermined; use `align` none/origin"
        )
    r = geometry.rot_z(float(np.arctan2(a, b)))
    return r, mean_y - r @ mean_x


#: The fewest pose pairs an alignment is estimated from (Umeyama and posyaw; origin uses one).
MIN_PAIRS = 3


def check_settings(mode: str | None, frames: int | None) -> None:
    """The one check of the alignment settings (``align``, ``align_frames``), wherever they come
    from: a known mode (None: each metric's own), and at least :data:`MIN_PAIRS` frames."""
    if mode is not None and mode not in ALIGN_MODES:
        raise UnknownNameError("alignment", mode, ALIGN_MODES)
    if frames is not None and (isinstance(frames, bool) or int(frames) != frames or frames < MIN_PAIRS):
        raise VibenchError(
            f"`align_frames={frames}`: an alignment is estimated from at least {MIN_PAIRS} pose pairs"
        )


def estimate(assoc: Association, mode: str, frames: int | None = None) -> Alignment:
    """The alignment of ``mode`` mapping the estimate onto the reference."""
    check_settings(mode, frames)
    if mode == "none":
        return _identity(mode)
    ref, est = assoc.ref, assoc.est
    if mode == "origin":
        r = geometry.to_matrix(ref.q[0]) @ geometry.to_matrix(est.q[0]).T
        return Alignment(mode, r, ref.xyz[0] - r @ est.xyz[0], 1.0, 1)
    n = len(est) if frames is None else min(int(frames), len(est))
    if n < MIN_PAIRS:
        raise AlignmentError(
            f"{mode} alignment needs at least 3 matched pose pairs, got {n}"
            f" between {est.path or 'estimate'} and {ref.path or 'reference'}"
        )
    x, y = est.xyz[:n], ref.xyz[:n]
    used = n if frames is not None else None
    if mode == "posyaw":
        r, t = posyaw(x, y)
        return Alignment(mode, r, t, 1.0, used)
    r, t, c = umeyama(x, y, with_scale=mode in ("sim3", "scale"))
    if mode == "scale":
        return _identity(mode, used, scale=c)
    return Alignment(mode, r, t, c, used)
