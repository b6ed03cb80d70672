"""Regenerate the README's figures (docs/figures/*.png) from the reproduction's bench folder.

    vibench bench experiments/synthetic.yaml --jobs 2 --out runs/bench/synthetic   # first, once
    python docs/make_figures.py [--bench runs/bench/synthetic] [--work DIR] [--keep]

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
- robustness: PoseNet, MMTM and BNN (apr) against blur severity.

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
    parser.add_argument("--bench", type=Path, default=Path("runs/bench/synthetic"),
                        help="A finished `vibench bench experiments/synthetic.yaml` folder.")
    parser.add_argument("--work", type=Path, default=Path("/tmp/vibench-figures"),
                        help="Folder for the copied runs predicted on corrupted images.")
    parser.add_argument("--keep", action="store_true", help="Reuse the copies already in --work.")
    args = parser.parse_args()
    from vibench.bench.experiment import load_experiment
    from vibench.bench.plan import expand

    planned = expand(load_experiment(HERE.parent / "experiments" / "synthetic.yaml"), args.bench)
    folders = {(r.task, r.method, r.seed): r.path for r in planned}

    def run(task: str, method: str, seed: int = 0) -> Path:
        folder = folders.get((task, method, seed))
        if folder is None or not (folder / "results.json").is_file():
            sys.exit(f"error: {args.bench}: no finished {method} ({task}) run of seed {seed}; run "
                     f"`vibench bench experiments/synthetic.yaml --out {args.bench}` first")
        return folder

    if not args.keep:
        shutil.rmtree(args.work, ignore_errors=True)
    FIGURES.mkdir(parents=True, exist_ok=True)

    # the learned methods (mean-pose's 2.9 m would squash the boxes' scale)
    apr_runs = [p for (task, method, _), p in sorted(folders.items()) if task == "apr"
                and method != "mean-pose" and (p / "results.json").is_file()]
    plot("box", *apr_runs, "-m", "med", "--quantity", "position", name="box.png")
    one_seq = [run("apr", m) / "predictions" / f"{SEQUENCE}.tum" for m in TRAJ_METHODS]
    plot("traj", *one_seq, name="traj.png")
    plot("error", *one_seq, "-m", "ate", name="error.png")
    plot("curves", *(run(t, m) for t, m in CURVES), name="curves.png")
    plot("uncertainty", run("apr", "bnn"), name="uncertainty.png", style="default", dpi="90")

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
    plot("gates", copies["mmtm"], name="gates.png")
    plot("robustness", *copies.values(), "-m", "med", name="robustness.png")
    print(f"figures in {FIGURES}")


if __name__ == "__main__":
    main()
