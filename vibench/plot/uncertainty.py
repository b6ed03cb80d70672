"""``vibench plot uncertainty``: a bnn run's predicted position uncertainty beside its actual error.

Per test sequence (one row each): the ground-truth path coloured by the predicted sigma, sigma
and the actual error over time, and sigma against error as a scatter with Pearson's r and
Spearman's rho. ``sigma = sqrt(var_x + var_y + var_z)`` (m) from ``<seq>.variance.txt``; the
actual error is the one ``vibench eval`` computes: for apr the position error of each pose
(``med``, no alignment), for rpr the error of each predicted interval (``rel``), both at the
stamps the variances were written for.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from vibench.errors import InputFileError, VibenchError
from vibench.plot import style as st
from vibench.plot.inputs import Run, read_variance

_MATCH_S = 1e-4  # a variance belongs to the error measured within 0.1 ms of its stamp


@dataclass
class SigmaSeries:
    sequence: str
    t: np.ndarray  # seconds since the first matched sample
    sigma: np.ndarray  # m
    error: np.ndarray  # m
    xy: np.ndarray  # (N, 2) ground-truth positions at the samples

    def correlation(self) -> tuple[float, float]:
        from scipy import stats

        if len(self.sigma) < 3 or np.ptp(self.sigma) == 0 or np.ptp(self.error) == 0:
            return float("nan"), float("nan")
        return (
            float(stats.pearsonr(self.sigma, self.error)[0]),
            float(stats.spearmanr(self.sigma, self.error)[0]),
        )


def sigma_series(run: Run) -> list[SigmaSeries]:
    from vibench.evaluation.evaluate import EvalSettings, evaluate

    files = run.prediction_files()
    var_files = {p.name[: -len(".variance.txt")]: p for p in run.predictions.glob("*.variance.txt")}
    if not var_files:
        raise VibenchError(
            f"{run.path}: no predicted variances (predictions/<sequence>.variance.txt): "
            f"'{run.method}' is not a bnn run; `vibench plot uncertainty` needs a run of a method "
            "that predicts its variance (bnn)"
        )
    if not files:
        raise InputFileError(run.predictions, "no predictions (*.tum)")
    metric = "rel" if run.config.get("task") == "rpr" else "med"
    settings = EvalSettings(
        metrics=[metric], sync="interpolate", data_root=run.data_root, on_degenerate="nan"
    )
    out = []
    for res in evaluate([f for f in files if f.stem in var_files], None, settings):
        if res.value.quantity != "position":
            continue
        seq = res.record.get("sequence") or res.record["label"]
        stamps_ns, var = read_variance(var_files[res.record["label"]])
        t_var = stamps_ns / 1e9
        t_err = np.asarray(res.value.timestamps, float)
        idx = np.clip(np.searchsorted(t_err, t_var), 1, max(len(t_err) - 1, 1))
        near = np.where(np.abs(t_err[idx - 1] - t_var) <= np.abs(t_err[idx] - t_var), idx - 1, idx)
        ok = np.abs(t_err[near] - t_var) <= _MATCH_S
        if not ok.any():
            raise InputFileError(
                var_files[res.record["label"]], "no variance stamp matches a scored pose of the prediction"
            )
        k = near[ok]
        est_t = res.association.est.t  # the ground truth was associated pose by pose with these
        ref_idx = np.clip(np.searchsorted(est_t, t_err[k] - 1e-9), 0, len(est_t) - 1)
        out.append(
            SigmaSeries(
                str(seq),
                t_err[k] - t_err[k][0],
                np.sqrt(var[ok].sum(axis=1)),
                np.asarray(res.value.errors)[k],
                res.association.ref.xyz[ref_idx, :2],
            )
        )
    if not out:
        raise VibenchError(f"{run.path}: no prediction has a variance file beside it")
    return out


def uncertainty_figure(run: Run, plot_style: str = "default") -> Any:
    from matplotlib.collections import LineCollection

    series = sigma_series(run)
    fig, axes = st.figure(plot_style, len(series), 3, aspect=0.36 * 3)
    colour = st.method_style(run.method).color
    for row, s in enumerate(series):
        path_ax, time_ax, scatter_ax = axes[row]
        segs = np.stack([s.xy[:-1], s.xy[1:]], axis=1)
        lc = LineCollection(list(segs), cmap="viridis", linewidths=2.0)  # a (2, 2) array per segment
        lc.set_array(0.5 * (s.sigma[:-1] + s.sigma[1:]))
        path_ax.add_collection(lc)
        path_ax.autoscale_view()
        path_ax.set_aspect("equal", adjustable="datalim")
        path_ax.set_xlabel("x [m]")
        path_ax.set_ylabel("y [m]")
        path_ax.set_title(f"{s.sequence}: predicted σ")
        fig.colorbar(lc, ax=path_ax, label="σ [m]", shrink=0.8, format="%.3g")
        time_ax.plot(s.t, s.sigma, color=colour, label="predicted σ")
        time_ax.plot(s.t, s.error, color="black", ls="--", label="actual error")
        time_ax.set_xlabel("time [s]")
        time_ax.set_ylabel("position [m]")
        time_ax.legend(frameon=False)
        time_ax.grid(True, lw=0.3, alpha=0.5)
        r, rho = s.correlation()
        scatter_ax.scatter(s.sigma, s.error, s=6, color=colour, alpha=0.7)
        scatter_ax.set_xlabel("predicted σ [m]")
        scatter_ax.set_ylabel("actual error [m]")
        scatter_ax.set_title(f"r = {r:.2f}, ρ = {rho:.2f}")
        scatter_ax.ticklabel_format(useOffset=False)
        scatter_ax.xaxis.set_major_formatter("{x:.3g}")
        scatter_ax.grid(True, lw=0.3, alpha=0.5)
    fig.suptitle(f"{run.label} ({run.config.get('task', '?')})")
    return fig
