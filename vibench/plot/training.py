"""``vibench plot curves``: training and validation curves from each run's ``metrics.csv``.

Left panel: losses (training solid, validation dashed); right panel: the validation error the
best epoch is chosen on (the first ``val_*`` column that is not the loss, e.g. ``val_p_median``
of absolute methods). The best epoch (``best.pt``) is marked with a star on both.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vibench.plot import style as st
from vibench.plot.inputs import Run, best_epoch, read_metrics

_UNITS = {"val_p_median": "m", "val_q_median_deg": "deg", "val_dp_median": "m", "val_dq_median_deg": "deg"}


def selection_key(metrics: dict[str, np.ndarray]) -> str | None:
    keys = [k for k in metrics if k.startswith("val_") and k != "val_loss"]
    return keys[0] if keys else None


def curves_figure(runs: list[Run], plot_style: str = "default") -> Any:
    data = [(run, read_metrics(run)) for run in runs]
    labels = _labels(runs)
    styles = st.distinct_styles(labels)
    fig, axes = st.figure(plot_style, 1, 2, aspect=0.8)
    loss_ax, err_ax = axes[0]
    handles: dict[str, Any] = {}
    err_keys = []
    for (_run, m), label in zip(data, labels, strict=False):
        colour = styles[label].color
        epoch = m["epoch"]
        best = best_epoch(m)
        for key, ls in (("train_loss", "-"), ("val_loss", "--")):
            if key in m and np.isfinite(m[key]).any():
                ok = np.isfinite(m[key])
                (h,) = loss_ax.plot(epoch[ok], m[key][ok], color=colour, ls=ls, marker=".", markersize=3)
                if key == "train_loss" or label not in handles:
                    handles[label] = h
        err_key = selection_key(m)
        if err_key is not None:
            err_keys.append(err_key)
            ok = np.isfinite(m[err_key])
            err_ax.plot(
                epoch[ok], m[err_key][ok], color=colour, ls=styles[label].linestyle, marker=".", markersize=3
            )
        if best is not None:
            row = int(np.flatnonzero(epoch == best)[0])
            for ax, k in ((loss_ax, "val_loss"), (err_ax, err_key)):
                if k and k in m and np.isfinite(m[k][row]):
                    ax.plot(
                        [best],
                        [m[k][row]],
                        marker="*",
                        markersize=9,
                        color=colour,
                        markeredgecolor="black",
                        markeredgewidth=0.5,
                        ls="none",
                        zorder=5,
                    )
    loss_ax.set_xlabel("epoch")
    loss_ax.set_ylabel("loss")
    loss_ax.set_title("loss (— train, - - val.)")
    err_ax.set_xlabel("epoch")
    keys = list(dict.fromkeys(err_keys))
    unit = _UNITS.get(keys[0], "") if len(keys) == 1 else ""
    err_ax.set_title("validation error")
    err_ax.set_ylabel((keys[0] if len(keys) == 1 else "val error") + (f" [{unit}]" if unit else ""))
    for ax in (loss_ax, err_ax):
        ax.grid(True, lw=0.3, alpha=0.5)
        _log_if_spread(ax)
    from matplotlib.lines import Line2D

    star = Line2D([], [], marker="*", color="0.4", markeredgecolor="black", ls="none", markersize=8)
    st.legend(fig, [*handles.values(), star], [*handles, "best epoch"], plot_style)
    return fig


def _log_if_spread(ax: Any) -> None:
    """A log scale when the curves of several runs differ by more than 20x (losses of absolute
    and relative methods in one figure), so none is flattened to the axis."""
    ys = np.concatenate([np.asarray(ln.get_ydata(), float) for ln in ax.lines] or [np.ones(1)])
    ys = ys[np.isfinite(ys)]
    if ys.size and ys.min() > 0 and ys.max() / ys.min() > 20:
        ax.set_yscale("log")


def _labels(runs: list[Run]) -> list[str]:
    labels = [run.label for run in runs]
    if len(set(labels)) == len(labels):
        return labels
    # the same method and seed in several trees: tell them apart by dataset/task
    return [f"{run.label} ({'/'.join(run.group)})" for run in runs]
