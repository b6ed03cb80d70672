"""Regenerate the README's figures (docs/figures/*.png) from the reproduction's bench folder.

    vibench bench experiments/synthetic.yaml --jobs 2 --out runs/bench/synthetic   # first, once
    python docs/make_figures.py [--bench runs/bench/synthetic] [--work DIR] [--keep]
                                [--study runs/bench-tune/tune/loss-weights] [--only box,tune,...]

Every figure is drawn by ``vibench plot`` from files the bench wrote (records, run folders,
predictions, ``metrics.csv``); nothing is retrained. The runs that are predicted again on
corrupted images (MMTM and SSF for the gates, PoseNet, MMTM and BNN for the robustness figure)
are copied into ``--work`` first (without ``last.pt``), so the bench folder is never modified.
Run it with the ``VIBENCH_DATA`` the bench used (the ground truth is found through the
predictions' ``# dataset:`` headers). ``--keep`` reuses the corrupted predictions of an earlier
call in the work folder.

- box: the APR median position error over 3 seeds x 2 test sequences per learned method;
- traj / error: seed 0 of PoseNet, APR-RPR+PGO and MMTM on the first test sequence;
- curves: training and validation curves of seed 0 of PoseNet, IMUNet, FlowNet and MMTM (apr);
- uncertainty: seed 0 of ``bnn`` (apr) on the test split;
- gates: MMTM (apr) excitations, clean against blur at severities 1, 3 and 5;
- robustness: PoseNet, MMTM and BNN (apr) against blur severity;
- tune: the study of ``benchmarks/bench_tune.py`` (``--study``, its folder holding ``study.db``;
  skipped with a note where there is none).

``--only`` draws some of them (names as above), e.g. ``--only box,traj,error`` after a change of
colours, without predicting the corrupted copies again.

Figures are written with ``--style paper --dpi 150`` (one LaTeX column, small files); the
three-panel uncertainty figure with the default style at 90 dpi.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
FIGURES = HERE / "figures"
SEVERITIES = ("1", "3", "5")
SEQUENCE = "test_0"
TRAJ_METHODS = ("posenet", "apr-rpr-pgo", "mmtm")
CURVES = (("apr", "posenet"), ("rpr", "imunet"), ("rpr", "flownet"), ("apr", "mmtm"))
#: runs predicted again on corrupted images: (task, method, record gates)
CORRUPTED = (("apr", "mmtm", True), ("apr", "posenet", False), ("apr", "bnn", False))
FIGURES_DRAWN = ("box", "traj", "error", "curves", "uncertainty", "gates", "robustness", "tune")


def vibench(*args: object) -> None:
    cmd = [sys.executable, "-m", "vibench", *map(str, args)]
    print("+ vibench " + " ".join(map(str, args)), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def plot(kind: str, *args: object, name: str, style: str = "paper", dpi: str = "150") -> None:
    vibench("plot", kind, *args, "--style", style, "--dpi", dpi, "--out", FIGURES / name)


def copy_run(src: Path, dst: Path) -> Path:
    """A copy of a finished run folder without its resume checkpoint (``last.pt``)."""
    if not dst.exists():
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("last.pt"))
    return dst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--bench",
        type=Path,
        default=Path("runs/bench/synthetic"),
        help="A finished `vibench bench experiments/synthetic.yaml` folder.",
    )
    parser.add_argument(
        "--work",
        type=Path,
        default=Path("/tmp/vibench-figures"),
        help="Folder for the copied runs predicted on corrupted images.",
    )
    parser.add_argument("--keep", action="store_true", help="Reuse the copies already in --work.")
    parser.add_argument(
        "--study",
        type=Path,
        default=Path("runs/bench-tune/tune/loss-weights"),
        help="The study folder of benchmarks/bench_tune.py (for tune.png).",
    )
    parser.add_argument(
        "--only",
        default=",".join(FIGURES_DRAWN),
        help="Comma-separated figures to draw: " + ", ".join(FIGURES_DRAWN),
    )
    args = parser.parse_args()
    only = set(args.only.split(","))
    if only - set(FIGURES_DRAWN):
        sys.exit(
            f"error: --only {args.only}: unknown figure(s) "
            f"{', '.join(sorted(only - set(FIGURES_DRAWN)))}; known: {', '.join(FIGURES_DRAWN)}"
        )
    from vibench.bench.experiment import load_experiment
    from vibench.bench.plan import expand

    planned = expand(load_experiment(HERE.parent / "experiments" / "synthetic.yaml"), args.bench)
    folders = {(r.task, r.method, r.seed): r.path for r in planned}

    def run(task: str, method: str, seed: int = 0) -> Path:
        folder = folders.get((task, method, seed))
        if folder is None or not (folder / "results.json").is_file():
            sys.exit(
                f"error: {args.bench}: no finished {method} ({task}) run of seed {seed}; run "
                f"`vibench bench experiments/synthetic.yaml --out {args.bench}` first"
            )
        return folder

    FIGURES.mkdir(parents=True, exist_ok=True)
    # the learned methods (mean-pose's 2.9 m would squash the boxes' scale)
    apr_runs = [
        p
        for (task, method, _), p in sorted(folders.items())
        if task == "apr" and method != "mean-pose" and (p / "results.json").is_file()
    ]
    one_seq = (
        [run("apr", m) / "predictions" / f"{SEQUENCE}.tum" for m in TRAJ_METHODS]
        if only & {"traj", "error"}
        else []
    )
    if "box" in only:
        plot("box", *apr_runs, "-m", "med", "--quantity", "position", name="box.png")
    if "traj" in only:
        plot("traj", *one_seq, name="traj.png")
    if "error" in only:
        plot("error", *one_seq, "-m", "ate", name="error.png")
    if "curves" in only:
        plot("curves", *(run(t, m) for t, m in CURVES), name="curves.png")
    if "uncertainty" in only:
        plot("uncertainty", run("apr", "bnn"), name="uncertainty.png", style="default", dpi="90")
    if "tune" in only:
        if (args.study / "study.db").is_file():
            plot("tune", args.study, name="tune.png")
        else:
            print(f"no study at {args.study} (run benchmarks/bench_tune.py first): no tune.png")

    if only & {"gates", "robustness"}:
        if not args.keep:
            shutil.rmtree(args.work, ignore_errors=True)
        copies = {}
        for task, method, gates in CORRUPTED:
            copy = args.work / task / method
            fresh = not copy.exists()
            copies[method] = copy_run(run(task, method), copy)
            if not fresh:
                continue
            flags = ("--record-gates",) if gates else ()
            if gates:
                vibench("predict", copy, *flags)
            for sev in SEVERITIES:
                vibench("predict", copy, *flags, "--corrupt", f"blur:{sev}")
        if "gates" in only:
            plot("gates", copies["mmtm"], name="gates.png")
        if "robustness" in only:
            plot("robustness", *copies.values(), "-m", "med", name="robustness.png")
    print(f"figures in {FIGURES}")


if __name__ == "__main__":
    main()
