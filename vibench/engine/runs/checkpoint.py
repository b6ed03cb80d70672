"""Checkpoints: written atomically, read with ``torch.load(weights_only=True)``.

A write that fails (a full disk, a quota, a read-only folder) is one error naming the checkpoint and
the cause, never torch's ``inline_container.cc`` message; the previous checkpoint stays as it was.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from vibench.errors import InputFileError, OutputFileError
from vibench.files.atomic import atomic_open, link_atomic

#: Marks of torch's own message for a write of its zip container that failed.
TORCH_WRITE_FAILED = ("inline_container", "PytorchStreamWriter", "file write failed")


def save(path: Path, state: dict[str, Any]) -> None:
    try:
        with atomic_open(path, "wb") as fh:
            torch.save(state, fh)
    except RuntimeError as exc:  # a failed write torch reports without the OSError behind it
        text = str(exc).strip()
        if not any(mark in text for mark in TORCH_WRITE_FAILED):
            raise
        first = text.splitlines()[0][:200]
        raise OutputFileError(path, f"cannot write the checkpoint (torch: {first})") from None


def save_as(path: Path, source: Path, state: dict[str, Any]) -> None:
    """Write ``state``, which the checkpoint ``source`` holds, to ``path``: as a hard link of
    ``source`` (checkpoints are only ever replaced by rename), else as a second file."""
    if not link_atomic(source, path):
        save(path, state)


def load(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise InputFileError(path, "no such checkpoint")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        text = str(exc).splitlines()[0] if str(exc) else ""
        if "Weights only load failed" in text or "weights_only" in text:
            text = "it holds objects a safe load (weights_only=True) refuses, or is not a checkpoint"
        raise InputFileError(
            path, f"corrupt or incompatible checkpoint ({type(exc).__name__}: {text[:200]})"
        ) from None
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
    if best:  # the same bytes: best.pt shares last.pt's file until the next last.pt replaces it
        save_as(run.checkpoint("best"), run.checkpoint("last"), state)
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
        save_as(best_path, last_path, last)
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
