"""``vibench plot traj`` and ``vibench plot error``: estimates against ground truth.

Both score the estimates with :func:`vibench.evaluation.evaluate.evaluate` -- the association,
alignment and metrics of ``vibench eval`` -- and draw what it computed: the aligned estimate
(as the metric saw it) over the associated reference poses, or the metric's per-pose errors.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vibench.errors import UnknownNameError
from vibench.plot import style as st
from vibench.plot.inputs import estimate_label, expand_estimates

PLANES = ("xy", "xz", "yz", "3d")
_AXIS = {"x": 0, "y": 1, "z": 2}


@dataclass
class Scored:
    """One estimate scored by vibench.evaluation: its record, the associated reference, the
    aligned estimate and the metric's values (one per quantity)."""

    label: str
    sequence: str
    record: dict[str, Any]
    ref: Any  # Trajectory (associated poses)
    est: Any  # Trajectory (aligned)
    values: list[Any]  # MetricValue per quantity


def score(
    paths: Sequence[str | Path],
    gt: str | Path | None,
    metric: str,
    *,
    align: str | None = None,
    sync: str = "nearest",
    max_diff: float = 0.01,
    data_root: str | None = None,
    duplicates: str = "keep",
) -> list[Scored]:
    """Score every estimate with ``metric``; one :class:`Scored` per estimate file."""
    from vibench.evaluation.evaluate import EvalSettings, evaluate

    est = expand_estimates(paths)
    settings = EvalSettings(
        metrics=[metric],
        align=align,
        sync=sync,
        max_diff=max_diff,
        data_root=data_root or est.data_root,
        duplicates=duplicates,
    )
    return scored(evaluate(est.files, gt, settings))


def scored(results: Sequence[Any]) -> list[Scored]:
    """One :class:`Scored` per estimate file of ``vibench.evaluation`` results (the first
    metric's association and alignment), for the figures."""
    by_file: dict[str, list[Any]] = {}
    for res in results:
        by_file.setdefault(res.record["estimate"], []).append(res)
    sequences = {rs[0].record.get("sequence") for rs in by_file.values()}
    out = []
    for rs in by_file.values():
        first = rs[0]
        assoc = first.association  # the estimate in it is already aligned, as the metric saw it
        out.append(
            Scored(
                estimate_label(first.record, len(sequences) > 1),
                str(first.record.get("sequence")),
                first.record,
                assoc.ref,
                assoc.est,
                [r.value for r in rs],
            )
        )
    return out


def _unique_labels(items: list[Scored]) -> None:
    seen: dict[str, int] = {}
    for it in items:
        n = seen.get(it.label, 0)
        seen[it.label] = n + 1
        if n:
            it.label = f"{it.label} ({n + 1})"


def _by_sequence(items: list[Scored]) -> dict[str, list[Scored]]:
    groups: dict[str, list[Scored]] = {}
    for it in items:
        groups.setdefault(it.sequence, []).append(it)
    return groups


