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

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg

from vibench import geometry
from vibench.errors import VibenchError

Array = np.ndarray

__all__ = ["PGOResult", "optimize", "optimize_windows", "so3_exp", "so3_log", "window_starts"]

# Default standard deviations (metres, radians); see the module docstring.
SIGMA_ABS_T = 1.0
SIGMA_ABS_R = 0.1
SIGMA_REL_T = 0.05
SIGMA_REL_R = 0.02

_SMALL = 1e-6  # angle (rad) below which series expansions are used
_MAX_BANDED_GAP = 16  # banded Cholesky if no pair spans more nodes than this ...
_MAX_BANDED_ENTRIES = 4_000_000  # ... or if the band storage is this small; else sparse LU
_TRIL_A, _TRIL_B = np.tril_indices(6)


@dataclass(frozen=True)
class PGOResult:
    """Optimised poses and solver summary.

    ``p`` (N, 3) and ``q`` (N, 4, xyzw, ``w >= 0``) are the optimised poses; ``cost_initial`` and
    ``cost_final`` are ``0.5 Σ ||r/σ||²`` at the initial estimate and at the result (for
    :func:`optimize_windows`, summed over all windows); ``iterations`` counts linearisations;
    ``converged`` is False when ``max_iter`` was reached first.
    """

    p: Array
    q: Array
    cost_initial: float
    cost_final: float
    iterations: int
    converged: bool


# ----------------------------------------------------------------------------- SO(3) helpers


def so3_exp(phi: Array) -> Array:
    """Unit quaternions (xyzw) of rotation vectors ``phi`` (..., 3)."""
    phi = np.asarray(phi, dtype=float)
    theta = np.linalg.norm(phi, axis=-1, keepdims=True)
    small = theta < _SMALL
    safe = np.where(small, 1.0, theta)
    k = np.where(small, 0.5 - theta**2 / 48.0, np.sin(0.5 * theta) / safe)
    return np.concatenate([k * phi, np.cos(0.5 * theta)], axis=-1)


def so3_log(q: Array) -> Array:
    """Rotation vectors (..., 3) of unit quaternions (xyzw), angle in ``[0, pi]`` (sign-safe)."""
    q = geometry.canonical(q)
    v = q[..., :3]
    w = q[..., 3:4]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    small = n < _SMALL
    safe_n = np.where(small, 1.0, n)
    safe_w = np.where(small, w, 1.0)  # w ~ 1 where n is small
    k = np.where(small, 2.0 / safe_w * (1.0 - n**2 / (3.0 * safe_w**2)),
                 2.0 * np.arctan2(n, w) / safe_n)
    return k * v


