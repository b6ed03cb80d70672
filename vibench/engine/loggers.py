"""Epoch loggers: where a run's epoch rows go besides ``metrics.csv``.

The training loop owns the rows (one per epoch: losses, validation errors, learning rate,
samples/s, the data-wait share, seconds) and ``metrics.csv``, which is part of the run's crash-safe
state (rebuilt from ``last.pt``). A run request names more loggers in ``log``; the loop hands each
of them every epoch row *after* the epoch is committed (``last.pt`` written), so a logger never
holds an epoch the run does not. Methods know nothing of loggers.

- ``csv``: ``metrics.csv``, always written; naming it changes nothing.
- ``tensorboard``: TensorBoard event files in ``<run>/tensorboard/`` (the ``tensorboard`` extra):
  the row's values as scalars by epoch (:func:`tag` names them) and the run's settings as
  hparams, with the selection metric.

A resumed run (``resume``) hands the loggers the rows it already holds (:attr:`RunInfo.history`);
the TensorBoard logger reads its folder back and writes only the (tag, epoch) values it lacks, so
an interrupted run never shows an epoch twice, and a run trained without the logger gets its whole
history when resumed with it (a finished run too: ``resume`` with ``evaluate=False`` trains no
epoch).

Another logger (MLflow, W&B) is a class with the three methods of :class:`EpochLogger`, named in
:data:`LOGGERS` and made by :func:`make`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

from vibench.errors import UnknownNameError, VibenchError

#: The loggers a run may name, with what each writes.
LOGGERS: dict[str, str] = {
    "csv": "metrics.csv in the run folder (always written)",
    "tensorboard": "TensorBoard event files in <run>/tensorboard/ (the tensorboard extra)",
}
#: The folder of the TensorBoard event files, in the run folder.
TENSORBOARD_DIR = "tensorboard"
TENSORBOARD_HINT = "needs the tensorboard package: pip install 'vibench[tensorboard]'"
#: The tags TensorBoard's hparams plugin writes (the experiment, the session's start and end).
_HPARAMS_PREFIX = "_hparams_/"


def settings_of(config: dict[str, Any]) -> dict[str, Any]:
    """The settings of a run's config record, flat: method, dataset, split, task, seed, preset
    (and variant), then every engine value and method option."""
    out = {k: config[k] for k in ("method", "dataset", "split", "task", "seed", "preset", "variant")}
    out = {k: v for k, v in out.items() if v is not None}
    for part in ("engine", "options"):
        out.update(config.get(part) or {})
    return out


@dataclass(frozen=True)
class RunInfo:
    """What a logger learns when the loop starts: the run folder, its settings (engine values and
    method options, after presets and ``--set``; method, dataset, split, task, seed, preset), the
    ``metrics.csv`` column the best epoch is selected on, and the rows already committed."""

    path: Path
    hparams: dict[str, Any]
    selection: str
    history: tuple[dict[str, Any], ...] = ()


class EpochLogger(Protocol):
    """A destination of epoch rows (the ``metrics.csv`` rows, as dicts)."""

    def start(self, run: RunInfo) -> None:
        """Called once before the first epoch (after a resume: with the run's history)."""

    def epoch(self, row: dict[str, Any]) -> None:
        """A committed epoch's row."""

    def close(self) -> None:
        """Called once at the end, whether the run finished, failed or was interrupted."""


def logger_names(values: str | Iterable[str] | None) -> tuple[str, ...]:
    """``["tensorboard,csv"]``, ``["tensorboard", "csv"]`` or ``"tensorboard"`` -> the names,
    each once, in order; an unknown one is an error suggesting the closest."""
    if values is None:
        return ()
    items = [values] if isinstance(values, str) else list(values)
    names: list[str] = []
    for item in items:
        if not isinstance(item, str):
            raise VibenchError(f"`log`: expected logger names ({', '.join(LOGGERS)}), got {item!r}")
        for part in item.split(","):
            name = part.strip()
            if not name:
                continue
            if name not in LOGGERS:
                raise UnknownNameError("logger", name, LOGGERS)
            if name not in names:
                names.append(name)
    return tuple(names)


def require(values: str | Iterable[str] | None) -> tuple[str, ...]:
    """Check the names and that each logger's package is installed (before anything is
    written); the names."""
    names = logger_names(values)
    if "tensorboard" in names:
        summary_writer()
    return names


def summary_writer() -> Any:
    """``torch.utils.tensorboard.SummaryWriter``, or the install hint."""
    try:
        import tensorboard  # noqa: F401  (torch's writer needs it; name it in the hint)
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise VibenchError(f"`log=tensorboard` {TENSORBOARD_HINT}") from None
    return SummaryWriter


def make(name: str) -> EpochLogger | None:
    """The logger of a name (``csv``: None, metrics.csv is written by the loop itself)."""
    if name == "tensorboard":
        return TensorBoardLogger()
    if name == "csv":
        return None
    raise UnknownNameError("logger", name, LOGGERS)


@dataclass
class Loggers:
    """The loggers of a run, called together; a context that closes them."""

    loggers: list[EpochLogger] = field(default_factory=list)
    _open: bool = False

    @classmethod
    def of(cls, values: str | Iterable[str] | None) -> Loggers:
        made = (make(n) for n in require(values))
        return cls([lg for lg in made if lg is not None])

    def start(self, run: RunInfo) -> None:
        self._open = True
        for lg in self.loggers:
            lg.start(run)

    def epoch(self, row: dict[str, Any]) -> None:
        for lg in self.loggers:
            lg.epoch(row)

    def close(self) -> None:
        if self._open:
            self._open = False
            for lg in self.loggers:
                lg.close()

    def __enter__(self) -> Loggers:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def tag(column: str) -> str | None:
    """The TensorBoard tag of a ``metrics.csv`` column (None: not a scalar of its own):
    ``train_loss`` -> ``train/loss``, ``lr`` -> ``train/lr``, ``val_X`` -> ``val/X``,
    ``samples_per_s`` and ``data_wait_share`` -> ``speed/...``, ``seconds``,
    ``train_seconds`` and ``val_seconds`` -> ``time/...``, any other value a method records
    (``gyro_bias_x``, ``var_temper``) -> ``method/...``."""
    if column in ("epoch", "best"):
        return None
    if column == "train_loss":
        return "train/loss"
    if column == "lr":
        return "train/lr"
    if column in ("seconds", "train_seconds", "val_seconds"):
        return "time/" + column
    if column in ("samples_per_s", "data_wait_share"):
        return "speed/" + column
    if column.startswith("val_"):
        return "val/" + column[4:]
    return "method/" + column


def best_tag(selection: str) -> str:
    """The tag of the selection metric's value at the best epoch so far (the hparams metric)."""
    return "best/" + (selection[4:] if selection.startswith("val_") else selection)


def _number(value: Any) -> float | None:
    """A finite number of a row (rows read back from metrics.csv hold text), else None."""
    if isinstance(value, bool) or value is None:
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _is_best(row: dict[str, Any]) -> bool:
    flag = row.get("best")
    return flag is True or str(flag).strip().lower() == "true"


def hparam_value(value: Any) -> bool | int | float | str:
    """A setting as TensorBoard's hparams take it: numbers, flags and text as they are, a list
    comma-separated, anything else as JSON."""
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return ",".join(str(v) for v in value)
    return json.dumps(value, default=str)


def logged_values(folder: Path) -> set[tuple[str, int]]:
    """The (tag, step) pairs the event files of ``folder`` hold (a truncated last record, left
    by a killed process, ends its file)."""
    if not folder.is_dir():
        return set()
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    seen: set[tuple[str, int]] = set()
    for path in sorted(folder.glob("events.out.tfevents.*")):
        try:
            for event in EventFileLoader(str(path)).Load():
                for value in event.summary.value:
                    seen.add((value.tag, int(event.step)))
        except Exception:  # a damaged file: what was read of it counts
            continue
    return seen


class TensorBoardLogger:
    """Event files in ``<run>/tensorboard/``: each row's numbers by epoch, the selection metric at
    the best epoch so far (``best/...``), and the run's settings as hparams."""

    def __init__(self) -> None:
        self._writer_class = summary_writer()
        self._writer: Any = None
        self._selection = ""
        self._best: float | None = None
        self._done: set[tuple[str, int]] = set()

    def start(self, run: RunInfo) -> None:
        folder = run.path / TENSORBOARD_DIR
        self._done = logged_values(folder)
        self._selection = run.selection
        self._writer = self._writer_class(log_dir=str(folder))
        if not any(t.startswith(_HPARAMS_PREFIX) for t, _ in self._done):
            from torch.utils.tensorboard.summary import hparams

            metrics = {best_tag(run.selection): math.nan, tag(run.selection) or run.selection: math.nan}
            values = {k: hparam_value(v) for k, v in run.hparams.items()}
            for summary in hparams(values, metrics):
                self._writer.file_writer.add_summary(summary)
        for row in run.history:
            self._write(row)
        self._writer.flush()

    def epoch(self, row: dict[str, Any]) -> None:
        self._write(row)
        self._writer.flush()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def _write(self, row: dict[str, Any]) -> None:
        step = int(float(row["epoch"]))
        if _is_best(row):
            self._best = _number(row.get(self._selection))
        values = {tag(k): _number(v) for k, v in row.items()}
        if self._best is not None:
            values[best_tag(self._selection)] = self._best
        for name, value in values.items():
            if name is not None and value is not None and (name, step) not in self._done:
                self._writer.add_scalar(name, value, step)
                self._done.add((name, step))
