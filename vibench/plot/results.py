"""``vibench plot box`` and ``vibench plot robustness``: figures of result records.

Records are read as ``vibench table`` reads them (:func:`vibench.results.collect_records`); a
record's value is its statistic ``stat`` (default: the metric's primary one, as in tables).
Runs of one method (seeds) are grouped by the method name without its corruption suffix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vibench.errors import VibenchError
from vibench.plot import style as st
from vibench.plot.inputs import parse_condition

GROUP_FIELDS = ("none", "sequence", "dataset", "task", "split")


def _value(rec: dict[str, Any], stat: str | None) -> float:
    key = stat or rec.get("primary_stat") or "rmse"
    v = rec.get(key)
    return float(v) if isinstance(v, int | float) and math.isfinite(v) else math.nan


def select(
    records: list[dict[str, Any]], metric: str, quantity: str | None
) -> tuple[list[dict[str, Any]], list[tuple[str, str]]]:
    """The records of ``metric`` (and ``quantity``) and the (quantity, unit) pairs, in order."""
    from vibench.results import NotInResultsError

    present = sorted({str(r.get("metric")) for r in records})
    chosen = [r for r in records if r.get("metric") == metric]
    if not chosen:
        raise NotInResultsError("metric", metric, present)
    quantities = list(dict.fromkeys((str(r.get("quantity")), str(r.get("unit") or "")) for r in chosen))
    if quantity is not None:
        quantities = [q for q in quantities if q[0] == quantity]
        if not quantities:
            raise NotInResultsError(
                "quantity",
                quantity,
                [str(r.get("quantity")) for r in chosen],
                scope=f"{metric} records",
                plural="quantities",
            )
        chosen = [r for r in chosen if r.get("quantity") == quantity]
    return chosen, quantities


def load(paths: Sequence[str | Path]) -> list[dict[str, Any]]:
    from vibench.results import collect_records

    return collect_records(paths)


def _method(rec: dict[str, Any]) -> str:
    return st.base_method(str(rec.get("method") or rec.get("label")))


def box_figure(
    records: list[dict[str, Any]],
    metric: str,
    quantity: str | None = None,
    stat: str | None = None,
    by: str = "none",
    plot_style: str = "default",
) -> Any:
    """One box per method (its values over seeds and sequences), one panel per quantity; with
    ``by`` (e.g. ``sequence``) the boxes of each value of that field side by side (rpg style)."""
    if by not in GROUP_FIELDS:
        from vibench.errors import UnknownNameError

        raise UnknownNameError("box grouping", by, GROUP_FIELDS)
    clean = [r for r in records if not r.get("corruption")]
    chosen, quantities = select(clean or records, metric, quantity)
    methods = list(dict.fromkeys(_method(r) for r in chosen))
    groups = list(dict.fromkeys("all" if by == "none" else str(r.get(by)) for r in chosen))
    fig, axes = st.figure(plot_style, len(quantities), 1, aspect=0.6)
    width = 0.8 / len(methods)
    styles = st.distinct_styles(methods)
    handles: dict[str, Any] = {}
    for row, (q, unit) in enumerate(quantities):
        ax = axes[row][0]
        for gi, group in enumerate(groups):
            for mi, method in enumerate(methods):
                vals = [
                    _value(r, stat)
                    for r in chosen
                    if r.get("quantity") == q
                    and _method(r) == method
                    and (by == "none" or str(r.get(by)) == group)
                ]
                vals = [v for v in vals if math.isfinite(v)]
                if not vals:
                    continue
                pos = gi + (mi - (len(methods) - 1) / 2) * width
                colour = styles[method].color
                bp = ax.boxplot(
                    [vals],
                    positions=[pos],
                    widths=width * 0.85,
                    patch_artist=True,
                    showfliers=True,
                    manage_ticks=False,
                    medianprops={"color": "black", "lw": 1.0},
                    flierprops={"marker": ".", "markersize": 3},
                )
                for patch in bp["boxes"]:
                    patch.set_facecolor(colour)
                    patch.set_alpha(0.8)
                handles.setdefault(method, bp["boxes"][0])
                # the runs themselves, so a box of three seeds is not mistaken for many
                jitter = (np.arange(len(vals)) - (len(vals) - 1) / 2) * width * 0.5 / max(len(vals), 1)
                ax.scatter(pos + jitter, vals, s=6, color="black", zorder=4, alpha=0.7)
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(groups if by != "none" else [""])
        if by != "none":
            ax.set_xlabel(by)
        shown = stat or (chosen[0].get("primary_stat") or "rmse")
        ax.set_ylabel(f"{metric.upper()} {shown} [{unit}]")
        ax.set_title(f"{metric.upper()} {q}")
        ax.grid(True, axis="y", lw=0.3, alpha=0.5)
    st.legend(fig, list(handles.values()), list(handles), plot_style)
    return fig


def robustness_figure(
    records: list[dict[str, Any]],
    metric: str,
    quantity: str | None = None,
    stat: str | None = None,
    plot_style: str = "default",
) -> Any:
    """Error against corruption severity per method, one panel per corruption (severity 0: the
    clean records); each point the mean over seeds and sequences, bars the std."""
    chosen, quantities = select(records, metric, quantity)
    q, unit = quantities[0]
    chosen = [r for r in chosen if r.get("quantity") == q]
    conds = [(parse_condition(r.get("corruption")), r) for r in chosen]
    names = list(dict.fromkeys(c.name for c, _ in conds if c.name is not None))
    if not names:
        raise VibenchError(
            f"no {metric} records of corrupted predictions: predict the runs under corruptions "
            "(vibench predict's `corrupt`, NAME:SEVERITY) and score them with vibench eval into "
            "a records file, "
            "or pass run folders that hold predictions/corrupt-*/"
        )
    methods = list(dict.fromkeys(_method(r) for _, r in conds))
    rows, cols = (1, len(names)) if len(names) <= 3 else (-(-len(names) // 3), 3)
    fig, axes = st.figure(plot_style, rows, cols, aspect=0.8 if cols > 1 else 0.6, sharey=True)
    styles = st.distinct_styles(methods)
    handles: dict[str, Any] = {}
    for k, name in enumerate(names):
        ax = axes[k // cols][k % cols]
        for method in methods:
            by_sev: dict[float, list[float]] = {}
            for c, r in conds:
                if _method(r) == method and c.name in (None, name):
                    v = _value(r, stat)
                    if math.isfinite(v):
                        by_sev.setdefault(c.severity, []).append(v)
            if not any(s > 0 for s in by_sev):
                continue
            sev = sorted(by_sev)
            mean = [float(np.mean(by_sev[s])) for s in sev]
            std = [float(np.std(by_sev[s])) for s in sev]
            h = ax.errorbar(
                sev, mean, yerr=std, marker="o", markersize=3, capsize=2, **styles[method].kw(), label=method
            )
            handles.setdefault(method, h)
        ax.set_title(name)
        ax.set_xlabel("severity (0: clean)")
        ax.ticklabel_format(axis="y", useOffset=False)
        if k % cols == 0:
            shown = stat or (chosen[0].get("primary_stat") or "rmse")
            ax.set_ylabel(f"{metric.upper()} {q} {shown} [{unit}]")
        ax.grid(True, lw=0.3, alpha=0.5)
    for k in range(len(names), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    st.legend(fig, list(handles.values()), list(handles), plot_style)
    return fig


def corruption_records(run: Any, metric: str) -> list[dict[str, Any]]:
    """Records of a run's clean and ``predictions/corrupt-*/`` predictions for ``metric``, scored
    by vibench.evaluation as ``vibench predict`` scores them (interpolated association)."""
    from vibench.evaluation.evaluate import EvalSettings, evaluate
    from vibench.plot.inputs import prediction_folders

    out: list[dict[str, Any]] = []
    folders = prediction_folders(run)
    if len(folders) < 2:
        return out
    settings = EvalSettings(
        metrics=[metric], sync="interpolate", data_root=run.data_root, on_degenerate="nan"
    )
    for _cond, folder in folders:
        files = run.prediction_files(folder)
        if files:
            out.extend(r.record for r in evaluate(files, None, settings))
    return out


def records_of(paths: Sequence[str | Path], metric: str) -> list[dict[str, Any]]:
    """Records of record files and folders; run folders (and runs inside folders) with corrupted
    predictions also give the records of those predictions, scored here."""
    from vibench.plot.inputs import find_runs

    records: list[dict[str, Any]] = []
    plain: list[Path] = []
    for raw in paths:
        p = Path(raw)
        runs = find_runs(p) if p.is_dir() else []
        scored = [rec for run in runs for rec in corruption_records(run, metric)]
        if scored:  # the run's own predictions, clean and corrupted, scored alike
            records.extend(scored)
        else:
            plain.append(p)
    if plain:
        records.extend(load(plain))
    if not records:
        raise VibenchError("no result records in " + ", ".join(str(p) for p in paths))
    return records
