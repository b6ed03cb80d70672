"""The ``vibench`` command line.

Every command module is imported here, but each keeps its heavy imports (numpy, pandas, evo,
torch) inside the command body, so ``vibench --help`` stays fast and never loads torch.
"""

from __future__ import annotations

from typing import Annotated

import typer

from vibench import __version__
from vibench.cli import (
    bench,
    data,
    example,
    info,
    listing,
    plot,
    quickstart,
    report,
    table,
    train,
    tune,
)
from vibench.cli import eval as eval_cmd
from vibench.cli._help import ReadableGroup

app = typer.Typer(
    name="vibench",
    help="Benchmark deep visual-inertial pose regression: train, predict, and score trajectories "
    "with evo-compatible numbers; render paper-style tables.",
    no_args_is_help=True,
    cls=ReadableGroup,  # help metavars read as words (PATH..., NAME), see vibench.cli._help
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        print(f"vibench {__version__}")
        raise typer.Exit()


@app.callback()
def root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = False,
) -> None:
    """vibench: visual-inertial pose regression benchmark."""


app.command("quickstart", rich_help_panel="Train")(quickstart.quickstart_command)
app.command("train", rich_help_panel="Train")(train.train_command)
app.command("predict", rich_help_panel="Train")(train.predict_command)
app.command("bench", rich_help_panel="Train")(bench.bench_command)
app.command("eval", rich_help_panel="Evaluate")(eval_cmd.eval_command)
app.command("table", rich_help_panel="Evaluate")(table.table_command)
app.command("info", rich_help_panel="Evaluate")(info.info_command)
app.command("example", rich_help_panel="Evaluate")(example.example_command)
app.add_typer(data.app, name="data", rich_help_panel="Data", cls=ReadableGroup)
app.add_typer(tune.app, name="tune", rich_help_panel="Train", cls=ReadableGroup)
app.add_typer(plot.app, name="plot", rich_help_panel="Evaluate", cls=ReadableGroup)
app.command("report", rich_help_panel="Evaluate")(report.report_command)
app.add_typer(listing.plugins_app, name="plugins", rich_help_panel="Plugins", cls=ReadableGroup)
app.command("methods", rich_help_panel="Plugins")(listing.methods_command)
app.command("datasets", rich_help_panel="Plugins")(listing.datasets_command)
app.command("metrics", rich_help_panel="Plugins")(listing.metrics_command)

__all__ = ["app"]
