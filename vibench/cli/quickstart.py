"""``vibench quickstart``: the main job on a fresh machine."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import check_output_folder, cli_errors, console
from vibench.cli.options import Device
from vibench.terminal.console import EpochProgress


@cli_errors
def quickstart_command(
    out: Annotated[Path, typer.Option(help="Runs folder.")] = Path("runs/quickstart"),
    method: Annotated[
        list[str] | None,
        typer.Option(
            "--method", "-m", help="Only these methods (repeatable). [default: baselines + references]"
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed.")] = 0,
    device: Device = "auto",
    fmt: Annotated[str, typer.Option("--format", help="markdown | latex | csv.")] = "markdown",
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress output.")] = False,
    fusion: Annotated[
        bool,
        typer.Option(
            "--fusion",
            help="Also fine-tune two fusion methods from the baselines (ssf apr, concat "
            "rpr; the first line says how long).",
        ),
    ] = False,
) -> None:
    """Generate the synthetic dataset if absent, train and score the baselines (quick preset on
    the quickstart's short budget), print tables."""
    import sys

    from vibench.quickstart import (
        FUSION_PLAN,
        PLAN,
        baseline_init_sets,
        dataset_present,
        estimate_seconds,
        probe_speed,
        run_quickstart,
        select,
        tables,
    )
    from vibench.results import formats as table_formats
    from vibench.terminal.console import OverallBar, duration_text

    if fmt not in table_formats.FORMATS:  # before minutes of training, not after
        from vibench.errors import UnknownNameError

        raise UnknownNameError("format", fmt, table_formats.FORMATS)
    check_output_folder(out, "--out", "the runs")
    plan = select(PLAN + FUSION_PLAN if fusion else PLAN, method)
    t0 = time.perf_counter()
    overall = None
    if not quiet:
        slowdown = probe_speed()
        generate = not dataset_present()
        estimates = estimate_seconds(plan, slowdown, with_data=generate)
        err = console(stderr=True)
        err.print(
            f"quickstart: {'generates the synthetic dataset, ' if generate else ''}trains and "
            f"scores {', '.join(m for m, _ in plan)} (quick preset, on the quickstart's short "
            f"budget) and prints their test "
            f"tables; about {duration_text(sum(estimates))} on this machine (its training steps "
            f"{_speed_words(slowdown)} the reference machine's)",
            soft_wrap=True,
        )
        overall = OverallBar("quickstart", estimates, err)
    try:
        records = run_quickstart(
            out,
            seed=seed,
            device=device,
            quiet=quiet,
            plan=plan,  # selected above
            sets=baseline_init_sets(out, seed),
            progress_factory=lambda m, advance: _RunProgress(quiet, m, advance),
            log=(lambda s: None) if quiet else (lambda s: print(f"vibench: {s}", file=sys.stderr)),
            overall=overall,
        )
    finally:
        if overall is not None:
            overall.close()
    print(tables(records, fmt))
    if not quiet:
        console(stderr=True).print(f"quickstart: {time.perf_counter() - t0:.0f} s; runs in {out}")


def _speed_words(slowdown: dict[str, float]) -> str:
    """``1.8x as slow as`` / ``1.3x as fast as``: the median of the encoders' factors."""
    import statistics

    f = statistics.median(slowdown.values())
    return f"{f:.1f}x as slow as" if f >= 1 else f"{1 / f:.1f}x as fast as"


class _RunProgress(EpochProgress):
    """A run's epoch display that also moves the overall quickstart bar (``advance(fraction)``)."""

    def __init__(self, quiet: bool, label: str, advance: Callable[[float], None]) -> None:
        super().__init__(quiet, label)
        self.advance, self.epoch, self.epochs, self.batches = advance, 0, 1, 1

    def start_epoch(self, epoch: int, epochs: int, batches: int) -> None:
        self.epoch, self.epochs, self.batches = epoch, max(epochs, 1), max(batches, 1)
        super().start_epoch(epoch, epochs, batches)

    def batch(self, done: int, loss: float, rate: float) -> None:
        super().batch(done, loss, rate)
        self.advance((self.epoch - 1 + done / self.batches) / self.epochs)

    def end_epoch(self, row: dict[str, Any], key: str) -> None:
        super().end_epoch(row, key)
        self.advance(int(row.get("epoch", self.epoch)) / self.epochs)
