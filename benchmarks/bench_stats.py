"""Does "significant" keep its promise? False positives and coverage of vibench's comparison over
seeds, before (percentile bootstrap over (sequence, seed) cells) and after (t-tests on per-seed
means, :mod:`vibench.results.stats`), on simulated grids.

    python benchmarks/bench_stats.py [--grids 2000] [--before-grids 400] [--boot 1000]

Each cell of the grid -- seeds {3, 5, 10} x sequences {1, 2, 5} x seed correlation rho {0, 0.5,
0.9} x noise {normal 10 %, lognormal sigma 0.5} -- simulates a baseline and a method drawn the
same way (:func:`vibench.results.calibration.simulate`) and prints, at 95 %:

- the share of null grids called significant: before (the old bootstrap, ``--before-grids``
  grids of ``--boot`` resamples each), after with the paired t-test and after with Welch's
  (``--grids`` grids each; nominal 5 %, target <= 6.5 %);
- the share of grids whose interval holds a true 10 % gain (nominal 95 %, target >= 93 %);
- and, per noise and seed count, the coverage of a cell's interval of the mean (``--ci``).

numpy and scipy only; about a minute on 2 cores.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time

from vibench.results import calibration as cal

SEEDS, SEQUENCES, RHOS = (3, 5, 10), (1, 2, 5), (0.0, 0.5, 0.9)


def pct(x: float) -> str:
    return f"{100 * x:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", type=int, default=2000, help="grids per cell, after")
    ap.add_argument("--before-grids", type=int, default=400, help="grids per cell, before")
    ap.add_argument("--boot", type=int, default=1000, help="bootstrap resamples, before")
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(
        f"### Null grids called significant at 95 % (nominal 5 %), and coverage of a true "
        f"1.1x gain (nominal 95 %)\n\n{args.grids} grids per cell after, {args.before_grids} "
        f"before ({args.boot} bootstrap resamples); percent.\n"
    )
    print(
        "| noise | seeds | sequences | rho | FP before | FP paired t | FP Welch | "
        "cover before | cover paired t | cover Welch |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    worst = {"fp": 0.0, "cover": 1.0}
    for i, (noise, n, k, rho) in enumerate(itertools.product(cal.NOISES, SEEDS, SEQUENCES, RHOS)):
        row = []
        null = cal.simulate(args.grids, k, n, rho, noise, seed=i)
        real = cal.simulate(args.grids, k, n, rho, noise, gain=1.1, seed=10_000 + i)
        before_null = cal.simulate(args.before_grids, k, n, rho, noise, seed=20_000 + i)
        before_real = cal.simulate(args.before_grids, k, n, rho, noise, gain=1.1, seed=30_000 + i)
        row.append(cal.false_positive_rate(*cal.bootstrap_rule(before_null, n_boot=args.boot)))
        for paired in (True, False):
            row.append(cal.false_positive_rate(*cal.t_rule(null, paired=paired)))
        row.append(cal.coverage(*cal.bootstrap_rule(before_real, n_boot=args.boot), 1.1))
        for paired in (True, False):
            row.append(cal.coverage(*cal.t_rule(real, paired=paired), 1.1))
        worst["fp"] = max(worst["fp"], row[1], row[2])
        worst["cover"] = min(worst["cover"], row[4], row[5])
        print(f"| {noise} | {n} | {k} | {rho:g} | " + " | ".join(map(pct, row)) + " |")
    print(
        f"\nAfter, worst cell: {pct(worst['fp'])} % false positives (target <= 6.5), "
        f"{pct(worst['cover'])} % coverage (target >= 93).\n"
    )
    print("### The interval of a cell's mean (`--ci 95`): coverage of the true mean, percent\n")
    print("| noise | runs | before (percentile bootstrap) | after (t, n - 1 df) |")
    print("|---|---:|---:|---:|")
    for noise, n in itertools.product(cal.NOISES, SEEDS):
        before = cal.mean_interval_coverage(
            args.before_grids * 5, n, noise, rule="bootstrap", n_boot=args.boot
        )
        after = cal.mean_interval_coverage(args.grids * 2, n, noise)
        print(f"| {noise} | {n} | {pct(before)} | {pct(after)} |")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
