"""Regenerate the README's figures (docs/figures/*.png) with the vibench command line.

    python docs/make_figures.py [--work DIR] [--keep]

``--keep`` reuses the runs of an earlier call in the work folder (only the predictions and
figures are made again).

What it runs (50 minutes measured on 2 heavily shared CPU cores; the synthetic dataset is
generated on first use):

- ``vibench example`` scored with ``vibench eval``: the box plot (3 methods x 3 seeds x 2
  sequences), the trajectories and the error over time of one sequence;
- on the synthetic dataset with the ``quick`` preset, shortened (3 epochs of 128 samples):
  ``imunet`` (rpr) and ``bnn`` and ``ssf`` (apr, 32x32 input) for the training curves and the
  uncertainty figure; ``ssf`` then predicts with ``--record-gates`` on clean and blurred images
  (severities 2 and 5) and ``bnn`` on images blurred at 5, for the gates and robustness figures.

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
EPOCHS = "3"
SAMPLES = "samples_per_epoch=128"
SEVERITIES = ("2", "5")
#: (method, task, extra options): ssf at 32x32 input and without the test prediction of `train`,
#: since `vibench predict --record-gates` writes it again with its gates.
RUNS = (("imunet", "rpr", ()), ("bnn", "apr", ()),
        ("ssf", "apr", ("--set", "image_size=32", "--no-eval")))


def vibench(*args: object) -> None:
    cmd = [sys.executable, "-m", "vibench", *map(str, args)]
    print("+ vibench " + " ".join(map(str, args)), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def plot(kind: str, *args: object, name: str, style: str = "paper", dpi: str = "150") -> None:
    vibench("plot", kind, *args, "--style", style, "--dpi", dpi, "--out", FIGURES / name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/vibench-figures"),
                        help="Folder for the example and the runs (replaced unless --keep).")
    parser.add_argument("--keep", action="store_true", help="Reuse the runs already in --work.")
    args = parser.parse_args()
    work = args.work
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    shutil.rmtree(work / "demo", ignore_errors=True)
    FIGURES.mkdir(parents=True, exist_ok=True)

    demo = work / "demo"
    vibench("example", demo)
    vibench("eval", demo / "predictions", "--gt", demo / "gt", "-m", "ate", "-m", "med",
            "--out", demo / "results.json", "-q")
    plot("box", demo / "results.json", "-m", "ate", "--by", "sequence", name="box.png")
    seq = sorted(p.name for p in (demo / "predictions").glob("*/seed-0/*.tum"))[0]
    one_seq = sorted((demo / "predictions").glob(f"*/seed-0/{seq}"))
    plot("traj", *one_seq, "--gt", demo / "gt", name="traj.png")
    plot("error", *one_seq, "--gt", demo / "gt", "-m", "ate", name="error.png")

    runs = work / "runs"
    if not args.keep:
        for method, task, extra in RUNS:
            vibench("train", "-m", method, "-d", "synthetic", "--task", task, "--epochs", EPOCHS,
                    "--set", SAMPLES, *extra, "--out", runs, "-q")
    run_of = {m: runs / "synthetic" / "default" / t / m / "seed-0" for m, t, _ in RUNS}
    plot("curves", *run_of.values(), name="curves.png")
    plot("uncertainty", run_of["bnn"], name="uncertainty.png", style="default", dpi="90")
    vibench("predict", run_of["ssf"], "--record-gates")
    for sev in SEVERITIES:
        vibench("predict", run_of["ssf"], "--record-gates", "--corrupt", f"blur:{sev}")
    vibench("predict", run_of["bnn"], "--corrupt", f"blur:{SEVERITIES[-1]}")
    plot("gates", run_of["ssf"], name="gates.png")
    plot("robustness", run_of["ssf"], run_of["bnn"], "-m", "med", name="robustness.png")
    vibench("report", runs, "--out", work / "report.html")
    print(f"figures in {FIGURES}; report of the runs in {work / 'report.html'}")


if __name__ == "__main__":
    main()
