"""``vibench report``: one self-contained HTML page for a runs tree, a bench folder or any folder
of records (``results.json``, ``vibench eval --out``), with the estimates they scored.

The page holds the tables of ``vibench table`` (:func:`vibench.results.pivot`, its cell texts and
best/worst marks, rendered as HTML) with the statistics of ``vibench table --ci 95 --average
--baseline NAME`` where runs of several seeds share a cell: the 95 % t-interval of each cell's
mean, the average over sequences, and per task a paired comparison with the single-modality
baselines in the records (:data:`DEFAULT_BASELINES`, or those asked for). Then trajectory
figures per dataset and sequence (the estimates of the records, aligned as they were scored),
training curves, box plots, robustness, gate and uncertainty figures where the data exist, and
each run's configuration in a ``<details>`` element. Figures are inline SVG; there are no
scripts, style sheets or images to fetch, so the file opens offline and can be mailed as it is. A
figure that cannot be drawn (a missing estimate file, say) is replaced by a one-line note; the
rest of the page is still written.
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError, VibenchError
from vibench.plot import style as st
from vibench.plot.inputs import Run, find_runs
from vibench.plot.page import Page
from vibench.plot.page import escape as _e
from vibench.results.views import metric_higher_is_better

#: Estimates per trajectory figure: the first seed of each method, at most this many methods.
MAX_TRAJECTORIES = 12
#: Level (percent) of the t-intervals, shown where a cell aggregates several runs.
CI_LEVEL = 95.0
#: The single-modality baselines each task's methods are compared with, where their records are.
DEFAULT_BASELINES = {"apr": ("posenet",), "rpr": ("imunet", "flownet")}


def _anchor(*parts: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", "-".join(parts)).strip("-").lower()


# ----------------------------------------------------------------------------- tables


def table_html(table: Any, decimals: int = 3, higher_is_better: bool = False) -> str:
    """A :class:`vibench.results.Table` (methods as rows) as an HTML table, with the cell texts,
    marks and caption of ``vibench table`` (best bold, worst italics; its t-intervals and
    average column when the table has them; † and ‡ on the method labels)."""
    from vibench.results import formats as tables

    single = len(table.quantities) == 1

    def avg(col: str) -> str:
        return ' class="avg"' if col == table.average else ""

    head = "".join(
        f"<th{avg(c)}>{_e(c if single else f'{c} {tables.quantity_header(table, q)}')}</th>"
        for c, q in table.columns
    )
    better = "highest" if higher_is_better else "lowest"
    caption = f"{tables.describe(table)} Bold: best ({better}) per column; italics: worst."
    out = [
        f'<p class="caption">{_e(caption)}</p><table><thead><tr><th>{_e(table.rows)}</th>'
        f"{head}</tr></thead><tbody>"
    ]
    best, worst = tables.table_marks(table, decimals, higher_is_better)
    for row in table.row_labels:
        cells = [f"<th>{_e(tables.method_label(table, row))}</th>"]
        for col, q in table.columns:
            text = tables.cell_text(table.cell(row, col, q), table.aggregate, decimals, table.ci)
            key = (row, col, q)
            cls = "num best" if key in best else "num worst" if key in worst else "num"
            cls += " avg" if col == table.average else ""
            cells.append(f'<td class="{cls}">{_e(text)}</td>')
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def comparison_html(comp: Any, decimals: int = 2) -> str:
    """A :class:`vibench.results.Comparison` as an HTML table, with the caption and cell texts of
    ``vibench table --baseline`` (gain, its interval, "n.s." greyed, exact p, wins, seeds, seeds
    needed)."""
    from vibench.results import comparison as tables

    qs = comp.table.quantities
    head = "".join(
        f"<th>{_e(('' if len(qs) == 1 else f'{q} ') + h)}</th>"
        for q in qs
        for h in tables.comparison_headers(comp)
    )
    out = [
        f'<p class="caption">{_e(tables.comparison_caption(comp))}</p><table><thead><tr>'
        f"<th>method</th>{head}</tr></thead><tbody>"
    ]
    for m in comp.methods:
        cells = [f"<th>{_e(m)}</th>"]
        for q in qs:
            paired = comp.results[(m, q)]
            ns = " ns" if paired.seeds and not paired.significant else ""
            cells += [
                f'<td class="num{ns}">{_e(t)}</td>' for t in tables.comparison_cells(comp, m, q, decimals)
            ]
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


# ----------------------------------------------------------------------------- inputs


def _records(folder: Path) -> list[dict[str, Any]]:
    from vibench import results as tables

    try:
        return tables.collect_records([folder])
    except InputFileError:
        raise
    except VibenchError:
        return []


def _group_key(rec: dict[str, Any]) -> tuple[str, str]:
    return (str(rec.get("dataset") or "-"), str(rec.get("task") or "-"))


def _by(items: Sequence[Any], key: Callable[[Any], Any]) -> dict[Any, list[Any]]:
    out: dict[Any, list[Any]] = {}
    for it in items:
        out.setdefault(key(it), []).append(it)
    return out


def _seed_order(rec: dict[str, Any]) -> Any:
    """A record's seed, -1 without one (it sorts first)."""
    seed = rec.get("seed")
    return seed if seed is not None else -1


