"""``vibench quickstart``: the main job on a fresh machine."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from vibench.cli._common import check_output_folder, cli_errors, console
from vibench.cli.options import Device


@cli_errors
def quickstart_command(
    out: Annotated[Path, typer.Option(help="Runs folder.")] = Path("runs/quickstart"),
    method: Annotated[list[str] | None, typer.Option(
        "--method", "-m", help="Only these methods (repeatable). [default: baselines + references]")] = None,
    seed: Annotated[int, typer.Option(help="Seed.")] = 0,
    device: Device = "auto",
    fmt: Annotated[str, typer.Option("--format", help="markdown | latex | csv.")] = "markdown",
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress output.")] = False,
    fusion: Annotated[bool, typer.Option(
        "--fusion", help="Also fine-tune two fusion methods from the baselines (ssf apr, concat "
                         "rpr; about 2 more minutes).")] = False,
) -> None:
    """Generate the synthetic dataset if absent, train and score the baselines (quick preset), print tables."""
    import sys

    from vibench.cli.train import EpochProgress
    from vibench.quickstart import (
        FUSION_PLAN,
        PLAN,
        baseline_init_sets,
        run_quickstart,
        tables,
    )
    from vibench.results import formats as table_formats

    if fmt not in table_formats.FORMATS:  # before minutes of training, not after
        from vibench.errors import UnknownNameError

        raise UnknownNameError("format", fmt, table_formats.FORMATS)
    check_output_folder(out, "--out", "the runs")
    t0 = time.perf_counter()
    records = run_quickstart(
        out, methods=method, seed=seed, device=device, quiet=quiet,
        plan=PLAN + FUSION_PLAN if fusion else PLAN, sets=baseline_init_sets(out, seed),
        progress_factory=lambda m: EpochProgress(quiet, m),
        log=(lambda s: None) if quiet else (lambda s: print(f"vibench: {s}", file=sys.stderr)))
    print(tables(records, fmt))
    if not quiet:
        console(stderr=True).print(f"quickstart: {time.perf_counter() - t0:.0f} s; runs in {out}")
