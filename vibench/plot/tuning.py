"""``vibench plot tune``: a study's optimisation history and its parameter importances.

Panel 1, what ``optuna.visualization.plot_optimization_history`` shows and more: the objective
(the validation error of each trial's best epoch) per trial number, complete trials as points,
the best so far as a step line, pruned trials at their last reported (per-epoch) validation
error, failed trials as ticks on the trial axis, and the best trial starred with its parameters.
Panel 2, what ``plot_param_importances`` shows: ``optuna.importance``'s default evaluator as
horizontal bars (:func:`vibench.tune.report.importances`, as ``vibench tune show`` prints them),
or why they cannot be computed yet.

Drawn here with matplotlib rather than by ``optuna.visualization.matplotlib``: that module is
experimental (it warns on every call), its history draws only complete trials (no pruned or
failed ones), and it makes its own figure, so neither the ``paper`` column width nor the atomic
save would apply; ``optuna.visualization`` proper draws with plotly, which vibench does not
need. The study comes from :func:`vibench.tune.report.load`, as ``vibench tune show`` reads it;
this module imports Optuna only through it, inside functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from vibench.errors import VibenchError
from vibench.plot import style as st

#: The error the engine selects epochs on, per output kind (``vibench.engine.error_summary.main_error_key``):
#: the default output of an apr method is absolute, of an rpr method relative.
_OBJECTIVE_OF_TASK = {"apr": ("val_p_median", "m"), "rpr": ("val_dp_median", "m")}

COMPLETE_COLOUR = st.PALETTE[0]
BEST_COLOUR = st.PALETTE[6]
PRUNED_COLOUR = "0.45"
FAILED_COLOUR = "#DC050C"  # a red of the palette
BAR_COLOUR = st.PALETTE[2]


@dataclass
class TuneHistory:
    """What the figure shows, read from a study (plain data: the tests check the figure by it)."""

    study: str
    minimise: bool
    objective: str  # the validation metric, e.g. val_p_median
    unit: str | None
    identity: dict[str, Any]
    complete: list[tuple[int, float]]  # (trial number, value), by trial number
    pruned: list[tuple[int, float | None]]  # (number, last reported value or None)
    failed: list[int]
    unfinished: int  # running or waiting trials, not drawn
    best: tuple[int, float, dict[str, Any]] | None  # (number, value, params)
    importances: dict[str, float] = field(default_factory=dict)
    importances_note: str | None = None

    def running_best(self) -> list[float]:
        """The best value so far after each complete trial (cumulative min, or max)."""
        out: list[float] = []
        for _, v in self.complete:
            out.append(v if not out else (min if self.minimise else max)(out[-1], v))
        return out


def objective_of(identity: dict[str, Any]) -> tuple[str, str | None]:
    """(metric, unit) of the objective: recorded in the study (``objective``, ``unit`` of its
    ``vibench`` attribute) where it is, else the metric the engine selects epochs on for the
    study's task."""
    if identity.get("objective"):
        return str(identity["objective"]), identity.get("unit")
    return _OBJECTIVE_OF_TASK.get(str(identity.get("task")), ("objective", None))


def history(study: Any) -> TuneHistory:
    """The trials of an Optuna study (from :func:`vibench.tune.report.load`)."""
    from vibench.tune.report import importances

    if len(study.directions) != 1:
        raise VibenchError(
            f"study '{study.study_name}' has {len(study.directions)} objectives; "
            "vibench plot tune draws single-objective studies (vibench tune's)"
        )
    identity = study.user_attrs.get("vibench") or {}
    complete, pruned, failed, unfinished = [], [], [], 0
    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        state = t.state.name
        if state == "COMPLETE":
            complete.append((t.number, float(t.value)))
        elif state == "PRUNED":
            steps = sorted(t.intermediate_values)
            last = t.intermediate_values[steps[-1]] if steps else None
            pruned.append((t.number, float(last) if last is not None and math.isfinite(last) else None))
        elif state == "FAIL":
            failed.append(t.number)
        else:
            unfinished += 1
    minimise = study.direction.name != "MAXIMIZE"  # vibench tune's studies minimise
    best = study.best_trial if complete else None
    imp, why = importances(study)
    objective, unit = objective_of(identity)
    return TuneHistory(
        study.study_name,
        minimise,
        objective,
        unit,
        identity,
        complete,
        pruned,
        failed,
        unfinished,
        None if best is None else (best.number, float(best.value), dict(best.params)),
        imp,
        why,
    )