def _trajectory_choices(
    records: list[dict[str, Any]],
) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    """(dataset, sequence, reference) -> one clean record per method (its lowest seed) whose
    estimate file exists, so each figure shows every method once."""
    chosen: dict[tuple[str, str, str], dict[str, dict[str, Any]]] = {}
    for rec in records:
        if rec.get("corruption") or not rec.get("estimate") or not rec.get("reference"):
            continue
        key = (str(rec.get("dataset") or "-"), str(rec.get("sequence")), str(rec["reference"]))
        method = str(rec.get("method") or rec.get("label"))
        have = chosen.setdefault(key, {}).get(method)
        if have is None or _seed_order(rec) < _seed_order(have):
            chosen[key][method] = rec
    return {k: list(v.values())[:MAX_TRAJECTORIES] for k, v in chosen.items()}


# ----------------------------------------------------------------------------- the page


def build_report(
    folder: str | Path,
    metrics: Sequence[str] | None = None,
    title: str | None = None,
    baselines: Sequence[str] | None = None,
    paper: bool = False,
    out: Path | None = None,
    any_preset: bool = False,
) -> str:
    """The HTML page of ``folder``; raises :class:`VibenchError` when it holds nothing to show.

    ``baselines``: the methods every task's methods are compared with, where a task has them
    (default: :data:`DEFAULT_BASELINES`); a name no record has is an error. ``paper``: the
    paper's tables and gate analysis first (:mod:`vibench.plot.report_paper`), and with ``out``
    their Markdown and LaTeX beside it; ``any_preset``: runs not trained the paper's way too,
    marked (see :mod:`vibench.results.paper.tables`)."""
    folder = Path(folder)
    if not folder.exists():
        raise InputFileError(folder, "no such folder")
    if not folder.is_dir():
        raise InputFileError(folder, "not a folder (vibench report reads a runs tree or a folder of records)")
    runs = find_runs(folder)
    records = _records(folder)
    if not runs and not records:
        raise VibenchError(
            f"{folder}: no runs (config.json) and no result records "
            "(results.json, written by vibench eval) to report"
        )
    if baselines:
        _check_baselines(records, baselines)
    page = Page(title or f"vibench report: {folder.resolve().name}")
    page.add(f"<p>{len(runs)} run(s), {len(records)} result record(s) under <code>{_e(folder)}</code>.</p>")
    if paper:
        from vibench.plot.report_paper import paper_section

        paper_section(page, records, runs, out, any_preset)
    if records:
        _tables(page, records, metrics, baselines or None)
        _trajectories(page, records)
        _boxes(page, records, metrics)
    if runs:
        _curves(page, runs)
    _robustness(page, records, runs)
    if runs:
        _gates(page, runs)
        _uncertainty(page, runs)
        _configs(page, runs, folder)
    return page.html()


