"""A trained run from Python: :func:`train` gives a :class:`Run`, and a run folder opens as one
(:meth:`Run.open`); ``predict``, ``evaluate`` and ``metrics`` are the commands ``vibench predict``,
scoring and ``metrics.csv`` of that folder -- the same calls the command line makes."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError


@dataclass
class Run:
    """A run folder (``config.json``, ``checkpoints/``, ``metrics.csv``, ``predictions/``)."""

    path: Path
    best_epoch: int | None = None
    records: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def open(cls, path: str | Path) -> Run:
        """The run in ``path``; its records are those of its ``results.json``, if scored."""
        path = Path(path)
        if not (path / "config.json").is_file():
            raise InputFileError(path, "is not a run folder (no config.json)")
        records: list[dict[str, Any]] = []
        if (path / "results.json").is_file():
            from vibench.results.records import load_records

            records = load_records(path / "results.json")
        best = None
        if records and records[0].get("best_epoch") is not None:
            best = int(records[0]["best_epoch"])
        return cls(path, best, records)

    @property
    def config(self) -> dict[str, Any]:
        """The run's ``config.json``: method, dataset, split, task, seed, engine, options."""
        data: dict[str, Any] = json.loads((self.path / "config.json").read_text(encoding="utf-8"))
        return data

    def predict(self, part: str = "test", *, checkpoint: str = "best", **options: Any) -> list[Path]:
        """Predict the sequences of ``part`` (test | val | train) with a checkpoint; the
        prediction files (``vibench predict``; ``options``: its corrupt, sets, perturb, ...)."""
        from vibench.engine.predict import predict_run

        return predict_run(self.path, part=part, which=checkpoint, **options)

    def evaluate(self, folder: str | Path | None = None) -> Any:
        """Score the test predictions (predicting them first if there are none; ``folder``:
        another predictions folder of this run, e.g. a corrupted one); writes ``results.json``
        and returns its records (a list of dicts)."""
        from vibench.engine.predict import score_run

        if not any((Path(folder) if folder else self.path / "predictions").glob("*.tum")):
            self.predict()
        self.records = score_run(self.path, folder=folder)
        return self.records

    def metrics(self) -> Any:
        """``metrics.csv`` as a pandas DataFrame: one row per epoch (losses, validation
        errors, samples/s, seconds)."""
        import pandas as pd

        csv = self.path / "metrics.csv"
        if not csv.is_file():
            raise InputFileError(csv, "no such file (the run has no finished epoch)")
        return pd.read_csv(csv)

    def frame(self) -> Any:
        """The run's records as a pandas DataFrame."""
        from vibench.results.views import records_frame

        return records_frame(self.records)

    def __repr__(self) -> str:
        try:
            cfg = self.config
            what = f"{cfg.get('method')} on {cfg.get('dataset')} ({cfg.get('task')}), seed {cfg.get('seed')}"
        except (OSError, ValueError):
            what = "unreadable config.json"
        best = f", best epoch {self.best_epoch}" if self.best_epoch is not None else ""
        scored = f", {len(self.records)} record(s)" if self.records else ""
        return f"Run({str(self.path)!r}: {what}{best}{scored})"


def train(
    method: str,
    dataset: str,
    *,
    progress: Any = None,
    **settings: Any,
) -> Run:
    """Train ``method`` on ``dataset`` as ``vibench train`` does (select the best epoch on
    validation, predict and score the test split unless ``evaluate=False``). ``settings`` are
    :class:`~vibench.engine.session.RunRequest`'s: ``split``, ``task``, ``preset``, ``seed``,
    ``device``, ``out``, ``sets`` (``["lr=1e-4"]``), ``epochs``, ``batch_size``, ``lr``,
    ``resume``, ``data_root``, ``datasets_file``, ``log`` (``["tensorboard"]``: loggers besides
    metrics.csv, :mod:`vibench.engine.loggers`). Interrupted (Ctrl-C): a
    :class:`~vibench.errors.VibenchError` saying how to resume."""
    from vibench.engine.session import RunRequest
    from vibench.engine.train import train as run_training
    from vibench.errors import VibenchError

    req = RunRequest.of(method, dataset, quiet=progress is None, **settings)
    result = run_training(req, progress=progress)
    if result.interrupted:
        raise VibenchError(
            f"interrupted; {result.run_dir}/checkpoints/last.pt holds the last finished epoch "
            "(train again with resume=True)"
        )
    return Run(result.run_dir, result.best_epoch, list(result.records))
