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
    ("gyro-calibrated", "rpr"),
    ("posenet", "apr"),
    ("imunet", "rpr"),
    ("flownet", "rpr"),
)

#: ``vibench quickstart --fusion`` adds these, fine-tuned from the baselines.
FUSION_PLAN: tuple[tuple[str, str], ...] = (("ssf", "apr"), ("concat", "rpr"))

#: The quickstart's budget: ``--set`` values on top of the ``quick`` preset, so that the tour ends
#: in about 10 minutes on a 2-core machine whose fp32 matmul runs at 43 GFLOP/s (``quick`` alone
#: took 1,251 s there, FlowNet's 16 epochs most of it). Images of 48 px for every camera run,
#: PoseNet 2 epochs (of 4), FlowNet 8 epochs with 2 of warp pre-training (of 16 with 8). Chosen on
#: validation (synthetic dataset, seeds 0 and 1), never on test: FlowNet's validation Δp/Δq
#: 0.0189 m/0.71 deg and 0.0214 m/0.93 deg (``quick``: 0.0194/0.41 and 0.0224/0.55; constant
#: velocity 0.0226/1.02), PoseNet's position error 1.35/1.31 m (``quick``: 1.15/0.88; mean pose
#: 2.71). Fewer warp epochs lost nothing on Δp; 600 or 1,000 samples per epoch, 40 px images or 6
#: epochs did (Δp 0.0205-0.0220 or Δq 0.87-1.20 deg). IMUNet keeps its 6 epochs: at 4 or 5 its Δq
#: rose from 0.23 to 0.33 deg. ``vibench bench`` and ``vibench train --preset quick`` keep
#: ``quick`` as it is.
BUDGET: dict[str, tuple[str, ...]] = {
    "posenet": ("epochs=2",),
    "flownet": ("epochs=8", "pretrain_epochs=2"),
}
BUDGET_IMAGE_SIZE = 48


def budget_sets(method: str) -> list[str]:
    """The quickstart's ``--set`` values of ``method`` (:data:`BUDGET`; 48 px images where the
    method reads the camera)."""
    from vibench import registry

    camera = "camera" in registry.methods().get(method).extra.get("inputs", ())
    return [*([f"image_size={BUDGET_IMAGE_SIZE}"] if camera else []), *BUDGET.get(method, ())]


#: Wall seconds of each part (the dataset's generation, then each run; quick preset and
#: :data:`BUDGET`, synthetic dataset, 2 threads) measured by ``benchmarks/bench_quickstart.py``
#: on a 2-core machine shared with other jobs (load 1-2; fp32 matmul 70 GFLOP/s), whose timed
#: encoder steps in the same call gave :data:`REFERENCE_STEP_S` (2026-12-25: 484 s without the
#: dataset's generation; that, and the two fusion runs of ``--fusion``, from a quickstart on
#: 2026-12-24 at 232 GFLOP/s, scaled by the median step factor between the two machines, 7.1).
REFERENCE_SECONDS: dict[tuple[str, str], float] = {
    ("data", ""): 28.0,
    ("mean-pose", "apr"): 4.1,
    ("zero-motion", "rpr"): 2.7,
    ("constant-velocity", "rpr"): 2.7,
    ("gyro-integration", "rpr"): 4.3,
    ("gyro-calibrated", "rpr"): 3.5,
    ("posenet", "apr"): 49.4,
    ("imunet", "rpr"): 138.1,
    ("flownet", "rpr"): 279.2,
    ("ssf", "apr"): 164.0,
    ("concat", "rpr"): 164.0,
}
#: Seconds per training sample of the encoders at the quickstart's 48 px images
#: (:func:`vibench.bench.costs.time_encoder`, 2 threads, the fastest of 2 steps) on the machine of
#: :data:`REFERENCE_SECONDS`, timed in the same call. The first line's estimate scales each part
#: by how much slower the same steps are here (:func:`probe_speed`): the workload itself, not a
#: matrix product, whose rate says little about convolutions and LSTMs (a probe of 51 GFLOP/s
#: against 232 once predicted 8 min for a quickstart of 192 s).
REFERENCE_STEP_S: dict[str, float] = {"googlenet": 30.28e-3, "flownet": 28.50e-3, "imu": 14.32e-3}
#: the encoders each learned part trains (the references and the data: none, the median factor)
PART_ENCODERS: dict[str, tuple[str, ...]] = {
    "posenet": ("googlenet",),
    "flownet": ("flownet",),
    "imunet": ("imu",),
    "ssf": ("googlenet", "imu"),
    "concat": ("flownet", "imu"),
}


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


def probe_speed(steps: int = 2) -> dict[str, float]:
    """How many times slower than on the reference machine each encoder's training step is here
    (:data:`REFERENCE_STEP_S`; a few timed steps at 48 px on torch's threads, about a second)."""
    from vibench.bench.costs import time_encoder

    return {
        name: time_encoder(name, BUDGET_IMAGE_SIZE, steps=steps).train / ref
        for name, ref in REFERENCE_STEP_S.items()
    }


def estimate_seconds(
    plan: tuple[tuple[str, str], ...], slowdown: dict[str, float] | float, with_data: bool = False
) -> list[float]:
    """Wall seconds of each run of ``plan`` (and first of generating the dataset, with
    ``with_data``) on a machine ``slowdown`` times slower than the reference per encoder
    (:func:`probe_speed`; a number: the same for all): :data:`REFERENCE_SECONDS`, each learned
    part scaled by its encoders' mean factor, the others by the median factor."""
    import statistics

    factors = slowdown if isinstance(slowdown, dict) else dict.fromkeys(REFERENCE_STEP_S, float(slowdown))
    middle = statistics.median(factors.values())
    parts = ([("data", "")] if with_data else []) + list(plan)
    out = []
    for method, task in parts:
        encs = [factors[e] for e in PART_ENCODERS.get(method, ()) if e in factors]
        out.append(REFERENCE_SECONDS.get((method, task), 60.0) * (statistics.fmean(encs) if encs else middle))
    return out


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
    budget: bool = True,
) -> list[dict[str, Any]]:
    """Train and score every (method, task) of ``plan`` on the synthetic dataset with the quick
    preset and (unless ``budget`` is False: the ``quick`` preset alone) the quickstart's
    :data:`BUDGET`; ``sets(method, task)``: extra ``--set`` values of a run. Runs that already
    have results are reused, interrupted ones resumed.

    ``progress_factory(method, advance)`` gives a run's progress display, which calls
    ``advance(fraction)`` as the run proceeds; ``overall`` (an :class:`vibench.terminal.console.OverallBar`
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
            sets=[*(budget_sets(method) if budget else []), *(sets(method, task) if sets else [])],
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
