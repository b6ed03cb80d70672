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


def _printable(text: str) -> str:
    from vibench.untrusted import printable

    return printable(text)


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


def _absent(loader: Any, sequence: str, data_root: Path | None, datasets: Path | None) -> str:
    """What to do about a sequence that is not on disk: the fetch command that gets it, where the
    dataset's registry entry says where it is published."""
    import shlex

    cfg = loader.config
    if cfg.download is None or sequence not in cfg.download.files:
        return f"not present under {cfg.root}"
    where = "".join(
        f" {flag} {shlex.quote(str(value))}"
        for flag, value in (("--data-root", data_root), ("--datasets", datasets))
        if value is not None
    )
    return f"not downloaded: vibench data fetch {cfg.name} -s {sequence}{where}"


def _print_reports(
    loader: Any,
    reports: list[Any],
    inputs: tuple[str, ...] | None,
    data_root: Path | None,
    datasets: Path | None,
) -> None:
    """The sequences on disk as a table, then one line per sequence that is not (how to fetch it:
    a line of its own, never folded into a table cell), then the warnings."""
    from rich.table import Table

    out = console()
    title = _shown(f"{loader.config.name} at {loader.config.root}")
    present = [r for r in reports if r.present]
    if present:
        tab = Table(title=title, title_justify="left")
        for col in ("sequence", "camera", "imu", "ground truth", "duration", "gt covers", "status"):
            tab.add_column(col, overflow="fold")
        for r in present:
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
        out.print(tab)
    else:
        out.print(title)
    for r in reports:
        if not r.present:
            out.print(
                _printable(f"{r.name}: {_absent(loader, r.name, data_root, datasets)}"),
                soft_wrap=True,
                markup=False,
                highlight=False,
            )
    for r in reports:
        for w in r.warnings:
            out.print(f"[yellow]warning[/yellow]: {r.name}: {_shown(w)}", soft_wrap=True)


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
        _print_reports(loader, reports, inputs, data_root, datasets)
    bad = [r for r in reports if r.present and not r.ok]
    absent = [r for r in reports if not r.present]
    if bad or absent:
        from vibench.cli._common import fail

        of = f"{len(reports)} sequences of '{name}'"
        said = [f"{len(bad)} of {of} have problems ({', '.join(r.name for r in bad)})"] if bad else []
        if absent:
            names = ", ".join(r.name for r in absent)
            said.append(f"{len(absent)} {'are' if bad else f'of {of} are'} not on disk ({names}; see above)")
        raise fail(" and ".join(said))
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


def _planned_size(fp: Any) -> str:
    """A planned download's size as the registry gives it: its own, else (a file fetched alone
    out of a remote zip) "part of" the zip's, else unknown."""
    from vibench.data.download import size_text

    if fp.size is not None:
        return size_text(fp.size)
    if fp.ranged and fp.bundle is not None and fp.bundle.size is not None:
        return f"part of {size_text(fp.bundle.size)}"
    return "unknown"


def _print_plan(name: str, root: Path, plans: list[Any]) -> None:
    """The dry run: a table of the files (no network: sizes are the registry's), then each URL
    whole on a line of its own, numbered as the table's files name it (``[1]``), so that no URL is
    broken across lines: each can be copied (or fetched by hand into a ``--from`` folder)."""
    from rich.table import Table

    from vibench.data.download import size_text

    rows: list[tuple[str, str, str, str, str]] = []
    urls: dict[str, int] = {}
    pending: dict[Path, int | None] = {}
    for sp in plans:
        for fp in sp.files:
            if not sp.present:
                pending[fp.download] = fp.remaining
            what = fp.file.name if fp.bundle is None or fp.file.is_archive else fp.file.path + "/"
            held = "" if fp.bundle is None else f" in {fp.bundle.name}"
            ref = urls.setdefault(fp.url, len(urls) + 1)
            disk = "present" if sp.present else size_text(fp.on_disk) if fp.on_disk else "-"
            rows.append((sp.sequence, f"{what}{held} [{ref}]", _planned_size(fp), disk, fp.check))
    with_disk = any(row[3] != "-" for row in rows)  # a column of dashes says nothing
    tab = Table(title=_shown(f"{name} into {root}"), title_justify="left")
    for col in ("sequence", "file", "size", *(("on disk",) if with_disk else ()), "verified by"):
        tab.add_column(col, no_wrap=col in ("sequence", "size", "on disk"), overflow="fold")
    for row in rows:
        tab.add_row(*(_shown(cell) for i, cell in enumerate(row) if with_disk or i != 3))
    out = console()
    out.print(tab)
    for url, n in urls.items():  # whole, never wrapped: a terminal shows a long one on two rows
        out.print(f"[{n}] {_printable(url)}", soft_wrap=True, markup=False, highlight=False)
    sizes = {row[2].split(" ", 1)[0] for row in rows}
    if "part" in sizes:
        out.print(
            "part of: only the file's bytes are fetched out of that zip; its own size is read from "
            "the zip's directory when fetching (--whole-bundles downloads the whole zip)",
            markup=False,
        )
    if "unknown" in sizes:
        out.print("unknown: the registry gives no size for that file", markup=False)
    todo = [sp for sp in plans if not sp.present]
    known = sum(s for s in pending.values() if s is not None)
    parts = sum(pending[fp.download] is None for sp in todo for fp in sp.files if fp.ranged)
    unsized = sum(s is None for s in pending.values()) - parts
    left = []
    if known or not (unsized or parts):
        left.append(f"{size_text(known)} left to download")
    if unsized:
        left.append(f"{unsized} of unknown size")
    if parts:
        left.append(f"{parts} out of remote zips (sized when fetched)")
    out.print(
        f"would fetch {len(pending)} file(s) for {len(todo)} sequence(s), {' and '.join(left)}; "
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
