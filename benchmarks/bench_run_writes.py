"""What crash consistency costs per epoch: the engine's commit of an epoch vs an unsynced write.

    python benchmarks/bench_run_writes.py            # 15 repetitions per case
    python benchmarks/bench_run_writes.py --reps 5 --workdir /tmp/bench-writes

Per epoch the engine writes ``last.pt`` (weights, Adam state, the metrics history), ``best.pt``
when the epoch improved, and ``metrics.csv``, each atomically with fsync of the file and of its
folder (``vibench.engine.runs.checkpoint.commit_epoch``). The reference is the same three writes with
``os.fsync`` disabled (atomic renames only: what vibench did before), and a bare ``torch.save`` of
the state into an open file. The states are the real ones of IMUNet (small) and PoseNet
(GoogLeNet trunk, the largest baseline), after one Adam step so the optimizer holds its moments.
Medians of ``--reps`` repetitions, in one process; the page cache is not dropped (fsync is what
waits for the disk).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from vibench.engine.runs import checkpoint as ckpt  # noqa: E402
from vibench.engine.runs.folder import RunDir  # noqa: E402
from vibench.methods.baselines import IMUNetNet, PoseNetNet  # noqa: E402


def _state(model: torch.nn.Module, epochs: int = 100) -> dict:
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    for p in model.parameters():
        p.grad = torch.zeros_like(p)
    opt.step()
    rows = [
        {"epoch": e, "train_loss": 0.1, "val_p_median": 0.2, "seconds": 1.0, "best": True}
        for e in range(1, epochs + 1)
    ]
    return {
        "model": model.state_dict(),
        "optimizer": opt.state_dict(),
        "epoch": epochs,
        "best_error": 0.2,
        "best_epoch": epochs,
        "config_json": "{}",
        "metrics": rows,
    }


def _median_ms(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args()
    work = args.workdir or Path(tempfile.mkdtemp(prefix="vibench-writes-"))
    work.mkdir(parents=True, exist_ok=True)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
        f"folder {work} ({os.statvfs(work).f_bsize} B blocks); torch {torch.__version__}"
    )
    print(f"medians of {args.reps} repetitions, ms per epoch\n")
    print(
        "| model | state MB | commit_epoch (fsync) | same, no fsync (reference) "
        "| bare torch.save | fsync share |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for name, model in (("IMUNet", IMUNetNet()), ("PoseNet", PoseNetNet())):
        state = _state(model)
        run = RunDir(work / name)
        run.checkpoints.mkdir(parents=True, exist_ok=True)
        size = 0

        def commit(run: RunDir = run, state: dict = state) -> None:
            ckpt.commit_epoch(run, state, best=True)

        commit()
        size = run.checkpoint("last").stat().st_size / 1e6
        synced = _median_ms(commit, args.reps)
        real_fsync = os.fsync
        os.fsync = lambda fd: None
        try:
            unsynced = _median_ms(commit, args.reps)
        finally:
            os.fsync = real_fsync
        bare_path = work / name / "bare.pt"

        def bare(bare_path: Path = bare_path, state: dict = state) -> None:
            with open(bare_path, "wb") as fh:
                torch.save(state, fh)

        plain = _median_ms(bare, args.reps)
        share = (synced - unsynced) / synced if synced > 0 else float("nan")
        print(f"| {name} | {size:.1f} | {synced:.1f} | {unsynced:.1f} | {plain:.1f} | {100 * share:.0f} % |")


if __name__ == "__main__":
    main()
