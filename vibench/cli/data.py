"""``vibench data``: check and generate datasets."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import cli_errors, cli_text, command_flags, console
from vibench.cli._help import ReadableGroup
from vibench.cli.options import (
    DataRoot,
    DatasetsFile,
    JsonAlias,
    ListFormat,
    Sequences,
    deprecated,
    list_format,
    sequence_names,
)

app = typer.Typer(help="Fetch, convert and check datasets; generate the synthetic one.", no_args_is_help=True)


def _fmt_rate(v: float | None) -> str:
    return "" if v is None else f"{v:.1f} Hz"


def _fmt_cov(v: float | None) -> str:
    return "" if v is None else f"{100 * v:.1f} %"


def _shown(text: str) -> str:
    """A report's text (it quotes files) as rich markup: printable, its brackets escaped."""
    from rich.markup import escape

    from vibench.untrusted import printable

    return escape(printable(text))


def _status(r: object, inputs: tuple[str, ...] | None) -> str:
    from vibench.data.check import KINDS

    if not r.ok:  # type: ignore[attr-defined]
        text = "[red]" + _shown("; ".join(r.errors)) + "[/red]"  # type: ignore[attr-defined]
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
    sequence: Sequences = None,
    method: Annotated[
        str | None,
        typer.Option("--method", "-m", help="Also fail when a sequence lacks the inputs this method needs."),
    ] = None,
    data_root: DataRoot = None,
    datasets: DatasetsFile = None,
    fmt: ListFormat = "table",
    as_json: JsonAlias = False,
) -> None:
    """Validate a dataset on disk: files present, images decode, monotonic timestamps, rates,
    ground-truth coverage, and which method kinds (visual, inertial, visual-inertial) it can feed."""
    from vibench.data.check import check_dataset
    from vibench.data.loaders import open_dataset

    as_json = list_format(fmt, as_json)
    sequence = sequence_names(sequence)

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
                out.print(f"[yellow]warning[/yellow]: {r.name}: {_shown(w)}", soft_wrap=True)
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
    motion: Annotated[str | None, typer.Option(metavar="NAME", help="Motion: mav | handheld.")] = None,
    preset: Annotated[str | None, typer.Option(hidden=True, help="Deprecated: --motion.")] = None,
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
    if preset is not None:
        deprecated("--preset", "--motion")
        motion = motion or preset
    for key, value in (
        ("seed", seed),
        ("color", color),
        ("preset", motion),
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


def _byte_counts(done: int, total: int | None) -> str:
    from vibench.data.download import size_text

    return size_text(done) + ("" if not total else f" / {size_text(total)}")


def _print_plan(name: str, root: Path, plans: list[Any]) -> None:
    from rich.table import Table

    from vibench.data.download import size_text

    tab = Table(title=f"{name} into {root}", title_justify="left")
    for col in ("sequence", "file", "download", "on disk", "verified by", "from"):
        tab.add_column(col, overflow="fold")
    pending: dict[Path, int | None] = {}
    for sp in plans:
        for fp in sp.files:
            if not sp.present:
                pending[fp.download] = fp.remaining
            tab.add_row(
                sp.sequence,
                fp.file.name
                if fp.bundle is None
                else f"{fp.file.name if fp.file.is_archive else fp.file.path + '/'} in {fp.bundle.name}",
                "unknown" if fp.size is None else size_text(fp.size),
                "present" if sp.present else size_text(fp.on_disk) if fp.on_disk else "-",
                fp.check,
                fp.url,
            )
    out = console()
    out.print(tab)
    todo = [sp for sp in plans if not sp.present]
    sizes = list(pending.values())
    left = "of unknown size" if any(s is None for s in sizes) else size_text(sum(s or 0 for s in sizes))
    out.print(
        f"would fetch {len(pending)} file(s) for {len(todo)} sequence(s), {left} left to download; "
        f"{len(plans) - len(todo)} present",
        markup=False,
    )


@app.command("fetch")
@cli_errors
def fetch_command(
    name: Annotated[str, typer.Argument(help="Dataset name from datasets.yaml.")],
    sequence: Sequences = None,
    old_sequences: Annotated[
        str | None, typer.Option("--sequences", hidden=True, help="Deprecated: -s/--sequence.")
    ] = None,
    root: Annotated[
        Path | None,
        typer.Option("--root", "--data-root", metavar="DIR", help="Dataset folder (default: its root)."),
    ] = None,
    mirror: Annotated[
        str | None,
        typer.Option(
            "--from",
            metavar="URL_OR_DIR",
            help="Fetch from this base URL or local folder (files looked up by their published name).",
        ),
    ] = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="List what would be fetched, and its size.")
    ] = False,
    keep_archives: Annotated[
        bool, typer.Option("--keep-archives", help="Keep the downloaded archives after unpacking.")
    ] = False,
    retries: Annotated[
        int,
        typer.Option(
            "--retries",
            min=0,
            help="Tries again after a dropped connection or a busy server, from where it stopped.",
        ),
    ] = 3,
    timeout: Annotated[
        float,
        typer.Option(
            "--timeout",
            min=0.1,
            metavar="SECONDS",
            help="Stop a transfer that brings less than 1 kB/s over this many seconds (or nothing at "
            "all), keeping its part: tried again as a dropped connection is (--retries), else one line.",
        ),
    ] = 60.0,
    whole_bundles: Annotated[
        bool,
        typer.Option(
            "--whole-bundles",
            help="Download whole multi-sequence archives (checked against the publisher's md5) instead "
            "of only the wanted sequences' files out of them (byte ranges, CRC-checked).",
        ),
    ] = False,
    datasets: DatasetsFile = None,
) -> None:
    """Download a dataset's published files, verify their size and checksum, unpack them safely
    into its root, then check it. Interrupted downloads resume where they stopped."""
    from vibench.console import Bar, note
    from vibench.data import fetch
    from vibench.data.loaders import open_dataset

    loader = open_dataset(name, data_root=root, user_file=datasets)
    if old_sequences is not None:
        deprecated("--sequences", "-s/--sequence")
    wanted = sequence_names([*(sequence or []), *([old_sequences] if old_sequences else [])])
    plans = fetch.plan(loader, wanted, mirror, whole_bundles)
    if dry_run:
        _print_plan(name, loader.config.root, plans)
        return
    spec = loader.config.download
    if spec is not None and spec.about:
        note(f"{name}: {spec.about}")
    fetched = fetch.fetch(
        loader,
        plans,
        keep_archives=keep_archives,
        say=lambda line: note(cli_text(line, command_flags(fetch_command))),
        bar=lambda label, total: Bar(label, total or 0, counts=_byte_counts),
        retries=retries,
        timeout_s=timeout,
    )
    note(f"{len(fetched)} sequence(s) fetched into {loader.config.root}; checking them")
    check_command(
        name, sequence=[sp.sequence for sp in plans], data_root=loader.config.root, datasets=datasets
    )