def best_text(h: TuneHistory, width: int) -> str:
    """``best: trial 1, 0.9189 m; gamma = 1.23, alpha = 0.704``: lines of at most ``width``
    characters, broken between parameters."""
    from vibench.tune.space import format_value

    assert h.best is not None
    number, value, params = h.best
    parts = [f"best: trial {number}, {value:.4g}" + (f" {h.unit}" if h.unit else "")]
    parts += [f"{k} = {f'{v:.3g}' if isinstance(v, float) else format_value(v)}" for k, v in params.items()]
    lines = [parts[0]]
    for k, part in enumerate(parts[1:]):
        sep = "; " if k == 0 else ", "
        if len(lines[-1]) + len(sep) + len(part) <= width:
            lines[-1] += sep + part
        else:
            lines[-1] += sep.rstrip()
            lines.append(part)
    return "\n".join(lines)


def _headroom(ax: Any, values: list[float], box: Any) -> None:
    """Y limits that leave the top of the axes free for the text ``box`` (laid out first), so
    the best trial's parameters never hide a point; a log scale where the values span more
    than 20x."""
    ys = [v for v in values if math.isfinite(v)]
    if not ys:
        return
    log = min(ys) > 0 and max(ys) / min(ys) > 20
    if log:
        ax.set_yscale("log")
        ys = [math.log10(v) for v in ys]
    lo, hi = min(ys), max(ys)
    span = (hi - lo) or max(abs(hi) * 0.05, 1e-3)
    fig = ax.figure
    fig.draw_without_rendering()  # the constrained layout: the axes' and the box's real sizes
    box_h = box.get_window_extent().height + 8  # pixels, with a gap
    free = min(0.6, box_h / max(ax.get_window_extent().height, 1.0))
    bottom = lo - 0.08 * span
    top = bottom + (hi - bottom + 0.04 * span) / (1 - free)
    ax.set_ylim(*((10**bottom, 10**top) if log else (bottom, top)))


