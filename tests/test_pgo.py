"""Pose graph optimisation: optimum vs scipy.optimize.least_squares, truth recovery, denoising,
chain integration, sliding windows vs per-window solves, and the errors on bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from vibench import geometry, pgo
from vibench.errors import VibenchError
from vibench.testing import smooth_trajectory

TIGHT = {"tol": 1e-13, "ftol": 0.0, "max_iter": 100}


def truth(n: int, seed: int = 0):
    tr = smooth_trajectory(n, seed=seed)
    return tr.xyz.copy(), geometry.normalize(tr.q)


def noisy(p, q, rng, sp, sr):
    p2 = p + rng.normal(0, sp, p.shape)
    q2 = (Rotation.from_quat(q) * Rotation.from_rotvec(rng.normal(0, sr, p.shape))).as_quat()
    return p2, q2


def rel(p, q, pairs):
    return geometry.relative(p[pairs[:, 0]], q[pairs[:, 0]], p[pairs[:, 1]], q[pairs[:, 1]])


def chain_pairs(n, extra=()):
    pairs = np.stack([np.arange(n - 1), np.arange(1, n)], 1)
    return np.concatenate([pairs, np.asarray(extra, dtype=int).reshape(-1, 2)]).astype(int)


def small_graph(seed=0, n=6, extra=((0, 2), (4, 1), (1, 5))):
    """Noisy absolute and relative measurements of a smooth trajectory (large-ish noise, so that
    the optimum is a real compromise and nonlinear effects matter)."""
    rng = np.random.default_rng(seed)
    p, q = truth(n, seed)
    pairs = chain_pairs(n, extra)
    ap, aq = noisy(p, q, rng, 0.3, 0.2)
    dp, dq = rel(p, q, pairs)
    dp = dp + rng.normal(0, 0.05, dp.shape)
    dq = (Rotation.from_quat(dq) * Rotation.from_rotvec(rng.normal(0, 0.05, dp.shape))).as_quat()
    return p, q, ap, aq, pairs, dp, dq


def reference_least_squares(ap, aq, pairs, dp, dq, w_abs, w_rel, mask):
    """The same residuals, written independently with scipy Rotation; rotations parametrised by
    rotation vectors relative to the initial estimate (the absolute poses)."""
    n = len(ap)
    r0 = Rotation.from_quat(aq)
    ra_inv = Rotation.from_quat(aq).inv()
    rd_inv = Rotation.from_quat(dq).inv()
    i, j = pairs[:, 0], pairs[:, 1]
    u = np.flatnonzero(mask)

    def unpack(x):
        return x[: 3 * n].reshape(n, 3), r0 * Rotation.from_rotvec(x[3 * n :].reshape(n, 3))

    def fun(x):
        p, r = unpack(x)
        ru = np.concatenate([p[u] - ap[u], (ra_inv[u] * r[u]).as_rotvec()], axis=1)
        t = r[i].inv().apply(p[j] - p[i]) - dp
        rr = (rd_inv * r[i].inv() * r[j]).as_rotvec()
        rb = np.concatenate([t, rr], axis=1)
        return np.concatenate([(ru * w_abs).ravel(), (rb * w_rel).ravel()])

    x0 = np.concatenate([ap.ravel(), np.zeros(3 * n)])
    sol = least_squares(fun, x0, jac="3-point", method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    p, r = unpack(sol.x)
    return p, r.as_quat(), sol.cost, fun(x0) @ fun(x0) / 2


@pytest.mark.parametrize("case", ["chain", "extra-pairs", "per-factor-sigmas", "masked"])
def test_optimum_equals_scipy_least_squares(case):
    n = 6
    extra = () if case == "chain" else ((0, 2), (4, 1), (1, 5))
    _, _, ap, aq, pairs, dp, dq = small_graph(seed=3, n=n, extra=extra)
    kw = {"sigma_abs_t": 0.5, "sigma_abs_r": 0.1, "sigma_rel_t": 0.05, "sigma_rel_r": 0.03}
    mask = np.ones(n, dtype=bool)
    if case == "per-factor-sigmas":
        rng = np.random.default_rng(1)
        kw = {
            "sigma_abs_t": rng.uniform(0.2, 1.0, n),
            "sigma_abs_r": rng.uniform(0.05, 0.2, (n, 3)),
            "sigma_rel_t": rng.uniform(0.02, 0.1, (len(pairs), 3)),
            "sigma_rel_r": rng.uniform(0.01, 0.05, len(pairs)),
        }
    if case == "masked":
        mask[[1, 2, 4]] = False
    res = pgo.optimize(ap, aq, pairs, dp, dq, unary_mask=mask, **kw, **TIGHT)
    assert res.converged

    def w(sig_t, sig_r, k):
        return 1.0 / np.concatenate(
            [
                np.broadcast_to(np.reshape(sig_t, (-1, 1)) if np.ndim(sig_t) == 1 else sig_t, (k, 3)),
                np.broadcast_to(np.reshape(sig_r, (-1, 1)) if np.ndim(sig_r) == 1 else sig_r, (k, 3)),
            ],
            axis=1,
        )

    w_abs = w(kw["sigma_abs_t"], kw["sigma_abs_r"], n)[mask]
    w_rel = w(kw["sigma_rel_t"], kw["sigma_rel_r"], len(pairs))
    ref_p, ref_q, ref_cost, ref_cost0 = reference_least_squares(ap, aq, pairs, dp, dq, w_abs, w_rel, mask)
    assert res.cost_initial == pytest.approx(ref_cost0, rel=1e-12)
    assert res.cost_final < 0.5 * res.cost_initial  # a real compromise, not a no-op
    assert abs(res.cost_final - ref_cost) <= 1e-8 * max(1.0, ref_cost)
    np.testing.assert_allclose(res.p, ref_p, atol=1e-8)
    assert geometry.angle_between(res.q, ref_q).max() < 1e-8


def test_gradient_matches_finite_differences():
    """The assembled ``Jᵀ r`` (with the rotation dependence of the relative translation) equals
    the numerical gradient of the cost on the manifold."""
    _, _, ap, aq, pairs, dp, dq = small_graph(seed=5)
    pr = pgo.problem.prepare(ap, aq, pairs, dp, dq, 0.5, 0.1, 0.05, 0.03, None, None, None)
    x_p, x_q = noisy(ap, aq, np.random.default_rng(2), 0.1, 0.1)
    _, cache = pgo.solver.residuals(pr, x_p, x_q)
    st = pgo.solver.structure(pr, True, 4)
    _, g = pgo.solver.normal_equations(pr, cache, st, True)
    eps = 1e-6
    num = np.zeros(6 * len(ap))
    for k in range(6 * len(ap)):
        node, c = divmod(k, 6)
        costs = []
        for s in (eps, -eps):
            pp, qq = x_p.copy(), x_q.copy()
            if c < 3:
                pp[node, c] += s
            else:
                d = np.zeros(3)
                d[c - 3] = s
                qq[node] = geometry.mul(qq[node], pgo.so3_exp(d))
            costs.append(pgo.solver.residuals(pr, pp, qq)[0])
        num[k] = (costs[0] - costs[1]) / (2 * eps)
    np.testing.assert_allclose(g, num, rtol=1e-6, atol=1e-5)


def test_exact_measurements_return_the_truth():
    n = 12
    p, q = truth(n, seed=2)
    pairs = chain_pairs(n, ((0, 3), (7, 2), (5, 11)))
    dp, dq = rel(p, q, pairs)
    init_p, init_q = noisy(p, q, np.random.default_rng(0), 0.2, 0.2)
    res = pgo.optimize(p, q, pairs, dp, dq, init_p=init_p, init_q=init_q)
    assert res.converged and res.cost_initial > 1.0
    assert res.cost_final < 1e-18
    np.testing.assert_allclose(res.p, p, atol=1e-9)
    assert geometry.angle_between(res.q, q).max() < 1e-9
    # started at the truth: nothing to do
    res0 = pgo.optimize(p, q, pairs, dp, dq)
    assert res0.cost_initial < 1e-20 and res0.iterations <= 1
    np.testing.assert_allclose(res0.p, p, atol=1e-12)


def test_exact_relative_poses_reduce_absolute_error():
    n = 200
    p, q = truth(n, seed=4)
    ap, aq = noisy(p, q, np.random.default_rng(7), 0.3, 0.1)
    dp, dq = rel(p, q, chain_pairs(n))
    res = pgo.optimize(ap, aq, None, dp, dq)
    e_before = np.median(np.linalg.norm(ap - p, axis=1))
    e_after = np.median(np.linalg.norm(res.p - p, axis=1))
    r_before = np.median(geometry.angle_between(aq, q))
    r_after = np.median(geometry.angle_between(res.q, q))
    assert e_after < e_before / 2, (e_before, e_after)
    assert r_after < r_before / 2, (r_before, r_after)
    assert res.converged and res.iterations < 15
    win = pgo.optimize_windows(ap, aq, None, dp, dq, window=7)
    assert np.median(np.linalg.norm(win.p - p, axis=1)) < e_before / 1.5


def test_pgo_full_is_the_whole_graph_and_differs_from_the_window():
    """A method's ``pgo: full`` solves the whole trajectory as one graph, ``window`` MapNet's
    7-frame windows: with exact relative poses and noisy absolute ones, the whole graph averages
    all 80 absolutes and a window only 7, so the two must differ, and full must be the better
    (a ``full`` that ran the window fails here)."""
    from vibench.methods.pgo_inference import PGOInference

    n = 80
    p, q = truth(n, seed=5)
    ap, aq = noisy(p, q, np.random.default_rng(2), 0.3, 0.1)
    pairs = chain_pairs(n)
    dp, dq = rel(p, q, pairs)
    outputs = {"p": ap, "q": aq, "rel_dp": dp, "rel_dq": dq, "rel_index": pairs, "node": np.arange(n)}

    def run(mode):
        m = PGOInference()
        m.opts = {**PGOInference.pgo_options, "pgo": mode}
        return m.postprocess(dict(outputs), None)

    full, window = run("full"), run("window")
    sig = {k.removeprefix("pgo_"): v for k, v in PGOInference.pgo_options.items() if "sigma" in k}
    whole = pgo.optimize(ap, aq, pairs, dp, dq, **sig)
    windows = pgo.optimize_windows(ap, aq, pairs, dp, dq, window=7, **sig)
    np.testing.assert_allclose(full["p"], whole.p, atol=1e-9)
    np.testing.assert_allclose(window["p"], windows.p, atol=1e-9)
    assert np.abs(full["p"] - window["p"]).max() > 0.05  # they must differ, by far more than noise
    err_full = np.linalg.norm(full["p"] - p, axis=1).mean()
    err_window = np.linalg.norm(window["p"] - p, axis=1).mean()
    assert err_full < 0.7 * err_window, (err_full, err_window)


def integrate(p0, q0, dp, dq):
    ps, qs = [np.asarray(p0)], [np.asarray(q0)]
    for k in range(len(dp)):
        pn, qn = geometry.compose(ps[-1], qs[-1], dp[k], dq[k])
        ps.append(pn)
        qs.append(qn)
    return np.array(ps), np.array(qs)


@pytest.mark.parametrize("anchor", [0, 4])
def test_relative_factors_and_one_anchor_integrate_the_chain(anchor):
    n = 15
    p, q = truth(n, seed=6)
    rng = np.random.default_rng(3)
    dp, dq = rel(p, q, chain_pairs(n))
    dp, dq = noisy(dp, dq, rng, 0.02, 0.02)  # a consistent chain: any measurements integrate
    ap, aq = noisy(p, q, rng, 0.3, 0.3)
    mask = np.zeros(n, dtype=bool)
    mask[anchor] = True
    res = pgo.optimize(ap, aq, None, dp, dq, unary_mask=mask)
    # chain integrated from the anchor, forwards and backwards
    fp, fq = integrate(ap[anchor], aq[anchor], dp[anchor:], dq[anchor:])
    bp, bq = integrate(
        ap[anchor],
        aq[anchor],
        *geometry.relative(
            dp[:anchor][::-1], dq[:anchor][::-1], np.zeros((anchor, 3)), np.tile([0, 0, 0, 1.0], (anchor, 1))
        ),
    )
    exp_p = np.concatenate([bp[::-1][:-1], fp])
    exp_q = np.concatenate([bq[::-1][:-1], fq])
    assert res.cost_final < 1e-16
    np.testing.assert_allclose(res.p, exp_p, atol=1e-9)
    assert geometry.angle_between(res.q, exp_q).max() < 1e-9


def test_no_unary_factor_holds_the_first_node():
    n = 10
    p, q = truth(n, seed=8)
    dp, dq = rel(p, q, chain_pairs(n))
    ap, aq = noisy(p, q, np.random.default_rng(5), 0.3, 0.3)
    res = pgo.optimize(ap, aq, None, dp, dq, unary_mask=np.zeros(n, dtype=bool))
    ep, eq = integrate(ap[0], aq[0], dp, dq)
    np.testing.assert_allclose(res.p, ep, atol=1e-9)
    assert geometry.angle_between(res.q, eq).max() < 1e-9


def test_sparse_solver_agrees_with_banded(monkeypatch):
    _, _, ap, aq, pairs, dp, dq = small_graph(seed=9, n=30, extra=((0, 29), (3, 20), (25, 2)))
    banded = pgo.optimize(ap, aq, pairs, dp, dq, **TIGHT)
    monkeypatch.setattr(pgo.solver, "MAX_BANDED_GAP", 0)
    monkeypatch.setattr(pgo.solver, "MAX_BANDED_ENTRIES", 0)
    sparse = pgo.optimize(ap, aq, pairs, dp, dq, **TIGHT)
    np.testing.assert_allclose(sparse.p, banded.p, atol=1e-9)
    assert geometry.angle_between(sparse.q, banded.q).max() < 1e-9
    assert sparse.cost_final == pytest.approx(banded.cost_final, rel=1e-10)


@pytest.mark.parametrize("window,stride,extra", [(7, 1, False), (5, 1, True), (6, 3, True), (40, 1, False)])
def test_sliding_window_matches_naive_per_window_solves(window, stride, extra):
    n = 23
    _, _, ap, aq, pairs, dp, dq = small_graph(
        seed=11, n=n, extra=((0, 2), (5, 3), (9, 11), (12, 16), (20, 22)) if extra else ()
    )
    mask = np.ones(n, dtype=bool)
    if extra:
        mask[[3, 4, 10]] = False
    got = pgo.optimize_windows(ap, aq, pairs, dp, dq, window=window, stride=stride, unary_mask=mask, **TIGHT)
    assert got.converged
    w = min(window, n)
    want_p, want_q = np.empty_like(ap), np.empty_like(aq)
    for first in range(0, n, stride):
        frames = np.arange(first, min(first + stride, n))
        s = int(np.clip(first - (w - len(frames)) // 2, 0, n - w))
        if stride == 1 and w % 2 == 1 and w // 2 <= first < n - w // 2:
            assert first - s == w // 2  # away from the ends the frame is the middle pose
        inside = (pairs >= s).all(1) & (pairs < s + w).all(1)
        sub = pgo.optimize(
            ap[s : s + w],
            aq[s : s + w],
            pairs[inside] - s,
            dp[inside],
            dq[inside],
            unary_mask=mask[s : s + w],
            **TIGHT,
        )
        want_p[frames], want_q[frames] = sub.p[frames - s], sub.q[frames - s]
    np.testing.assert_allclose(got.p, want_p, atol=1e-8)
    assert geometry.angle_between(got.q, want_q).max() < 1e-8


def test_sliding_window_without_unary_factors_holds_each_window_start():
    n = 9
    p, q = truth(n, seed=1)
    dp, dq = rel(p, q, chain_pairs(n))
    ap, aq = noisy(p, q, np.random.default_rng(2), 0.2, 0.2)
    res = pgo.optimize_windows(ap, aq, None, dp, dq, window=3, unary_mask=np.zeros(n, bool))
    # frame t (1 <= t <= n-2) is the middle of window t-1..t+1: start t-1 held, one step of chain
    ep, eq = geometry.compose(ap[:-2], aq[:-2], dp[:-1], dq[:-1])
    np.testing.assert_allclose(res.p[1:-1], ep, atol=1e-9)
    assert geometry.angle_between(res.q[1:-1], eq).max() < 1e-9


def _inputs(n=20):
    p, q = truth(n)
    dp, dq = rel(p, q, chain_pairs(n))
    return p, q, dp, dq


def _bad(case):
    p, q, dp, dq = _inputs()
    pairs = None
    kw = {}
    if case == "nan-position":
        p[17, 1] = np.nan
    elif case == "inf-quaternion":
        q[3, 0] = np.inf
    elif case == "one-node":
        p, q, dp, dq = p[:1], q[:1], dp[:0], dq[:0]
    elif case == "mismatched-abs":
        q = q[:-1]
    elif case == "mismatched-rel":
        dp = dp[:-2]
    elif case == "zero-abs-quaternion":
        q[5] = 0.0
    elif case == "zero-rel-quaternion":
        dq[2] = 0.0
    elif case == "nan-rel":
        dp[4, 0] = np.nan
    elif case == "pair-out-of-range":
        pairs = chain_pairs(20, ((3, 20),))
        dp, dq = np.vstack([dp, dp[:1]]), np.vstack([dq, dq[:1]])
    elif case == "negative-pair":
        pairs = chain_pairs(20, ((-1, 2),))
        dp, dq = np.vstack([dp, dp[:1]]), np.vstack([dq, dq[:1]])
    elif case == "self-pair":
        pairs = chain_pairs(20, ((4, 4),))
        dp, dq = np.vstack([dp, dp[:1]]), np.vstack([dq, dq[:1]])
    elif case == "unanchored":
        pairs = chain_pairs(20)[:-1]  # node 19 joined to nothing, and it has no unary factor
        dp, dq = dp[:-1], dq[:-1]
        kw["unary_mask"] = np.arange(20) < 10
    elif case == "bad-sigma":
        kw["sigma_rel_t"] = -1.0
    elif case == "bad-sigma-shape":
        kw["sigma_abs_r"] = np.ones(7)
    elif case == "bad-mask":
        kw["unary_mask"] = np.ones(3, bool)
    elif case == "wrong-shape":
        p = p[:, :2]
    return p, q, pairs, dp, dq, kw


BAD = {
    "nan-position": "PGO: non-finite absolute pose at node 17",
    "inf-quaternion": "PGO: non-finite absolute pose at node 3",
    "one-node": "PGO: need at least two nodes, got 1",
    "mismatched-abs": "PGO: abs_p has 20 poses but abs_q has 19",
    "mismatched-rel": "PGO: 19 relative pairs but rel_dp has 17 rows and rel_dq 19",
    "zero-abs-quaternion": "PGO: zero-norm quaternion in abs_q at node 5",
    "zero-rel-quaternion": "PGO: zero-norm quaternion in rel_dq of pair 2",
    "nan-rel": "PGO: non-finite relative pose of pair 4",
    "pair-out-of-range": "PGO: pair 19 (3, 20) is out of range for 20 nodes",
    "negative-pair": "PGO: pair 19 (-1, 2) is out of range for 20 nodes",
    "self-pair": "PGO: pair 19 joins node 4 to itself",
    "unanchored": "PGO: node 19 ",
    "bad-sigma": "PGO: sigma_rel_t must be positive and finite",
    "bad-sigma-shape": "PGO: sigma_abs_r must be a scalar, (20,) or (20, 3)",
    "bad-mask": "PGO: unary_mask must have shape (20,)",
    "wrong-shape": "PGO: abs_p must have shape (K, 3)",
}


@pytest.mark.parametrize("case", sorted(BAD))
@pytest.mark.parametrize("fn", [pgo.optimize, pgo.optimize_windows])
def test_bad_input_gives_one_line_error(case, fn):
    p, q, pairs, dp, dq, kw = _bad(case)
    with pytest.raises(VibenchError) as info:
        fn(p, q, pairs, dp, dq, **kw)
    msg = str(info.value)
    assert msg.startswith(BAD[case]), msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    "kw,msg",
    [
        ({"window": 1}, "PGO: window must be an integer >= 2"),
        ({"window": 5, "stride": 6}, "PGO: stride must be an integer"),
    ],
)
def test_bad_window_arguments(kw, msg):
    p, q, dp, dq = _inputs()
    with pytest.raises(VibenchError, match=msg):
        pgo.optimize_windows(p, q, None, dp, dq, **kw)


def test_so3_exp_log_round_trip():
    rng = np.random.default_rng(0)
    phi = np.concatenate([rng.normal(0, 1, (50, 3)), rng.normal(0, 1e-9, (5, 3)), np.zeros((1, 3))])
    phi = phi[np.linalg.norm(phi, axis=1) < np.pi - 1e-6]
    np.testing.assert_allclose(pgo.so3_log(pgo.so3_exp(phi)), phi, atol=1e-14)
    np.testing.assert_allclose(pgo.so3_exp(phi), Rotation.from_rotvec(phi).as_quat(), atol=1e-15)
