"""A run folder's life around a training: what a resume may change, refusing to overwrite a
finished run, taking over an unfinished one, and removing what a failed first attempt created."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from vibench.engine.runs import checkpoint as ckpt
from vibench.engine.session import (
    Session,
)
from vibench.errors import InputFileError, VibenchError

#: Values that must match for --resume to continue a run (engine and options key by key).

_RESUME_KEYS = (
    "method",
    "dataset",
    "split",
    "task",
    "seed",
    "train_sequences",
    "val_sequences",
    "test_sequences",
    "engine",
    "options",
)
#: Engine keys --resume may change: they do not change what is computed.
_RESUME_FREE = ("num_workers",)


def resume_differences(old: dict[str, Any], now: dict[str, Any]) -> list[str]:
    diffs = []
    for key in _RESUME_KEYS:
        a, b = old.get(key), now.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            for k in sorted(set(a) | set(b)):
                if k not in _RESUME_FREE and a.get(k, "(unset)") != b.get(k, "(unset)"):
                    diffs.append(f"{key}.{k} {a.get(k, '(unset)')!r} -> {b.get(k, '(unset)')!r}")
        elif a != b:
            diffs.append(f"{key} {a!r} -> {b!r}")
    return diffs


def check_resume(session: Session, saved: dict[str, Any], path: Path) -> None:
    now = json.loads(json.dumps(session.config_record(None), default=str))
    try:
        old = json.loads(saved.get("config_json", "{}"))
    except (TypeError, ValueError):
        raise InputFileError(path, "its recorded configuration is not valid JSON") from None
    diffs = resume_differences(old if isinstance(old, dict) else {}, now)
    if diffs:
        raise InputFileError(
            path,
            "`resume` continues a run with the settings it was started with; "
            f"this command changes {'; '.join(diffs)} (pass the run's "
            "settings, see its config.json, or train into another `out`)",
        )


def check_out(out: Path, run_path: Path) -> None:
    """``--out`` and every folder down to the run folder are folders (or do not exist yet)."""
    for folder in (run_path, *run_path.parents):
        if folder.exists():
            if not folder.is_dir():
                what = "`out`" if folder == Path(out) else "a folder of the run path"
                raise VibenchError(f"{folder}: {what} names an existing file, not a folder")
            return


def first_missing(path: Path) -> Path | None:
    """The topmost folder of ``path`` that does not exist yet (what ``mkdir -p`` would create)."""
    missing = None
    for folder in (path, *path.parents):
        if folder.exists():
            break
        missing = folder
    return missing


def remove_created(run_path: Path, created: Path) -> None:
    """Remove the run folder, then the parents this call created while they are empty (another
    process may be training into a sibling folder meanwhile)."""
    import shutil

    shutil.rmtree(run_path, ignore_errors=True)
    for folder in run_path.parents:
        if not folder.is_relative_to(created):
            break
        try:
            folder.rmdir()
        except OSError:
            break


def holds_finished_run(run: Any) -> bool:
    """A run folder with a finished epoch (or scored results): only a resume may continue it."""
    last = run.checkpoint("last")
    if run.results_file.exists():
        return True
    if not last.exists():
        return False
    try:
        return int(ckpt.load(last).get("epoch", 0)) > 0
    except (InputFileError, TypeError, ValueError):
        return True  # unreadable: never overwrite it silently


def discard_unfinished(run: Any) -> None:
    """A previous attempt that stopped before its first finished epoch: start afresh."""
    import shutil

    from vibench.engine.loggers import TENSORBOARD_DIR

    for path in (run.checkpoints, run.predictions, run.path / TENSORBOARD_DIR):
        if path.is_dir():
            shutil.rmtree(path)
    for path in (run.metrics_file, run.results_file):
        path.unlink(missing_ok=True)
