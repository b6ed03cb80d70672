"""Is the BNN's uncertainty learned and calibrated? Measured on the synthetic dataset.

    python benchmarks/bench_bnn.py [--out DIR] [--baselines DIR] [--tasks apr,rpr]
        [--corrupt blur,salt-pepper,occlusion] [--set KEY=VALUE ...]
    python benchmarks/bench_bnn.py --bench runs/bench/synthetic [--out DIR]   # no training

``--bench``: measure seed 0's ``bnn`` runs of the reproduction's bench folder instead (copied
into --out first, so the corrupted predictions never land in the bench's folders).

Trains (or reuses, under --out, default runs/bnn) the baselines and ``bnn`` with the quick preset,
``bnn`` starting from the baselines as in the reproduction (``--baselines``: trained baselines
under another folder, so that ``bnn`` variants given by ``--set`` train into their own --out
from the same start). First, what ``bnn`` recorded on the *validation* split at its selected
epoch (``metrics.csv``: NLL, Spearman's rho, the fitted variance scale), the figures its options
are chosen by. Then, per task, on the test split:

- Spearman's rank correlation between the predicted variance (sum over the three axes) and the
  squared error of the mean prediction (apr: the position; rpr: Δp), pooled over the test poses;
- the Gaussian negative log-likelihood of the errors (per pose, three axes, nats) under the
  predicted variances, against a constant variance per axis fitted on the *validation* split (the
  best a model without per-sample uncertainty can do without looking at test);
- the same rho with the aleatoric variance alone (``mc_samples=0``: no Monte-Carlo dropout);
- the mean predicted variance on clean images and for each ``--corrupt`` severity 1-5 (the paper's
  claim: the BNN's uncertainty flags hard images), beside the mean squared error at that level
  (a calibrated variance rises where the errors rise);
- the prediction time of the test split with and without the Monte-Carlo passes.

Prints one table per task with the targets beside the measured values.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np


def squared_errors(task: str, folder: Path, loader, sequences: list[str]):
    """(variances (N, 3), squared errors (N, 3)) over the test files in ``folder``."""
    from vibench import geometry
    from vibench.trajectory import read_trajectory

    var_all, sq_all = [], []
    for name in sequences:
        seq = loader.sequence(name)
        var_rows = np.loadtxt(folder / f"{name}.variance.txt", comments="#", dtype=object, ndmin=2)
        # nanosecond stamps do not survive float64: parse them as integers
        var_t, var = var_rows[:, 0].astype(np.int64), var_rows[:, 1:4].astype(np.float64)
        if task == "apr":
            est = read_trajectory(folder / f"{name}.tum")
            gt = seq.poses_at(est.t_ns)
            sq = (est.xyz - gt.xyz) ** 2
            assert np.array_equal(est.t_ns, var_t)
        else:
            data = np.loadtxt(folder / f"{name}.relative.txt", comments="#", dtype=object, ndmin=2)
            t = data[:, :2].astype(np.int64)
            dp = data[:, 2:5].astype(np.float64)
            a, b = seq.poses_at(t[:, 0]), seq.poses_at(t[:, 1])
            sq = (dp - geometry.relative(a.xyz, a.q, b.xyz, b.q)[0]) ** 2
            assert np.array_equal(t[:, 1], var_t)
        var_all.append(var)
        sq_all.append(sq)
    return np.concatenate(var_all), np.concatenate(sq_all)


def validation_errors(run: Path, passes: list[int]) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """Squared errors (N, 3) of the run's best model on its validation split, and its predicted
    variances (N, 3) with each number of Monte-Carlo dropout passes in ``passes`` (the run's own
    validation-fitted scale applied; the errors do not depend on the passes)."""
    import torch

    from vibench import geometry
    from vibench.engine.predict import collect_outputs
    from vibench.engine.runs import checkpoint as ckpt
    from vibench.engine.session import pick_device, session_from_run
    from vibench.engine.train import build_training_data, image_channels

    session, _ = session_from_run(run)
    _, val, stats = build_training_data(session)
    model = session.method.build(session.model_context(stats, image_channels(val)))
    ckpt.load_model_state(model, ckpt.load(session.run.checkpoint("best")), run)
    device = pick_device("cpu")
    sq_all, var_all = [], {n: [] for n in passes}
    original = session.method
    for ds in val.datasets:
        seq = session.loader.sequence(ds.data.name.split("/", 1)[1])
        for n in passes:
            session.method = type(original)(original.task, {**original.opts, "mc_samples": n})
            session.method.context = original.context
            with torch.no_grad():
                pred = collect_outputs(session, model, ds, device, record_gates=False)
            t = pred["t_ns"].astype(np.int64)
            key = "var_p" if session.task == "apr" else "var_dp"
            keep = slice(None) if session.task == "apr" else t[:, 0] != t[:, 1]
            var_all[n].append(pred[key][keep])
        if session.task == "apr":
            sq_all.append((pred["p"] - seq.poses_at(t).xyz) ** 2)
        else:
            a, b = seq.poses_at(t[keep, 0]), seq.poses_at(t[keep, 1])
            sq_all.append((pred["dp"][keep] - geometry.relative(a.xyz, a.q, b.xyz, b.q)[0]) ** 2)
    session.method = original
    return np.concatenate(sq_all), {n: np.concatenate(v) for n, v in var_all.items()}


def nll(sq: np.ndarray, var: np.ndarray) -> float:
    """Mean Gaussian negative log-likelihood per pose (three independent axes), nats."""
    var = np.broadcast_to(var, sq.shape)
    return float(np.mean(np.sum(0.5 * (sq / var + np.log(2 * math.pi * var)), axis=1)))


def selected_row(run: Path) -> dict[str, str]:
    """The metrics.csv row of the epoch model selection kept (the last marked best)."""
    rows = list(csv.DictReader(open(run / "metrics.csv")))
    return [r for r in rows if r["best"] == "True"][-1]


def timed_predict(run: Path, **kw) -> float:
    from vibench.engine.predict import predict_run

    t0 = time.perf_counter()
    predict_run(run, quiet=True, **kw)
    return time.perf_counter() - t0


def bench_runs(
    bench: Path, out: Path, tasks: list[str], experiment_file: Path | None = None
) -> dict[str, Path]:
    """Seed 0's bnn run per task of a bench folder (of ``experiment_file``, default the
    reproduction's experiments/synthetic.yaml), copied under ``out`` (without ``last.pt``) so
    that the corrupted predictions never land in the bench's folders."""
    import shutil

    from vibench.bench.experiment import load_experiment
    from vibench.bench.plan import expand

    experiment = load_experiment(
        experiment_file or Path(__file__).resolve().parents[1] / "experiments" / "synthetic.yaml"
    )
    found = {}
    for r in expand(experiment, bench, only={"method": {"bnn"}, "seed": {"0"}}):
        if r.method != "bnn" or r.task not in tasks:  # expand() adds the runs bnn depends on
            continue
        if not (r.path / "results.json").is_file():
            sys.exit(f"error: {r.path}: not a finished run; run the bench first")
        copy = out / "bench-copies" / r.task
        if not copy.exists():
            shutil.copytree(r.path, copy, ignore=shutil.ignore_patterns("last.pt"))
        found[r.task] = copy
    missing = [t for t in tasks if t not in found]
    if missing:
        sys.exit(f"error: {bench}: no bnn run of task(s) {', '.join(missing)}")
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/bnn"))
    parser.add_argument(
        "--baselines", type=Path, default=None, help="trained baselines under this folder (default: --out)"
    )
    parser.add_argument(
        "--bench",
        type=Path,
        default=None,
        help="measure seed 0's bnn runs of this `vibench bench "
        "experiments/synthetic.yaml` folder (copied into --out) instead "
        "of training",
    )
    parser.add_argument(
        "--experiment",
        type=Path,
        default=None,
        help="with --bench: the experiment file whose bnn runs to measure "
        "(default: experiments/synthetic.yaml)",
    )
    parser.add_argument("--tasks", default="apr,rpr")
    parser.add_argument("--corrupt", default="blur,salt-pepper,occlusion")
    parser.add_argument(
        "--val-mc", default="8,32", help="also score these numbers of MC passes on validation"
    )
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        help="a bnn option for this measurement (repeatable)",
    )
    args = parser.parse_args()
    from scipy.stats import spearmanr

    from vibench.data.loaders import open_dataset
    from vibench.engine.predict import predict_run
    from vibench.engine.session import RunRequest, open_session
    from vibench.quickstart import baseline_init_sets, run_quickstart

    tasks = [t for t in args.tasks.split(",") if t]
    if args.bench is not None:
        runs = bench_runs(args.bench, args.out, tasks, args.experiment)
    else:
        plan = [("posenet", "apr"), ("imunet", "rpr")] if "apr" in tasks else [("imunet", "rpr")]
        if "rpr" in tasks:
            plan.append(("flownet", "rpr"))
        base = args.baselines or args.out
        run_quickstart(base, plan=tuple(plan), quiet=True, budget=False)
        init = baseline_init_sets(base)

        def sets(method: str, task: str) -> list[str]:
            return [*init(method, task), *args.sets]

        run_quickstart(args.out, plan=tuple(("bnn", t) for t in tasks), sets=sets, quiet=True, budget=False)
        runs = {}
        for task in tasks:
            req = RunRequest(
                method="bnn",
                dataset="synthetic",
                task=task,
                preset="quick",
                out=args.out,
                sets=sets("bnn", task),
                quiet=True,
            )
            runs[task] = open_session(req).run.path
    loader = open_dataset("synthetic")
    for task in tasks:
        run = runs[task]
        config = json.loads((run / "config.json").read_text())
        session = SimpleNamespace(options=config["options"], engine=config["engine"])
        test = list(config["test_sequences"])
        sel = selected_row(run)
        passes = sorted(
            {0, int(session.options["mc_samples"]), *(int(x) for x in args.val_mc.split(",") if x)}
        )
        val_sq, val_var = validation_errors(run, passes)
        const = val_sq.mean(0)
        rows = [
            (
                f"validation (epoch {sel['epoch']}): Spearman(var, squared error)",
                f"{float(sel['val_var_rho']):.3f}",
                "",
            ),
            (
                "validation: NLL, predicted / constant variance [nats]",
                f"{float(sel['val_nll']):.3f} / {nll(val_sq, const):.3f}",
                "",
            ),
            (
                "validation: fitted variance scale x / y / z",
                " / ".join(f"{float(sel[f'var_scale_{a}']):.3g}" for a in "xyz"),
                "",
            ),
            (
                "validation: fitted temperature of the log-variances",
                f"{float(sel['var_temper']):.2f}" if sel.get("var_temper") else "1 (none)",
                "",
            ),
        ]
        for n in passes:  # the scale refitted on validation for each number of passes
            v = val_var[n] * (val_sq / val_var[n]).mean(0)
            rows.append(
                (
                    f"validation, mc_samples={n}: Spearman / NLL (scale refitted)",
                    f"{spearmanr(v.sum(1), val_sq.sum(1)).statistic:.3f} / {nll(val_sq, v):.3f}",
                    "",
                )
            )
        t_mc = timed_predict(run)
        var, sq = squared_errors(task, run / "predictions", loader, test)
        t_plain = timed_predict(run, sets=["mc_samples=0"])
        ale, _ = squared_errors(task, run / "predictions" / "set-mc_samples-0", loader, test)
        rho = spearmanr(var.sum(1), sq.sum(1)).statistic
        rho_ale = spearmanr(ale.sum(1), sq.sum(1)).statistic
        rows += [
            ("test: Spearman(var, squared error)", f"{rho:.3f}", ">= 0.3"),
            ("test: the same, aleatoric variance alone (mc_samples=0)", f"{rho_ale:.3f}", ""),
            ("test: NLL, predicted variance [nats]", f"{nll(sq, var):.3f}", "lower than the next"),
            ("test: NLL, constant variance fitted on validation", f"{nll(sq, const):.3f}", ""),
            (
                "test: median predicted / squared error",
                f"{np.median(var.sum(1)) / np.median(sq.sum(1)):.2f}",
                "~1",
            ),
            ("mean predicted variance, clean [m^2]", f"{var.sum(1).mean():.3g}", ""),
            (
                "prediction of the test split, with / without the MC passes [s]",
                f"{t_mc:.1f} / {t_plain:.1f}",
                "",
            ),
        ]
        rows.append(("mean squared error, clean [m^2]", f"{sq.sum(1).mean():.3g}", ""))
        for name in [c for c in args.corrupt.split(",") if c]:
            means, errs = [], []
            for level in range(1, 6):
                tag = f"{name}:{level}"
                folder = run / "predictions" / f"corrupt-{name}-{level}"
                if not (folder / f"{test[0]}.variance.txt").exists():
                    predict_run(run, corrupt=tag, quiet=True)
                v, e = squared_errors(task, folder, loader, test)
                means.append(v.sum(1).mean())
                errs.append(e.sum(1).mean())
            rising = all(b >= a for a, b in zip(means, means[1:], strict=False))
            rows.append(
                (
                    f"mean predicted variance, {name} 1..5 [m^2]",
                    " / ".join(f"{m:.3g}" for m in means),
                    "rises with severity" + (" (yes)" if rising else " (no)"),
                )
            )
            rows.append((f"mean squared error, {name} 1..5 [m^2]", " / ".join(f"{m:.3g}" for m in errs), ""))
        opts = session.options
        print(
            f"\n### bnn {task} ({session.engine['image_size']}x{session.engine['image_size']}, "
            f"quick preset, seed 0, test sequences {', '.join(test)}; mc_samples "
            f"{opts['mc_samples']}, calibrate {opts['calibrate']}, var_lr_mult "
            f"{opts['var_lr_mult']}, var_detach {opts['var_detach']})\n"
        )
        print("| measure | measured | target |\n|---|---:|---|")
        for r in rows:
            print(f"| {r[0]} | {r[1]} | {r[2]} |")


if __name__ == "__main__":
    main()
