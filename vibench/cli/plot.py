"""``vibench plot``: figures (PNG, PDF or SVG) from files vibench wrote.

Register with ``app.add_typer(plot.app, name="plot")``. matplotlib and :mod:`vibench.plot` are
imported inside the command bodies, so ``vibench --help`` never loads them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import cli_errors
from vibench.cli.options import DataRoot

app = typer.Typer(
    help="Figures from records, run folders and predictions (matplotlib).",
    no_args_is_help=True,
    rich_markup_mode=None,
)

Out = Annotated[Path, typer.Option("--out", "-o", help="Figure file: .png, .pdf or .svg.", dir_okay=False)]
Dpi = Annotated[float | None, typer.Option(help="Resolution of PNGs. [default: 150; paper: 300]")]
Style = Annotated[str, typer.Option("--style", help="default | paper (one LaTeX column).")]
Gt = Annotated[
    Path | None,
    typer.Option(
        "--gt",
        help="Ground truth: a file, or a folder matched by sequence name. "
        "[default: from the files' '# dataset:' headers]",
    ),
]
Sync = Annotated[str, typer.Option(help="nearest | interpolate (as vibench eval).")]
MaxDiff = Annotated[float, typer.Option(help="Association window in seconds.")]
Duplicates = Annotated[
    str,
    typer.Option(
        metavar="POLICY", help="Duplicate timestamps: keep (as evo) | first | error (as vibench eval)."
    ),
]
Paths = Annotated[
    list[Path], typer.Argument(help="Estimate files, folders of them, or run folders.", show_default=False)
]
Results = Annotated[
    list[Path],
    typer.Argument(
        metavar="RESULTS",
        help="Record files (vibench eval --out, results.json) or folders of them.",
        show_default=False,
    ),
]


def _emit(out: Path, dpi: float | None, style: str, build: Callable[[], Any]) -> None:
    """Check the output name first (no work for a bad suffix), draw under the style, save."""
    from vibench.plot import style as st

    st.format_of(out)
    st.check_style(style)
    with st.rc(style):
        fig = build()
        st.save(fig, out, dpi, style)
    typer.echo(f"wrote {out}", err=True)


@app.command("traj")
@cli_errors
def traj_command(
    paths: Paths,
    out: Out,
    gt: Gt = None,
    align: Annotated[
        str, typer.Option(help="se3 | sim3 | posyaw | origin | scale | none (as vibench eval).")
    ] = "se3",
    plane: Annotated[str, typer.Option(help="xy | xz | yz | 3d.")] = "xy",
    sync: Sync = "nearest",
    max_diff: MaxDiff = 0.01,
    duplicates: Duplicates = "keep",
    data_root: DataRoot = None,
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """Estimates against ground truth, aligned as vibench eval aligns them (one panel per
    sequence; start o, end x)."""
    from vibench.errors import UnknownNameError
    from vibench.plot import trajectories as tr

    if plane not in tr.PLANES:
        raise UnknownNameError("plane", plane, tr.PLANES)
    items = tr.score(
        paths,
        gt,
        "ate",
        align=align,
        sync=sync,
        max_diff=max_diff,
        data_root=str(data_root) if data_root else None,
        duplicates=duplicates,
    )
    _emit(out, dpi, style, lambda: tr.trajectory_figure(items, plane, style))


@app.command("error")
@cli_errors
def error_command(
    paths: Paths,
    out: Out,
    gt: Gt = None,
    metric: Annotated[
        str, typer.Option("--metric", "-m", help="ate | rel | med (or any metric of `vibench metrics`).")
    ] = "ate",
    along: Annotated[
        bool, typer.Option("--along", help="The path coloured by the error instead of error over time.")
    ] = False,
    plane: Annotated[str, typer.Option(help="With --along: xy | xz | yz (KITTI: xz).")] = "xy",
    align: Annotated[str | None, typer.Option(help="Alignment. [default: the metric's own]")] = None,
    sync: Sync = "nearest",
    max_diff: MaxDiff = 0.01,
    duplicates: Duplicates = "keep",
    data_root: DataRoot = None,
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """Error of each estimate over time (one panel per quantity), or --along the trajectory."""
    from vibench.plot import trajectories as tr

    tr.check_plane(plane, along)
    items = tr.score(
        paths,
        gt,
        metric,
        align=align,
        sync=sync,
        max_diff=max_diff,
        data_root=str(data_root) if data_root else None,
        duplicates=duplicates,
    )
    _emit(out, dpi, style, lambda: tr.error_figure(items, along, style, plane))


Metric = Annotated[str, typer.Option("--metric", "-m", help="Metric of the records.")]
Quantity = Annotated[
    str | None,
    typer.Option(help="One quantity of the metric. [box: all, one panel each; robustness: the first]"),
]
Stat = Annotated[str | None, typer.Option(help="rmse | mean | median | ... [default: the metric's primary]")]


@app.command("box")
@cli_errors
def box_command(
    results: Results,
    out: Out,
    metric: Metric = "ate",
    quantity: Quantity = None,
    stat: Stat = None,
    by: Annotated[
        str,
        typer.Option(
            help="none | sequence | dataset | task | split: boxes side by side per value of this field."
        ),
    ] = "none",
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """Distribution over seeds and sequences per method (rpg-style box plots)."""
    from vibench.plot import results as res

    records = res.load(results)
    _emit(out, dpi, style, lambda: res.box_figure(records, metric, quantity, stat, by, style))


@app.command("curves")
@cli_errors
def curves_command(
    runs: Annotated[
        list[Path],
        typer.Argument(metavar="RUN", help="Run folders (or folders holding runs).", show_default=False),
    ],
    out: Out,
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """Training and validation curves from metrics.csv, best epoch marked, runs overlaid."""
    from vibench.plot import training
    from vibench.plot.inputs import find_runs, open_run

    found = []
    for path in runs:
        found.extend(
            find_runs(path) if path.is_dir() and not (path / "config.json").exists() else [open_run(path)]
        )
    if not found:
        from vibench.errors import VibenchError

        raise VibenchError("no run folders (config.json) in " + ", ".join(map(str, runs)))
    _emit(out, dpi, style, lambda: training.curves_figure(found, style))


@app.command("uncertainty")
@cli_errors
def uncertainty_command(
    run: Annotated[Path, typer.Argument(help="A bnn run folder.", show_default=False)],
    out: Out,
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """Predicted σ along the trajectory beside the actual error; σ against error with the
    correlation (bnn runs)."""
    from vibench.plot import uncertainty
    from vibench.plot.inputs import open_run

    r = open_run(run)
    _emit(out, dpi, style, lambda: uncertainty.uncertainty_figure(r, style))


@app.command("gates")
@cli_errors
def gates_command(
    run: Annotated[Path, typer.Argument(help="A fusion run with recorded gates.", show_default=False)],
    out: Out,
    corrupt: Annotated[
        str | None,
        typer.Option(help="Only this corruption (its name, e.g. blur). [default: every one recorded]"),
    ] = None,
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """SSF mask / MMTM excitation means per modality, clean against each corruption severity
    (from `vibench predict --record-gates`)."""
    from vibench.plot import gates
    from vibench.plot.inputs import open_run

    r = open_run(run)
    _emit(out, dpi, style, lambda: gates.gates_figure(r, corrupt, style))


@app.command("activations")
@cli_errors
def activations_command(
    folder: Annotated[
        Path, typer.Argument(help="A bench folder or runs tree with MMTM runs.", show_default=False)
    ],
    out: Out,
    module: Annotated[str, typer.Option(help="The MMTM module counted (mmtm1, mmtm2, mmtm3).")] = "mmtm3",
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """The paper's gate analysis (its activation masks): per task, the share of an MMTM module's
    channels whose sigmoid is above 0.5 per test frame, visual and inertial, clean and under
    each recorded corruption."""
    from vibench.errors import InputFileError
    from vibench.plot import gate_counts
    from vibench.plot.inputs import find_runs

    if not folder.exists():
        raise InputFileError(folder, "no such folder")
    runs = [r for r in find_runs(folder) if r.method == "mmtm"]
    if not runs:
        raise InputFileError(folder, "no MMTM run here (a run folder whose config.json names mmtm)")
    _emit(out, dpi, style, lambda: gate_counts.gate_counts_figure(runs, module, style))


@app.command("robustness")
@cli_errors
def robustness_command(
    results: Annotated[
        list[Path],
        typer.Argument(
            metavar="RESULTS",
            help="Record files or folders; run folders with predictions/corrupt-*/ "
            "are scored as vibench predict scores them.",
            show_default=False,
        ),
    ],
    out: Out,
    metric: Metric = "ate",
    quantity: Quantity = None,
    stat: Stat = None,
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """Error against corruption severity per method, one panel per corruption."""
    from vibench.plot import results as res

    records = res.records_of(results, metric)
    _emit(out, dpi, style, lambda: res.robustness_figure(records, metric, quantity, stat, style))


@app.command("tune")
@cli_errors
def tune_command(
    study: Annotated[
        str,
        typer.Argument(
            help="Study folder (holding study.db), or a study name (under --studies, or in --storage).",
            show_default=False,
        ),
    ],
    out: Out,
    storage: Annotated[
        str | None,
        typer.Option(help="SQLAlchemy URL of the storage. [default: study.db in the study folder]"),
    ] = None,
    studies: Annotated[Path, typer.Option(help="Folder of study folders (vibench tune --out).")] = Path(
        "tune"
    ),
    dpi: Dpi = None,
    style: Style = "default",
) -> None:
    """A study's optimisation history (each trial's validation error, the best so far, pruned
    and failed trials, the best trial's parameters) and parameter importances (vibench tune)."""
    from vibench.plot import style as st
    from vibench.plot import tuning
    from vibench.tune.report import load

    st.format_of(out)  # a bad suffix fails before the storage is opened
    loaded, _ = load(study, storage_url=storage, out=str(studies))
    hist = tuning.history(loaded)
    _emit(out, dpi, style, lambda: tuning.tune_figure(hist, style))
    if hist.unfinished:
        typer.echo(
            f"note: {hist.unfinished} running or waiting trial(s) of '{hist.study}' not drawn", err=True
        )