def _metrics_of(records: list[dict[str, Any]], wanted: Sequence[str] | None) -> list[str]:
    present = list(dict.fromkeys(str(r.get("metric")) for r in records))
    if not wanted:
        return present
    missing = [m for m in wanted if m not in present]
    if missing and not any(m in present for m in wanted):
        from vibench.results import NotInResultsError

        raise NotInResultsError("metric", missing[0], present)
    return [m for m in wanted if m in present]


def _check_baselines(records: list[dict[str, Any]], names: Sequence[str]) -> None:
    from vibench.results import NotInResultsError

    methods = list(dict.fromkeys(str(r.get("method")) for r in records))
    for name in names:
        if not any(_is_method(m, name) for m in methods):
            raise NotInResultsError("method", name, methods, "records", "methods")


def _is_method(label: str, name: str) -> bool:
    """Whether a method label is ``name`` or one of its configurations or corruptions."""
    return label == name or label.startswith((f"{name} (", f"{name} ["))


def _stats_table(records: list[dict[str, Any]], metric: str) -> Any:
    """The table of ``vibench table``; where a cell aggregates several runs, with the
    t-intervals and (over two or more sequences) the average over sequences."""
    from vibench import results as tables

    table = tables.pivot(records, "method", "sequence", metric)
    if not table.aggregated:
        return table
    return tables.pivot(records, "method", "sequence", metric, ci=CI_LEVEL, average=len(table.col_labels) > 1)


def _tables(
    page: Page, records: list[dict[str, Any]], wanted: Sequence[str] | None, baselines: Sequence[str] | None
) -> None:
    page.section("tables", "Tables")
    for (dataset, task), group in _by(records, _group_key).items():
        page.add(f"<h3>{_e(dataset)} · {_e(task)}</h3>")
        names = baselines if baselines is not None else DEFAULT_BASELINES.get(task, ())
        for metric in _metrics_of(group, wanted):
            try:
                table = _stats_table(group, metric)
            except VibenchError as exc:
                page.note(f"{metric}: no table ({exc})")
                continue
            higher = metric_higher_is_better(metric)
            page.add(table_html(table, higher_is_better=higher))
            for name in names:
                _comparison(page, table, name, higher)


def _comparison(page: Page, table: Any, name: str, higher_is_better: bool) -> None:
    """The paired comparison of the table's methods with ``name``, where the table has it and
    other methods; where no cell holds several runs, a note (one pair per sequence has no
    interval to speak of)."""
    from vibench import results as tables

    labels = table.method_labels
    if not any(_is_method(m, name) for m in labels) or len(labels) < 2:
        return
    if table.ci is None:
        page.note(
            f"no paired comparison with {name}: one run per cell (it needs several seeds)", table.metric
        )
        return
    try:
        comp = tables.compare(table, name, higher_is_better, table.ci)
    except VibenchError as exc:
        page.note(f"no paired comparison with {name} ({exc})", table.metric)
        return
    page.add(comparison_html(comp))


def _trajectory_figure(files: list[str], ref: str, first: dict[str, Any]) -> Any:
    """The estimates ``files`` against ``ref`` (aligned se3, as ATE), with the first record's
    association settings."""
    from vibench.plot import trajectories as tr

    return tr.trajectory_figure(
        tr.score(
            files,
            ref,
            "ate",
            sync=str(first.get("sync") or "nearest"),
            max_diff=float(first.get("max_diff") or 0.01),
        ),
        "xy",
    )


