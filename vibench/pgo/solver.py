"""Levenberg-Marquardt on the factor graph: residuals, Jacobians, the (banded or sparse) normal
equations and the damped solve."""

from __future__ import annotations

from typing import TypedDict

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg

from vibench import geometry
from vibench.pgo.constants import (
    MAX_BANDED_ENTRIES,
    MAX_BANDED_GAP,
    TRIL_A,
    TRIL_B,
    PGOResult,
)
from vibench.pgo.problem import Problem, check_gauge, pgo_error
from vibench.pgo.so3 import jr_inv, mm_product, skew, so3_exp, so3_log, tt_product

Array = np.ndarray


class Structure(TypedDict, total=False):
    """What :func:`structure` returns: scatter indices of the normal equations. ``h_idx`` and
    ``shape`` are set for the banded layout, ``rows`` and ``cols`` for the sparse one."""

    g_idx: Array
    fixed_cols: Array
    i_lt_j: Array
    fixed_u: Array
    fixed_i: Array
    fixed_j: Array
    h_idx: Array
    shape: tuple[int, int]
    rows: Array
    cols: Array


def residuals(pr: Problem, p: Array, q: Array) -> tuple[float, dict[str, Array]]:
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


def block_matrix(a11: Array, a12: Array, a21: Array | None, a22: Array) -> Array:
    """Batched 6x6 matrices from 3x3 blocks (``a21 = None``: zero)."""
    out = np.empty((len(a11), 6, 6))
    out[:, :3, :3] = a11
    out[:, :3, 3:] = a12
    out[:, 3:, :3] = 0.0 if a21 is None else a21
    out[:, 3:, 3:] = a22
    return out


def structure(pr: Problem, banded: bool, gap: int) -> Structure:
    """Scatter indices of the normal equations; they depend only on the graph, not the state."""
    six = np.arange(6)
    n = pr.n
    lo = np.minimum(pr.b_i, pr.b_j)
    hi = np.maximum(pr.b_i, pr.b_j)
    st: Structure = {
        "g_idx": np.concatenate(
            [
                (6 * pr.u_idx[:, None] + six).ravel(),
                (6 * pr.b_i[:, None] + six).ravel(),
                (6 * pr.b_j[:, None] + six).ravel(),
            ]
        ),
        "fixed_cols": (6 * np.flatnonzero(pr.fixed)[:, None] + six).ravel(),
        "i_lt_j": pr.b_i < pr.b_j,
        "fixed_u": pr.fixed[pr.u_idx],
        "fixed_i": pr.fixed[pr.b_i],
        "fixed_j": pr.fixed[pr.b_j],
    }
    oa, ob = np.divmod(np.arange(36), 6)
    if banded:
        ncol = 6 * n
        ta, tb = TRIL_A, TRIL_B
        dflat = (ta - tb)[None, :] * ncol + tb[None, :]  # diagonal blocks: ab[a - b, 6 i + b]
        st["h_idx"] = np.concatenate(
            [
                (dflat + 6 * pr.u_idx[:, None]).ravel(),
                (dflat + 6 * pr.b_i[:, None]).ravel(),
                (dflat + 6 * pr.b_j[:, None]).ravel(),
                ((6 * (hi - lo)[:, None] + oa - ob) * ncol + 6 * lo[:, None] + ob).ravel(),
            ]
        )
        st["shape"] = (6 * gap + 6, ncol)
    else:

        def rc(r_nodes: Array, c_nodes: Array) -> tuple[Array, Array]:
            return (6 * r_nodes[:, None] + oa).ravel(), (6 * c_nodes[:, None] + ob).ravel()

        parts = [rc(pr.u_idx, pr.u_idx), rc(pr.b_i, pr.b_i), rc(pr.b_j, pr.b_j), rc(hi, lo), rc(lo, hi)]
        st["rows"] = np.concatenate([x[0] for x in parts] + [st["fixed_cols"]])
        st["cols"] = np.concatenate([x[1] for x in parts] + [st["fixed_cols"]])
    return st