convert_app = typer.Typer(
    help="Convert a dataset's published format to the EuRoC ASL layout vibench reads.", no_args_is_help=True
)
app.add_typer(convert_app, name="convert", cls=ReadableGroup)


@convert_app.command("rosbag")
@cli_errors
def convert_rosbag_command(
    bag: Annotated[Path, typer.Argument(help="A ROS 1 .bag file or a ROS 2 bag folder.")],
    out: Annotated[Path, typer.Argument(help="The sequence folder to write (gets mav0/); must not exist.")],
    camera_topic: Annotated[str, typer.Option(help="sensor_msgs/Image topic.")] = "/cam0/image_raw",
    imu_topic: Annotated[str, typer.Option(help="sensor_msgs/Imu topic.")] = "/imu0",
    pose_topic: Annotated[
        str | None,
        typer.Option(help="Ground-truth pose topic (default: EuRoC's Vicon topic when present)."),
    ] = None,
    extrinsic: Annotated[
        Path | None,
        typer.Option(help="sensor.yaml whose T_BS moves the pose topic to the body frame (EuRoC: vicon0)."),
    ] = None,
    camera_yaml: Annotated[
        Path | None, typer.Option(help="sensor.yaml of the camera, copied to cam0/ (intrinsics, T_BS).")
    ] = None,
) -> None:
    """Write a ROS bag's camera, IMU and ground-truth topics as an EuRoC ASL sequence (no ROS needed)."""
    import shutil

    from vibench.data.converters.rosbag import convert_bag
    from vibench.data.euroc import matrix_field, read_sensor_yaml

    T_BS = None
    if extrinsic is not None:
        meta = read_sensor_yaml(extrinsic)
        if "T_BS" not in meta:
            from vibench.errors import InputFileError

            raise InputFileError(extrinsic, "has no T_BS (the pose sensor's extrinsic, a 4x4 matrix)")
        T_BS = matrix_field(meta, "T_BS", extrinsic)
    if camera_yaml is not None:
        read_sensor_yaml(camera_yaml)  # a bad file fails before the conversion
    res = convert_bag(
        bag, out, camera_topic=camera_topic, imu_topic=imu_topic, pose_topic=pose_topic, T_BS=T_BS
    )
    if camera_yaml is not None and (out / "mav0" / "cam0").is_dir():
        shutil.copyfile(camera_yaml, out / "mav0" / "cam0" / "sensor.yaml")
    print(
        f"{out}: {res.frames} camera frames, {res.imu} IMU samples, {res.poses} ground-truth poses"
        + (f", {res.positions} positions" if res.positions else "")
    )
    from vibench.console import note

    for line in res.notes:
        note(line)
