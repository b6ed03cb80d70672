"""Progress of a bench: one rich overview on a terminal, plain lines otherwise.

The overview shows runs done / running / failed / queued, the current epoch of each running run
(read from its ``metrics.csv``), the elapsed time and an ETA: the estimates of the runs left
(:mod:`vibench.bench.estimate`; finished runs of this bench correct them by the ratio of their
measured to estimated time) spread over the parallel jobs. Plain lines report each start, finish
and failure, so a log file or CI output tells the same story.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from vibench.bench import state


def duration(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    seconds = max(0.0, float(seconds))
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class BenchProgress:
    def __init__(
        self,
        runs: list[dict[str, Any]],
        statuses: dict[str, str],
        slots: int,
        stream: Any = None,
        live: bool | None = None,
    ) -> None:
        self.runs = {r["key"]: r for r in runs}
        self.status = dict(statuses)
        self.slots = max(1, slots)
        self.stream = stream or sys.stderr
        self.live = self.stream.isatty() if live is None else live
        self.t0 = time.time()
        self.started: dict[str, float] = {}
        self.measured: list[tuple[float, float]] = []  # (estimate, seconds) of runs done here
        self._live: Any = None

    # -- counts and ETA
    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(state.STATES, 0)
        for s in self.status.values():
            out[s] = out.get(s, 0) + 1
        return out

    def eta(self) -> float | None:
        ratio = 1.0
        pairs = [(e, s) for e, s in self.measured if e]
        if pairs:
            ratio = sum(s for _, s in pairs) / sum(e for e, _ in pairs)
        left = 0.0
        for key, s in self.status.items():
            if s not in ("queued", "running"):
                continue
            est = self.runs[key].get("estimate_s")
            if est is None:
                return None
            est *= ratio
            if s == "running":
                est = max(0.0, est - (time.time() - self.started.get(key, time.time())))
            left += est
        return left / self.slots

    def headline(self) -> str:
        c = self.counts()
        text = f"{c['done']} done, {c['running']} running, {c['failed']} failed, {c['queued']} queued"
        if c["blocked"]:
            text += f", {c['blocked']} blocked"
        return text + f"; elapsed {duration(time.time() - self.t0)}, ETA {duration(self.eta())}"

    # -- events
    def start(self) -> None:
        if self.live:
            from rich.console import Console
            from rich.live import Live

            self._live = Live(
                self._render(), console=Console(file=self.stream), refresh_per_second=2, transient=False
            )
            self._live.start()
        else:
            self._line(f"bench: {self.headline()}")

    def began(self, key: str) -> None:
        self.status[key] = "running"
        self.started[key] = time.time()
        if not self.live:
            self._line(f"started {self._label(key)}")

    def finished(self, outcome: dict[str, Any]) -> None:
        key = outcome["key"]
        status = outcome["status"]
        self.status[key] = "queued" if status == "interrupted" else status
        if status == "done":
            self.measured.append((self.runs[key].get("estimate_s") or 0.0, outcome["seconds"]))
        text = {
            "done": f"done {self._label(key)} in {duration(outcome['seconds'])}",
            "failed": f"FAILED {self._label(key)} (exit {outcome.get('exit')}): "
            f"{outcome.get('reason', '')}; log: {Path(self.runs[key]['path']) / state.LOG}",
            "blocked": f"skipped {self._label(key)}: {outcome.get('reason', '')}",
            "interrupted": f"interrupted {self._label(key)}",
        }[status]
        if self._live is not None:
            from rich.text import Text

            self._live.console.print(Text(text))
        else:
            self._line(f"{text} [{self.headline()}]")

    def refresh(self) -> None:
        for key, run in self.runs.items():  # Ray starts runs on its own: see their markers
            if self.status.get(key) == "queued" and state.running(Path(run["path"])) is not None:
                self.began(key)
        if self._live is not None:
            self._live.update(self._render())

    def stop(self) -> None:
        if self._live is not None:
            self._live.update(self._render())
            self._live.stop()
            self._live = None

    # -- rendering
    def _label(self, key: str) -> str:
        r = self.runs[key]
        entry = f"{r['method']}@{r['variant']}" if r.get("variant") else r["method"]
        return f"{entry} {r['task']} {r['dataset']}/{r['split']} seed {r['seed']}"

    def _render(self) -> Any:
        from rich.console import Group
        from rich.table import Table
        from rich.text import Text

        table = Table(box=None, show_header=True, pad_edge=False)
        for col in ("running", "epoch", "elapsed", "estimate"):
            table.add_column(col)
        for key, s in self.status.items():
            if s != "running":
                continue
            run = self.runs[key]
            epoch = state.last_epoch(Path(run["path"]))
            table.add_row(
                self._label(key),
                f"{epoch}/{run.get('epochs', '?')}",
                duration(time.time() - self.started.get(key, time.time())),
                duration(run.get("estimate_s")),
            )
        return Group(Text(f"vibench bench: {self.headline()}"), table)

    def _line(self, text: str) -> None:
        print(text, file=self.stream, flush=True)
