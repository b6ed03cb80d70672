"""``vibench tune``: Optuna search over a method's space on validation data; ``tune show``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from vibench.cli._common import cli_errors, console, fail
from vibench.cli.options import (
    DataRoot,
    DatasetsFile,
    Device,
    JsonAlias,
    ListFormat,
    Loggers,
    list_format,
)

app = typer.Typer(
    help="Tune a method's hyperparameters with Optuna on the validation split (never the test "
    "split); `vibench tune show STUDY` prints a study. Needs the tune extra: "
    'pip install "vibench[tune]".',
    invoke_without_command=True,
    no_args_is_help=False,
)


@app.callback(invoke_without_command=True)
@cli_errors
def tune_command(
    ctx: typer.Context,
    method: Annotated[
        str | None, typer.Option("--method", "-m", help="Method name (see `vibench methods`).")
    ] = None,
    dataset: Annotated[str | None, typer.Option("--dataset", "-d", help="Dataset name.")] = None,
    trials: Annotated[
        int, typer.Option(help="Finished trials the study should hold (a re-run adds only the missing ones).")
    ] = 20,
    task: Annotated[str | None, typer.Option(help="apr | rpr. [default: the method's first]")] = None,
    split: Annotated[
        str | None, typer.Option(help="Split name of datasets.yaml. [default: the first]")
    ] = None,
    preset: Annotated[str | None, typer.Option(help="quick | paper. [default: quick for synthetic]")] = None,
    space: Annotated[Path | None, typer.Option(help="Search space YAML (replaces the method's).")] = None,
    storage: Annotated[
        str | None,
        typer.Option(
            help="SQLAlchemy URL of Optuna's storage. [default: sqlite file study.db in the study folder]"
        ),
    ] = None,
    study: Annotated[str | None, typer.Option(help="Study name. [default: METHOD-DATASET-TASK]")] = None,
    out: Annotated[Path, typer.Option(help="Folder of study folders.")] = Path("tune"),
    jobs: Annotated[
        int, typer.Option("--jobs", "-j", help="Trials in parallel (processes, cores // N threads each).")
    ] = 1,
    executor: Annotated[
        str, typer.Option(help="local (processes) | ray (each trial a Ray task of cores // jobs CPUs).")
    ] = "local",
    address: Annotated[
        str | None,
        typer.Option(help="Ray cluster address (--executor ray); default: a local Ray for this call."),
    ] = None,
    pruner: Annotated[str, typer.Option(help="median | none (prunes on per-epoch validation).")] = "median",
    timeout: Annotated[str | None, typer.Option(help="Stop starting trials after e.g. 90s, 30m, 2h.")] = None,
    seed: Annotated[int, typer.Option(help="Training seed of every trial; seeds the sampler.")] = 0,
    heartbeat: Annotated[
        int, typer.Option(help="Seconds between heartbeats; a trial silent for two is failed and retried.")
    ] = 60,
    sets: Annotated[
        list[str] | None,
        typer.Option("--set", help="Fixed key=value for every trial, e.g. epochs=3 (repeatable)."),
    ] = None,
    device: Device = "auto",
    data_root: DataRoot = None,
    datasets: DatasetsFile = None,
    log: Loggers = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No per-trial lines.")] = False,
) -> None:
    """Search a method's hyperparameters; every trial is a run folder under the study folder."""
    if ctx.invoked_subcommand is not None:
        return
    if method is None or dataset is None:
        raise fail("vibench tune needs --method and --dataset (or: vibench tune show STUDY)")
    from vibench.engine.session import RunRequest
    from vibench.tune.storage import require_optuna
    from vibench.tune.study import TuneRequest, parse_duration, tune

    require_optuna()
    run = RunRequest.of(
        method,
        dataset,
        split=split,
        task=task,
        preset=preset,
        seed=seed,
        device=device,
        sets=sets,
        data_root=data_root,
        datasets_file=datasets,
        log=log,
    )
    req = TuneRequest(
        run=run,
        trials=trials,
        space_file=str(space) if space else None,
        storage=storage,
        study=study,
        out=str(out),
        jobs=jobs,
        executor=executor,
        address=address,
        pruner=pruner,
        timeout=parse_duration(timeout),
        heartbeat=heartbeat,
        quiet=quiet,
    )
    result = tune(req)
    err = console(stderr=True)
    if result.best is None:
        raise fail(
            f"study '{result.plan.name}': no trial completed ({result.finished} finished); "
            f"see `vibench tune show {result.plan.folder}`"
        )
    err.print(
        f"study '{result.plan.name}': {result.finished} trials, best trial "
        f"{result.best.number} with validation error {result.best.value:.6g}"
    )
    print(
        f"best parameters: {result.preset_file} (vibench train -m {result.plan.method} "
        f"-d {dataset} --set @{result.preset_file})"
    )


@app.command("show")
@cli_errors
def show_command(
    study: Annotated[
        str, typer.Argument(help="Study folder, or a study name (under --out, or in --storage).")
    ],
    storage: Annotated[str | None, typer.Option(help="SQLAlchemy URL of the storage.")] = None,
    out: Annotated[Path, typer.Option(help="Folder of study folders.")] = Path("tune"),
    top: Annotated[int, typer.Option(help="Best trials to list.")] = 5,
    fmt: ListFormat = "table",
    as_json: JsonAlias = False,
) -> None:
    """Print a study's best trials, parameter importances (optuna.importance) and history."""
    from vibench.tune.report import load, print_summary, summary

    as_json = list_format(fmt, as_json)
    loaded, _ = load(study, storage_url=storage, out=str(out))
    data = summary(loaded, top=top)
    if as_json:
        print(json.dumps(data, indent=2, default=str))
        return
    print_summary(data, console())
