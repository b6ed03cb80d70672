"""``vibench eval``: score trajectories against ground truth."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

from vibench.cli._common import (
    check_output_file,
    check_output_folder,
    cli_errors,
    console,
)
from vibench.cli.options import DataRoot, DatasetsFile

_PROGRESS_MIN_FILES = 20


@cli_errors
def eval_command(
    paths: Annotated[
        list[Path],
        typer.Argument(
            metavar="PATH",
            help="Estimate trajectory files or folders of them (searched recursively).",
            show_default=False,
        ),
    ],
    gt: Annotated[
        Path | None,
        typer.Option(
            "--gt", metavar="PATH", help="Ground truth: a file, or a folder matched by sequence name."
        ),
    ] = None,
    metric: Annotated[
        list[str] | None,
        typer.Option(
            "--metric",
            "-m",
            metavar="NAME",
            help="Metric name (repeatable); see `vibench metrics`. [default: ate]",
        ),
    ] = None,
    align: Annotated[
        str | None,
        typer.Option(
            metavar="MODE", help="none | origin | se3 | sim3 | scale | posyaw. [default: each metric's own]"
        ),
    ] = None,
    align_frames: Annotated[
        int | None,
        typer.Option(metavar="N", help="Estimate the alignment from the first N matched pairs only."),
    ] = None,
    max_diff: Annotated[
        float, typer.Option(metavar="SECONDS", help="Association window in seconds (evo: 0.01).")
    ] = 0.01,
    t_offset: Annotated[
        float, typer.Option(metavar="SECONDS", help="Seconds added to the estimate's timestamps.")
    ] = 0.0,
    sync: Annotated[str, typer.Option(metavar="MODE", help="nearest | interpolate.")] = "nearest",
    delta: Annotated[
        float | None, typer.Option(metavar="N", help="rpe/rre pair distance. [default: 1]")
    ] = None,
    delta_unit: Annotated[str, typer.Option(metavar="UNIT", help="frames | m.")] = "frames",
    delta_tol: Annotated[
        float, typer.Option(metavar="FRACTION", help="Relative tolerance of metre deltas.")
    ] = 0.1,
    all_pairs: Annotated[
        bool, typer.Option("--all-pairs", help="rpe/rre: all overlapping pairs instead of consecutive ones.")
    ] = False,
    pairs_from_reference: Annotated[
        bool, typer.Option("--pairs-from-reference", help="rpe/rre: select pairs on the reference path.")
    ] = False,
    est_format: Annotated[
        str, typer.Option(metavar="FORMAT", help="auto | tum | euroc | kitti | penncosyvio.")
    ] = "auto",
    gt_format: Annotated[
        str, typer.Option(metavar="FORMAT", help="auto | tum | euroc | kitti | penncosyvio.")
    ] = "auto",
    est_times: Annotated[
        Path | None, typer.Option(metavar="FILE", help="KITTI times file of the estimate.")
    ] = None,
    gt_times: Annotated[
        Path | None, typer.Option(metavar="FILE", help="KITTI times file of the ground truth.")
    ] = None,
    duplicates: Annotated[
        str,
        typer.Option(
            metavar="POLICY",
            help="Duplicate timestamps: keep (every pose, as evo) | first (the first pose of each) | error.",
        ),
    ] = "keep",
    fmt: Annotated[
        str, typer.Option("--format", "-f", metavar="FORMAT", help="table | markdown | latex | csv | json.")
    ] = "table",
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", metavar="FILE", help="Also write the results to FILE (.json, .csv, .md or .tex)."
        ),
    ] = None,
    save_results: Annotated[
        Path | None,
        typer.Option(
            "--save-results",
            metavar="DIR",
            help="Write evo-compatible result zips (readable by evo_res) into DIR.",
        ),
    ] = None,
    save_trajectories: Annotated[
        Path | None,
        typer.Option(
            "--save-trajectories",
            metavar="DIR",
            help="Write each estimate as DIR/<method>-<sequence>-seed<n>.tum and its ground truth as "
            "DIR/groundtruth/<sequence>.tum, so evo_traj legends tell them apart.",
        ),
    ] = None,
    data_root: DataRoot = None,
    datasets: DatasetsFile = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    verbose: Annotated[
        bool,
        typer.Option(
            "--verbose",
            "-v",
            help="Also print each estimate's association and alignment (pairs, scale, ...).",
        ),
    ] = False,
    evo_align: Annotated[
        bool, typer.Option("-a", help="As evo's -a: align SE(3) (with -s: Sim(3)); the same as --align se3.")
    ] = False,
    correct_scale: Annotated[
        bool,
        typer.Option("--correct-scale", "-s", help="As evo's -s: correct the scale (with -a: --align sim3)."),
    ] = False,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            metavar="FILE",
            help="Also draw the aligned estimates over the ground truth (as plot traj): .png, .pdf, .svg.",
        ),
    ] = None,
    plane: Annotated[str, typer.Option(metavar="PLANE", help="--plot's plane: xy | xz | yz | 3d.")] = "xy",
) -> None:
    """Score estimate trajectories against ground truth with evo-compatible numbers.

    evo's order also works: `vibench eval [tum|euroc|kitti] REF EST` (two files, no --gt)
    scores EST against REF."""
    from vibench.api import MetricOptions
    from vibench.errors import UnknownNameError, VibenchError
    from vibench.evaluation import report
    from vibench.evaluation.evaluate import (
        EvalSettings,
        evaluate_files,
        expand_estimates,
    )
    from vibench.io_utils import write_text_atomic

    if fmt not in report.OUTPUT_FORMATS:
        raise UnknownNameError("format", fmt, report.OUTPUT_FORMATS)
    align = _evo_alignment(align, evo_align, correct_scale)
    paths, gt = _evo_order(paths, gt)
    if plot is not None:
        from vibench.plot import style as st
        from vibench.plot import trajectories as tr

        check_output_file(plot, "--plot", "a figure file (.png, .pdf or .svg)")
        st.format_of(plot)
        if plane not in tr.PLANES:
            raise UnknownNameError("plane", plane, tr.PLANES)
    if out is not None:
        check_output_file(out, "--out", "a file (.json, .csv, .md or .tex)")
    out_fmt = None
    if out is not None:
        try:
            out_fmt = report.format_from_suffix(str(out))
        except VibenchError as exc:
            raise VibenchError(f"--out {out}: {exc}") from None
    if save_results is not None:
        check_output_folder(save_results, "--save-results", "the result zips")
    if save_trajectories is not None:
        check_output_folder(save_trajectories, "--save-trajectories", "the trajectory files")
    files = expand_estimates(paths, gt)
    settings = EvalSettings(
        # one file asked for is one file failed (as evo refuses it); a batch goes on with NaN
        # records and a warning per degenerate file
        on_degenerate="error" if len(files) == 1 else "nan",
        metrics=metric or ["ate"],
        align=align,
        align_frames=align_frames,
        max_diff=max_diff,
        t_offset=t_offset,
        sync=sync,
        est_format=est_format,
        gt_format=gt_format,
        est_times=str(est_times) if est_times else None,
        gt_times=str(gt_times) if gt_times else None,
        duplicates=duplicates,
        data_root=str(data_root) if data_root else None,
        datasets_file=str(datasets) if datasets else None,
        options=MetricOptions(
            delta=delta,
            delta_unit=delta_unit,
            all_pairs=all_pairs,
            pairs_from_reference=pairs_from_reference,
            delta_tol=delta_tol,
        ),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        if len(files) >= _PROGRESS_MIN_FILES and not quiet:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TimeRemainingColumn,
            )

            with Progress(
                "[progress.description]{task.description}",
                BarColumn(),
                MofNCompleteColumn(),
                TimeRemainingColumn(),
                console=console(stderr=True),
                transient=True,
            ) as bar:
                task = bar.add_task("scoring", total=len(files))
                results = evaluate_files(
                    files, gt, settings, progress=lambda k, n, p: bar.update(task, completed=k)
                )
        else:
            results = evaluate_files(files, gt, settings)
    records = [r.record for r in results]
    # All computed: only now write anything, so a failure never leaves partial output.
    written: list[str] = []
    try:
        if save_results is not None:
            from vibench.evaluation.evo_results import save_all

            zips = save_all(save_results, results)
            written.append(f"wrote {len(zips)} evo result zip(s) to {save_results}")
        if save_trajectories is not None:
            from vibench.evaluation.evo_trajectories import (
                save_trajectories as save_tum,
            )

            tums = save_tum(save_trajectories, results, settings)
            written.append(
                f"wrote {len(tums)} estimate(s) and their ground truth for evo_traj to {save_trajectories}"
            )
        if out is not None and out_fmt is not None:
            write_text_atomic(out, report.render(records, out_fmt))
            written.append(f"wrote {len(records)} record(s) to {out}")
        if plot is not None:
            from vibench.plot import style as st
            from vibench.plot import trajectories as tr

            with st.rc("default"):
                st.save(tr.trajectory_figure(tr.scored(results), plane), plot, None, "default")
            written.append(f"wrote {plot}")
    except OSError as exc:
        from vibench.errors import VibenchError

        where = exc.filename or out or save_results or save_trajectories
        raise VibenchError(f"{where}: cannot write ({exc.strerror or exc})") from None
    if verbose:
        from vibench.evaluation.detail import detail_lines

        for line in detail_lines(results):
            print(line, file=sys.stderr)
    if fmt == "table":
        report.print_rich(records, console())
    else:
        print(report.render(records, fmt), end="")
    for line in written:
        print(f"vibench: {line}", file=sys.stderr)


_EVO_FORMATS = ("tum", "euroc", "kitti")


def _evo_alignment(align: str | None, evo_align: bool, correct_scale: bool) -> str | None:
    """evo's -a / -s (and -as) as an alignment mode; one way of asking at a time."""
    from vibench.errors import VibenchError

    if not (evo_align or correct_scale):
        return align
    if align is not None:
        raise VibenchError("give either --align MODE or evo's -a/-s, not both")
    return "sim3" if evo_align and correct_scale else "se3" if evo_align else "scale"


def _evo_order(paths: list[Path], gt: Path | None) -> tuple[list[Path], Path | None]:
    """``[tum|euroc|kitti] REF EST`` as evo users type it: with no --gt, a leading format word
    (not a file) is dropped (formats are detected), and two files are reference then estimate,
    as evo reads them -- unless the first names its own ground truth (a ``# dataset:`` header)."""
    if paths and str(paths[0]) in _EVO_FORMATS and not paths[0].exists():
        paths = paths[1:]
    if gt is not None or len(paths) != 2 or not all(p.is_file() for p in paths):
        return paths, gt
    from vibench.trajectory.text import header_meta

    if any(header_meta(p).get("dataset") for p in paths):
        return paths, gt
    print(
        f"vibench: scoring {paths[1]} against {paths[0]} (evo's order: reference first; --gt names it)",
        file=sys.stderr,
    )
    return [paths[1]], paths[0]