def _skew(v: Array) -> Array:
    out = np.zeros(v.shape[:-1] + (3, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def _jr_inv(phi: Array) -> Array:
    """Inverse right Jacobian of SO(3): ``Log(Exp(phi) Exp(d)) ≈ phi + J_r^-1(phi) d``."""
    theta = np.linalg.norm(phi, axis=-1)
    small = theta < 1e-4
    t = np.where(small, 1.0, theta)
    c = np.where(small, 1.0 / 12.0 + theta**2 / 720.0,
                 1.0 / t**2 - (1.0 + np.cos(t)) / (2.0 * t * np.sin(t)))
    k = _skew(phi)
    return np.eye(3) + 0.5 * k + c[:, None, None] * _mm(k, k)


# ----------------------------------------------------------------------------- the problem


@dataclass
class _Problem:
    n: int
    p0: Array  # (n, 3) initial positions
    q0: Array  # (n, 4) initial unit quaternions
    u_idx: Array  # (nu,) nodes with a unary factor
    u_p: Array  # (nu, 3)
    u_qinv: Array  # (nu, 4) conj of the measured rotation
    u_w: Array  # (nu, 6) weights 1/σ
    b_i: Array  # (m,)
    b_j: Array  # (m,)
    b_dp: Array  # (m, 3)
    b_dqinv: Array  # (m, 4)
    b_w: Array  # (m, 6)
    fixed: Array  # (n,) bool: nodes held at their initial value


def _fail(message: str) -> VibenchError:
    return VibenchError(f"PGO: {message}")


def _as_array(x: Any, name: str, cols: int) -> Array:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise _fail(f"{name} is not a numeric array ({exc})") from None
    if a.ndim != 2 or a.shape[1] != cols:
        raise _fail(f"{name} must have shape (K, {cols}), got {a.shape}")
    return a


def _check_finite(a: Array, what: str) -> None:
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        raise _fail(f"non-finite {what} {int(np.argmax(bad))}")


def _unit(q: Array, what: str) -> Array:
    norm = np.linalg.norm(q, axis=1)
    bad = norm < 1e-12
    if bad.any():
        raise _fail(f"zero-norm quaternion in {what} {int(np.argmax(bad))}")
    return q / norm[:, None]


def _weights(sigma_t: Any, sigma_r: Any, k: int, name: str) -> Array:
    out = np.empty((k, 6))
    for cols, sigma, label in ((slice(0, 3), sigma_t, "t"), (slice(3, 6), sigma_r, "r")):
        try:
            s = np.asarray(sigma, dtype=float)
        except (TypeError, ValueError):
            raise _fail(f"sigma_{name}_{label} is not numeric") from None
        if s.ndim == 1:
            s = s[:, None]
        if s.ndim > 2 or (s.ndim == 2 and (s.shape[0] != k or s.shape[1] not in (1, 3))):
            raise _fail(f"sigma_{name}_{label} must be a scalar, ({k},) or ({k}, 3); "
                        f"got shape {np.shape(sigma)}")
        if not (np.isfinite(s).all() and (s > 0).all()):
            raise _fail(f"sigma_{name}_{label} must be positive and finite")
        out[:, cols] = 1.0 / s
    return out


def _prepare(abs_p, abs_q, rel_pairs, rel_dp, rel_dq, sigma_abs_t, sigma_abs_r, sigma_rel_t,
             sigma_rel_r, unary_mask, init_p, init_q) -> _Problem:
    p = _as_array(abs_p, "abs_p", 3)
    q = _as_array(abs_q, "abs_q", 4)
    n = len(p)
    if len(q) != n:
        raise _fail(f"abs_p has {n} poses but abs_q has {len(q)}")
    if n < 2:
        raise _fail(f"need at least two nodes, got {n}")
    if unary_mask is None:
        mask = np.ones(n, dtype=bool)
    else:
        mask = np.asarray(unary_mask)
        if mask.shape != (n,):
            raise _fail(f"unary_mask must have shape ({n},), got {mask.shape}")
        mask = mask.astype(bool)
    u_idx = np.flatnonzero(mask)
    need = mask if init_p is not None and init_q is not None else np.ones(n, dtype=bool)
    bad = ~np.isfinite(np.concatenate([p, q], axis=1)).all(axis=1) & need
    if bad.any():
        raise _fail(f"non-finite absolute pose at node {int(np.argmax(bad))}")
    bad = (np.linalg.norm(np.where(np.isfinite(q), q, 1.0), axis=1) < 1e-12) & need
    if bad.any():
        raise _fail(f"zero-norm quaternion in abs_q at node {int(np.argmax(bad))}")
    p0 = p if init_p is None else _as_array(init_p, "init_p", 3)
    q0 = q if init_q is None else _as_array(init_q, "init_q", 4)
    if len(p0) != n or len(q0) != n:
        raise _fail(f"initial estimate has {len(p0)} positions and {len(q0)} rotations "
                    f"for {n} nodes")
    _check_finite(np.concatenate([p0, q0], axis=1), "initial pose at node")
    q0 = _unit(q0, "the initial pose at node")
    uq = _unit(q[u_idx], "abs_q at node")

    if rel_pairs is None:
        pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    else:
        pairs = np.asarray(rel_pairs)
        if pairs.ndim != 2 or pairs.shape[1] != 2 or (pairs.size and not
                                                      np.issubdtype(pairs.dtype, np.integer)):
            raise _fail(f"rel_pairs must be integer pairs of shape (M, 2), got {pairs.shape} "
                        f"{pairs.dtype}")
        pairs = pairs.astype(np.int64)
    m = len(pairs)
    dp = _as_array(rel_dp, "rel_dp", 3) if m or np.size(rel_dp) else np.zeros((0, 3))
    dq = _as_array(rel_dq, "rel_dq", 4) if m or np.size(rel_dq) else np.zeros((0, 4))
    if len(dp) != m or len(dq) != m:
        raise _fail(f"{m} relative pairs but rel_dp has {len(dp)} rows and rel_dq {len(dq)}")
    if m:
        out = (pairs < 0) | (pairs >= n)
        if out.any():
            k = int(np.argmax(out.any(axis=1)))
            raise _fail(f"pair {k} ({pairs[k, 0]}, {pairs[k, 1]}) is out of range for {n} nodes")
        same = pairs[:, 0] == pairs[:, 1]
        if same.any():
            k = int(np.argmax(same))
            raise _fail(f"pair {k} joins node {pairs[k, 0]} to itself")
        _check_finite(np.concatenate([dp, dq], axis=1), "relative pose of pair")
        dq = _unit(dq, "rel_dq of pair")
    return _Problem(
        n=n, p0=p0.copy(), q0=q0, u_idx=u_idx, u_p=p[u_idx].copy(), u_qinv=geometry.conj(uq),
        u_w=_weights(sigma_abs_t, sigma_abs_r, len(u_idx), "abs"),
        b_i=pairs[:, 0].copy(), b_j=pairs[:, 1].copy(), b_dp=dp.copy(),
        b_dqinv=geometry.conj(dq), b_w=_weights(sigma_rel_t, sigma_rel_r, m, "rel"),
        fixed=np.zeros(n, dtype=bool),
    )


def _check_gauge(pr: _Problem, orig: Array | None = None, window: int = 0) -> None:
    """Every connected component needs a unary factor or a fixed node. ``orig`` maps the nodes of
    a batched window problem to frames (for the message)."""
    g = scipy.sparse.coo_matrix((np.ones(len(pr.b_i)), (pr.b_i, pr.b_j)), shape=(pr.n, pr.n))
    ncomp, labels = scipy.sparse.csgraph.connected_components(g, directed=False)
    anchored = np.zeros(ncomp, dtype=bool)
    anchored[labels[pr.u_idx]] = True
    anchored[labels[pr.fixed]] = True
    loose = ~anchored[labels]
    if loose.any():
        k = int(np.argmax(loose))
        if orig is None:
            where, more = f"node {k}", int(loose.sum()) - 1
        else:
            s = int(orig[k - k % window])
            where = f"node {int(orig[k])} (in the window of frames {s}..{s + window - 1})"
            more = len(np.unique(orig[loose])) - 1
        more_txt = f" (and {more} more nodes)" if more else ""
        raise _fail(f"{where}{more_txt} is linked to no absolute pose factor by relative factors: "
                    "the problem is under-determined")


# ----------------------------------------------------------------------------- residuals, solver


def _residuals(pr: _Problem, p: Array, q: Array) -> tuple[float, dict]:
    """Weighted residuals and the cost ``0.5 Σ ||r/σ||²``, with what the Jacobians need."""
    ru = np.empty((len(pr.u_idx), 6))
    ru[:, :3] = p[pr.u_idx] - pr.u_p
    ru[:, 3:] = so3_log(geometry.mul(pr.u_qinv, q[pr.u_idx]))
    rot = geometry.to_matrix(q)
    rit = np.swapaxes(rot[pr.b_i], 1, 2)
    u = np.einsum("kab,kb->ka", rit, p[pr.b_j] - p[pr.b_i])
    qij = geometry.mul(geometry.conj(q[pr.b_i]), q[pr.b_j])
    rb = np.empty((len(pr.b_i), 6))
    rb[:, :3] = u - pr.b_dp
    rb[:, 3:] = so3_log(geometry.mul(pr.b_dqinv, qij))
    ru_w = ru * pr.u_w
    rb_w = rb * pr.b_w
    cost = 0.5 * (float(np.sum(ru_w**2)) + float(np.sum(rb_w**2)))
    return cost, {"ru": ru, "rb": rb, "ru_w": ru_w, "rb_w": rb_w, "rot": rot, "rit": rit, "u": u}


def _tt(x: Array, y: Array) -> Array:
    """Batched ``x_k^T y_k`` of small matrices (a sum of outer products: for 3x3 blocks this is
    several times faster than ``np.matmul``, whose per-matrix overhead dominates)."""
    out = x[:, 0, :, None] * y[:, 0, None, :]
    for a in range(1, x.shape[1]):
        out += x[:, a, :, None] * y[:, a, None, :]
    return out


def _mm(x: Array, y: Array) -> Array:
    """Batched ``x_k y_k`` of small matrices."""
    out = x[:, :, 0, None] * y[:, 0, None, :]
    for a in range(1, x.shape[2]):
        out += x[:, :, a, None] * y[:, a, None, :]
    return out


def _blocks(a11: Array, a12: Array, a21: Array | None, a22: Array) -> Array:
    """Batched 6x6 matrices from 3x3 blocks (``a21 = None``: zero)."""
    out = np.empty((len(a11), 6, 6))
    out[:, :3, :3] = a11
    out[:, :3, 3:] = a12
    out[:, 3:, :3] = 0.0 if a21 is None else a21
    out[:, 3:, 3:] = a22
    return out


def _structure(pr: _Problem, banded: bool, gap: int) -> dict:
    """Scatter indices of the normal equations; they depend only on the graph, not the state."""
    six = np.arange(6)
    n = pr.n
    lo = np.minimum(pr.b_i, pr.b_j)
    hi = np.maximum(pr.b_i, pr.b_j)
    st = {
        "g_idx": np.concatenate([(6 * pr.u_idx[:, None] + six).ravel(),
                                 (6 * pr.b_i[:, None] + six).ravel(),
                                 (6 * pr.b_j[:, None] + six).ravel()]),
        "fixed_cols": (6 * np.flatnonzero(pr.fixed)[:, None] + six).ravel(),
        "i_lt_j": pr.b_i < pr.b_j,
        "fixed_u": pr.fixed[pr.u_idx], "fixed_i": pr.fixed[pr.b_i], "fixed_j": pr.fixed[pr.b_j],
    }
    oa, ob = np.divmod(np.arange(36), 6)
    if banded:
        ncol = 6 * n
        ta, tb = _TRIL_A, _TRIL_B
        dflat = (ta - tb)[None, :] * ncol + tb[None, :]  # diagonal blocks: ab[a - b, 6 i + b]
        st["h_idx"] = np.concatenate([
            (dflat + 6 * pr.u_idx[:, None]).ravel(),
            (dflat + 6 * pr.b_i[:, None]).ravel(),
            (dflat + 6 * pr.b_j[:, None]).ravel(),
            ((6 * (hi - lo)[:, None] + oa - ob) * ncol + 6 * lo[:, None] + ob).ravel(),
        ])
        st["shape"] = (6 * gap + 6, ncol)
    else:
        def rc(r_nodes, c_nodes):
            return (6 * r_nodes[:, None] + oa).ravel(), (6 * c_nodes[:, None] + ob).ravel()

        parts = [rc(pr.u_idx, pr.u_idx), rc(pr.b_i, pr.b_i), rc(pr.b_j, pr.b_j), rc(hi, lo),
                 rc(lo, hi)]
        st["rows"] = np.concatenate([x[0] for x in parts] + [st["fixed_cols"]])
        st["cols"] = np.concatenate([x[1] for x in parts] + [st["fixed_cols"]])
    return st


def _normal_equations(pr: _Problem, c: dict, st: dict, banded: bool):
    """``H = Jᵀ J`` (banded lower storage, or sparse CSC) and ``g = Jᵀ r``, vectorised.

    Weighted Jacobian blocks, 3x3 (rows scaled by ``1/σ``): unary ``[[W_t, 0], [0, W_r Jr⁻¹(r)]]``;
    binary w.r.t. node i ``[[-W_t R_iᵀ, W_t [u]×], [0, -W_r Jr⁻¹(r) R_ijᵀ]]`` with
    ``u = R_iᵀ (p_j - p_i)``, ``R_ij = R_iᵀ R_j``, and w.r.t. node j ``[[W_t R_iᵀ, 0], [0, W_r Jr⁻¹(r)]]``.
    """
    n, m = pr.n, len(pr.b_i)
    uwt, uwr = pr.u_w[:, :3], pr.u_w[:, 3:]
    bwt, bwr = pr.b_w[:, :3, None], pr.b_w[:, 3:, None]
    ru_w, rb_w = c["ru_w"], c["rb_w"]
    # unary
    ju = uwr[:, :, None] * _jr_inv(c["ru"][:, 3:])
    if st["fixed_u"].any():
        ju[st["fixed_u"]] = 0.0
        uwt = np.where(st["fixed_u"][:, None], 0.0, uwt)
    huu = np.zeros((len(ju), 6, 6))
    huu[:, [0, 1, 2], [0, 1, 2]] = uwt**2
    huu[:, 3:, 3:] = _tt(ju, ju)
    gu = np.concatenate([uwt * ru_w[:, :3], np.einsum("kab,ka->kb", ju, ru_w[:, 3:])], axis=1)
    # binary
    rit = c["rit"]
    jr = _jr_inv(c["rb"][:, 3:])
    at = -bwt * rit
    a_s = bwt * _skew(c["u"])
    am = -bwr * _mm(jr, _tt(c["rot"][pr.b_j], c["rot"][pr.b_i]))  # R_ijᵀ = R_jᵀ R_i
    bt = -at
    bj = bwr * jr
    if st["fixed_i"].any():
        fi = st["fixed_i"]
        at[fi] = 0.0
        a_s[fi] = 0.0
        am[fi] = 0.0
    if st["fixed_j"].any():
        fj = st["fixed_j"]
        bt[fj] = 0.0
        bj[fj] = 0.0
    ata = _tt(at, at)
    ats = _tt(at, a_s)
    haa = _blocks(ata, ats, np.swapaxes(ats, 1, 2), _tt(a_s, a_s) + _tt(am, am))
    hbb = _blocks(_tt(bt, bt), np.zeros((m, 3, 3)), None, _tt(bj, bj))
    hba = _blocks(_tt(bt, at), _tt(bt, a_s), None, _tt(bj, am))  # J_jᵀ J_i
    lt = st["i_lt_j"]
    hlo = hba if lt.all() else np.where(lt[:, None, None], hba, np.swapaxes(hba, 1, 2))
    rt, rr = rb_w[:, :3], rb_w[:, 3:]

    def tv(x, v):
        return np.einsum("kab,ka->kb", x, v)

    ga = np.concatenate([tv(at, rt), tv(a_s, rt) + tv(am, rr)], axis=1)
    gb = np.concatenate([tv(bt, rt), tv(bj, rr)], axis=1)
    g = np.bincount(st["g_idx"], weights=np.concatenate([gu.ravel(), ga.ravel(), gb.ravel()]),
                    minlength=6 * n)
    fixed_cols = st["fixed_cols"]
    if banded:
        ta, tb = _TRIL_A, _TRIL_B
        w = np.concatenate([huu[:, ta, tb].ravel(), haa[:, ta, tb].ravel(),
                            hbb[:, ta, tb].ravel(), hlo.reshape(-1)])
        shape = st["shape"]
        ab = np.bincount(st["h_idx"], weights=w, minlength=shape[0] * shape[1]).reshape(shape)
        ab[0, fixed_cols] += 1.0
        return ab, g
    vals = np.concatenate([huu.reshape(-1), haa.reshape(-1), hbb.reshape(-1), hlo.reshape(-1),
                           np.swapaxes(hlo, 1, 2).reshape(-1), np.ones(len(fixed_cols))])
    h = scipy.sparse.csc_matrix((vals, (st["rows"], st["cols"])), shape=(6 * n, 6 * n))
    return h, g


def _solve_damped(h, g: Array, lam: float, banded: bool) -> Array | None:
    if banded:
        ab = h.copy()
        ab[0] += lam * np.maximum(ab[0], 1e-12)
        try:
            return scipy.linalg.solveh_banded(ab, -g, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            return None
    d = h.diagonal()
    hd = h + scipy.sparse.diags(lam * np.maximum(d, 1e-12), format="csc")
    x = scipy.sparse.linalg.spsolve(hd, -g, permc_spec="MMD_AT_PLUS_A")
    return x if np.isfinite(x).all() else None


def _run(pr: _Problem, max_iter: int, tol: float, ftol: float, orig: Array | None = None,
         window: int = 0) -> PGOResult:
    if int(max_iter) != max_iter or max_iter < 0:
        raise _fail(f"max_iter must be an integer >= 0, got {max_iter}")
    _check_gauge(pr, orig, window)
    gap = int(np.max(np.abs(pr.b_i - pr.b_j))) if len(pr.b_i) else 1
    banded = gap <= _MAX_BANDED_GAP or (6 * gap + 6) * 6 * pr.n <= _MAX_BANDED_ENTRIES
    p, q = pr.p0.copy(), geometry.normalize(pr.q0)
    cost, cache = _residuals(pr, p, q)
    cost0 = cost
    st = _structure(pr, banded, gap)
    lam = 1e-8
    iterations = 0
    converged = cost == 0.0
    while not converged and iterations < max_iter:
        iterations += 1
        h, g = _normal_equations(pr, cache, st, banded)
        while True:
            x = _solve_damped(h, g, lam, banded)
            if x is not None:
                d = x.reshape(pr.n, 6)
                p_new = p + d[:, :3]
                q_new = geometry.normalize(geometry.mul(q, so3_exp(d[:, 3:])))
                cost_new, cache_new = _residuals(pr, p_new, q_new)
                if np.isfinite(cost_new) and cost_new <= cost:
                    break
            lam *= 10.0
            if lam > 1e12:  # no descent step: at a (numerical) minimum
                converged = True
                break
        if converged:
            break
        step = float(np.max(np.abs(d)))
        decrease = cost - cost_new
        p, q, cost, cache = p_new, q_new, cost_new, cache_new
        lam = max(lam / 10.0, 1e-12)
        if step <= tol or decrease <= ftol * cost_new or cost == 0.0:
            converged = True
    return PGOResult(p=p, q=geometry.canonical(q), cost_initial=cost0, cost_final=cost,
                     iterations=iterations, converged=converged)


# ----------------------------------------------------------------------------- public API


def optimize(
    abs_p: Array,
    abs_q: Array,
    rel_pairs: Array | None,
    rel_dp: Array,
    rel_dq: Array,
    *,
    sigma_abs_t: float | Array = SIGMA_ABS_T,
    sigma_abs_r: float | Array = SIGMA_ABS_R,
    sigma_rel_t: float | Array = SIGMA_REL_T,
    sigma_rel_r: float | Array = SIGMA_REL_R,
    unary_mask: Array | None = None,
    init_p: Array | None = None,
    init_q: Array | None = None,
    max_iter: int = 50,
    tol: float = 1e-10,
    ftol: float = 1e-14,
) -> PGOResult:
    """Optimise the whole trajectory as one pose graph.

    ``abs_p`` (N, 3), ``abs_q`` (N, 4 xyzw): absolute predictions, the unary factors of the nodes
    where ``unary_mask`` (N,) is true (default all), and the initial estimate unless ``init_p``/
    ``init_q`` are given. ``rel_pairs`` (M, 2) integer node pairs ``(i, j)`` (``None``: consecutive
    ``(k, k+1)``, M = N-1), ``rel_dp`` (M, 3) relative translations in the frame of ``i``,
    ``rel_dq`` (M, 4) relative rotations ``q_i^-1 q_j``. ``sigma_*``: standard deviations (metres,
    radians), scalars or per-factor arrays (see the module docstring). Without unary factors the
    first node stays at its initial value. Raises :class:`VibenchError` on bad input.
    """
    pr = _prepare(abs_p, abs_q, rel_pairs, rel_dp, rel_dq, sigma_abs_t, sigma_abs_r, sigma_rel_t,
                  sigma_rel_r, unary_mask, init_p, init_q)
    if len(pr.u_idx) == 0:
        pr.fixed[0] = True
    return _run(pr, max_iter, tol, ftol)


def window_starts(n: int, window: int, stride: int = 1) -> tuple[Array, Array]:
    """The windows of :func:`optimize_windows`: for each block of ``stride`` consecutive frames
    (block ``k`` = frames ``k*stride ..``), the first frame of the ``window``-frame window centred
    on it (shifted inwards at the ends so that every window is full). Returns ``(block_first,
    start)``; with ``stride = 1`` block ``t`` is frame ``t`` at index ``(window - 1) // 2`` of its
    window, i.e. the middle frame for odd windows."""
    first = np.arange(0, n, stride)
    size = np.minimum(first + stride, n) - first
    start = np.clip(first - (window - size) // 2, 0, n - window)
    return first, start


def optimize_windows(
    abs_p: Array,
    abs_q: Array,
    rel_pairs: Array | None,
    rel_dp: Array,
    rel_dq: Array,
    *,
    window: int = 7,
    stride: int = 1,
    sigma_abs_t: float | Array = SIGMA_ABS_T,
    sigma_abs_r: float | Array = SIGMA_ABS_R,
    sigma_rel_t: float | Array = SIGMA_REL_T,
    sigma_rel_r: float | Array = SIGMA_REL_R,
    unary_mask: Array | None = None,
    init_p: Array | None = None,
    init_q: Array | None = None,
    max_iter: int = 50,
    tol: float = 1e-10,
    ftol: float = 1e-14,
) -> PGOResult:
    """MapNet's sliding-window PGO: each frame's pose is the middle pose of the PGO of the
    ``window`` frames centred on it (T = 7 as in geomapnet's pgo_inference configs).

    Same inputs as :func:`optimize`. A window holds the unary factors of its frames and the pairs
    with both nodes inside it. Near the ends the window is shifted inwards (it stays ``window``
    frames long) and the frame keeps its own pose from it. With ``stride = s`` one window is solved
    per block of ``s`` consecutive frames (``s <= window``), centred on the block, and the block's
    frames are kept. A window without unary factors holds its first frame at its initial value.
    Every window's result equals :func:`optimize` on that window alone; all windows are solved
    together as one block-banded system (disjoint copies), so the cost is linear in the number of
    frames. ``cost_initial``/``cost_final`` are summed over the windows solved.
    """
    pr = _prepare(abs_p, abs_q, rel_pairs, rel_dp, rel_dq, sigma_abs_t, sigma_abs_r, sigma_rel_t,
                  sigma_rel_r, unary_mask, init_p, init_q)
    n = pr.n
    if int(window) != window or window < 2:
        raise _fail(f"window must be an integer >= 2, got {window}")
    if int(stride) != stride or not 1 <= stride <= window:
        raise _fail(f"stride must be an integer in 1..window ({window}), got {stride}")
    w = min(int(window), n)
    stride = min(int(stride), w)
    _, start = window_starts(n, w, stride)
    starts, block_win = np.unique(start, return_inverse=True)
    nw = len(starts)
    local = np.arange(w)
    orig = (starts[:, None] + local).ravel()  # super node -> original node
    # unary factors, copied into every window that holds their node
    u_of = np.full(n, -1)
    u_of[pr.u_idx] = np.arange(len(pr.u_idx))
    su_nodes = np.flatnonzero(u_of[orig] >= 0)
    su = u_of[orig[su_nodes]]
    # binary factors: window s holds pair (lo, hi) iff hi - w + 1 <= s <= lo
    lo = np.minimum(pr.b_i, pr.b_j)
    hi = np.maximum(pr.b_i, pr.b_j)
    a = np.searchsorted(starts, hi - w + 1, side="left")
    b = np.searchsorted(starts, lo, side="right")
    cnt = np.maximum(b - a, 0)
    fac = np.repeat(np.arange(len(lo)), cnt)
    offs = np.arange(len(fac)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    win = np.repeat(a, cnt) + offs
    base = win * w - starts[win]
    has_unary = np.zeros(nw, dtype=bool)
    has_unary[su_nodes // w] = True
    fixed = np.zeros(nw * w, dtype=bool)
    fixed[np.flatnonzero(~has_unary) * w] = True
    sp = _Problem(
        n=nw * w, p0=pr.p0[orig], q0=pr.q0[orig], u_idx=su_nodes, u_p=pr.u_p[su],
        u_qinv=pr.u_qinv[su], u_w=pr.u_w[su], b_i=base + pr.b_i[fac], b_j=base + pr.b_j[fac],
        b_dp=pr.b_dp[fac], b_dqinv=pr.b_dqinv[fac], b_w=pr.b_w[fac], fixed=fixed,
    )
    res = _run(sp, max_iter, tol, ftol, orig, w)
    frames = np.arange(n)
    blk = frames // stride
    node = block_win[blk] * w + frames - starts[block_win[blk]]
    return PGOResult(p=res.p[node], q=res.q[node], cost_initial=res.cost_initial,
                     cost_final=res.cost_final, iterations=res.iterations,
                     converged=res.converged)
