"""The public solvers: one graph (:func:`optimize`) and MapNet's sliding windows
(:func:`optimize_windows`)."""

from __future__ import annotations

import numpy as np

from vibench.pgo.constants import (
    SIGMA_ABS_R,
    SIGMA_ABS_T,
    SIGMA_REL_R,
    SIGMA_REL_T,
    PGOResult,
)
from vibench.pgo.problem import Problem, pgo_error, prepare
from vibench.pgo.solver import solve

Array = np.ndarray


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
    pr = prepare(
        abs_p,
        abs_q,
        rel_pairs,
        rel_dp,
        rel_dq,
        sigma_abs_t,
        sigma_abs_r,
        sigma_rel_t,
        sigma_rel_r,
        unary_mask,
        init_p,
        init_q,
    )
    if len(pr.u_idx) == 0:
        pr.fixed[0] = True
    return solve(pr, max_iter, tol, ftol)


def sliding_windows(n: int, window: int, stride: int = 1) -> tuple[Array, Array]:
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
    pr = prepare(
        abs_p,
        abs_q,
        rel_pairs,
        rel_dp,
        rel_dq,
        sigma_abs_t,
        sigma_abs_r,
        sigma_rel_t,
        sigma_rel_r,
        unary_mask,
        init_p,
        init_q,
    )
    n = pr.n
    if int(window) != window or window < 2:
        raise pgo_error(f"window must be an integer >= 2, got {window}")
    if int(stride) != stride or not 1 <= stride <= window:
        raise pgo_error(f"stride must be an integer in 1..window ({window}), got {stride}")
    w = min(int(window), n)
    stride = min(int(stride), w)
    _, start = sliding_windows(n, w, stride)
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
    sp = Problem(
        n=nw * w,
        p0=pr.p0[orig],
        q0=pr.q0[orig],
        u_idx=su_nodes,
        u_p=pr.u_p[su],
        u_qinv=pr.u_qinv[su],
        u_w=pr.u_w[su],
        b_i=base + pr.b_i[fac],
        b_j=base + pr.b_j[fac],
        b_dp=pr.b_dp[fac],
        b_dqinv=pr.b_dqinv[fac],
        b_w=pr.b_w[fac],
        fixed=fixed,
    )
    res = solve(sp, max_iter, tol, ftol, orig, w)
    frames = np.arange(n)
    blk = frames // stride
    node = block_win[blk] * w + frames - starts[block_win[blk]]
    return PGOResult(
        p=res.p[node],
        q=res.q[node],
        cost_initial=res.cost_initial,
        cost_final=res.cost_final,
        iterations=res.iterations,
        converged=res.converged,
    )
