"""Run directories: ``runs/<dataset>/<split>/<task>/<method>/seed-<n>/`` (docs/architecture.md,
"Files vibench writes")."""

from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vibench.files.atomic import TMP_SUFFIX, atomic_open, fsync_dir, write_text_atomic


@dataclass
class RunDir:
    path: Path

    @classmethod
    def for_run(cls, out: Path, dataset: str, split: str, task: str, method: str, seed: int) -> RunDir:
        from vibench.data.registry import path_component

        safe_method = path_component(method.replace(":", "_"), "method name")
        parts = [
            path_component(v, what)
            for v, what in ((dataset, "dataset name"), (split, "split name"), (task, "task"))
        ]
        return cls(Path(out).joinpath(*parts, safe_method, f"seed-{int(seed)}"))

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

        path = self.config_file
        if not self.path.is_dir():
            raise InputFileError(
                self.path,
                "no such run folder"
                if not self.path.exists()
                else "is a file, not a run folder (one holding config.json)",
            )
        if not path.exists():
            raise InputFileError(path, "no such file: not a vibench run directory")
        if not path.is_file():
            raise InputFileError(path, "is not a file: not a vibench run directory")
        try:
            text = path.read_bytes().decode("utf-8")
        except UnicodeDecodeError:
            raise InputFileError(
                path, "not a text file (config.json is JSON written by vibench train)"
            ) from None
        except OSError as exc:
            raise InputFileError(path, f"cannot be read ({exc.strerror})") from None
        try:
            config = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputFileError(path, f"not valid JSON ({exc.msg})", exc.lineno) from None
        if not isinstance(config, dict):
            raise InputFileError(path, "not a vibench run configuration (expected a JSON object)")
        return config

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

    def remove_stale_temporaries(self) -> list[Path]:
        """Delete the ``.*.tmp`` files a killed process left behind (never read; safe to drop
        while this process holds the run's lock)."""
        stale = [p for p in self.path.rglob(f".*{TMP_SUFFIX}") if p.is_file()]
        for p in stale:
            p.unlink(missing_ok=True)
        for folder in {p.parent for p in stale}:
            fsync_dir(folder)
        return stale

    def read_metrics(self) -> list[dict[str, Any]]:
        if not self.metrics_file.exists():
            return []
        with open(self.metrics_file, encoding="utf-8") as fh:
            return list(csv.DictReader(fh))


def git_commit() -> str | None:
    """vibench's git commit, ``-dirty`` where its files differ from it
    (:func:`vibench.engine.runs.code.git_state`); None outside a checkout."""
    from vibench.engine.runs.code import commit_text, git_state

    return commit_text(*git_state())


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
