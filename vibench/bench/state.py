"""What a run's folder says about it, and the bench's own files.

In a run folder (besides what ``vibench train`` writes):

- ``bench-job.json``: what the child process runs (request, threads, corruptions);
- ``bench.log``: the child's whole output (progress lines, warnings, errors, tracebacks);
- ``bench-running.json``: pid, host and start time while a child runs it;
- ``bench-failed.json``: the last failure: exit status, the log's last lines, when.

A run is **done** when its folder holds ``results.json`` and a ``config.json`` whose identity hash
is the planned one (the same resolved configuration and data), with the results of every
corruption of the experiment (``results.corrupt-<name>.json``), made by the code importable now
(``config.json``'s ``code``, :mod:`vibench.engine.runs.code`); a finished run made by other
code is **stale**: the bench refuses to reuse it, naming the difference, unless told to accept
it (``bench-stale-accepted.json`` then says so in the folder, for ``bench status`` and tables)
or to train it again (its files move to ``.stale-<n>/`` in the folder first). A folder with
checkpoints but no results is resumed from ``checkpoints/last.pt``.

The bench folder holds ``bench.json``: the experiment, the planned runs and their dependencies
(``vibench bench status DIR`` reads it).
"""

from __future__ import annotations

import json
import os
import re
import socket
import time
from pathlib import Path
from typing import Any

from vibench.files.atomic import write_text_atomic
from vibench.results.records import STALE_ACCEPTED

JOB = "bench-job.json"
LOG = "bench.log"
RUNNING = "bench-running.json"
FAILED = "bench-failed.json"
PLAN = "bench.json"
TAIL_LINES = 20

STATES = ("done", "running", "failed", "blocked", "queued")
#: what ``bench status`` reports: a stale run (finished, by other code) is not done
STATUS_STATES = ("done", "stale", "running", "failed", "blocked", "queued")


def corruption_file(run_path: Path, corruption: str) -> Path:
    from vibench.samples.corruptions import corruption_slug

    return Path(run_path) / f"results.corrupt-{corruption_slug(corruption)}.json"


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def config_matches(run_path: Path, config_hash: str, seed: int) -> bool:
    from vibench.identity import config_hash as hash_of

    cfg = _read_json(Path(run_path) / "config.json")
    return cfg is not None and hash_of(cfg) == config_hash and cfg.get("seed") == seed


#: written where a prediction with gates recorded found none (a method without fusion gates)
NO_GATES = "gates-none"


def gate_folder(run_path: Path, corruption: str | None = None) -> Path:
    """The run's clean test predictions, or those under ``corruption``."""
    folder = Path(run_path) / "predictions"
    if corruption is not None:
        from vibench.samples.corruptions import corrupt_folder_name

        folder = folder / corrupt_folder_name(corruption)
    return folder


def gates_recorded(run_path: Path, corruption: str | None = None) -> bool:
    """Whether the predictions were made with the gates recorded: they hold gates, or the
    method has none (:data:`NO_GATES`)."""
    folder = gate_folder(run_path, corruption)
    return (folder / NO_GATES).exists() or any(folder.glob("*.gates.npz"))


def mark_gates_recorded(run_path: Path, corruption: str | None = None) -> None:
    """After a prediction with gates recorded: mark a folder where the method wrote none."""
    folder = gate_folder(run_path, corruption)
    if folder.is_dir() and not any(folder.glob("*.gates.npz")):
        (folder / NO_GATES).touch()


def is_done(
    run_path: Path,
    config_hash: str,
    seed: int,
    corruptions: tuple[str, ...] = (),
    record_gates: bool = False,
) -> bool:
    """Trained and scored with this configuration, under every corruption; with
    ``record_gates``, the gates recorded too (clean and under every corruption)."""
    run_path = Path(run_path)
    if not (run_path / "results.json").exists():
        return False
    if not all(corruption_file(run_path, c).exists() for c in corruptions):
        return False
    if record_gates and not all(gates_recorded(run_path, c) for c in (None, *corruptions)):
        return False
    return config_matches(run_path, config_hash, seed)


def run_code(run_path: Path) -> dict[str, Any] | None:
    """The ``code`` a run's config.json records (None: not recorded)."""
    cfg = _read_json(Path(run_path) / "config.json")
    code = cfg.get("code") if cfg else None
    return code if isinstance(code, dict) else None


def code_differences(run_path: Path) -> list[str]:
    """How the code that made a finished run differs from the code importable now (empty: the
    same code)."""
    from vibench.engine.runs.code import differences

    return differences(run_code(run_path))


