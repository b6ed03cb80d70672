"""Terminal output shared by the command line and the library: consoles, progress, tables.

Rules (issue #14, "Terminal output"):

- Width: ``TERMINAL_WIDTH``, else ``COLUMNS``, else the terminal's; piped output without either
  is 160 columns wide, so tables are not squeezed into 80.
- Logs (output that is not a terminal) get no live displays, so no blank line where a progress
  bar stopped, and no trailing blanks padding lines to the console width.
- Table cells holding numbers never wrap; text cells (names, paths) fold, and a table wider than
  the console continues in further blocks below, each repeating the key columns.

Kept import-light: rich is imported inside the functions, numpy never.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    pass

#: Width of piped output when neither TERMINAL_WIDTH nor COLUMNS says otherwise.
LOG_WIDTH = 160


def env_width() -> int | None:
    """The width asked for through ``TERMINAL_WIDTH`` or ``COLUMNS`` (positive integers only)."""
    for var in ("TERMINAL_WIDTH", "COLUMNS"):
        raw = os.environ.get(var, "").strip()
        if raw.isdigit() and int(raw) > 0:
            return int(raw)
    return None


class _TrimmedLines:
    """A text stream that drops the blanks rich pads lines with before each newline."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self._pending = ""  # trailing blanks of the last write: kept only if text follows

    def write(self, text: str) -> int:
        text = self._pending + text
        body = text.rstrip(" ")
        self._pending = text[len(body) :]
        self.stream.write("\n".join(line.rstrip(" ") for line in body.split("\n")))
        return len(text)

    def flush(self) -> None:
        self.stream.flush()

    def isatty(self) -> bool:
        return False

    def fileno(self) -> int:
        return self.stream.fileno()

    @property
    def encoding(self) -> str:
        return getattr(self.stream, "encoding", None) or "utf-8"


def _is_tty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _log_console_class() -> Any:
    from rich.console import Console

    class LogConsole(Console):
        """A console for logs: rich's Progress, which draws nothing off a terminal, still prints
        an empty line when it stops; that bare ``print()`` is dropped here."""

        def print(self, *objects: Any, **kwargs: Any) -> None:
            if objects:
                super().print(*objects, **kwargs)

    return LogConsole


