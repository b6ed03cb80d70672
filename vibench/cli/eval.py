"""``vibench eval``: score trajectories against ground truth."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import (
    check_output_file,
    check_output_folder,
    cli_errors,
    console,
)
from vibench.cli.options import DataRoot, DatasetsFile

_PROGRESS_MIN_FILES = 20


PathsOpt = Annotated[
    list[Path],
    typer.Argument(
        metavar="PATH",
        help="Estimate trajectory files or folders of them (searched recursively).",
        show_default=False,
    ),
]
GtOpt = Annotated[
    Path | None,
    typer.Option("--gt", metavar="PATH", help="Ground truth: a file, or a folder matched by sequence name."),
]
MetricOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--metric",
        "-m",
        metavar="NAME",
        help="Metric name (repeatable); see `vibench metrics`. [default: ate]",
    ),
]
AlignOpt = Annotated[
    str | None,
    typer.Option(
        metavar="MODE", help="none | origin | se3 | sim3 | scale | posyaw. [default: each metric's own]"
    ),
]
AlignFramesOpt = Annotated[
    int | None,
    typer.Option(metavar="N", help="Estimate the alignment from the first N matched pairs only."),
]
MaxDiffOpt = Annotated[
    float, typer.Option(metavar="SECONDS", help="Association window in seconds (evo: 0.01).")
]
TOffsetOpt = Annotated[
    float, typer.Option(metavar="SECONDS", help="Seconds added to the estimate's timestamps.")
]
SyncOpt = Annotated[str, typer.Option(metavar="MODE", help="nearest | interpolate.")]
DeltaOpt = Annotated[float | None, typer.Option(metavar="N", help="rpe/rre pair distance. [default: 1]")]
DeltaUnitOpt = Annotated[str, typer.Option(metavar="UNIT", help="frames | m.")]
DeltaTolOpt = Annotated[float, typer.Option(metavar="FRACTION", help="Relative tolerance of metre deltas.")]
AllPairsOpt = Annotated[
    bool, typer.Option("--all-pairs", help="rpe/rre: all overlapping pairs instead of consecutive ones.")
]
PairsFromReferenceOpt = Annotated[
    bool, typer.Option("--pairs-from-reference", help="rpe/rre: select pairs on the reference path.")
]
EstFormatOpt = Annotated[
    str, typer.Option(metavar="FORMAT", help="auto | tum | euroc | kitti | penncosyvio.")
]
GtFormatOpt = Annotated[str, typer.Option(metavar="FORMAT", help="auto | tum | euroc | kitti | penncosyvio.")]
EstTimesOpt = Annotated[Path | None, typer.Option(metavar="FILE", help="KITTI times file of the estimate.")]
GtTimesOpt = Annotated[
    Path | None, typer.Option(metavar="FILE", help="KITTI times file of the ground truth.")
]
DuplicatesOpt = Annotated[
    str,
    typer.Option(
        metavar="POLICY",
        help="Duplicate timestamps: keep (every pose, as evo) | first (the first pose of each) | error.",
    ),
]
FmtOpt = Annotated[
    str, typer.Option("--format", "-f", metavar="FORMAT", help="table | markdown | latex | csv | json.")
]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out", "-o", metavar="FILE", help="Also write the results to FILE (.json, .csv, .md or .tex)."
    ),
]
SaveResultsOpt = Annotated[
    Path | None,
    typer.Option(
        "--save-results",
        metavar="DIR",
        help="Write evo-compatible result zips (readable by evo_res) into DIR.",
    ),
]
SaveTrajectoriesOpt = Annotated[
    Path | None,
    typer.Option(
        "--save-trajectories",
        metavar="DIR",
        help="Write each estimate as DIR/<method>-<sequence>-seed<n>.tum and its ground truth as "
        "DIR/groundtruth/<sequence>.tum, so evo_traj legends tell them apart.",
    ),
]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")]
VerboseOpt = Annotated[
    bool,
    typer.Option(
        "--verbose",
        "-v",
        help="Also print each estimate's association and alignment (pairs, scale, ...).",
    ),
]
EvoAlignOpt = Annotated[
    bool, typer.Option("-a", help="As evo's -a: align SE(3) (with -s: Sim(3)); the same as --align se3.")
]
CorrectScaleOpt = Annotated[
    bool,
    typer.Option("--correct-scale", "-s", help="As evo's -s: correct the scale (with -a: --align sim3)."),
]
PlotOpt = Annotated[
    Path | None,
    typer.Option(
        "--plot",
        metavar="FILE",
        help="Also draw the aligned estimates over the ground truth (as plot traj): .png, .pdf, .svg.",
    ),
]
PlaneOpt = Annotated[str, typer.Option(metavar="PLANE", help="--plot's plane: xy | xz | yz | 3d.")]


@cli_errors
def eval_command(
    paths: PathsOpt,
    gt: GtOpt = None,
    metric: MetricOpt = None,
    align: AlignOpt = None,
    align_frames: AlignFramesOpt = None,
    max_diff: MaxDiffOpt = 0.01,
    t_offset: TOffsetOpt = 0.0,
    sync: SyncOpt = "nearest",
    delta: DeltaOpt = None,
    delta_unit: DeltaUnitOpt = "frames",
    delta_tol: DeltaTolOpt = 0.1,
    all_pairs: AllPairsOpt = False,
    pairs_from_reference: PairsFromReferenceOpt = False,
    est_format: EstFormatOpt = "auto",
    gt_format: GtFormatOpt = "auto",
    est_times: EstTimesOpt = None,
    gt_times: GtTimesOpt = None,
    duplicates: DuplicatesOpt = "keep",
    fmt: FmtOpt = "table",
    out: OutOpt = None,
    save_results: SaveResultsOpt = None,
    save_trajectories: SaveTrajectoriesOpt = None,
    data_root: DataRoot = None,
    datasets: DatasetsFile = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = False,
    evo_align: EvoAlignOpt = False,
    correct_scale: CorrectScaleOpt = False,
    plot: PlotOpt = None,
    plane: PlaneOpt = "xy",
) -> None:
    """Score estimate trajectories against ground truth with evo-compatible numbers.

    evo's order also works: `vibench eval [tum|euroc|kitti] REF EST` (two files, no --gt)
    scores EST against REF."""
    from vibench.errors import UnknownNameError
    from vibench.evaluation import report
    from vibench.evaluation.scoring import score

    if fmt not in report.OUTPUT_FORMATS:
        raise UnknownNameError("format", fmt, report.OUTPUT_FORMATS)
    paths, gt = _evo_order(paths, gt)
    _check_outputs(out, save_results, save_trajectories, plot, plane)
    bar = _ScoringBar(quiet)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        scores = score(
            paths,
            gt,
            metrics=metric or ["ate"],
            align=_evo_alignment(align, evo_align, correct_scale),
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
            delta=delta,
            delta_unit=delta_unit,
            all_pairs=all_pairs,
            pairs_from_reference=pairs_from_reference,
            delta_tol=delta_tol,
            progress=bar.update,
        )
    bar.close()
    # all computed: only now is anything written, so a failure never leaves partial output
    written = scores.save(out, results_dir=save_results, trajectories_dir=save_trajectories)
    if plot is not None:
        written.append(_plot(scores, plot, plane))
    for line in scores.detail() if verbose else []:
        print(line, file=sys.stderr)
    if fmt == "table":
        report.print_rich(scores.records, console())
    else:
        print(scores.table(fmt), end="")
    for line in written:
        print(f"vibench: {line}", file=sys.stderr)


class _ScoringBar:
    """The progress of a batch of 20 estimates or more (console.Bar; none when quiet)."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.bar: Any = None

    def update(self, done: int, total: int, path: Path) -> None:
        from vibench.terminal.console import Bar

        if self.quiet or total < _PROGRESS_MIN_FILES:
            return
        if self.bar is None:
            self.bar = Bar("scoring", total)
        self.bar.update(done)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _check_outputs(
    out: Path | None, results: Path | None, trajectories: Path | None, plot: Path | None, plane: str
) -> None:
    """Every output named can be written, before any scoring."""
    from vibench.errors import UnknownNameError, VibenchError
    from vibench.evaluation import report

    if out is not None:
        check_output_file(out, "--out", "a file (.json, .csv, .md or .tex)")
        try:
            report.format_from_suffix(str(out))
        except VibenchError as exc:
            raise VibenchError(f"--out {out}: {exc}") from None
    if results is not None:
        check_output_folder(results, "--save-results", "the result zips")
    if trajectories is not None:
        check_output_folder(trajectories, "--save-trajectories", "the trajectory files")
    if plot is not None:
        from vibench.plot import style as st
        from vibench.plot import trajectories as tr

        check_output_file(plot, "--plot", "a figure file (.png, .pdf or .svg)")
        st.format_of(plot)
        if plane not in tr.PLANES:
            raise UnknownNameError("plane", plane, tr.PLANES)


def _plot(scores: Any, plot: Path, plane: str) -> str:
    """The aligned estimates over their ground truth, as `vibench plot traj` draws them."""
    from vibench.plot import style as st
    from vibench.plot import trajectories as tr

    with st.rc("default"):
        st.save(tr.trajectory_figure(tr.scored(scores.results), plane), plot, None, "default")
    return f"wrote {plot}"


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