def accept_stale(run_path: Path, diffs: list[str]) -> None:
    """Record in the folder that a stale run was reused on purpose, and why it is stale."""
    info = {"differences": diffs, "when": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    write_text_atomic(Path(run_path) / STALE_ACCEPTED, json.dumps(info, indent=2) + "\n")


def stale_accepted(run_path: Path) -> dict[str, Any] | None:
    return _read_json(Path(run_path) / STALE_ACCEPTED)


#: what a run folder holds of a finished run (moved aside before a stale run trains again)
RUN_FILES = ("config.json", "metrics.csv", "checkpoints", "predictions", "results.json", STALE_ACCEPTED)


def set_aside(run_path: Path) -> Path:
    """Move a stale run's files into ``.stale-<n>/`` of its folder (hidden from record
    collection), so that it trains again from scratch and nothing is lost; returns the folder."""
    run_path = Path(run_path)
    n = 1
    while (run_path / f".stale-{n}").exists():
        n += 1
    dest = run_path / f".stale-{n}"
    dest.mkdir()
    for p in sorted(run_path.iterdir()):
        if p.name in RUN_FILES or p.name.startswith("results."):
            p.rename(dest / p.name)
    return dest


def failure(run_path: Path) -> dict[str, Any] | None:
    return _read_json(Path(run_path) / FAILED)


def running(run_path: Path) -> dict[str, Any] | None:
    """The running marker, if its process still lives (on this host; other hosts: trusted)."""
    info = _read_json(Path(run_path) / RUNNING)
    if info is None:
        return None
    if info.get("host") == socket.gethostname():
        try:
            os.kill(int(info["pid"]), 0)
        except (OSError, ValueError, KeyError):
            return None
    return info


def last_epoch(run_path: Path) -> int:
    """Epochs finished so far (rows of metrics.csv after epoch 0)."""
    path = Path(run_path) / "metrics.csv"
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError:
        return 0
    epochs = [line.split(",", 1)[0] for line in lines[1:]]
    return max((int(e) for e in epochs if e.isdigit()), default=0)


def epoch_seconds(run_path: Path) -> list[float]:
    """Seconds of each trained epoch (epoch >= 1) of a run's metrics.csv."""
    import csv

    try:
        with open(Path(run_path) / "metrics.csv", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError:
        return []
    out = []
    for row in rows:
        try:
            if int(row["epoch"]) >= 1:
                out.append(float(row["seconds"]))
        except (KeyError, ValueError, TypeError):
            continue
    return out


def log_tail(run_path: Path, lines: int = TAIL_LINES) -> list[str]:
    try:
        text = (Path(run_path) / LOG).read_text(encoding="utf-8", errors="replace")
    except OSError:
        return []
    return [line.rstrip() for line in text.splitlines() if line.strip()][-lines:]


def mark_running(run_path: Path, pid: int) -> None:
    write_text_atomic(
        Path(run_path) / RUNNING,
        json.dumps({"pid": pid, "host": socket.gethostname(), "started": time.time()}) + "\n",
    )


def clear_running(run_path: Path) -> None:
    (Path(run_path) / RUNNING).unlink(missing_ok=True)


def mark_failed(run_path: Path, exit_code: int, reason: str, command: list[str]) -> dict[str, Any]:
    info = {
        "exit": exit_code,
        "reason": reason,
        "tail": log_tail(run_path),
        "command": command,
        "when": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    write_text_atomic(Path(run_path) / FAILED, json.dumps(info, indent=2) + "\n")
    return info


def clear_failed(run_path: Path) -> None:
    (Path(run_path) / FAILED).unlink(missing_ok=True)


def write_plan(out: Path, payload: dict[str, Any]) -> None:
    write_text_atomic(Path(out) / PLAN, json.dumps(payload, indent=2, default=str) + "\n")


def read_plan(out: Path) -> dict[str, Any]:
    from vibench.errors import InputFileError

    path = Path(out) / PLAN
    if not path.exists():
        raise InputFileError(path, "no such file: not a bench folder (vibench bench creates one)")
    data = _read_json(path)
    if data is None or not isinstance(data.get("runs"), list):
        raise InputFileError(path, "not a bench plan (expected JSON with a 'runs' list)")
    return data


def state_of(run: dict[str, Any], failed_keys: set[str] | None = None) -> str:
    """done | stale | running | failed | blocked | queued for a run of a plan (a
    :meth:`Run.as_dict`); a stale run reused on purpose (:data:`STALE_ACCEPTED`) is done."""
    path = Path(run["path"])
    corruptions = tuple(run.get("corruptions") or ())
    if is_done(path, run["config_hash"], int(run["seed"]), corruptions, bool(run.get("record_gates"))):
        if code_differences(path) and stale_accepted(path) is None:
            return "stale"
        return "done"
    if running(path) is not None:
        return "running"
    if failure(path) is not None:
        return "failed"
    if failed_keys and any(d in failed_keys for d in run.get("deps") or ()):
        return "blocked"
    return "queued"


_ATTEMPT = re.compile(r"^--- (\d{4}-\d\d-\d\d \d\d:\d\d:\d\d) ", re.M)
_DONE = re.compile(r": done in ([0-9.]+) s$", re.M)


def wall_seconds(run_path: Path) -> float | None:
    """Wall time of a run from its ``bench.log``: the last attempt's start line (written by the
    parent before the child starts) to the log's last write, when that attempt trained from
    scratch and finished ("done in"); else None (a resumed or unfinished run). The child's own
    "done in" figure, which leaves out its interpreter start, is the fallback for a log whose
    modification time was not kept."""
    log = Path(run_path) / LOG
    try:
        text = log.read_text(encoding="utf-8", errors="replace")
        mtime = log.stat().st_mtime
    except OSError:
        return None
    starts = list(_ATTEMPT.finditer(text))
    if not starts:
        return None
    last = text[starts[-1].end() :]
    done = _DONE.search(last)
    if done is None or " training in " not in last:
        return None
    child = float(done.group(1))
    began = time.mktime(time.strptime(starts[-1].group(1), "%Y-%m-%d %H:%M:%S"))
    wall = mtime - began
    # the start stamp has whole seconds; a copied log loses its modification time
    return wall if child - 1.0 <= wall <= child + 60.0 else child
