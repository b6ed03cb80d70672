"""``vibench quickstart``: the synthetic dataset, the baselines and trivial references trained with
the ``quick`` preset, and paper-style tables of their test results."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vibench.engine.session import RunRequest

#: (method, task) in the order they run; trivial references first (seconds each).
PLAN: tuple[tuple[str, str], ...] = (
    ("mean-pose", "apr"),
    ("zero-motion", "rpr"),
    ("constant-velocity", "rpr"),
    ("gyro-integration", "rpr"),
    ("posenet", "apr"),
    ("imunet", "rpr"),
    ("flownet", "rpr"),
)

#: ``vibench quickstart --fusion`` adds these, fine-tuned from the baselines.
FUSION_PLAN: tuple[tuple[str, str], ...] = (("ssf", "apr"), ("concat", "rpr"))

#: Wall seconds of each run of the plan (quick preset, synthetic dataset, 2 threads) measured by
#: ``vibench quickstart`` on a 2-core machine whose fp32 matmul probe gave
#: :data:`REFERENCE_GFLOPS` (2026-12-18: 491 s in all, FlowNet's 16 epochs 347 s of it). The
#: dataset's generation (``("data", "")``) and the two ``--fusion`` runs were not measured there:
#: their figures are rough guesses.
REFERENCE_SECONDS: dict[tuple[str, str], float] = {
    ("data", ""): 40.0,
    ("mean-pose", "apr"): 4.0,
    ("zero-motion", "rpr"): 2.0,
    ("constant-velocity", "rpr"): 2.0,
    ("gyro-integration", "rpr"): 2.0,
    ("posenet", "apr"): 64.0,
    ("imunet", "rpr"): 69.0,
    ("flownet", "rpr"): 347.0,
    ("ssf", "apr"): 60.0,
    ("concat", "rpr"): 60.0,
}
REFERENCE_GFLOPS = 149.0
#: Wall time scales as (rate ratio) ** SPEED_EXPONENT: measured quickstarts took 1,251 s at
#: 43 GFLOP/s and 322 s at 310 GFLOP/s (3.9x for 7.2x), since data loading, image decoding and
#: the references do not speed up with matmul.
SPEED_EXPONENT = 0.69


def probe_gflops(seconds: float = 0.5, size: int = 1024) -> float:
    """fp32 matmul GFLOP/s of this machine with torch's threads, as a training uses them (a short
    probe: ``size`` x ``size`` products for ``seconds``)."""
    import torch

    a, b = torch.randn(size, size), torch.randn(size, size)
    a @ b  # warm-up
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        n += 1
    return 2 * size**3 * n / (time.perf_counter() - t0) / 1e9


def estimate_seconds(
    plan: tuple[tuple[str, str], ...], gflops: float, with_data: bool = False
) -> list[float]:
    """Rough wall seconds of each run of ``plan`` (and first of generating the dataset, with
    ``with_data``) on a machine of ``gflops``: :data:`REFERENCE_SECONDS` scaled by speed."""
    scale = (REFERENCE_GFLOPS / max(gflops, 1e-3)) ** SPEED_EXPONENT
    parts = ([("data", "")] if with_data else []) + list(plan)
    return [REFERENCE_SECONDS.get(part, 60.0) * scale for part in parts]


def baseline_init_sets(out: Path, seed: int = 0) -> Callable[[str, str], list[str]]:
    """``--set`` values that start a fusion method from the trained baselines under ``out`` (the
    paper starts from pretrained single-modality networks): the visual encoder from PoseNet (apr)
    or FlowNet (rpr), the IMU encoder from IMUNet. Methods without ``init_visual``/``init_imu``
    options get none."""
    from vibench import registry

    base = Path(out) / "synthetic" / "default"

    def sets(method: str, task: str) -> list[str]:
        options = getattr(registry.methods().get(method).load(), "options", {})
        found = []
        if "init_visual" in options:
            visual = "posenet" if task == "apr" else "flownet"
            found.append(f"init_visual={base / task / visual / f'seed-{seed}'}")
        if "init_imu" in options:
            found.append(f"init_imu={base / 'rpr' / 'imunet' / f'seed-{seed}'}")
        return found

    return sets


#: The paper's tables: APR reports e_med,p/q and Δe_med,p/q; RPR Δe_med,p/q and the ATE.
TABLES = {
    "apr": (("med", "median"), ("rel", "median")),
    "rpr": (("rel", "median"), ("ate", "rmse"), ("atle", "rmse")),
}


def dataset_present() -> bool:
    """Whether the synthetic dataset is on disk and current (else quickstart generates it)."""
    from vibench.data.loaders import SyntheticLoader, open_dataset

    loader = open_dataset("synthetic")
    # a datasets.yaml may point 'synthetic' at recorded data: only the generator's data go stale
    if isinstance(loader, SyntheticLoader):
        return loader.is_current()
    return all(loader.is_present(s) for s in loader.config.sequences)


def run_quickstart(
    out: Path,
    *,
    methods: list[str] | None = None,
    seed: int = 0,
    device: str = "auto",
    quiet: bool = False,
    progress_factory: Callable[[str, Callable[[float], None]], Any] | None = None,
    log: Callable[[str], None] = print,
    plan: tuple[tuple[str, str], ...] = PLAN,
    sets: Callable[[str, str], list[str]] | None = None,
    overall: Any = None,
) -> list[dict[str, Any]]:
    """Train and score every (method, task) of ``plan`` on the synthetic dataset with the quick
    preset (``sets(method, task)``: extra ``--set`` values of a run); runs that already have
    results are reused, interrupted ones resumed.

    ``progress_factory(method, advance)`` gives a run's progress display, which calls
    ``advance(fraction)`` as the run proceeds; ``overall`` (an :class:`vibench.console.OverallBar`
    over the generation of the dataset, when absent, and the runs) hears of every part."""
    from vibench.data.loaders import open_dataset
    from vibench.engine.train import train

    plan = select(plan, methods)
    loader = open_dataset("synthetic")
    generate = not dataset_present()
    loader.prepare()
    offset = 0
    if generate and overall is not None:
        overall.part_done(0)
        offset = 1
    records: list[dict[str, Any]] = []
    for k, (method, task) in enumerate(plan):
        part = k + offset
        req = RunRequest(
            method=method,
            dataset="synthetic",
            task=task,
            preset="quick",
            seed=seed,
            device=device,
            out=out,
            quiet=quiet,
            sets=sets(method, task) if sets else [],
        )
        from vibench.engine.session import open_session

        run = open_session(req).run
        if run.results_file.exists():
            log(f"{method}: reusing {run.results_file}")
            records += json.loads(run.results_file.read_text())["records"]
        else:
            req.resume = run.checkpoint("last").exists()
            t0 = time.perf_counter()

            def advance(fraction: float, part: int = part) -> None:
                if overall is not None:
                    overall.advance(part, fraction)

            progress = progress_factory(method, advance) if progress_factory else None
            result = train(req, progress=progress)
            if result.interrupted:
                raise KeyboardInterrupt
            log(f"{method} ({task}): {time.perf_counter() - t0:.0f} s, best epoch {result.best_epoch}")
            records += result.records
        if overall is not None:
            overall.part_done(part)
    return records


def select(plan: tuple[tuple[str, str], ...], methods: list[str] | None) -> tuple[tuple[str, str], ...]:
    """The runs of ``plan`` of ``methods`` (all when None); an unknown name is refused."""
    names = [m for m, _ in plan]
    for name in methods or ():
        if name not in names:
            from vibench.errors import UnknownNameError

            raise UnknownNameError("quickstart method", name, names)
    return tuple((m, t) for m, t in plan if methods is None or m in methods)


def tables(records: list[dict[str, Any]], fmt: str = "markdown") -> str:
    """Paper-style tables of quickstart records, one per task and metric."""
    from vibench import results as tab

    parts = []
    for task, metrics in TABLES.items():
        recs = [r for r in records if r.get("task") == task]
        if not recs:
            continue
        for metric, stat in metrics:
            if not any(r["metric"] == metric for r in recs):
                continue
            table = tab.pivot(recs, rows="method", cols="sequence", metric=metric, stat=stat)
            parts.append(f"**{task.upper()}: {metric}**\n\n" + tab.render(table, fmt=fmt))
    return "\n".join(parts)
