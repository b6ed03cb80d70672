"""What the figures read: estimates (files, folders, run folders), runs, metrics.csv, predicted
variances, recorded gates and corrupted-prediction folders.

Nothing here re-runs a model; estimates are scored by :mod:`vibench.evaluation` itself (the same
association and alignment as ``vibench eval``).
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vibench.errors import InputFileError, VibenchError
from vibench.samples.corruptions import CORRUPT_PREFIX

# ----------------------------------------------------------------------------- runs


@dataclass
class Run:
    """A run folder: ``config.json`` plus whatever training and prediction left there."""

    path: Path
    config: dict[str, Any]

    @property
    def method(self) -> str:
        return str(self.config.get("method", self.path.name))

    @property
    def label(self) -> str:
        seed = self.config.get("seed")
        return f"{self.method}/seed-{seed}" if seed is not None else self.method

    @property
    def group(self) -> tuple[str, str, str]:
        """(dataset, split, task): runs comparable in one figure."""
        c = self.config
        return (str(c.get("dataset", "?")), str(c.get("split", "?")), str(c.get("task", "?")))

    @property
    def predictions(self) -> Path:
        return self.path / "predictions"

    @property
    def metrics_file(self) -> Path:
        return self.path / "metrics.csv"

    @property
    def data_root(self) -> str | None:
        return self.config.get("data_root")

    def prediction_files(self, folder: Path | None = None) -> list[Path]:
        """The ``*.tum`` files of the clean test predictions (or of ``folder``), sorted."""
        return sorted((folder or self.predictions).glob("*.tum"))


def is_run(path: Path) -> bool:
    return path.is_dir() and (path / "config.json").is_file()


def open_run(path: str | Path) -> Run:
    path = Path(path)
    if not path.exists():
        raise InputFileError(path, "no such file or folder")
    if not is_run(path):
        raise InputFileError(path, "not a vibench run folder (no config.json)")
    cfg_file = path / "config.json"
    try:
        config = json.loads(cfg_file.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputFileError(cfg_file, f"not valid JSON ({exc.msg})", exc.lineno) from None
    if not isinstance(config, dict):
        raise InputFileError(cfg_file, "expected a JSON object")
    return Run(path, config)


def find_runs(root: str | Path) -> list[Run]:
    """Every run folder at or below ``root`` (sorted; hidden folders skipped)."""
    root = Path(root)
    if is_run(root):
        return [open_run(root)]
    found = sorted(
        p.parent
        for p in root.rglob("config.json")
        if not any(part.startswith(".") for part in p.relative_to(root).parts)
    )
    return [open_run(p) for p in found if is_run(p)]


# ----------------------------------------------------------------------------- estimates


@dataclass
class Estimates:
    """Estimate files to score, and the data root their runs were trained with (for ground truth
    found through ``# dataset:`` headers)."""

    files: list[Path]
    data_root: str | None = None


def expand_estimates(paths: Sequence[str | Path]) -> Estimates:
    """Files as given; a run folder gives its clean test predictions; other folders give their
    trajectory files (recursively), as ``vibench eval`` reads them."""
    from vibench.evaluation.evaluate import expand_estimates as eval_expand

    files: list[Path] = []
    data_root = None
    for raw in paths:
        p = Path(raw)
        if is_run(p):
            run = open_run(p)
            found = run.prediction_files()
            if not found:
                raise InputFileError(run.predictions, "no predictions (*.tum); run `vibench predict` first")
            files.extend(found)
            data_root = data_root or run.data_root
        else:
            files.extend(eval_expand([p]))
    if not files:
        raise VibenchError("no estimate files given")
    return Estimates(files, data_root)


def estimate_label(record: dict[str, Any], several_sequences: bool = False) -> str:
    """A legend label: ``method/seed-n`` for vibench predictions, else the file stem; with the
    sequence when one figure holds several."""
    method = record.get("method")
    if method and method != record.get("label"):
        seed = f"/seed-{record['seed']}" if record.get("seed") is not None else ""
        text = f"{method}{seed}"
        return f"{text}/{record.get('sequence')}" if several_sequences else text
    return str(record.get("label"))


# ----------------------------------------------------------------------------- metrics.csv


def read_metrics(run: Run) -> dict[str, np.ndarray]:
    """``metrics.csv`` as float columns (empty cells NaN; ``best`` as 0/1)."""
    path = run.metrics_file
    if not path.is_file():
        raise InputFileError(path, "no such file (the run has not finished an epoch)")
    with open(path, encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise InputFileError(path, "no epochs recorded")
    if "epoch" not in rows[0]:
        raise InputFileError(path, "no 'epoch' column", line=1)
    cols: dict[str, list[float]] = {k: [] for k in rows[0]}
    for line, row in enumerate(rows, start=2):
        for key in cols:
            text = (row.get(key) or "").strip()
            if key == "best":
                cols[key].append(1.0 if text.lower() == "true" else 0.0)
                continue
            try:
                cols[key].append(float(text) if text else math.nan)
            except ValueError:
                raise InputFileError(path, f"column '{key}': not a number: {text!r}", line) from None
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def best_epoch(metrics: dict[str, np.ndarray]) -> int | None:
    """The epoch of the checkpoint ``best.pt``: the last row flagged ``best``."""
    flags = np.flatnonzero(metrics.get("best", np.zeros(0)) > 0)
    return int(metrics["epoch"][flags[-1]]) if len(flags) else None


# ----------------------------------------------------------------------------- variances


def read_variance(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``<seq>.variance.txt``: int64 stamps (ns) and (N, 3) variances in m^2."""
    stamps: list[int] = []
    values: list[list[float]] = []
    with open(path, encoding="utf-8") as fh:
        for line_no, line in enumerate(fh, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            parts = text.split()
            try:
                if len(parts) != 4:
                    raise ValueError
                stamps.append(int(parts[0]))
                values.append([float(x) for x in parts[1:]])
            except ValueError:
                raise InputFileError(path, "expected 't_ns var_x var_y var_z'", line_no) from None
    if not stamps:
        raise InputFileError(path, "no variances")
    var = np.asarray(values)
    if not np.all(np.isfinite(var)) or np.any(var < 0):
        raise InputFileError(path, "variances must be finite and non-negative")
    return np.asarray(stamps, dtype=np.int64), var


# ----------------------------------------------------------------------------- corruptions


@dataclass(frozen=True)
class Condition:
    """Clean input (``name`` None, severity 0) or one corruption at one severity."""

    name: str | None
    severity: float
    text: str = "clean"


def parse_condition(text: str | None) -> Condition:
    """``None``/``""`` -> clean; ``"blur:3"`` -> (blur, 3); ``"blur"`` -> (blur, 3, the default);
    chains (``"blur:3+patch:2"``) are one name at severity 1 (their own panel)."""
    from vibench.samples.corruptions import DEFAULT_SEVERITY

    if not text:
        return Condition(None, 0.0)
    text = str(text).strip()
    if "+" in text:
        return Condition(text, 1.0, text)
    m = re.fullmatch(r"(.+?)(?::(\d+(?:\.\d*)?))?", text)
    assert m is not None
    name, sev = m.group(1), m.group(2)
    severity = float(sev) if sev else float(DEFAULT_SEVERITY)
    if sev and "." in sev:  # a float in [0, 1] is a fraction of level 5
        from vibench.samples.corruptions import LEVELS

        severity = severity * LEVELS
    return Condition(name, severity, text)


def prediction_folders(run: Run) -> list[tuple[Condition, Path]]:
    """The clean test predictions and every ``predictions/corrupt-*/`` folder, with its condition
    (read from the ``# corruption:`` header of its first file)."""
    from vibench.trajectory import read_trajectory

    out: list[tuple[Condition, Path]] = []
    if run.predictions.is_dir():
        out.append((Condition(None, 0.0), run.predictions))
        for folder in sorted(run.predictions.glob(CORRUPT_PREFIX + "*")):
            files = sorted(folder.glob("*.tum"))
            if not folder.is_dir() or not files:
                continue
            meta = read_trajectory(files[0]).meta
            text = meta.get("corruption") or folder.name[len(CORRUPT_PREFIX) :]
            out.append((parse_condition(text), folder))
    return out


# ----------------------------------------------------------------------------- gates


@dataclass
class GateSet:
    """Per-frame gates of one prediction folder: name -> (frames, channels)."""

    condition: Condition
    gates: dict[str, np.ndarray] = field(default_factory=dict)


def read_gates(folder: Path, condition: Condition) -> GateSet | None:
    """The gates of every ``<seq>.gates.npz`` in ``folder`` (frames of all sequences stacked)."""
    files = sorted(folder.glob("*.gates.npz"))
    if not files:
        return None
    out = GateSet(condition)
    for path in files:
        try:
            with np.load(path, allow_pickle=False) as data:
                for key in data.files:
                    if not key.startswith("gate_"):
                        continue
                    arr = np.asarray(data[key], dtype=float)
                    arr = arr.reshape(len(arr), -1)
                    name = key[len("gate_") :]
                    prev = out.gates.get(name)
                    out.gates[name] = arr if prev is None else np.concatenate([prev, arr])
        except (OSError, ValueError) as exc:
            raise InputFileError(
                path, f"not a gates file written by vibench predict with `record_gates` ({exc})"
            ) from None
    return out


def run_gates(run: Run) -> list[GateSet]:
    sets = [g for cond, folder in prediction_folders(run) if (g := read_gates(folder, cond))]
    return [g for g in sets if g.gates]


def modalities(name: str, gate: np.ndarray) -> dict[str, np.ndarray]:
    """Per-modality channels of a gate: MMTM gates are one modality each (``mmtm1_visual``);
    the SSF mask covers ``[a_V; a_I]`` with equal widths (visual first, as VIFusionNet builds it)."""
    if name.endswith("_visual"):
        return {"visual": gate}
    if name.endswith("_imu"):
        return {"inertial": gate}
    half = gate.shape[1] // 2
    return {"visual": gate[:, :half], "inertial": gate[:, half:]}


def module_of(name: str) -> str:
    return name.rsplit("_", 1)[0] if name.endswith(("_visual", "_imu")) else name
