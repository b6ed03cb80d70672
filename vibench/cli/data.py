"""``vibench data``: check and generate datasets."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from vibench.cli._common import cli_errors, console
from vibench.cli.options import DataRoot, DatasetsFile

app = typer.Typer(help="Check datasets on disk and generate the synthetic one.", no_args_is_help=True)


def _fmt_rate(v: float | None) -> str:
    return "" if v is None else f"{v:.1f} Hz"


def _fmt_cov(v: float | None) -> str:
    return "" if v is None else f"{100 * v:.1f} %"


def _status(r: object, inputs: tuple[str, ...] | None) -> str:
    from vibench.data.check import KINDS

    if not r.ok:  # type: ignore[attr-defined]
        text = "[red]" + "; ".join(r.errors) + "[/red]"  # type: ignore[attr-defined]
    elif inputs is not None and not r.ok_for(inputs):  # type: ignore[attr-defined]
        text = "[red]not usable by this method[/red]"
    elif all(r.usable_by.values()):  # type: ignore[attr-defined]
        text = "[green]ok[/green]"
    else:
        kinds = [k for k in KINDS if r.usable_by.get(k)]  # type: ignore[attr-defined]
        text = "[yellow]ok for " + (", ".join(kinds) if kinds else "no") + " methods[/yellow]"
    if r.warnings:  # type: ignore[attr-defined]
        n = len(r.warnings)  # type: ignore[attr-defined]
        text += f" [yellow]({n} warning{'s' if n > 1 else ''}, below)[/yellow]"
    return text


@app.command("check")
@cli_errors
def check_command(
    name: Annotated[str, typer.Argument(help="Dataset name from datasets.yaml.")],
    sequence: Annotated[list[str] | None, typer.Option("--sequence", "-s", help="Only these.")] = None,
    method: Annotated[
        str | None,
        typer.Option("--method", "-m", help="Also fail when a sequence lacks the inputs this method needs."),
    ] = None,
    data_root: DataRoot = None,
    datasets: DatasetsFile = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Validate a dataset on disk: files present, images decode, monotonic timestamps, rates,
    ground-truth coverage, and which method kinds (visual, inertial, visual-inertial) it can feed."""
    from vibench.data.check import check_dataset
    from vibench.data.loaders import open_dataset

    inputs: tuple[str, ...] | None = None
    if method:
        from vibench import registry

        spec = registry.methods().get(method)
        inputs = tuple(spec.extra.get("inputs") or ())
    loader = open_dataset(name, data_root=data_root, user_file=datasets)
    reports = check_dataset(loader, sequence)
    if as_json:
        print(json.dumps([r.as_dict() for r in reports], indent=2))
    else:
        from rich.table import Table

        tab = Table(title=f"{name} at {loader.config.root}", title_justify="left")
        for col in ("sequence", "camera", "imu", "ground truth", "duration", "gt covers", "status"):
            tab.add_column(col, overflow="fold")
        for r in reports:
            tab.add_row(
                r.name,
                f"{r.camera_frames} @ {_fmt_rate(r.camera_rate)}" if r.camera_frames else "-",
                f"{r.imu_samples} @ {_fmt_rate(r.imu_rate)}" if r.imu_samples else "-",
                f"{r.gt_poses} @ {_fmt_rate(r.gt_rate)}" if r.gt_poses else "-",
                "" if r.duration_s is None else f"{r.duration_s:.1f} s",
                ", ".join(
                    f"{k} {_fmt_cov(v)}"
                    for k, v in (("cam", r.camera_coverage), ("imu", r.imu_coverage))
                    if v is not None
                ),
                _status(r, inputs),
            )
        out = console()
        out.print(tab)
        for r in reports:
            for w in r.warnings:
                out.print(f"[yellow]warning[/yellow]: {r.name}: {w}", soft_wrap=True)
    bad = [r for r in reports if not r.ok]
    if bad:
        from vibench.cli._common import fail

        raise fail(
            f"{len(bad)} of {len(reports)} sequences of '{name}' have problems "
            f"({', '.join(r.name for r in bad)})"
        )
    unusable = [r for r in reports if inputs is not None and not r.ok_for(inputs)]
    if unusable:
        from vibench.cli._common import fail

        first = unusable[0]
        missing = {k: v for k, v in first.missing_inputs.items() if k in (inputs or ())}
        raise fail(
            f"method '{method}' needs {' and '.join(inputs or ())}: "
            f"{len(unusable)} of {len(reports)} sequences of '{name}' lack it "
            f"({', '.join(r.name for r in unusable)}; e.g. {first.name}: no "
            f"{', '.join(missing)} at {', '.join(missing.values())})"
        )


