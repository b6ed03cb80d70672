"""Pose graph optimisation (PGO) of absolute poses with absolute and relative pose factors.

This is the inference-time fusion of MapNet+PGO and APR_V-RPR_I+PGO: absolute pose predictions
(APR) become unary factors, relative pose predictions (visual or inertial odometry) become binary
factors, and a Levenberg–Marquardt solver finds the poses that best agree with both. numpy/scipy
only (no torch). Conventions as in :mod:`vibench.geometry`: quaternions xyzw, poses body-to-world,
relative pose from a to b in frame a: ``dp = R_a^T (p_b - p_a)``, ``dq = q_a^-1 q_b``.

Graph
    Nodes ``i = 0..N-1`` with states ``(p_i, q_i)``.

    Unary factor of node ``i`` (an absolute prediction ``(p̂_i, q̂_i)``; every node has one unless
    ``unary_mask`` says otherwise), residual in the tangent space::

        r = [p_i - p̂_i,  Log(q̂_i^-1 q_i)]

    Binary factor of a pair ``(i, j)`` (a relative prediction ``(dp̂_ij, dq̂_ij)`` from ``i`` to ``j``
    in the frame of ``i``; default pairs ``(k, k+1)``, any pairs allowed, e.g. all pairs of a window
    as geomapnet's ``PoseGraphFC``)::

        r = [R_i^T (p_j - p_i) - dp̂_ij,  Log(dq̂_ij^-1 q_i^-1 q_j)]

    ``Log`` is the SO(3) logarithm (rotation vector, radians). Improvements over geomapnet's
    ``PoseGraph`` (reference/methods.md §1d): rotation residuals are 3-D rotation vectors, not 4-D
    differences of raw quaternions (which depend on the quaternion sign and are not a metric in
    radians), and the Jacobian of the binary translation residual includes its dependence on the
    rotation of node ``i`` (geomapnet drops that term), so the solver converges to the true optimum.

Information (weights)
    Isotropic per factor type, given as standard deviations ``σ`` in metres and radians; the residual
    is weighted by ``1/σ`` and the cost is ``0.5 Σ ||r / σ||²`` (the same scaling as
    ``scipy.optimize.least_squares``'s ``cost``). Defaults: ``sigma_abs_t = 1.0`` m,
    ``sigma_abs_r = 0.1`` rad (APR errors are metres and degrees), ``sigma_rel_t = 0.05`` m,
    ``sigma_rel_r = 0.02`` rad (frame-to-frame odometry is far more precise). Each σ may instead be
    an array per factor, ``(K,)`` (isotropic) or ``(K, 3)`` (per axis; e.g. the square root of
    predicted variances), with ``K`` the number of unary (masked) nodes or of pairs. geomapnet's
    ``s_abs_trans, s_abs_rot, s_rel_trans, s_rel_rot`` (eval defaults 1, 1, 20, 20) are variances:
    its residual weight is ``1/sqrt(s)``, i.e. ``σ = sqrt(s)`` here (and its rotation residual is a
    quaternion difference, about half the rotation angle, so ``σ_r ≈ 2 sqrt(s)``).

Solver
    Levenberg–Marquardt (Marquardt's diagonal damping; with a good initial estimate every step is
    the Gauss–Newton step) on a 6-D increment per node, ``p ← p + δp``, ``q ← q ⊗ Exp(δθ)``, with
    analytic Jacobians (right Jacobians of SO(3)) built vectorised over all factors. The normal
    equations are assembled with ``numpy.bincount``; graphs whose pairs span few nodes (chains,
    windows) are solved by banded Cholesky (``scipy.linalg.solveh_banded``, linear in ``N``), others
    by sparse LU (``scipy.sparse.linalg.spsolve``). Stops when the largest increment is below ``tol``
    (metres / radians) or the relative cost decrease is below ``ftol``, or after ``max_iter``
    iterations.

Gauge
    Without any unary factor the problem is fixed only up to a rigid motion: the first node is then
    held at its initial value (the relative factors integrate from it). A set of nodes that is
    connected neither to a unary factor nor to that node raises :class:`VibenchError`.

Modes
    :func:`optimize` optimises the whole trajectory as one graph; :func:`optimize_windows` is
    MapNet's inference: one PGO per centred window of ``window`` frames, keeping the middle pose,
    solved as one batched problem (all windows as disjoint copies in one banded system).
"""

from __future__ import annotations

from vibench.pgo.constants import (
    SIGMA_ABS_R,
    SIGMA_ABS_T,
    SIGMA_REL_R,
    SIGMA_REL_T,
    PGOResult,
)
from vibench.pgo.optimize import optimize, optimize_windows, sliding_windows
from vibench.pgo.so3 import so3_exp, so3_log

__all__ = [
    "SIGMA_ABS_R",
    "SIGMA_ABS_T",
    "SIGMA_REL_R",
    "SIGMA_REL_T",
    "PGOResult",
    "optimize",
    "optimize_windows",
    "sliding_windows",
    "so3_exp",
    "so3_log",
]
