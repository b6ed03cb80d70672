"""The factor graph as arrays: inputs checked and converted into unary and binary factors."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg

from vibench import geometry
from vibench.errors import VibenchError

Array = np.ndarray


@dataclass
class Problem:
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


def pgo_error(message: str) -> VibenchError:
    return VibenchError(f"PGO: {message}")


def as_array(x: Any, name: str, cols: int) -> Array:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise pgo_error(f"{name} is not a numeric array ({exc})") from None
    if a.ndim != 2 or a.shape[1] != cols:
        raise pgo_error(f"{name} must have shape (K, {cols}), got {a.shape}")
    return a


def check_finite(a: Array, what: str) -> None:
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        raise pgo_error(f"non-finite {what} {int(np.argmax(bad))}")


def unit_quaternions(q: Array, what: str) -> Array:
    norm = np.linalg.norm(q, axis=1)
    bad = norm < 1e-12
    if bad.any():
        raise pgo_error(f"zero-norm quaternion in {what} {int(np.argmax(bad))}")
    return q / norm[:, None]


def factor_weights(sigma_t: Any, sigma_r: Any, k: int, name: str) -> Array:
    out = np.empty((k, 6))
    for cols, sigma, label in ((slice(0, 3), sigma_t, "t"), (slice(3, 6), sigma_r, "r")):
        try:
            s = np.asarray(sigma, dtype=float)
        except (TypeError, ValueError):
            raise pgo_error(f"sigma_{name}_{label} is not numeric") from None
        if s.ndim == 1:
            s = s[:, None]
        if s.ndim > 2 or (s.ndim == 2 and (s.shape[0] != k or s.shape[1] not in (1, 3))):
            raise pgo_error(
                f"sigma_{name}_{label} must be a scalar, ({k},) or ({k}, 3); got shape {np.shape(sigma)}"
            )
        if not (np.isfinite(s).all() and (s > 0).all()):
            raise pgo_error(f"sigma_{name}_{label} must be positive and finite")
        out[:, cols] = 1.0 / s
    return out


def prepare(
    abs_p: npt.ArrayLike,
    abs_q: npt.ArrayLike,
    rel_pairs: npt.ArrayLike | None,
    rel_dp: npt.ArrayLike,
    rel_dq: npt.ArrayLike,
    sigma_abs_t: npt.ArrayLike,
    sigma_abs_r: npt.ArrayLike,
    sigma_rel_t: npt.ArrayLike,
    sigma_rel_r: npt.ArrayLike,
    unary_mask: npt.ArrayLike | None,
    init_p: npt.ArrayLike | None,
    init_q: npt.ArrayLike | None,
) -> Problem:
    p = as_array(abs_p, "abs_p", 3)
    q = as_array(abs_q, "abs_q", 4)
    n = len(p)
    if len(q) != n:
        raise pgo_error(f"abs_p has {n} poses but abs_q has {len(q)}")
    if n < 2:
        raise pgo_error(f"need at least two nodes, got {n}")
    if unary_mask is None:
        mask = np.ones(n, dtype=bool)
    else:
        mask = np.asarray(unary_mask)
        if mask.shape != (n,):
            raise pgo_error(f"unary_mask must have shape ({n},), got {mask.shape}")
        mask = mask.astype(bool)
    u_idx = np.flatnonzero(mask)
    need = mask if init_p is not None and init_q is not None else np.ones(n, dtype=bool)
    bad = ~np.isfinite(np.concatenate([p, q], axis=1)).all(axis=1) & need
    if bad.any():
        raise pgo_error(f"non-finite absolute pose at node {int(np.argmax(bad))}")
    bad = (np.linalg.norm(np.where(np.isfinite(q), q, 1.0), axis=1) < 1e-12) & need
    if bad.any():
        raise pgo_error(f"zero-norm quaternion in abs_q at node {int(np.argmax(bad))}")
    p0 = p if init_p is None else as_array(init_p, "init_p", 3)
    q0 = q if init_q is None else as_array(init_q, "init_q", 4)
    if len(p0) != n or len(q0) != n:
        raise pgo_error(f"initial estimate has {len(p0)} positions and {len(q0)} rotations for {n} nodes")
    check_finite(np.concatenate([p0, q0], axis=1), "initial pose at node")
    q0 = unit_quaternions(q0, "the initial pose at node")
    uq = unit_quaternions(q[u_idx], "abs_q at node")

    if rel_pairs is None:
        pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    else:
        pairs = np.asarray(rel_pairs)
        if (
            pairs.ndim != 2
            or pairs.shape[1] != 2
            or (pairs.size and not np.issubdtype(pairs.dtype, np.integer))
        ):
            raise pgo_error(
                f"rel_pairs must be integer pairs of shape (M, 2), got {pairs.shape} {pairs.dtype}"
            )
        pairs = pairs.astype(np.int64)
    m = len(pairs)
    dp = as_array(rel_dp, "rel_dp", 3) if m or np.size(rel_dp) else np.zeros((0, 3))
    dq = as_array(rel_dq, "rel_dq", 4) if m or np.size(rel_dq) else np.zeros((0, 4))
    if len(dp) != m or len(dq) != m:
        raise pgo_error(f"{m} relative pairs but rel_dp has {len(dp)} rows and rel_dq {len(dq)}")
    if m:
        out = (pairs < 0) | (pairs >= n)
        if out.any():
            k = int(np.argmax(out.any(axis=1)))
            raise pgo_error(f"pair {k} ({pairs[k, 0]}, {pairs[k, 1]}) is out of range for {n} nodes")
        same = pairs[:, 0] == pairs[:, 1]
        if same.any():
            k = int(np.argmax(same))
            raise pgo_error(f"pair {k} joins node {pairs[k, 0]} to itself")
        check_finite(np.concatenate([dp, dq], axis=1), "relative pose of pair")
        dq = unit_quaternions(dq, "rel_dq of pair")
    return Problem(
        n=n,
        p0=p0.copy(),
        q0=q0,
        u_idx=u_idx,
        u_p=p[u_idx].copy(),
        u_qinv=geometry.conj(uq),
        u_w=factor_weights(sigma_abs_t, sigma_abs_r, len(u_idx), "abs"),
        b_i=pairs[:, 0].copy(),
        b_j=pairs[:, 1].copy(),
        b_dp=dp.copy(),
        b_dqinv=geometry.conj(dq),
        b_w=factor_weights(sigma_rel_t, sigma_rel_r, m, "rel"),
        fixed=np.zeros(n, dtype=bool),
    )


def check_gauge(pr: Problem, orig: Array | None = None, window: int = 0) -> None:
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
        raise pgo_error(
            f"{where}{more_txt} is linked to no absolute pose factor by relative factors: "
            "the problem is under-determined"
        )
