"""vibench vs evo: wall time and peak memory of trajectory evaluation, side by side.

    python benchmarks/bench_eval.py            # full run: 1,000,000-pose pair, 200 EuRoC pairs
    python benchmarks/bench_eval.py --quick    # 100,000 poses, 20 pairs (a minute or two)

Generates deterministic synthetic trajectories (``synth.py``; generation is not timed), then runs
every measurement in its own fresh child process, one after the other (``measure.py``), and
prints one Markdown table: case | vibench | reference (evo) | ratio | target | met?. The
"agree" rows check that both sides computed the same numbers, so the timings compare equal work.
See benchmarks/README.md for what each row means.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import measure
import synth

HERE = Path(__file__).resolve().parent
WORKLOADS = str(HERE / "workloads.py")
BIN_DIR = Path(sys.executable).parent
HELP_REPEATS = 7
SINGLE_PAIR_REPEATS = 5
AGREE_TOL = 1e-9  # full-precision comparisons (vibench and evo APIs, vibench JSON)
PRINTED_TOL = 5e-7  # evo_ape prints statistics with 6 decimals: half a unit of the last one


# ----------------------------------------------------------------------------- table rows


@dataclass
class Row:
    case: str
    vibench: str
    reference: str
    ratio: str
    target: str
    met: bool | None  # None: informative row without a target


def speed_row(case: str, vib_s: float, evo_s: float, min_speedup: float) -> Row:
    """evo's time / vibench's time must be at least ``min_speedup``."""
    speedup = evo_s / vib_s
    target = f">= {min_speedup:g}x faster" if min_speedup > 1 else "no slower"
    return Row(
        case, f"{vib_s:.3g} s", f"{evo_s:.3g} s", speed_ratio(vib_s, evo_s), target, speedup >= min_speedup
    )


def speed_ratio(vib_s: float, evo_s: float) -> str:
    speedup = evo_s / vib_s
    if speedup >= 1:
        return f"{speedup:.{1 if speedup >= 10 else 2}f}x faster"
    return f"{1 / speedup:.2f}x slower"


def memory_row(case: str, vib_mb: float, evo_mb: float, max_fraction: float) -> Row:
    """vibench's peak RSS / evo's must be at most ``max_fraction``."""
    fraction = vib_mb / evo_mb
    return Row(
        case,
        f"{vib_mb:.0f} MB",
        f"{evo_mb:.0f} MB",
        f"{fraction:.2f}x",
        f"<= {max_fraction:g}x",
        fraction <= max_fraction,
    )


def agree_row(case: str, vib: float, evo: float, tol: float) -> Row:
    diff = abs(vib - evo)
    met = diff <= tol * (1 + 1e-6)  # slack for the rounding of the printed value itself
    return Row(case, f"{vib:.9g}", f"{evo:.9g}", f"abs diff {diff:.1e}", f"<= {tol:.0e}", met)


def render(rows: list[Row]) -> str:
    header = ("case", "vibench", "reference (evo)", "ratio", "target", "met?")
    cells = [header] + [
        (
            r.case,
            r.vibench,
            r.reference,
            r.ratio,
            r.target,
            "-" if r.met is None else ("yes" if r.met else "NO"),
        )
        for r in rows
    ]
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]

    def line(row: tuple[str, ...]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) + " |"

    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(cells[0]), rule, *(line(c) for c in cells[1:])])


# ----------------------------------------------------------------------------- helpers


def progress(message: str) -> None:
    print(f"[bench] {message}", file=sys.stderr, flush=True)


def executable(name: str) -> str:
    """The console script next to this Python (not a pyenv shim, which adds ~60 ms a call)."""
    beside = BIN_DIR / name
    found = str(beside) if beside.exists() else shutil.which(name)
    if found is None:
        sys.exit(f"error: '{name}' is not installed")
    return found


def evo_ape_cmd(ref: Path, est: Path) -> list[str]:
    kind = "euroc" if ref.suffix == ".csv" else "tum"
    return [executable("evo_ape"), kind, str(ref), str(est), "-a"]


def vibench_eval_cmd(est: Path, gt: Path, metrics: tuple[str, ...] = ("ate",)) -> list[str]:
    args = [executable("vibench"), "eval", str(est), "--gt", str(gt)]
    for name in metrics:
        args += ["-m", name]
    return args + ["--format", "json", "--quiet"]


def workload_cmd(tool: str, ref: Path, est: Path) -> list[str]:
    ref_format = "euroc" if ref.suffix == ".csv" else "tum"
    return [sys.executable, WORKLOADS, tool, str(ref), str(est), "--ref-format", ref_format]


def run_workload(tool: str, ref: Path, est: Path) -> tuple[dict, measure.Measurement]:
    m = measure.run(workload_cmd(tool, ref, est))
    return json.loads(m.stdout.strip().splitlines()[-1]), m


def evo_ape_rmse(stdout: str) -> float:
    match = re.search(r"^\s*rmse\s+(\S+)", stdout, re.MULTILINE)
    if match is None:
        raise RuntimeError(f"no rmse in evo_ape output:\n{stdout}")
    return float(match.group(1))


def vibench_rmse_by_label(stdout: str) -> dict[str, float]:
    return {r["label"]: r["rmse"] for r in json.loads(stdout) if r["metric"] == "ate"}


def count(n: int) -> str:
    return f"{n:,}"


# ----------------------------------------------------------------------------- cases


def bench_long_pair(ref: Path, est: Path, n_poses: int) -> tuple[list[Row], list[str]]:
    """One long TUM pair: Python APIs (timed inside the child, imports excluded), then the CLIs."""
    size = count(n_poses)
    progress(f"{size}-pose pair: vibench API")
    vib, vib_m = run_workload("vibench", ref, est)
    progress(f"{size}-pose pair: evo API (rotation-angle APE is slow: minutes at 1M poses)")
    evo, evo_m = run_workload("evo", ref, est)
    progress(f"{size}-pose pair: evo_ape -a")
    ape = measure.run(evo_ape_cmd(ref, est))
    progress(f"{size}-pose pair: vibench eval -m ate")
    cli = measure.run(vibench_eval_cmd(est, ref))
    cli_rmse = vibench_rmse_by_label(cli.stdout)[est.stem]
    rows = [
        speed_row(
            f"{size}-pose pair, API: read+associate+SE(3)+ate+are", vib["compute_s"], evo["compute_s"], 20
        ),
        memory_row(
            f"{size}-pose pair, peak RSS: vibench API (ate+are) vs evo_ape -a",
            vib_m.peak_rss_mb,
            ape.peak_rss_mb,
            0.5,
        ),
        memory_row(
            f"{size}-pose pair, peak RSS: vibench eval -m ate vs evo_ape -a",
            cli.peak_rss_mb,
            ape.peak_rss_mb,
            0.5,
        ),
        Row(
            f"{size}-pose pair, CLI wall: vibench eval -m ate vs evo_ape -a",
            f"{cli.wall_s:.3g} s",
            f"{ape.wall_s:.3g} s",
            speed_ratio(cli.wall_s, ape.wall_s),
            "-",
            None,
        ),
        Row(
            f"agree: {size}-pose pair, matched pairs",
            count(vib["pairs"]),
            count(evo["pairs"]),
            f"diff {vib['pairs'] - evo['pairs']}",
            "equal",
            vib["pairs"] == evo["pairs"],
        ),
        agree_row(
            f"agree: {size}-pose pair, ATE rmse [m] (APIs)", vib["ate_rmse"], evo["ate_rmse"], AGREE_TOL
        ),
        agree_row(
            f"agree: {size}-pose pair, ARE rmse [deg] (APIs)", vib["are_rmse"], evo["are_rmse"], AGREE_TOL
        ),
        agree_row(
            f"agree: {size}-pose pair, ATE rmse [m] (vibench eval vs evo_ape print)",
            cli_rmse,
            evo_ape_rmse(ape.stdout),
            PRINTED_TOL,
        ),
    ]
    details = [
        stage_line("vibench API", vib, vib_m),
        stage_line("evo API    ", evo, evo_m),
    ]
    return rows, details


def stage_line(name: str, result: dict, m: measure.Measurement) -> str:
    stages = ", ".join(f"{k} {v:.3g}" for k, v in result["stages"].items())
    return (
        f"{name}: {stages} s (compute {result['compute_s']:.3g} s; child wall "
        f"{m.wall_s:.3g} s, peak RSS {m.peak_rss_mb:.0f} MB)"
    )


def bench_euroc_batch(gt_dir: Path, est_dir: Path, pairs: list[tuple[Path, Path]]) -> list[Row]:
    """All pairs in one ``vibench eval`` call vs one ``evo_ape`` call per pair."""
    n = len(pairs)
    progress(f"{n} EuRoC pairs: one vibench eval call")
    vib = measure.run(vibench_eval_cmd(est_dir, gt_dir), keep_stdout=False)
    progress(f"{n} EuRoC pairs: {n} evo_ape calls")
    evo_wall, evo_rmse = 0.0, {}
    for ref, est in pairs:
        m = measure.run(evo_ape_cmd(ref, est))
        evo_wall += m.wall_s
        evo_rmse[est.stem] = evo_ape_rmse(m.stdout)
    progress(f"{n} EuRoC pairs: vibench eval again, untimed, to compare the numbers")
    vib_rmse = vibench_rmse_by_label(measure.run(vibench_eval_cmd(est_dir, gt_dir)).stdout)
    worst = max(evo_rmse, key=lambda k: abs(vib_rmse[k] - evo_rmse[k]))
    return [
        speed_row(f"{n} EuRoC pairs: 1 vibench eval vs {n} evo_ape -a", vib.wall_s, evo_wall, 10),
        agree_row(
            f"agree: {n} EuRoC pairs, worst ATE rmse [m] (vs evo_ape print)",
            vib_rmse[worst],
            evo_rmse[worst],
            PRINTED_TOL,
        ),
    ]


def bench_single_euroc(ref: Path, est: Path) -> list[Row]:
    """One EuRoC-sized pair (EuRoC csv reference): the common interactive use."""
    progress(f"1 EuRoC pair: median of {SINGLE_PAIR_REPEATS} runs each")
    gt_dir = ref.parent
    vib_s, vib_m = measure.median_wall(vibench_eval_cmd(est, gt_dir), SINGLE_PAIR_REPEATS)
    evo_s, _ = measure.median_wall(evo_ape_cmd(ref, est), SINGLE_PAIR_REPEATS)
    evo, _ = run_workload("evo", ref, est)
    vib_rmse = vibench_rmse_by_label(vib_m.stdout)[est.stem]
    return [
        speed_row("1 EuRoC pair: vibench eval vs evo_ape -a (median)", vib_s, evo_s, 1),
        agree_row(
            "agree: 1 EuRoC pair, ATE rmse [m] (vibench eval vs evo API)",
            vib_rmse,
            evo["ate_rmse"],
            AGREE_TOL,
        ),
    ]


def bench_help() -> list[Row]:
    progress(f"--help: median of {HELP_REPEATS} runs each")
    vib_s, _ = measure.median_wall([executable("vibench"), "--help"], HELP_REPEATS)
    evo_s, _ = measure.median_wall([executable("evo_ape"), "--help"], HELP_REPEATS)
    return [
        Row(
            "vibench --help (reference: evo_ape --help), median",
            f"{vib_s:.3f} s",
            f"{evo_s:.3f} s",
            speed_ratio(vib_s, evo_s),
            "< 0.3 s",
            vib_s < 0.3,
        )
    ]


# ----------------------------------------------------------------------------- main


def machine_info() -> str:
    def version(pkg: str) -> str:
        try:
            return metadata.version(pkg)
        except metadata.PackageNotFoundError:
            return "not installed"

    return (
        f"machine: {os.cpu_count()} CPUs ({cpu_model()}), Python {platform.python_version()}, "
        f"numpy {version('numpy')}, pandas {version('pandas')}, scipy {version('scipy')}, "
        f"evo {version('evo')}, vibench {version('vibench')} (checkout {git_commit()})"
    )


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            names = (line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
            return next(names)
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def _git(*args: str) -> str:
    done = subprocess.run(["git", "-C", str(HERE.parent), *args], capture_output=True, text=True, check=True)
    return done.stdout.strip()


def git_commit() -> str:
    """The commit of the vibench checkout this script belongs to (``+dirty`` if modified)."""
    try:
        dirty = "+dirty" if _git("status", "--porcelain") else ""
        return _git("rev-parse", "--short", "HEAD") + dirty
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--poses", type=int, help="poses of the long pair (default 1,000,000)")
    parser.add_argument("--pairs", type=int, help="EuRoC-sized pairs (default 200)")
    parser.add_argument(
        "--quick", action="store_true", help="smaller sizes: 100,000 poses and 20 pairs (unless given)"
    )
    parser.add_argument(
        "--workdir",
        type=Path,
        help="where to write the trajectories (kept); default a temporary folder, deleted afterwards",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the generated data")
    args = parser.parse_args(argv)
    if args.poses is None:
        args.poses = 100_000 if args.quick else 1_000_000
    if args.pairs is None:
        args.pairs = 20 if args.quick else 200
    if args.pairs < 1 or args.poses < 10:
        parser.error("--pairs must be >= 1 and --poses >= 10")
    return args


def generate(workdir: Path, args: argparse.Namespace):
    start = time.perf_counter()
    progress(
        f"generating a {count(args.poses)}-pose pair and {args.pairs} EuRoC-sized pairs "
        f"in {workdir} (seed {args.seed}; not timed)"
    )
    long_ref, long_est = synth.long_pair(workdir / "long", args.poses, args.seed)
    pairs = synth.euroc_pairs(workdir / "euroc", args.pairs, args.seed)
    progress(f"generated in {time.perf_counter() - start:.0f} s")
    return (long_ref, long_est), pairs


def run_all(workdir: Path, args: argparse.Namespace) -> str:
    (long_ref, long_est), pairs = generate(workdir, args)
    start, load_before = time.perf_counter(), os.getloadavg()[0]
    # Quick cases first, so a broken set-up shows before the long evo runs.
    help_rows = bench_help()
    single_rows = bench_single_euroc(*pairs[0])
    batch_rows = bench_euroc_batch(workdir / "euroc" / "gt", workdir / "euroc" / "est", pairs)
    long_rows, details = bench_long_pair(long_ref, long_est, args.poses)
    rows = long_rows + batch_rows + help_rows + single_rows  # the order
    progress(f"measured in {time.perf_counter() - start:.0f} s")
    return "\n".join(
        [
            render(rows),
            "",
            machine_info(),
            sizes_line(args),
            f"load average (1 min) before / after the measurements: {load_before:.2f} / "
            f"{os.getloadavg()[0]:.2f} (the measurements themselves keep about 1 of the "
            f"{os.cpu_count()} CPUs busy; more means other processes competed)",
            "stage seconds on the long pair (API rows time read..are; imports excluded):",
            *(f"  {line}" for line in details),
        ]
    )


def sizes_line(args: argparse.Namespace) -> str:
    est_poses = count(synth.EUROC_REF_POSES // synth.EUROC_EST_STEP)
    return (
        f"sizes: long pair {count(args.poses)} + {count(args.poses)} poses (TUM); "
        f"{args.pairs} EuRoC-sized pairs of {count(synth.EUROC_REF_POSES)} reference poses "
        f"(200 Hz; EuRoC csv and TUM alternating) and {est_poses} estimate poses (20 Hz); "
        f"association window 0.01 s; seed {args.seed}"
    )


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if args.workdir is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
        report = run_all(args.workdir, args)
    else:
        with tempfile.TemporaryDirectory(prefix="vibench-bench-") as tmp:
            report = run_all(Path(tmp), args)
    print(report)


if __name__ == "__main__":
    main()
