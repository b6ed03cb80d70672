"""``vibench bench FILE``: run an experiment's grid; ``vibench bench status DIR``: where it stands.

Register with ``app.command("bench")(bench_command)``. Everything heavy (the engine, torch through
the methods, rich, Ray) is imported inside the command body.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import cli_errors, console, fail

GpuCount = Annotated[
    int,
    typer.Option(
        "--gpus",
        metavar="N",
        help="With --dry-run: also estimate the grid on N GPUs at once (Ray).",
    ),
]
GpuPeak = Annotated[
    float,
    typer.Option(
        "--gpu-peak",
        metavar="TFLOPS",
        help="With --dry-run: the GPU's dense peak in the training's precision (default: H100 SXM, bf16).",
    ),
]
GpuUtil = Annotated[
    float,
    typer.Option(
        "--gpu-util",
        metavar="SHARE",
        help="With --dry-run: the share of --gpu-peak a training achieves (0-1; "
        "benchmarks/gpu_check.py measures it).",
    ),
]


@cli_errors
def bench_command(
    target: Annotated[
        list[str],
        typer.Argument(
            metavar="FILE",
            help="An experiment file (experiments/*.yaml); or the two words `status DIR` for the "
            "state of a bench folder.",
            show_default=False,
        ),
    ],
    jobs: Annotated[
        int, typer.Option("--jobs", "-j", help="Runs at once; each gets max(1, cores // jobs) threads.")
    ] = 1,
    executor: Annotated[str, typer.Option(help="local | ray.")] = "local",
    address: Annotated[
        str | None,
        typer.Option(help="Ray cluster address (--executor ray); default: a local Ray for this call."),
    ] = None,
    only: Annotated[
        list[str] | None,
        typer.Option(
            "--only",
            help="Only runs with these fields (and their baselines), e.g. "
            "method=mmtm,ssf,task=rpr (fields: method task dataset split seed).",
        ),
    ] = None,
    dry_run: Annotated[
        bool,
        typer.Option(
            "--dry-run", help="Print the runs, their dependencies, states and a time estimate; run nothing."
        ),
    ] = False,
    retry_failed: Annotated[
        bool, typer.Option("--retry-failed", help="Run again the runs that failed before.")
    ] = False,
    out: Annotated[Path | None, typer.Option(help="Bench folder. [default: runs/bench/<name>]")] = None,
    threads: Annotated[int | None, typer.Option(help="Threads per run (default: cores // jobs).")] = None,
    device: Annotated[str | None, typer.Option(help="auto | cpu | cuda (default: the experiment's).")] = None,
    plain: Annotated[bool, typer.Option("--plain", help="Plain progress lines even on a terminal.")] = False,
    accept_stale: Annotated[
        bool,
        typer.Option(
            "--accept-stale",
            help="Reuse finished runs made by other code than now (the output, bench status and "
            "tables say so). Without it or --rerun-stale the bench refuses, naming the difference.",
        ),
    ] = False,
    rerun_stale: Annotated[
        bool,
        typer.Option(
            "--rerun-stale",
            help="Train again the finished runs made by other code (their old files are kept "
            "in .stale-<n>/ of each run folder).",
        ),
    ] = False,
    gpus: GpuCount = 8,
    gpu_peak: GpuPeak = 989.0,
    gpu_util: GpuUtil = 0.05,
) -> None:
    """Run an experiment file's grid: every (method, task, dataset, split, seed), baselines before
    the fusion runs that start from them; finished runs are reused, interrupted ones resumed, a
    failed run is recorded and the rest goes on. Tables: `vibench table DIR --baseline NAME`.

    `vibench bench status DIR` shows what is done, running, failed and queued, with an ETA.
    """
    if target[0] == "status":
        if len(target) != 2:
            raise fail("usage: vibench bench status DIR")
        _status(Path(target[1]))
        return
    if len(target) != 1:
        raise fail("expected one experiment file (or: vibench bench status DIR)")
    if jobs < 1:
        raise fail("--jobs must be 1 or more")
    if executor not in ("local", "ray"):
        from vibench.errors import UnknownNameError

        raise UnknownNameError("executor", executor, ("local", "ray"))
    if address and executor != "ray":
        raise fail("--address needs --executor ray")
    if accept_stale and rerun_stale:
        raise fail("--accept-stale and --rerun-stale exclude each other")
    if gpus < 1:
        raise fail("--gpus must be 1 or more")
    if gpu_peak <= 0 or not 0 < gpu_util <= 1:
        raise fail("--gpu-peak must be positive and --gpu-util in (0, 1]")
    from vibench.bench.costs import GpuSpec

    _run(
        Path(target[0]),
        jobs=jobs,
        executor=executor,
        address=address,
        only=only,
        dry_run=dry_run,
        retry_failed=retry_failed,
        out=out,
        threads=threads,
        device=device,
        plain=plain,
        stale="accept" if accept_stale else "rerun" if rerun_stale else "refuse",
        gpus=gpus,
        gpu=GpuSpec(gpu_peak, gpu_util),
    )


def _run(
    path: Path,
    *,
    jobs: int,
    executor: str,
    address: str | None,
    only: list[str] | None,
    dry_run: bool,
    retry_failed: bool,
    out: Path | None,
    threads: int | None,
    device: str | None,
    plain: bool,
    stale: str = "refuse",
    gpus: int = 8,
    gpu: Any = None,
) -> None:
    from vibench.bench import estimate, plan, runner, state
    from vibench.bench.costs import Calibration, GpuSpec
    from vibench.bench.experiment import load_experiment
    from vibench.engine.threads import cores, threads_per_job

    exp = load_experiment(path)
    out = Path(out) if out is not None else Path("runs") / "bench" / exp.name
    filters = plan.parse_only(only)
    if not dry_run:
        from vibench.data.loaders import open_dataset

        for name in exp.all_datasets():
            open_dataset(name).prepare()
    runs = plan.expand(exp, out, only=filters, device=device)
    per_job = threads_per_job(jobs, threads)
    t_est = time.perf_counter()
    # the dry run times the encoders here (seconds); a bench that runs corrects the constants'
    # estimates by its finished runs (vibench.bench.progress)
    calibration = Calibration(threads=per_job) if dry_run else None
    est = estimate.estimate(runs, out, threads=per_job, calibration=calibration)
    runs = plan.cheap_first(runs)
    if dry_run:
        _print_plan(runs, retry_failed, jobs, per_job)
        _print_estimates(
            runs, retry_failed, est, jobs=jobs, per_job=per_job, gpus=gpus, gpu=gpu or GpuSpec(),
            seconds=time.perf_counter() - t_est,
        )  # fmt: skip
        return
    state.write_plan(out, runner.plan_payload(exp, runs, jobs=jobs, threads=per_job, executor=executor))
    if executor == "ray":
        from vibench.bench.executors import RayExecutor

        ray_gpus = 1.0 if str(device or exp.device).startswith("cuda") else 0.0
        ex: Any = RayExecutor(address, per_job, gpus=ray_gpus, cpus=None if address else cores())
    else:
        from vibench.bench.executors import LocalExecutor

        ex = LocalExecutor(jobs)
    from vibench.bench.progress import BenchProgress

    try:
        left, settled = runner.settle_stale(runs, stale)
    except runner.StaleRunsError as exc:
        raise fail(
            str(exc).replace("`accept_stale`", "--accept-stale").replace("`rerun_stale`", "--rerun-stale")
        ) from None
    progress = BenchProgress(
        [r.as_dict() for r in runs],
        runner.initial_states(runs, retry_failed, left),
        jobs if executor == "local" else ex.jobs,
        live=False if plain else None,
    )
    try:
        summary = runner.run_bench(
            runs, ex, threads=per_job, retry_failed=retry_failed, progress=progress, stale=stale
        )
    except runner.BenchInterrupted:
        raise fail(
            f"interrupted; running runs saved their last epoch. Run the same command again "
            f"to continue ({out})",
            code=130,
        ) from None
    say(
        f"bench {exp.name}: {len(runs)} runs: {len(summary.done)} run now, "
        f"{len(summary.reused)} already done, {len(summary.failed)} failed, "
        f"{len(summary.blocked)} skipped; {summary.seconds:.1f} s ({executor}, "
        f"{jobs if executor == 'local' else ex.jobs} at once, {per_job} thread(s) each)"
    )
    _say_code(settled, summary)
    say(f"tables: vibench table {out}")
    if summary.failed or summary.blocked:
        by_key = {r.key: r for r in runs}
        for item in summary.failed:
            run = by_key[item["key"]]
            when = " (before; --retry-failed retries it)" if item.get("before") else ""
            say(f"  failed{when}: {run.label}: {item.get('reason', '')} [{run.path / state.LOG}]")
        for item in summary.blocked:
            say(f"  skipped: {by_key[item['key']].label}: {item.get('reason', '')}")
        raise fail(f"{len(summary.failed)} run(s) failed, {len(summary.blocked)} skipped")


def _say_code(settled: Any, summary: Any) -> None:
    """The stale runs accepted or trained again, and runs whose code changed while they ran."""
    for key, diffs in settled.stale_accepted.items():
        say(f"  stale, reused (--accept-stale): {key}: made by other code ({', '.join(diffs)})")
    for key, diffs in settled.stale_rerun.items():
        say(f"  stale, trained again (--rerun-stale): {key}: {', '.join(diffs)}")
    for key, diffs in summary.changed_during.items():
        say(f"  code changed while the bench ran: {key}: {', '.join(diffs)} (bench status shows it stale)")


def say(text: str) -> None:
    """One plain line on stderr (paths in brackets are not rich markup)."""
    print(text, file=sys.stderr, flush=True)


def _cells(*values: object) -> list[Any]:
    from rich.text import Text

    return [Text(str(v)) for v in values]


def _print_plan(runs: list[Any], retry_failed: bool, jobs: int, per_job: int) -> None:
    from rich.table import Table

    from vibench.bench.progress import duration
    from vibench.bench.runner import initial_states

    states = initial_states(runs, retry_failed)
    table = Table(box=None, pad_edge=False)
    for col in ("run", "config", "state", "epochs", "estimate", "starts from"):
        table.add_column(col)
    left, unknown = 0.0, 0
    for run in runs:
        s = states[run.key]
        if s == "queued":
            if run.estimate_s is None:
                unknown += 1
            else:
                left += run.estimate_s
        table.add_row(
            *_cells(
                run.key, run.config_hash, s, run.epochs, duration(run.estimate_s), ", ".join(run.deps) or "-"
            )
        )
    out = console()
    out.print(table)
    counts = {s: list(states.values()).count(s) for s in dict.fromkeys(states.values())}
    note = f"; {unknown} run(s) without an estimate (no data on disk, no finished run)" if unknown else ""
    out.print(
        f"{len(runs)} runs (" + ", ".join(f"{n} {s}" for s, n in counts.items()) + "); "
        f"estimated {duration(left)} of runs in all on this machine{note}",
        markup=False,
    )
    absent = sorted({r.dataset for r in runs if not r.data_present})
    if absent:
        from vibench.data.registry import load_registry

        registry = load_registry()
        fetchable = [n for n in absent if n in registry and registry[n].download is not None]
        how = f" (fetch: {'; '.join(f'vibench data fetch {n}' for n in fetchable)})" if fetchable else ""
        out.print(
            f"note: {', '.join(absent)} not on disk yet{how}; their runs' configuration hashes "
            "change once the data is there (the data fingerprint is part of them)",
            markup=False,
        )


def _hours(seconds: float) -> str:
    """Hours: ``1,191.6`` (10 and more), ``0.0123`` (three significant digits below)."""
    h = seconds / 3600
    return f"{h:,.1f}" if h >= 10 else f"{h:.3g}"


def _print_estimates(
    runs: list[Any],
    retry_failed: bool,
    est: Any,
    *,
    jobs: int,
    per_job: int,
    gpus: int,
    gpu: Any,
    seconds: float,
) -> None:
    """The three estimates of the queued runs: this machine (CPU, from timed steps or finished
    runs), one GPU and ``gpus`` GPUs (from FLOPs), each with its assumptions."""
    from vibench.bench import estimate
    from vibench.bench.progress import duration
    from vibench.bench.runner import initial_states

    states = initial_states(runs, retry_failed)
    todo = {k for k, s in states.items() if s == "queued"}
    t = estimate.totals(runs, todo, est, jobs=jobs, gpus=gpus, gpu=gpu)
    cal = est.calibration
    rates = ", ".join(
        f"{name}{f' {size} px' if size else ''} {g:.0f} GFLOP/s ({share:.0%})"
        for name, size, g, share in (cal.rates() if cal is not None else [])
    )
    basis = (
        f"timed steps here at {per_job} thread(s): {rates}, of fp32 matmul {cal.matmul:.0f} GFLOP/s"
        if cal is not None and cal.matmul
        else "finished runs of the folder"
    )
    missing = f"; {t.unknown} run(s) without an estimate" if t.unknown else ""
    print(
        f"estimate, this machine (CPU): {duration(t.cpu_s)} of runs in all, about "
        f"{duration(t.cpu_makespan_s)} with --jobs {jobs} ({per_job} thread(s) each; finished "
        f"runs of the same shape, else {basis}){missing}"
    )
    pflop = f"{t.flops / 1e15:,.1f} PFLOP" if t.flops >= 1e16 else f"{t.flops / 1e12:.3g} TFLOP"
    gmiss = f"; {t.gpu_unknown} run(s) without an estimate" if t.gpu_unknown else ""
    print(
        f"estimate, one GPU: {_hours(t.gpu_s)} GPU-hours ({pflop} at "
        f"{gpu.describe()} (--gpu-peak, --gpu-util), plus {estimate.START_S:.0f} s per run and "
        f"{estimate.CHECKPOINT_S:.0f} s per epoch of start-up and checkpoints){gmiss}"
    )
    print(
        f"estimate, {gpus} GPUs (--gpus {gpus}, --executor ray; each run after the runs it starts "
        f"from): {duration(t.gpu_makespan_s)} wall ({_hours(t.gpu_makespan_s)} h; "
        f"{_hours(t.gpu_s / gpus)} h if the GPU-hours split evenly)"
    )
    nominal = (
        f"; frames of {', '.join(t.nominal)} from the published counts (estimate.NOMINAL_FRAMES)"
        if t.nominal
        else ""
    )
    timed = f", {cal.timed_s:.1f} s of it timing steps" if cal is not None else ""
    print(f"estimated in {seconds:.1f} s{timed}{nominal}")


def _status(out: Path) -> None:
    from rich.table import Table

    from vibench.bench import state
    from vibench.bench.progress import duration
    from vibench.bench.runner import folder_status

    plan, rows = folder_status(out)
    from vibench.engine.runs.code import code_text

    table = Table(box=None, pad_edge=False)
    for col in ("run", "state", "epoch", "code", "note"):
        table.add_column(col)
    left, unknown = 0.0, 0
    for run, s in rows:
        path = Path(run["path"])
        note = ""
        code = code_text(state.run_code(path)) if (path / "config.json").exists() else "-"
        accepted = state.stale_accepted(path) if s == "done" else None
        if s == "stale":
            note = "made by other code: " + ", ".join(state.code_differences(path))
        elif accepted is not None:
            note = "stale, reused (--accept-stale): " + ", ".join(accepted.get("differences") or ())
        elif s == "failed":
            info = state.failure(path) or {}
            note = f"exit {info.get('exit')}: {info.get('reason', '')} [{path / state.LOG}]"
        elif s == "blocked":
            note = "a baseline failed"
        if s in ("queued", "running"):
            est = run.get("estimate_s")
            if est is None:
                unknown += 1
            else:
                done_share = state.last_epoch(path) / max(1, int(run.get("epochs") or 1))
                left += est * (1.0 - min(1.0, done_share))
        epoch = f"{state.last_epoch(path)}/{run.get('epochs', '?')}"
        table.add_row(*_cells(run["key"], s, epoch, code, note))
    con = console()
    con.print(table)
    counts = {s: sum(1 for _, x in rows if x == s) for s in state.STATUS_STATES}
    slots = max(1, int(plan.get("jobs") or 1))
    eta = "?" if unknown else duration(left / slots)
    con.print(
        f"{plan.get('name')}: "
        + ", ".join(f"{n} {s}" for s, n in counts.items() if n)
        + f"; ETA {eta} at {slots} job(s) at once",
        markup=False,
    )
    if counts.get("done") and not counts.get("queued") and not counts.get("running"):
        _seed_advice(out)


def _seed_advice(out: Path) -> None:
    """For a finished grid: each method against the baselines it started from, with the seeds a
    gain that is not significant would need."""
    from rich.table import Table

    from vibench.errors import VibenchError
    from vibench.results import collect_records
    from vibench.results.comparison import (
        POWER,
        gain_text,
        needed_text,
        seed_advice,
        seeds_text,
    )

    try:
        advice = seed_advice(collect_records([out]))
    except VibenchError:
        return
    if not advice:
        return
    table = Table(box=None, pad_edge=False, title="against the runs each method started from")
    for col in ("task", "metric", "method", "baseline", "quantity", "gain [95% CI]", "seeds", "seeds needed"):
        table.add_column(col)
    for a in advice:
        table.add_row(
            a.task,
            a.metric,
            a.method,
            a.baseline,
            a.quantity,
            gain_text(a.result, 2),
            seeds_text(a.result),
            needed_text(a.result) or "significant",
        )
    con = console()
    con.print(table)
    con.print(
        f"seeds needed: per method, to detect the observed gain with {round(POWER * 100)}% "
        "power at its per-seed spread (paired t, two-sided at the level Holm's correction "
        "holds the row to, as its verdict); n.s. after Holm's correction over the methods "
        "of each table (vibench table DIR --baseline B "
        "--min-gain G asks for another gain)",
        markup=False,
    )
