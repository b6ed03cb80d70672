"""Checkpoints: written atomically, read with ``torch.load(weights_only=True)``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from vibench.errors import InputFileError
from vibench.io_utils import atomic_open


def save(path: Path, state: dict[str, Any]) -> None:
    with atomic_open(path, "wb") as fh:
        torch.save(state, fh)


def load(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise InputFileError(path, "no such checkpoint")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        text = str(exc).splitlines()[0] if str(exc) else ""
        if "Weights only load failed" in text or "weights_only" in text:
            text = "it holds objects a safe load (weights_only=True) refuses, or is not a checkpoint"
        raise InputFileError(path, f"corrupt or incompatible checkpoint ({type(exc).__name__}: "
                                   f"{text[:200]})") from None
    if not isinstance(state, dict) or "model" not in state:
        raise InputFileError(path, "not a vibench checkpoint (no 'model' entry)")
    return state


def load_model_state(model: torch.nn.Module, state: dict[str, Any], path: Path) -> None:
    try:
        model.load_state_dict(state["model"])
    except (RuntimeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0][:200]
        raise InputFileError(path, f"checkpoint does not fit this model: {first}") from None


def commit_epoch(run: Any, state: dict[str, Any], *, best: bool) -> None:
    """Write an epoch's results in crash-safe order. ``last.pt`` (weights, optimizer, selection
    and the metrics history) is the commit point; ``best.pt`` and ``metrics.csv`` follow and are
    rebuilt from it by :func:`reconcile` when a crash comes between the writes."""
    save(run.checkpoint("last"), state)
    if best:
        save(run.checkpoint("best"), state)
    run.write_metrics(state.get("metrics") or [])


def metrics_of(state: dict[str, Any], run: Any) -> list[dict[str, Any]]:
    """The metrics rows up to the checkpoint's epoch (from the checkpoint; runs written before it
    held them: from metrics.csv)."""
    rows = state.get("metrics")
    if isinstance(rows, list):
        return [dict(r) for r in rows]
    return [r for r in run.read_metrics() if int(r["epoch"]) <= int(state["epoch"])]


def reconcile(run: Any) -> dict[str, Any]:
    """Make ``best.pt`` and ``metrics.csv`` agree with ``last.pt`` after a crash between the writes
    of :func:`commit_epoch`; return the state of ``last.pt``. The caller holds the run's lock."""
    last_path, best_path = run.checkpoint("last"), run.checkpoint("best")
    last = load(last_path)
    epoch = last.get("epoch")
    if not isinstance(epoch, int):
        raise InputFileError(last_path, "not a vibench checkpoint (no epoch number)")
    best_epoch = last.get("best_epoch")
    stale_best = not best_path.exists()
    if not stale_best and best_epoch == epoch:
        stale_best = _epoch_of(best_path) != epoch
    if stale_best:  # the crash came after last.pt, which holds the best weights, before best.pt
        save(best_path, last)
    rows = last.get("metrics")
    if isinstance(rows, list) and rows:
        on_disk = run.read_metrics()
        if [str(r.get("epoch")) for r in on_disk] != [str(r.get("epoch")) for r in rows]:
            run.write_metrics(rows)
    return last


def _epoch_of(path: Path) -> int | None:
    try:
        return load(path).get("epoch")
    except InputFileError:
        return None
