"""``vibench train``, ``vibench predict``, ``vibench quickstart``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import cli_errors, console
from vibench.cli.options import DataRoot, DatasetsFile, Device, Loggers
from vibench.terminal.console import EpochProgress, StepProgress


def _print_results(records: list[dict[str, Any]], task: str) -> None:
    from vibench.evaluation import report

    report.print_rich(records, console())


@cli_errors
def train_command(
    method: Annotated[str, typer.Option("--method", "-m", help="Method name (see `vibench methods`).")],
    dataset: Annotated[str, typer.Option("--dataset", "-d", help="Dataset name (see `vibench datasets`).")],
    split: Annotated[
        str | None, typer.Option(help="Split name of datasets.yaml. [default: the first]")
    ] = None,
    task: Annotated[str | None, typer.Option(help="apr | rpr. [default: the method's first]")] = None,
    preset: Annotated[str | None, typer.Option(help="quick | paper. [default: quick for synthetic]")] = None,
    epochs: Annotated[int | None, typer.Option(help="Epochs (overrides the preset).")] = None,
    batch_size: Annotated[int | None, typer.Option(help="Batch size.")] = None,
    lr: Annotated[float | None, typer.Option(help="Learning rate (Adam).")] = None,
    seed: Annotated[int, typer.Option(help="Seed for python, numpy and torch.")] = 0,
    device: Device = "auto",
    out: Annotated[Path, typer.Option(help="Runs folder.")] = Path("runs"),
    sets: Annotated[list[str] | None, typer.Option("--set", help="key=value (repeatable).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from checkpoints/last.pt.")] = False,
    no_eval: Annotated[
        bool, typer.Option("--no-eval", help="Skip predicting and scoring the test split.")
    ] = False,
    data_root: DataRoot = None,
    datasets: DatasetsFile = None,
    log: Loggers = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress output.")] = False,
) -> None:
    """Train a method on a dataset split, select the best epoch on validation, score the test split."""
    from vibench.engine.session import RunRequest
    from vibench.engine.train import train

    req = RunRequest.of(
        method,
        dataset,
        split=split,
        task=task,
        preset=preset,
        seed=seed,
        device=device,
        out=out,
        sets=sets,
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        resume=resume,
        evaluate=not no_eval,
        quiet=quiet,
        data_root=data_root,
        datasets_file=datasets,
        log=log,
    )
    result = train(req, progress=EpochProgress(quiet, method))
    if result.interrupted:
        from vibench.cli._common import fail

        raise fail(
            f"interrupted; {result.run_dir}/checkpoints/last.pt holds the last finished "
            "epoch, continue with --resume",
            code=130,
        )
    if not quiet:
        best = "none" if result.best_epoch is None else f"epoch {result.best_epoch}"
        console(stderr=True).print(f"run: {result.run_dir} (best {best})")
    if result.records:
        _print_results(result.records, req.task or "")


@cli_errors
def predict_command(
    run_dir: Annotated[Path, typer.Argument(help="A run directory (holds config.json).")],
    part: Annotated[
        str, typer.Option(metavar="PART", help="Which part of the run's split: test | val | train.")
    ] = "test",
    old_split: Annotated[str | None, typer.Option("--split", hidden=True, help="Deprecated: --part.")] = None,
    checkpoint: Annotated[str, typer.Option(help="best | last.")] = "best",
    corrupt: Annotated[
        str | None,
        typer.Option(
            help="Corrupt the images: NAME[:SEVERITY], e.g. blur:3 (see vibench.samples.corruptions)."
        ),
    ] = None,
    record_gates: Annotated[
        bool,
        typer.Option("--record-gates", help="Save fusion gates (SSF masks, MMTM excitations) per frame."),
    ] = False,
    device: Device = "auto",
    score: Annotated[bool, typer.Option(help="Score the predictions against ground truth.")] = True,
    sets: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Method option for this prediction only, e.g. pgo=none (repeatable); "
            "writes predictions/set-.../",
        ),
    ] = None,
    perturb: Annotated[
        list[str] | None,
        typer.Option(
            "--perturb",
            help="Perturb the IMU samples: gyro_bias=RAD_S or accel_bias=M_S2 (added to each "
            "axis), gravity_tilt=DEG (the accelerometer rotated about its x axis; repeatable); "
            "writes predictions/perturb-.../",
        ),
    ] = None,
) -> None:
    """Predict a split's sequences with a trained run; write predictions/<sequence>.tum."""
    import contextlib

    from vibench.engine.predict import predict_run, score_run
    from vibench.files.locks import run_lock

    if old_split is not None:
        from vibench.cli.options import deprecated

        deprecated("--split (of predict)", "--part: --split names a dataset split, as in train")
        part = old_split
    # one lock over predicting and scoring (predict_run checks the folder before it locks)
    held = run_lock(run_dir) if (run_dir / "config.json").is_file() else contextlib.nullcontext()
    with held:
        files = predict_run(
            run_dir,
            part=part,
            which=checkpoint,
            corrupt=corrupt,
            device=device,
            record_gates=record_gates,
            sets=sets,
            progress=StepProgress(),
            perturb=perturb,
        )
        console(stderr=True).print(f"wrote {len(files)} predictions to {files[0].parent}")
        records = []
        if score and part == "test":
            folder = files[0].parent if (corrupt or sets or perturb) else None
            records = score_run(run_dir, folder=folder)
    if records:
        _print_results(records, "")