def console(stderr: bool = False) -> Any:
    """A rich Console on stdout (or stderr) following the width and log rules above."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    tty = _is_tty(stream)
    width = env_width()
    if width is None and not tty:
        width = LOG_WIDTH
    # soft_wrap: text lines (messages naming paths) are never broken by rich; tables still fit
    if tty:
        return Console(file=stream, width=width, highlight=False, soft_wrap=True)
    return _log_console_class()(file=_TrimmedLines(stream), width=width, highlight=False, soft_wrap=True)


def note(message: str) -> None:
    """One line on stderr, e.g. about work that takes a while (any control character from outside
    escaped: :func:`vibench.terminal.untrusted.printable`)."""
    from vibench.terminal.untrusted import printable

    print(f"vibench: {printable(message)}", file=sys.stderr)


def warn(message: str) -> None:
    """One warning line on stderr."""
    note(f"warning: {message}")


# ----------------------------------------------------------------------------- progress


#: The live display of an :class:`OverallBar`, while one runs: bars made meanwhile become rows of
#: it (rich shows one live display at a time), under the overall row.
_host: Any = None


def _progress(out: Any) -> Any:
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
    from rich.text import Text

    class Remaining(TimeRemainingColumn):
        """rich's time left, or the one of an :class:`OverallBar` (its task's ``left`` field)."""

        def render(self, task: Any) -> Any:
            left = task.fields.get("left")
            if left is None:
                return super().render(task)
            return Text(f"about {duration_text(left)} left", style="progress.remaining")

    return Progress(
        TextColumn("{task.description}", markup=False),
        BarColumn(),
        TextColumn("{task.fields[info]}", markup=False),
        Remaining(),
        console=out,
        transient=True,
    )


class Bar:
    """A transient progress bar on terminals; nothing at all in logs. While an
    :class:`OverallBar` runs, the bar is a row under it."""

    def __init__(
        self,
        label: str,
        total: int,
        out: Any = None,
        info: bool = False,
        counts: Callable[[int, int], str] | None = None,
    ) -> None:
        self.out = out if out is not None else console(stderr=True)
        self.live: Any = None
        self.task: Any = None
        self.total = total
        self.shared = False
        self.counts = counts or (lambda done, total: f"{done}/{total}")  # e.g. sizes in bytes
        if not self.out.is_terminal:
            return
        if _host is not None:
            self.live, self.shared = _host, True
        else:
            self.live = _progress(self.out)
            self.live.start()
        self.task = self.live.add_task(label, total=total, info=self.counts(0, total))

    def update(self, done: int, total: int | None = None, info: str = "") -> None:
        if self.live is not None:
            self.total = total if total is not None else self.total
            text = self.counts(done, self.total) + (f"  {info}" if info else "")
            self.live.update(self.task, completed=done, total=total, info=text)

    def close(self) -> None:
        if self.live is not None:
            if self.shared:
                self.live.remove_task(self.task)
            else:
                self.live.stop()
            self.live = None


class OverallBar:
    """The progress of a whole job made of parts of estimated length (seconds), with the time
    left; on terminals a bar that stays above the bars of the parts, in logs one line per part
    done (``label: 3/7 done, about 4 min left``).

    The time left (:meth:`remaining_s`) is the estimated work left over a speed (estimated
    seconds of work per second): the speed measured since the start (1 before 5 % is done), but
    kept at the figure last used unless it is faster, or slower by more than :data:`ETA_RISE`.
    So the time left falls as the work gets done and does not rise with the bursts of a part's
    epochs or parts whose estimates are a little off; it rises only when the work really went
    that much slower than assumed (a busier machine, a part far longer than its estimate)."""

    def __init__(
        self,
        label: str,
        estimates: Sequence[float],
        out: Any = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        global _host
        self.out = out if out is not None else console(stderr=True)
        self.label, self.estimates = label, [max(float(e), 1e-9) for e in estimates]
        self.total = sum(self.estimates)
        self.clock = clock
        self.t0 = clock()
        self.parts_done = 0
        self.done_s = 0.0  # estimated seconds of the work finished
        self._speed: float | None = None  # the speed the time left was last given at
        self.live: Any = None
        if self.out.is_terminal and _host is None:
            self.live = _progress(self.out)
            self.live.start()
            self.task = self.live.add_task(label, total=self.total, info=self._info(), left=self.total)
            _host = self.live

    def _info(self) -> str:
        return f"{self.parts_done}/{len(self.estimates)} done"

    def speed(self) -> float:
        """Estimated seconds of work done per second since the start (1 before 5 % is done)."""
        elapsed = self.clock() - self.t0
        return self.done_s / elapsed if self.done_s > 0.05 * self.total and elapsed > 0 else 1.0

    def measured_s(self) -> float:
        """Seconds left at the speed measured so far (not kept monotone)."""
        return max(0.0, self.total - self.done_s) / max(self.speed(), 1e-9)

    def remaining_s(self) -> float:
        """Seconds left: the work left over the speed last used, which follows the measured
        speed up at once and down only when it fell more than :data:`ETA_RISE` times."""
        speed = self.speed()
        if self._speed is None or speed > self._speed or speed * ETA_RISE < self._speed:
            self._speed = speed
        return max(0.0, self.total - self.done_s) / max(self._speed, 1e-9)

    def advance(self, part: int, fraction: float) -> None:
        """Part ``part`` (0-based) is ``fraction`` (0..1) done."""
        done = sum(self.estimates[:part]) + self.estimates[part] * min(max(fraction, 0.0), 1.0)
        self.done_s = max(self.done_s, done)
        if self.live is not None:
            self.live.update(self.task, completed=self.done_s, info=self._info(), left=self.remaining_s())

    def part_done(self, part: int) -> None:
        self.parts_done = part + 1
        self.advance(part, 1.0)
        if self.live is None:
            self.out.print(f"{self.label}: {self._info()}, about {duration_text(self.remaining_s())} left")

    def close(self) -> None:
        global _host
        if self.live is not None:
            self.live.stop()
            if _host is self.live:
                _host = None
            self.live = None


#: How much higher than the time left shown (counted down since) a new figure must be for the
#: overall bar to show it: below that, a rise is the noise of a measured speed, not a change.
ETA_RISE = 1.5


def duration_text(seconds: float) -> str:
    """``45 s``, ``4 min``, ``1 h 05 min``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = round(seconds / 60)
    return f"{minutes} min" if minutes < 60 else f"{minutes // 60} h {minutes % 60:02d} min"