@app.command("synth")
@cli_errors
def synth_command(
    name: Annotated[str, typer.Argument(help="Dataset entry with loader 'synthetic'.")] = "synthetic",
    out: Annotated[Path | None, typer.Option(help="Write here instead of the dataset root.")] = None,
    seed: Annotated[int | None, typer.Option(help="Scene and route seed.")] = None,
    size: Annotated[str | None, typer.Option(help="Image size WxH, e.g. 640x480.")] = None,
    color: Annotated[str | None, typer.Option(help="gray | rgb.")] = None,
    preset: Annotated[str | None, typer.Option(help="Motion: mav | handheld.")] = None,
    pace: Annotated[str | None, typer.Option(help="handheld pace: slow | fast.")] = None,
    duration: Annotated[float | None, typer.Option(help="Seconds per sequence.")] = None,
    exposure: Annotated[bool | None, typer.Option("--exposure/--no-exposure", help="Exposure drift.")] = None,
    blur: Annotated[bool | None, typer.Option("--blur/--no-blur", help="Motion blur.")] = None,
    imu_noise: Annotated[
        bool | None, typer.Option("--imu-noise/--no-imu-noise", help="ADIS16448 noise and bias walk.")
    ] = None,
    trajectory: Annotated[
        Path | None, typer.Option(help="Drive the sensors along this ground-truth file (EuRoC csv or TUM).")
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace sequences of another recipe.")
    ] = False,
    data_root: DataRoot = None,
    datasets: DatasetsFile = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
) -> None:
    """Generate a synthetic visual-inertial dataset (EuRoC ASL layout): rendered camera, IMU, ground truth."""
    from vibench.data import synth
    from vibench.data.loaders import open_dataset
    from vibench.errors import VibenchError

    loader = open_dataset(name, data_root=data_root, user_file=datasets)
    if loader.config.loader != "synthetic":
        raise VibenchError(f"dataset '{name}' uses loader '{loader.config.loader}', not 'synthetic'")
    overrides: dict[str, object] = {}
    if size:
        try:
            w, h = (int(v) for v in size.lower().split("x"))
        except ValueError:
            raise VibenchError(f"--size expects WxH, e.g. 64x64, got '{size}'") from None
        if w < 8 or h < 8:
            raise VibenchError(f"--size {size}: width and height must be at least 8 pixels")
        overrides.update(width=w, height=h)
    if duration is not None and not duration > 0:  # nan too
        raise VibenchError(f"--duration must be a positive number of seconds, got {duration}")
    for key, value in (
        ("seed", seed),
        ("color", color),
        ("preset", preset),
        ("pace", pace),
        ("duration_s", duration),
        ("exposure", exposure),
        ("blur", blur),
        ("imu_noise", imu_noise),
        ("trajectory", str(trajectory.resolve()) if trajectory else None),
    ):
        if value is not None:
            overrides[key] = value
    recipe = synth.recipe_from_config(loader.config)
    if duration is not None:  # --duration applies to every sequence, overriding per-pass lengths
        import dataclasses

        overrides["sequences"] = {
            name: dataclasses.replace(spec, duration_s=duration) for name, spec in recipe.sequences.items()
        }
    if overrides:
        recipe = recipe.replace(**overrides)
    root = out or loader.config.root
    if quiet:
        written = synth.generate(root, recipe, overwrite=overwrite)
    else:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TimeRemainingColumn,
        )

        with Progress(
            "generating",
            BarColumn(),
            MofNCompleteColumn(),
            TimeRemainingColumn(),
            console=console(stderr=True),
            transient=True,
        ) as bar:
            task = bar.add_task("frames", total=None)
            written = synth.generate(
                root,
                recipe,
                overwrite=overwrite,
                progress=lambda d, n: bar.update(task, completed=d, total=n),
            )
    print(f"{name}: {len(written)} sequence(s) in {root}")