def normal_equations(
    pr: Problem, c: dict[str, Array], st: Structure, banded: bool
) -> tuple[Array | scipy.sparse.csc_matrix, Array]:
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
    ju = uwr[:, :, None] * jr_inv(c["ru"][:, 3:])
    if st["fixed_u"].any():
        ju[st["fixed_u"]] = 0.0
        uwt = np.where(st["fixed_u"][:, None], 0.0, uwt)
    huu = np.zeros((len(ju), 6, 6))
    huu[:, [0, 1, 2], [0, 1, 2]] = uwt**2
    huu[:, 3:, 3:] = tt_product(ju, ju)
    gu = np.concatenate([uwt * ru_w[:, :3], np.einsum("kab,ka->kb", ju, ru_w[:, 3:])], axis=1)
    # binary
    rit = c["rit"]
    jr = jr_inv(c["rb"][:, 3:])
    at = -bwt * rit
    a_s = bwt * skew(c["u"])
    am = -bwr * mm_product(jr, tt_product(c["rot"][pr.b_j], c["rot"][pr.b_i]))  # R_ijᵀ = R_jᵀ R_i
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
    ata = tt_product(at, at)
    ats = tt_product(at, a_s)
    haa = block_matrix(ata, ats, np.swapaxes(ats, 1, 2), tt_product(a_s, a_s) + tt_product(am, am))
    hbb = block_matrix(tt_product(bt, bt), np.zeros((m, 3, 3)), None, tt_product(bj, bj))
    hba = block_matrix(tt_product(bt, at), tt_product(bt, a_s), None, tt_product(bj, am))  # J_jᵀ J_i
    lt = st["i_lt_j"]
    hlo = hba if lt.all() else np.where(lt[:, None, None], hba, np.swapaxes(hba, 1, 2))
    rt, rr = rb_w[:, :3], rb_w[:, 3:]

    def tv(x: Array, v: Array) -> Array:
        return np.einsum("kab,ka->kb", x, v)

    ga = np.concatenate([tv(at, rt), tv(a_s, rt) + tv(am, rr)], axis=1)
    gb = np.concatenate([tv(bt, rt), tv(bj, rr)], axis=1)
    g = np.bincount(
        st["g_idx"], weights=np.concatenate([gu.ravel(), ga.ravel(), gb.ravel()]), minlength=6 * n
    )
    fixed_cols = st["fixed_cols"]
    if banded:
        ta, tb = TRIL_A, TRIL_B
        w = np.concatenate(
            [huu[:, ta, tb].ravel(), haa[:, ta, tb].ravel(), hbb[:, ta, tb].ravel(), hlo.reshape(-1)]
        )
        shape = st["shape"]
        ab = np.bincount(st["h_idx"], weights=w, minlength=shape[0] * shape[1]).reshape(shape)
        ab[0, fixed_cols] += 1.0
        return ab, g
    vals = np.concatenate(
        [
            huu.reshape(-1),
            haa.reshape(-1),
            hbb.reshape(-1),
            hlo.reshape(-1),
            np.swapaxes(hlo, 1, 2).reshape(-1),
            np.ones(len(fixed_cols)),
        ]
    )
    h = scipy.sparse.csc_matrix((vals, (st["rows"], st["cols"])), shape=(6 * n, 6 * n))
    return h, g


def solve_damped(h: Array | scipy.sparse.csc_matrix, g: Array, lam: float, banded: bool) -> Array | None:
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


def solve(
    pr: Problem, max_iter: int, tol: float, ftol: float, orig: Array | None = None, window: int = 0
) -> PGOResult:
    if int(max_iter) != max_iter or max_iter < 0:
        raise pgo_error(f"max_iter must be an integer >= 0, got {max_iter}")
    check_gauge(pr, orig, window)
    gap = int(np.max(np.abs(pr.b_i - pr.b_j))) if len(pr.b_i) else 1
    banded = gap <= MAX_BANDED_GAP or (6 * gap + 6) * 6 * pr.n <= MAX_BANDED_ENTRIES
    p, q = pr.p0.copy(), geometry.normalize(pr.q0)
    cost, cache = residuals(pr, p, q)
    cost0 = cost
    st = structure(pr, banded, gap)
    lam = 1e-8
    iterations = 0
    converged = cost == 0.0
    while not converged and iterations < max_iter:
        iterations += 1
        h, g = normal_equations(pr, cache, st, banded)
        while True:
            x = solve_damped(h, g, lam, banded)
            if x is not None:
                d = x.reshape(pr.n, 6)
                p_new = p + d[:, :3]
                q_new = geometry.normalize(geometry.mul(q, so3_exp(d[:, 3:])))
                cost_new, cache_new = residuals(pr, p_new, q_new)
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
    return PGOResult(
        p=p,
        q=geometry.canonical(q),
        cost_initial=cost0,
        cost_final=cost,
        iterations=iterations,
        converged=converged,
    )