def _grid(n: int) -> tuple[int, int]:
    cols = 1 if n == 1 else 2 if n <= 4 else 3
    return -(-n // cols), cols


def _xyz_label(axis: str) -> str:
    return f"{axis} [m]"


def trajectory_figure(items: list[Scored], plane: str = "xy", plot_style: str = "default") -> Any:
    """One panel per sequence: ground truth (black) and each aligned estimate; start (o) and
    end (x) markers."""
    if plane not in PLANES:
        raise UnknownNameError("plane", plane, PLANES)
    _unique_labels(items)
    groups = _by_sequence(items)
    rows, cols = _grid(len(groups))
    fig, axes = st.figure(plot_style, rows, cols, aspect=0.8, projection="3d" if plane == "3d" else None)
    styles = st.distinct_styles([it.label for it in items])
    handles: dict[str, Any] = {}
    for k, (seq, group) in enumerate(groups.items()):
        ax = axes[k // cols][k % cols]
        ref = max((g.ref for g in group), key=len)  # the longest associated reference
        dims = [0, 1, 2] if plane == "3d" else [_AXIS[plane[0]], _AXIS[plane[1]]]
        (h,) = ax.plot(*(ref.xyz[:, d] for d in dims), color=st.GT_COLOUR, lw=1.0, label="ground truth")
        handles.setdefault("ground truth", h)
        for it in group:
            (h,) = ax.plot(*(it.est.xyz[:, d] for d in dims), **styles[it.label].kw(), label=it.label)
            handles.setdefault(it.label, h)
        for points, colour, size in [(ref.xyz, st.GT_COLOUR, 28)] + [
            (it.est.xyz, styles[it.label].color, 18) for it in group
        ]:
            h1 = ax.scatter(
                *(points[0, d] for d in dims),
                marker="o",
                s=size,
                facecolors="none",
                edgecolors=colour,
                zorder=5,
            )
            h2 = ax.scatter(*(points[-1, d] for d in dims), marker="x", s=size, color=colour, zorder=5)
            if colour == st.GT_COLOUR:
                handles.setdefault("start", h1)
                handles.setdefault("end", h2)
        names = "xyz" if plane == "3d" else plane
        ax.set_xlabel(_xyz_label(names[0]))
        ax.set_ylabel(_xyz_label(names[1]))
        if plane == "3d":
            ax.set_zlabel(_xyz_label("z"))
        else:
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, lw=0.3, alpha=0.5)
        mode = group[0].record.get("align")
        ax.set_title(f"{seq} (align {mode})")
    for k in range(len(groups), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    st.legend(fig, list(handles.values()), list(handles), plot_style)
    return fig


def _plane_dims(plane: str) -> tuple[int, int]:
    """The two axes of a plane (``xz``: x and z; KITTI's ground plane)."""
    if plane not in PLANES or plane == "3d":
        raise UnknownNameError("plane", plane, tuple(p for p in PLANES if p != "3d"))
    return _AXIS[plane[0]], _AXIS[plane[1]]


def check_plane(plane: str, along: bool = True) -> None:
    """Refuse a plane the error figure cannot draw (before any scoring)."""
    if along:
        _plane_dims(plane)


def error_figure(
    items: list[Scored], along: bool = False, plot_style: str = "default", plane: str = "xy"
) -> Any:
    """Error over time (one panel per quantity of the metric, every estimate overlaid), or with
    ``along``: the ground-truth path in ``plane`` coloured by each estimate's error there, the
    aligned estimate dashed, one panel per estimate."""
    _unique_labels(items)
    metric = items[0].record["metric"]
    if along:
        return _along_figure(items, metric, plot_style, _plane_dims(plane))
    quantities = [(v.quantity, v.unit) for v in items[0].values]
    fig, axes = st.figure(
        plot_style, len(quantities), 1, aspect=0.62 if len(quantities) == 1 else 0.42, sharex=True
    )
    styles = st.distinct_styles([it.label for it in items])
    handles: dict[str, Any] = {}
    for row, (quantity, unit) in enumerate(quantities):
        ax = axes[row][0]
        for it in items:
            value = next((v for v in it.values if v.quantity == quantity), None)
            if value is None:
                continue
            t = value.timestamps if value.timestamps is not None else np.arange(len(value.errors))
            t0 = it.est.t[0] if len(it.est) else 0.0
            (h,) = ax.plot(np.asarray(t) - t0, value.errors, **styles[it.label].kw(), label=it.label)
            handles.setdefault(it.label, h)
        ax.set_ylabel(f"{metric} {quantity} [{unit}]")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[-1][0].set_xlabel("time since the first pose [s]")
    st.legend(fig, list(handles.values()), list(handles), plot_style)
    return fig


def _along_figure(items: list[Scored], metric: str, plot_style: str, dims: tuple[int, int]) -> Any:
    from matplotlib.collections import LineCollection

    value0 = items[0].values[0]
    rows, cols = _grid(len(items))
    fig, axes = st.figure(plot_style, rows, cols, aspect=0.8)
    errs = [np.asarray(it.values[0].errors, float) for it in items]
    finite = np.concatenate([e[np.isfinite(e)] for e in errs] or [np.zeros(1)])
    vmax = float(finite.max()) if finite.size else 1.0
    norm_max = vmax if vmax > 0 else 1.0
    mappable = None
    for k, (it, err) in enumerate(zip(items, errs, strict=False)):
        ax = axes[k // cols][k % cols]
        ax.plot(it.est.xyz[:, dims[0]], it.est.xyz[:, dims[1]], color="0.55", lw=0.8, ls="--")
        xy = _error_points(it, len(err), dims)
        segs = np.stack([xy[:-1], xy[1:]], axis=1)
        lc = LineCollection(list(segs), cmap="viridis", linewidths=2.0)  # a (2, 2) array per segment
        lc.set_array(0.5 * (err[:-1] + err[1:]) if len(err) > 1 else err)
        lc.set_clim(0.0, norm_max)
        ax.add_collection(lc)
        ax.autoscale_view()
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(_xyz_label("xyz"[dims[0]]))
        ax.set_ylabel(_xyz_label("xyz"[dims[1]]))
        ax.set_title(it.label)
        mappable = lc
    for k in range(len(items), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    if mappable is not None:
        fig.colorbar(mappable, ax=axes.ravel().tolist(), label=f"{metric} {value0.quantity} [{value0.unit}]")
    return fig


def _error_points(it: Scored, n: int, dims: tuple[int, int] = (0, 1)) -> np.ndarray:
    """Reference positions at which the ``n`` errors were measured (relative metrics measure the
    pair (i, j) at pose j); the path stays readable however far the estimate is off."""
    ts = it.values[0].timestamps
    if ts is not None and len(ts) == n:
        idx = np.clip(np.searchsorted(it.est.t, np.asarray(ts)), 0, len(it.ref) - 1)
        return it.ref.xyz[idx][:, list(dims)]
    return it.ref.xyz[-n:][:, list(dims)]
