"""The child process of one bench run: ``python -m vibench.bench.child RUN/bench-job.json``.

It limits torch to the job's share of the cores before anything runs (``torch.set_num_threads``
and the interop threads; the parent also sets ``OMP_NUM_THREADS`` and friends in its
environment), then trains through the engine's public calls (:func:`vibench.engine.train.train`,
resuming from ``checkpoints/last.pt`` when an earlier attempt left one), and predicts and scores
the test split under each corruption of the experiment. Output goes to stdout/stderr, which the
parent writes to the run's ``bench.log``.

Exit status: 0 done, 1 a user-facing error (one ``error:`` line), 130 interrupted (the next bench
resumes), anything else a crash (its traceback is in the log).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

THREAD_VARS = (
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)


def thread_env(threads: int) -> dict[str, str]:
    """Environment values that keep the BLAS/OpenMP pools of a child at ``threads``."""
    return {var: str(threads) for var in THREAD_VARS}


def limit_threads(threads: int) -> None:
    os.environ.update(thread_env(threads))
    import torch

    torch.set_num_threads(threads)
    try:
        torch.set_num_interop_threads(threads)
    except RuntimeError:  # already set (only possible before any parallel work)
        pass


class LineProgress:
    """One flushed line per finished epoch (the parent reads epochs from metrics.csv)."""

    def __init__(self, label: str) -> None:
        self.label = label

    def start_epoch(self, epoch: int, epochs: int, batches: int) -> None:
        print(f"{self.label}: epoch {epoch}/{epochs} ({batches} batches)", flush=True)

    def batch(self, done: int, loss: float, rate: float) -> None:
        pass

    def end_epoch(self, row: dict[str, Any], key: str) -> None:
        print(
            f"{self.label}: epoch {row['epoch']} loss {row['train_loss']:.4g}, {key} "
            f"{row.get(key, float('nan')):.4g}{' *' if row.get('best') else ''}, "
            f"{row['samples_per_s']:.0f} samples/s, {row['seconds']:.1f} s",
            flush=True,
        )


def score_corruption(run_path: Path, corruption: str, device: str, record_gates: bool = False) -> Path:
    """Predict and score the test split corrupted by ``corruption`` (with the fusion gates
    recorded, ``record_gates``); write its results file."""
    from vibench.bench.state import corruption_file
    from vibench.engine.predict import predict_run, score_run
    from vibench.files.atomic import write_text_atomic

    files = predict_run(run_path, corrupt=corruption, device=device, record_gates=record_gates)
    records = score_run(run_path, folder=files[0].parent)
    for rec in records:
        rec["corruption"] = corruption
    cfg = json.loads((run_path / "config.json").read_text())
    payload = {
        "run": str(run_path),
        "method": cfg["method"],
        "dataset": cfg["dataset"],
        "split": cfg["split"],
        "task": cfg["task"],
        "seed": cfg["seed"],
        "corruption": corruption,
        "records": records,
    }
    path = corruption_file(run_path, corruption)
    write_text_atomic(path, json.dumps(payload, indent=2, default=str) + "\n")
    return path


def run_job(job: dict[str, Any]) -> int:
    from vibench.bench.state import config_matches, corruption_file, gates_recorded, mark_gates_recorded
    from vibench.engine.session import RunRequest
    from vibench.engine.train import train

    path = Path(job["path"])
    label = f"{job['method']} ({job['task']}, seed {job['seed']})"
    t0 = time.perf_counter()
    trained = (path / "results.json").exists() and config_matches(path, job["config_hash"], job["seed"])
    if not trained:
        req = RunRequest.of(
            job["method"],
            job["dataset"],
            split=job["split"],
            task=job["task"],
            preset=job["preset"],
            seed=job["seed"],
            device=job["device"],
            out=job["out"],
            sets=job["sets"],
            resume=(path / "checkpoints" / "last.pt").exists(),
            quiet=True,
            variant=str(job.get("variant") or ""),
            log=list(job.get("log") or ()),
        )
        import torch

        print(
            f"{label}: {'resuming' if req.resume else 'training'} in {path} with "
            f"{torch.get_num_threads()} thread(s), {torch.get_num_interop_threads()} interop",
            flush=True,
        )
        result = train(req, progress=LineProgress(label))
        if result.interrupted:
            print(f"{label}: interrupted; checkpoints/last.pt holds the last finished epoch", flush=True)
            return 130
        if Path(result.run_dir).resolve() != path.resolve():
            print(f"error: the run went to {result.run_dir}, not the planned {path}", flush=True)
            return 1
        if not config_matches(path, job["config_hash"], job["seed"]):
            print(
                f"error: {path}/config.json does not have the planned configuration "
                f"{job['config_hash']} (did the data change while the bench ran?)",
                flush=True,
            )
            return 1
    gates = bool(job.get("record_gates"))
    if gates and not gates_recorded(path):
        from vibench.engine.predict import predict_run

        print(f"{label}: predicting the test split with the fusion gates recorded", flush=True)
        predict_run(path, device=job["device"], record_gates=True)
        mark_gates_recorded(path)
    for corruption in job.get("corruptions") or ():
        if not corruption_file(path, corruption).exists() or (gates and not gates_recorded(path, corruption)):
            print(f"{label}: predicting and scoring the test split with {corruption}", flush=True)
            score_corruption(path, corruption, job["device"], gates)
            if gates:
                mark_gates_recorded(path, corruption)
    print(f"{label}: done in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m vibench.bench.child RUN/bench-job.json", file=sys.stderr)
        return 2
    from vibench.errors import VibenchError

    try:
        job = json.loads(Path(argv[0]).read_text(encoding="utf-8"))
        limit_threads(int(job["threads"]))
        return run_job(job)
    except VibenchError as exc:
        print(f"error: {exc}", flush=True)
        return 1
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        return 130


if __name__ == "__main__":
    sys.exit(main())
