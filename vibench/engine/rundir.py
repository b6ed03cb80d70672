"""Run directories: ``runs/<dataset>/<split>/<task>/<method>/seed-<n>/`` (DESIGN.md §5)."""

from __future__ import annotations

import csv
import hashlib
import json
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vibench.io_utils import atomic_open, write_text_atomic


@dataclass
class RunDir:
    path: Path

    @classmethod
    def for_run(cls, out: Path, dataset: str, split: str, task: str, method: str, seed: int) -> RunDir:
        safe_method = method.replace(":", "_")
        return cls(Path(out) / dataset / split / task / safe_method / f"seed-{seed}")

    @property
    def config_file(self) -> Path:
        return self.path / "config.json"

    @property
    def metrics_file(self) -> Path:
        return self.path / "metrics.csv"

    @property
    def checkpoints(self) -> Path:
        return self.path / "checkpoints"

    def checkpoint(self, which: str) -> Path:
        return self.checkpoints / f"{which}.pt"

    @property
    def predictions(self) -> Path:
        return self.path / "predictions"

    @property
    def results_file(self) -> Path:
        return self.path / "results.json"

    def write_config(self, config: dict[str, Any]) -> None:
        write_text_atomic(self.config_file, json.dumps(config, indent=2, default=str) + "\n")

    def read_config(self) -> dict[str, Any]:
        from vibench.errors import InputFileError

        if not self.config_file.exists():
            raise InputFileError(self.config_file, "no such file: not a vibench run directory")
        try:
            return json.loads(self.config_file.read_text())
        except json.JSONDecodeError as exc:
            raise InputFileError(self.config_file, f"not valid JSON ({exc.msg})", exc.lineno) from None

    def write_metrics(self, rows: list[dict[str, Any]]) -> None:
        """Rewrite metrics.csv with all rows so far (atomic; one row per epoch)."""
        if not rows:
            return
        fields = list(rows[0])
        for row in rows[1:]:
            fields += [k for k in row if k not in fields]
        with atomic_open(self.metrics_file) as fh:
            writer = csv.DictWriter(fh, fieldnames=fields, lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)

    def read_metrics(self) -> list[dict[str, Any]]:
        if not self.metrics_file.exists():
            return []
        with open(self.metrics_file, encoding="utf-8") as fh:
            return list(csv.DictReader(fh))


def git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                           capture_output=True, text=True, timeout=5).stdout.strip()
    return out.stdout.strip() + ("-dirty" if dirty else "")


def fingerprint(files: list[Path]) -> str:
    """A hash of the names, sizes and modification times of the dataset files a run used."""
    h = hashlib.sha256()
    for f in sorted(files):
        try:
            st = f.stat()
            h.update(f"{f}:{st.st_size}:{int(st.st_mtime)}\n".encode())
        except OSError:
            h.update(f"{f}:missing\n".encode())
    return h.hexdigest()[:16]


def plugin_versions() -> dict[str, str]:
    from vibench.plugins import get_plugins

    return {i.name: i.version for i in get_plugins().infos}
