"""``vibench data``: the group, ``synth`` and ``convert``; ``check`` and ``fetch`` have modules of
their own (:mod:`.data_check`, :mod:`.data_fetch`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from vibench.cli._common import cli_errors
from vibench.cli._help import ReadableGroup
from vibench.cli.data.check import check_command
from vibench.cli.data.fetch import fetch_command
from vibench.cli.options import (
    DataRoot,
    DatasetsFile,
    deprecated,
)

app = typer.Typer(help="Fetch, convert and check datasets; generate the synthetic one.", no_args_is_help=True)


app.command("check")(check_command)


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
    from vibench.terminal.console import Bar

    bar = None if quiet else Bar("generating frames", 0)
    try:
        written = synth.generate(
            root,
            recipe,
            overwrite=overwrite,
            progress=None if bar is None else (lambda d, n: bar.update(d, n)),
        )
    finally:
        if bar is not None:
            bar.close()
    print(f"{name}: {len(written)} sequence(s) in {root}")


app.command("fetch")(fetch_command)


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

    from vibench.data.euroc import matrix_field, read_sensor_yaml
    from vibench.data.fetch.converters.rosbag import convert_bag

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
    from vibench.terminal.console import note

    for line in res.notes:
        note(line)