def tune_figure(h: TuneHistory, plot_style: str = "default") -> Any:
    """History above, importances below (one column, so ``paper`` fits a LaTeX column)."""
    import matplotlib as mpl
    from matplotlib.font_manager import FontProperties
    from matplotlib.lines import Line2D

    n_params = max(len(h.importances), 1)
    fig, axes = st.figure(
        plot_style, 2, 1, aspect=0.42, gridspec_kw={"height_ratios": [3, min(3.0, 1.0 + 0.3 * n_params)]}
    )
    hist_ax, imp_ax = axes[0][0], axes[1][0]
    small = FontProperties(size="small").get_size_in_points()  # the style's font size, smaller
    handles, labels = [], []

    if h.complete:
        xs = [n for n, _ in h.complete]
        ys = [v for _, v in h.complete]
        handles.append(hist_ax.scatter(xs, ys, s=14, color=COMPLETE_COLOUR, zorder=3, label="complete"))
        labels.append(f"complete ({len(xs)})")
        running = h.running_best()
        last = max([xs[-1], *(n for n, _ in h.pruned), *h.failed])
        (line,) = hist_ax.step(
            [*xs, last],
            [*running, running[-1]],
            where="post",
            color=BEST_COLOUR,
            label="best so far",
            zorder=2,
        )
        handles.append(line)
        labels.append("best so far")
    reported = [(n, v) for n, v in h.pruned if v is not None]
    if reported:
        hist_ax.scatter(
            [n for n, _ in reported],
            [v for _, v in reported],
            s=18,
            marker="x",
            color=PRUNED_COLOUR,
            zorder=3,
            label="pruned",
        )
    unreported = [n for n, v in h.pruned if v is None]
    if unreported:  # pruned before any report: on the axis, like failed trials
        hist_ax.plot(
            unreported,
            [0.0] * len(unreported),
            marker="x",
            ls="none",
            color=PRUNED_COLOUR,
            transform=hist_ax.get_xaxis_transform(),
            clip_on=False,
            zorder=4,
            label="pruned (no report)",
        )
    if h.pruned:
        handles.append(Line2D([], [], marker="x", color=PRUNED_COLOUR, ls="none"))
        labels.append(f"pruned ({len(h.pruned)}; last report)")
    if h.failed:
        hist_ax.plot(
            h.failed,
            [0.0] * len(h.failed),
            marker="|",
            markersize=10,
            ls="none",
            color=FAILED_COLOUR,
            transform=hist_ax.get_xaxis_transform(),
            clip_on=False,
            zorder=4,
            label="failed",
        )
        handles.append(Line2D([], [], marker="|", markersize=10, color=FAILED_COLOUR, ls="none"))
        labels.append(f"failed ({len(h.failed)}; on the axis)")
    if h.best is not None:
        number, value, _ = h.best
        (star,) = hist_ax.plot(
            [number],
            [value],
            marker="*",
            markersize=10,
            ls="none",
            color=st.PALETTE[5],
            markeredgecolor="black",
            markeredgewidth=0.5,
            zorder=5,
            label="best trial",
        )
        handles.append(star)
        labels.append("best trial")
        # characters of the box's width: about half an em each, over 90 % of the axes
        width_pt = hist_ax.get_position().width * fig.get_size_inches()[0] * 72
        box = hist_ax.annotate(
            best_text(h, max(24, int(0.9 * width_pt / (0.55 * small)))),
            xy=(number, value),
            xytext=(0.02, 0.97),
            textcoords="axes fraction",
            ha="left",
            va="top",
            fontsize=small,
            arrowprops={"arrowstyle": "->", "lw": 0.6, "color": "0.3"},
            bbox={"boxstyle": "round,pad=0.3", "fc": "white", "ec": "0.7", "lw": 0.5},
        )
    if not (h.complete or reported):
        hist_ax.text(
            0.5,
            0.5,
            "no complete or reported trials yet",
            ha="center",
            va="center",
            transform=hist_ax.transAxes,
            fontsize=small,
        )
    goal = "minimised" if h.minimise else "maximised"
    hist_ax.set_title(f"{h.study}: validation {h.objective}, {goal}")
    hist_ax.set_xlabel("trial")
    hist_ax.set_ylabel(h.objective + (f" [{h.unit}]" if h.unit else ""))
    hist_ax.xaxis.set_major_locator(mpl.ticker.MaxNLocator(integer=True))
    hist_ax.grid(True, lw=0.3, alpha=0.5)

    if h.importances:
        names = list(h.importances)[::-1]  # the most important at the top
        vals = [h.importances[n] for n in names]
        bars = imp_ax.barh(names, vals, color=BAR_COLOUR, height=0.6)
        imp_ax.bar_label(bars, labels=[f"{v:.2f}" for v in vals], padding=2, fontsize=small)
        imp_ax.set_xlim(0, 1.0)
        imp_ax.set_xlabel("importance (optuna.importance; they sum to 1)")
        imp_ax.grid(True, axis="x", lw=0.3, alpha=0.5)
    else:
        imp_ax.set_axis_off()
        imp_ax.text(
            0.5,
            0.5,
            f"parameter importances: {h.importances_note}",
            ha="center",
            va="center",
            transform=imp_ax.transAxes,
            fontsize=small,
        )
    imp_ax.set_title("parameter importances")
    st.legend(fig, handles, labels, plot_style)
    if h.best is not None:
        _headroom(hist_ax, [v for _, v in h.complete] + [v for _, v in reported], box)
    return fig
