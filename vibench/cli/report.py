"""``vibench report``: one self-contained HTML page of a runs tree, bench folder or records folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from vibench.cli._common import cli_errors


@cli_errors
def report_command(
    folder: Annotated[
        Path,
        typer.Argument(
            help="A runs tree, a bench folder, or any folder of records (results.json).", show_default=False
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="The HTML file to write.", dir_okay=False)] = Path(
        "report.html"
    ),
    metric: Annotated[
        list[str] | None,
        typer.Option(
            "--metric", "-m", help="Metrics of the tables (repeatable). [default: all in the records]"
        ),
    ] = None,
    title: Annotated[str | None, typer.Option(help="Page title. [default: the folder's name]")] = None,
    baseline: Annotated[
        list[str] | None,
        typer.Option(
            "--baseline",
            metavar="NAME",
            help="Compare each task's methods with this one, where the "
            "task has it (repeatable). [default: posenet for apr; imunet and flownet for rpr]",
        ),
    ] = None,
    paper: Annotated[
        bool,
        typer.Option(
            "--paper",
            help="First the paper's tables (measured beside published, what was not run listed) "
            "and its gate analysis; also written as OUT.paper.md and OUT.paper.tex.",
        ),
    ] = False,
    any_preset: Annotated[
        bool,
        typer.Option(
            "--any-preset",
            help="With --paper: also runs not trained the paper's way, each such cell marked § and "
            "its set-up in the caption.",
        ),
    ] = False,
) -> None:
    """Tables, trajectories, training curves, box plots, robustness and gate figures, and each
    run's configuration, in one HTML file (figures inlined; no network, no JavaScript).

    Where runs of several seeds share a cell, the tables show the 95 % t-interval of each
    cell's mean and the average over sequences, and each task's methods are compared with its
    baselines over seeds (gain, interval, Holm-corrected significance or "n.s.", seeds needed),
    as vibench table --ci 95 --average --baseline NAME shows them."""
    from vibench.files.atomic import write_text_atomic
    from vibench.plot.report import build_report

    html = build_report(
        folder, metrics=metric, title=title, baselines=baseline, paper=paper, out=out, any_preset=any_preset
    )
    write_text_atomic(out, html)
    typer.echo(f"wrote {out}", err=True)
    if paper:
        for suffix in (".md", ".tex"):
            typer.echo(f"wrote {out.with_name(f'{out.stem}.paper{suffix}')}", err=True)