def _trajectories(page: Page, records: list[dict[str, Any]]) -> None:
    choices = _trajectory_choices(records)
    if not choices:
        return
    page.section("trajectories", "Trajectories")
    for (dataset, sequence, ref), recs in choices.items():
        files = [r["estimate"] for r in recs if Path(r["estimate"]).is_file()]
        if not files:
            page.note("the estimate files of the records are not there", f"{dataset} {sequence}")
            continue
        first = recs[0]
        page.figure(
            f"{dataset} / {sequence}: each method's first seed against ground truth (aligned se3, as ATE)",
            functools.partial(_trajectory_figure, files, ref, first),
        )


def _boxes(page: Page, records: list[dict[str, Any]], wanted: Sequence[str] | None) -> None:
    from vibench.plot import results

    drawn = False
    for (dataset, task), group in _by(records, _group_key).items():
        clean = [r for r in group if not r.get("corruption")]
        per_method = _by(
            clean, lambda r: (st.base_method(str(r.get("method"))), r.get("metric"), r.get("quantity"))
        )
        if not any(len(v) > 1 for v in per_method.values()):
            continue  # one value per method: the table says it all
        for metric in _metrics_of(clean, wanted):
            if not drawn:
                page.section("boxes", "Distributions over seeds and sequences")
                drawn = True
            page.figure(
                f"{dataset} · {task}: {metric} per method over seeds and sequences",
                functools.partial(results.box_figure, clean, metric),
            )


def _curves(page: Page, runs: list[Run]) -> None:
    from vibench.plot import training

    with_metrics = [r for r in runs if r.metrics_file.is_file()]
    if not with_metrics:
        return
    page.section("curves", "Training curves")
    for group, rs in _by(with_metrics, lambda r: r.group).items():
        page.figure(
            f"{' / '.join(group)}: training and validation curves (star: best epoch)",
            functools.partial(training.curves_figure, rs),
        )


def _robustness(page: Page, records: list[dict[str, Any]], runs: list[Run]) -> None:
    from vibench.plot import results

    corrupted = [r for r in records if r.get("corruption")]
    if corrupted:
        metric = str(corrupted[0]["metric"])
        groups = _by([r for r in records if r.get("metric") == metric], _group_key)
    else:
        metric = "ate"
        scored = [rec for run in runs for rec in results.corruption_records(run, metric)]
        if not any(r.get("corruption") for r in scored):
            return
        groups = _by(scored, _group_key)
    page.section("robustness", "Robustness to image corruption")
    for (dataset, task), group in groups.items():
        if any(r.get("corruption") for r in group):
            page.figure(
                f"{dataset} · {task}: {metric} against corruption severity",
                functools.partial(results.robustness_figure, group, metric),
            )


def _gates(page: Page, runs: list[Run]) -> None:
    from vibench.plot import gates
    from vibench.plot.inputs import run_gates

    with_gates = [r for r in runs if run_gates(r)]
    if not with_gates:
        return
    page.section("gates", "Fusion gates")
    for run in with_gates:
        page.figure(
            f"{run.label} ({'/'.join(run.group)}): mean gate per modality against corruption severity",
            functools.partial(gates.gates_figure, run),
        )


def _uncertainty(page: Page, runs: list[Run]) -> None:
    from vibench.plot import uncertainty

    with_var = [r for r in runs if any(r.predictions.glob("*.variance.txt"))]
    if not with_var:
        return
    page.section("uncertainty", "Predicted uncertainty")
    for run in with_var:
        page.figure(
            f"{run.label} ({'/'.join(run.group)}): predicted σ and actual error",
            functools.partial(uncertainty.uncertainty_figure, run),
        )


def _configs(page: Page, runs: list[Run], root: Path) -> None:
    page.section("runs", "Runs")
    for run in runs:
        try:
            where = run.path.relative_to(root)
        except ValueError:
            where = run.path
        text = json.dumps(run.config, indent=2, default=str)
        page.add(
            f"<details><summary>{_e(run.label)} · {_e('/'.join(run.group))} · "
            f"<code>{_e(where)}</code></summary><pre>{_e(text)}</pre></details>"
        )