def report_step(progress: Any, stage: str, done: int, total: int) -> None:
    """Tell ``progress`` (any object, or None) that ``done`` of ``total`` steps of ``stage`` are
    finished; objects without a ``step`` method are left alone. The engine calls this from its
    validation and prediction loops."""
    step = getattr(progress, "step", None)
    if step is not None:
        step(stage, done, total)


class StepProgress:
    """The display side of :func:`report_step`: one bar per stage on terminals; in logs, one line
    when a stage named ``predict ...`` finishes (validation is summed up by the epoch line)."""

    def __init__(self, quiet: bool = False, out: Any = None, prefix: str = "") -> None:
        self.quiet = quiet
        self.out = out if out is not None else console(stderr=True)
        self.prefix = prefix  # shown before each stage name
        self._stage = ""
        self._bar: Bar | None = None
        self._t0 = 0.0

    def step(self, stage: str, done: int, total: int) -> None:
        if self.quiet:
            return
        if stage != self._stage or self._bar is None:
            self.close()
            self._stage, self._t0 = stage, time.perf_counter()
            self._bar = Bar(self.prefix + stage, total, self.out)
        self._bar.update(done, total)
        if done >= total:
            self.close()
            if not self.out.is_terminal and stage.startswith("predict"):
                self.out.print(
                    f"{self.prefix}{stage}: {total} batches, {time.perf_counter() - self._t0:.1f} s"
                )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            self._stage = ""


class EpochProgress(StepProgress):
    """Training display: a bar per epoch (loss, samples/s, ETA) on terminals, one line per epoch,
    and the validation / prediction bars of :class:`StepProgress`."""

    def __init__(self, quiet: bool, label: str, out: Any = None) -> None:
        super().__init__(quiet, out, prefix=f"{label} ")
        self.label = label
        self.bar: Bar | None = None

    def start_epoch(self, epoch: int, epochs: int, batches: int) -> None:
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.close()
        self.bar = Bar(f"{self.label} epoch {epoch}/{epochs}", batches, self.out, info=True)

    def batch(self, done: int, loss: float, rate: float) -> None:
        if self.bar is not None:
            self.bar.update(done, info=f"loss {loss:.4g}  {rate:.0f} samples/s")

    def step(self, stage: str, done: int, total: int) -> None:
        if self.bar is not None:  # validation follows the epoch's batches: one bar at a time
            self.bar.close()
            self.bar = None
        super().step(stage, done, total)

    def end_epoch(self, row: dict[str, Any], key: str) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        self.close()
        if self.quiet:
            return
        err = row.get(key)
        mark = " *" if row.get("best") else ""
        self.out.print(
            f"{self.label} epoch {row['epoch']}: loss {row['train_loss']:.4g}, "
            f"{key} {err:.4g}{mark}, {row['samples_per_s']:.0f} samples/s, "
            f"data wait {100 * row['data_wait_share']:.1f} %, {_epoch_time(row)}"
        )


def _epoch_time(row: dict[str, Any]) -> str:
    """``train 1.2 s + validation 44.5 s`` (the samples/s are training's), or the total."""
    if row.get("train_seconds") is None or row.get("val_seconds") is None:
        return f"{row['seconds']:.1f} s"
    return f"train {row['train_seconds']:.1f} s + validation {row['val_seconds']:.1f} s"


# ----------------------------------------------------------------------------- tables
# Tables live in vibench.terminal.tables; re-exported here, where the commands look for them.
from vibench.terminal.tables import (  # noqa: E402, F401  (re-exported)
    BOXED,
    COMPACT,
    TEXT_BUDGET,
    Column,
    column_blocks,
    print_table,
)
