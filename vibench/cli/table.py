"""``vibench table``: result records -> a Markdown, LaTeX or CSV comparison table.

Register with ``app.command("table")(table_command)``. pandas and :mod:`vibench.results` are imported
inside the command body, so ``vibench --help`` stays fast.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from vibench.cli._common import cli_errors, console, fail
from vibench.files.atomic import write_text_atomic

ResultsOpt = Annotated[
    list[Path],
    typer.Argument(
        metavar="RESULTS",
        help="JSON record files, or folders searched recursively for results.json / *.json.",
        show_default=False,
    ),
]
RowsOpt = Annotated[str, typer.Option("--rows", help="Record field of the rows.")]
ColsOpt = Annotated[str, typer.Option("--cols", help="Record field of the columns.")]
MetricOpt = Annotated[str, typer.Option("--metric", "-m", help="Metric to tabulate.")]
StatOpt = Annotated[
    str | None,
    typer.Option(
        "--stat",
        help="rmse, mean, median, std, min, max or sse (default: the metric's primary).",
    ),
]
QuantityOpt = Annotated[
    str | None,
    typer.Option("--quantity", help="One quantity of the metric (default: all, as sub-columns)."),
]
AggregateOpt = Annotated[
    str,
    typer.Option(
        "--aggregate",
        help="Runs in one cell: mean-std, rpg ('mean, median (min, max)') or median.",
    ),
]
DecimalsOpt = Annotated[int, typer.Option("--decimals", help="Decimals of the values shown.")]
FmtOpt = Annotated[
    str | None,
    typer.Option(
        "--format",
        "-f",
        help="markdown, latex or csv (default: from --out's suffix, else markdown).",
    ),
]
OutOpt = Annotated[
    Path | None,
    typer.Option("--out", "-o", help="Write to this file (atomically) instead of stdout.", dir_okay=False),
]
CaptionOpt = Annotated[
    str | None,
    typer.Option("--caption", help="Caption text, put before the generated description."),
]
LabelOpt = Annotated[str | None, typer.Option("--label", help="LaTeX \\label of the table.")]
HigherIsBetterOpt = Annotated[
    bool | None,
    typer.Option(
        "--higher-is-better/--lower-is-better",
        help="Which way is best (default: as the metric is registered, else lower).",
        show_default=False,
    ),
]
CiOpt = Annotated[
    float | None,
    typer.Option(
        "--ci",
        help="Add t-intervals of the mean of this level (percent, e.g. 95) to the cells.",
        show_default=False,
    ),
]
BaselineOpt = Annotated[
    str | None,
    typer.Option(
        "--baseline",
        help="Add a comparison of every method with this one over seeds: gain, t-interval, "
        "significance after Holm's correction, exact p, wins, seeds needed.",
        show_default=False,
    ),
]
OnlyOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--only",
        help="Only records with FIELD=VALUE[,VALUE...] (repeatable), e.g. task=apr.",
        show_default=False,
    ),
]
PValuesOpt = Annotated[
    bool,
    typer.Option("--p-values", help="With --baseline: also the raw and Holm-adjusted t p."),
]
MinGainOpt = Annotated[
    float | None,
    typer.Option(
        "--min-gain",
        help="With --baseline: seeds needed to detect this gain (e.g. 1.05) instead of each "
        "row's observed gain.",
        show_default=False,
    ),
]
AverageOpt = Annotated[
    bool | None,
    typer.Option(
        "--average/--no-average",
        help="Add the average over sequences (default: with --ci or --baseline).",
        show_default=False,
    ),
]
PaperOpt = Annotated[
    bool,
    typer.Option(
        "--paper",
        help="The paper's tables in its layout, measured values beside the published ones "
        "(every table the records have runs for; --paper-table for others).",
    ),
]
AnyPresetOpt = Annotated[
    bool,
    typer.Option(
        "--any-preset",
        help="With --paper: also runs not trained the paper's way (preset, epochs, input size, "
        "the method's paper options), each such cell marked § and its set-up in the caption.",
    ),
]
PaperTableOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--paper-table",
        metavar="LABEL",
        help="With --paper: this table of the paper (its label, e.g. table_results4), run or "
        "not (repeatable).",
        show_default=False,
    ),
]


@cli_errors
def table_command(
    results: ResultsOpt,
    rows: RowsOpt = "method",
    cols: ColsOpt = "sequence",
    metric: MetricOpt = "ate",
    stat: StatOpt = None,
    quantity: QuantityOpt = None,
    aggregate: AggregateOpt = "mean-std",
    decimals: DecimalsOpt = 3,
    fmt: FmtOpt = None,
    out: OutOpt = None,
    caption: CaptionOpt = None,
    label: LabelOpt = None,
    higher_is_better: HigherIsBetterOpt = None,
    ci: CiOpt = None,
    baseline: BaselineOpt = None,
    only: OnlyOpt = None,
    p_values: PValuesOpt = False,
    min_gain: MinGainOpt = None,
    average: AverageOpt = None,
    paper: PaperOpt = False,
    any_preset: AnyPresetOpt = False,
    paper_table: PaperTableOpt = None,
) -> None:
    """Render result records (vibench eval --format json, results.json of runs) as a table.

    Rows and columns are record fields (default: methods x sequences); each quantity of the metric
    is a sub-column. Several runs in one cell (seeds) are aggregated. The best value of each column
    is bold, the worst in italics (Markdown) or dotted underline (LaTeX, needs ulem), compared
    among the methods whichever axis they are on. The caption states the statistic, the
    alignment and the association window of the numbers.

    Runs of one method with different configurations (bench folders, run folders) are separate
    rows. --ci 95 adds t-intervals of the mean over runs (over seeds for the average);
    --baseline NAME compares every method with NAME over seeds, the unit of replication: the gain
    with its t-interval (paired where a method started from NAME's runs, else Welch), "n.s."
    where it is not significant after Holm's correction over the rows, the exact sign-flip or
    permutation p, the seeds where it wins, and for rows that are not significant the seeds that
    would detect the gain (or --min-gain) with 80 % power. A † marks a method with fewer runs.
    """
    from vibench import results as tables
    from vibench.results import views

    fmt = fmt or (tables.format_for(out) if out is not None else "markdown")
    if paper or paper_table:
        _paper(results, only, fmt, out, paper_table, decimals, any_preset)
        return
    if fmt not in tables.FORMATS:
        from vibench.errors import UnknownNameError

        raise UnknownNameError("format", fmt, tables.FORMATS)
    if baseline is None and (p_values or min_gain is not None):
        raise fail("--p-values and --min-gain need --baseline")
    view = views.table(
        tables.collect_records(results),
        metric,
        rows=rows,
        cols=cols,
        stat=stat,
        quantity=quantity,
        aggregate=aggregate,
        ci=ci,
        average=(ci is not None or baseline is not None) if average is None else average,
        only=only,
        decimals=decimals,
        higher_is_better=higher_is_better,
    )
    text = view.render(fmt, caption, label)
    extra = None
    if baseline is not None:
        comparison = views.compare(view, baseline, level=ci, min_gain=min_gain, p_values=p_values)
        extra = comparison.render(fmt, min(decimals, 2))
    _write(text, extra, fmt, out, baseline)


def _wrapped(text: str, width: int) -> str:
    """Markdown's prose lines (captions, notes) wrapped at the terminal's width, as Markdown
    reads them the same; table rows (``|``) and headings are left whole."""
    import textwrap

    lines = []
    for line in text.split("\n"):
        wrap = line and not line.startswith(("|", "#", "    ")) and len(line) > width
        lines.append(textwrap.fill(line, width, break_on_hyphens=False) if wrap else line)
    return "\n".join(lines)


def _write(text: str, extra: str | None, fmt: str, out: Path | None, baseline: str | None) -> None:
    """The table (and its comparison) on stdout, or into ``out`` (a CSV comparison beside it)."""
    if out is None:
        if fmt == "markdown":
            width = console().width
            text, extra = _wrapped(text, width), None if extra is None else _wrapped(extra, width)
        sys.stdout.write(text + ("" if extra is None else "\n" + extra))
        return
    if extra is not None and fmt == "csv":
        side = out.with_name(f"{out.stem}.vs-{baseline}{out.suffix}")
        write_text_atomic(side, extra)
        typer.echo(f"wrote {side}", err=True)
    elif extra is not None:
        text += "\n" + extra
    write_text_atomic(out, text)
    typer.echo(f"wrote {out}", err=True)


def _paper(
    results: list[Path],
    only: list[str] | None,
    fmt: str,
    out: Path | None,
    labels: list[str] | None,
    decimals: int,
    any_preset: bool = False,
) -> None:
    """``--paper``: the published tables with the records' measured values."""
    from vibench import results as tables
    from vibench.results.paper.tables import paper_text

    if fmt not in ("markdown", "latex"):
        raise fail(f"--paper renders markdown or latex, not {fmt}")
    records = tables.collect_records(results)
    if only:
        records = tables.filter_records(records, only)
    text = paper_text(records, fmt, labels, decimals, any_preset)
    _write(text, None, fmt, out, None)
