"""Pose graph optimisation at inference, as a mixin of the methods that predict absolute poses and
relative poses from an independent head (``apr-rpr-pgo``, ``mapnet-pgo``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar, TypedDict

import numpy as np

if TYPE_CHECKING:
    from vibench.trajectory.sequence import Sequence


class _Sigmas(TypedDict):
    """The standard deviations passed on to :func:`vibench.pgo.optimize` (metres, radians)."""

    sigma_abs_t: float
    sigma_abs_r: float
    sigma_rel_t: float
    sigma_rel_r: float


class PGOInference:
    """Mixin: pose graph optimisation of a sequence's absolute predictions with the relative
    predictions of an independent head (``rel_dp``, ``rel_dq`` between frames ``rel_index``).

    Options: ``pgo`` = ``window`` (MapNet's sliding window of ``pgo_window`` frames, the middle
    pose kept), ``full`` (the whole trajectory as one graph) or ``none``; the four ``pgo_sigma_*``
    standard deviations (metres, radians) of :mod:`vibench.pgo`.
    """

    pgo_options: ClassVar[dict[str, Any]] = {
        "pgo": "window",
        "pgo_window": 7,
        "pgo_sigma_abs_t": 1.0,
        "pgo_sigma_abs_r": 0.1,
        "pgo_sigma_rel_t": 0.05,
        "pgo_sigma_rel_r": 0.02,
    }
    #: PGO standard deviations, a decade either side of the defaults
    pgo_space: ClassVar[dict[str, Any]] = {
        "pgo_sigma_abs_t": ("float", 0.1, 10.0, True),
        "pgo_sigma_abs_r": ("float", 0.01, 1.0, True),
        "pgo_sigma_rel_t": ("float", 0.005, 0.5, True),
        "pgo_sigma_rel_r": ("float", 0.002, 0.2, True),
    }
    opts: dict[str, Any]

    def check_pgo(self) -> None:
        if self.opts["pgo"] not in ("window", "full", "none"):
            from vibench.errors import UnknownNameError

            raise UnknownNameError("option pgo mode", self.opts["pgo"], ("window", "full", "none"))

    def postprocess(self, outputs: dict[str, np.ndarray], sequence: Sequence | None) -> dict[str, np.ndarray]:
        from vibench import pgo

        graph_keys = ("rel_index", "node")  # the relative poses themselves are written too
        if self.opts["pgo"] == "none" or "rel_dp" not in outputs:
            return {k: v for k, v in outputs.items() if k not in graph_keys}
        node = outputs["node"].astype(np.int64)
        pairs = outputs["rel_index"].astype(np.int64)
        keep = pairs[:, 0] != pairs[:, 1]
        a = np.searchsorted(node, pairs[keep, 0])
        b = np.searchsorted(node, pairs[keep, 1])
        ok = (a < len(node)) & (b < len(node))
        ok[ok] &= (node[a[ok]] == pairs[keep][ok, 0]) & (node[b[ok]] == pairs[keep][ok, 1])
        rel_pairs = np.column_stack([a[ok], b[ok]])
        dp = outputs["rel_dp"][keep][ok].astype(np.float64)
        dq = outputs["rel_dq"][keep][ok].astype(np.float64)
        sig: _Sigmas = {
            "sigma_abs_t": float(self.opts["pgo_sigma_abs_t"]),
            "sigma_abs_r": float(self.opts["pgo_sigma_abs_r"]),
            "sigma_rel_t": float(self.opts["pgo_sigma_rel_t"]),
            "sigma_rel_r": float(self.opts["pgo_sigma_rel_r"]),
        }
        p, q = outputs["p"].astype(np.float64), outputs["q"].astype(np.float64)
        if self.opts["pgo"] == "full" or len(p) < 3:
            res = pgo.optimize(p, q, rel_pairs, dp, dq, **sig)
        else:
            res = pgo.optimize_windows(p, q, rel_pairs, dp, dq, window=int(self.opts["pgo_window"]), **sig)
        out = {k: v for k, v in outputs.items() if k not in graph_keys}
        out["p"], out["q"] = res.p, res.q
        return out
