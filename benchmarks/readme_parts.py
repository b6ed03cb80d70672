"""Parts and key sentences of benchmarks/README.md's generated blocks that are not a ``vibench
table`` (:func:`readme_blocks.vibench_table`): the validation errors of the selected epochs
(from the runs' ``metrics.csv``), the physics start seed by seed, the MMTM placements in the
paper's layout and the gate counts -- each from committed records only."""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from readme_blocks import Context, Finding, Part
from readme_records import SavedRun


def _mean(values: Sequence[float]) -> float:
    values = [v for v in values if math.isfinite(v)]
    return statistics.fmean(values) if values else math.nan


def _text(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}" if math.isfinite(value) else "-"


def _float(row: dict[str, str] | None, key: str) -> float:
    try:
        return float((row or {}).get(key) or "nan")
    except ValueError:
        return math.nan


@dataclass(frozen=True)
class Row:
    """A row of a validation table: the runs of ``method`` (its ``variant``; "" for none) on
    ``task``, at ``seeds`` (None: all), at the selected epoch or at ``epoch``."""

    label: str
    method: str
    variant: str = ""
    task: str = "rpr"
    seeds: tuple[int, ...] | None = None
    epoch: int | None = None

    def runs(self, ctx: Context) -> list[SavedRun]:
        return [
            r
            for r in ctx.runs
            if r.method == self.method
            and r.variant == self.variant
            and r.config.get("task") == self.task
            and (self.seeds is None or r.seed in self.seeds)
        ]

    def row(self, run: SavedRun) -> dict[str, str] | None:
        if self.epoch is None:
            return run.selected_row
        return next((r for r in run.metrics if r.get("epoch") == str(self.epoch)), None)


#: the validation errors of metrics.csv: (header, column, decimals)
VAL_DP = ("val Δe_med,p [m]", "val_dp_median", 4)
VAL_DQ = ("val Δe_med,q [deg]", "val_dq_median_deg", 4)


def validation(head: str, rows: tuple[Row, ...], columns: tuple[tuple[str, str, int], ...]) -> Part:
    """A part: per row, the mean over its runs of each validation column of ``metrics.csv`` at
    the epoch model selection kept (what a choice on validation uses), and how many seeds."""

    def part(ctx: Context) -> str:
        lines = [
            f"Validation, from the runs' `metrics.csv` at the epoch model selection kept "
            f"(mean over seeds), `{ctx.shown_dir}/`:",
            "",
            "| " + " | ".join([head] + [h for h, _, _ in columns] + ["seeds"]) + " |",
            "|---|" + "---:|" * (len(columns) + 1),
        ]
        for row in rows:
            runs = row.runs(ctx)
            cells = [_text(_mean([_float(row.row(r), key) for r in runs]), d) for _, key, d in columns]
            lines.append("| " + " | ".join([row.label, *cells, str(len(runs))]) + " |")
        return "\n".join(lines) + "\n"

    return part


# ----------------------------------------------------------------------------- the physics start

#: test Δq within this share of the start's is a tie (a correction scaled to 0 is the start's
#: rotation, up to float32 rounding)
TIE = 1e-4


@dataclass(frozen=True)
class StartSeed:
    seed: int | None
    selected: str
    scale: float
    val_dq: float
    val_dq_start: float
    test_dq: float
    test_dq_start: float
    test_dp: float

    @property
    def outcome(self) -> str:
        """better, tie or worse: test Δq against the start's of the same seed."""
        if not (math.isfinite(self.test_dq) and math.isfinite(self.test_dq_start)):
            return "-"
        if abs(self.test_dq - self.test_dq_start) <= TIE * abs(self.test_dq_start):
            return "tie"
        return "better" if self.test_dq < self.test_dq_start else "worse"


def start_seeds(ctx: Context, method: str, start: str) -> list[StartSeed]:
    """Per seed of ``method`` (no variant): what selection kept, and its validation and test
    errors beside those of ``start`` (the reference it starts as) of the same seed."""
    starts = {r.seed: r for r in ctx.runs if r.method == start and r.config.get("task") == "rpr"}
    out = []
    for run in sorted(
        (r for r in ctx.runs if r.method == method and not r.variant), key=lambda r: r.seed or 0
    ):
        first = next((r for r in run.metrics if r.get("epoch") == "0"), None)
        ref = starts.get(run.seed)
        out.append(
            StartSeed(
                run.seed,
                str(run.results.get("selected") or "-"),
                _float(run.selected_row, "correction_scale"),
                _float(run.selected_row, "val_dq_median_deg"),
                _float(first, "val_dq_median_deg"),
                run.test_value("rel", "orientation"),
                ref.test_value("rel", "orientation") if ref else math.nan,
                run.test_value("rel", "position"),
            )
        )
    return out


def physics_start(method: str = "imunet-residual", start: str = "gyro-calibrated") -> Part:
    """A part: ``method`` seed by seed against its physics start ``start``."""

    def part(ctx: Context) -> str:
        seeds = start_seeds(ctx, method, start)
        lines = [
            f"{method} seed by seed against its start, {start} (test: mean of the test sequences; "
            f"val: the selected epoch's, and epoch 0's, the start's; a tie: within {TIE:.0e} of "
            "the start's test Δq):",
            "",
            "| seed | selected | correction scale | val Δq [deg] | val Δq start [deg] | test Δq [deg] "
            f"| test Δq {start} [deg] | on test Δq | test Δp [m] |",
            "|---:|---|---:|---:|---:|---:|---:|---|---:|",
        ]
        for s in seeds:
            cells = [
                str(s.seed),
                s.selected,
                _text(s.scale, 2),
                _text(s.val_dq, 5),
                _text(s.val_dq_start, 5),
                _text(s.test_dq, 5),
                _text(s.test_dq_start, 5),
                s.outcome,
                _text(s.test_dp, 4),
            ]
            lines.append("| " + " | ".join(cells) + " |")
        if len(seeds) > 1:
            dq, dp = [s.test_dq for s in seeds], [s.test_dp for s in seeds]
            lines.append(
                f"| mean ± std | | | | | {_text(_mean(dq), 5)} ± {_text(statistics.stdev(dq), 5)} | | | "
                f"{_text(_mean(dp), 4)} ± {_text(statistics.stdev(dp), 4)} |"
            )
        return "\n".join(lines) + "\n"

    return part


def physics_start_outcomes(method: str = "imunet-residual", start: str = "gyro-calibrated") -> Finding:
    """Key sentences: the share of seeds where the correction beats its own start on test, and
    where validation (the selection) kept a model worse than the start."""

    def finding(ctx: Context) -> list[str]:
        seeds = start_seeds(ctx, method, start)
        n = len(seeds)
        count = {k: sum(s.outcome == k for s in seeds) for k in ("better", "tie", "worse")}
        val_worse = sum(s.val_dq > s.val_dq_start for s in seeds)
        kept_start = sum("physics start" in s.selected for s in seeds)
        return [
            f"{method} beats its own start ({start}) on test Δe_med,q in {count['better']} of {n} "
            f"seeds, ties it in {count['tie']} and loses in {count['worse']}; on validation, where "
            f"the selection is made, its Δq is above the start's in {val_worse} of {n} seeds; "
            f"selection kept the physics start (epoch 0) in {kept_start} of {n}."
        ]

    return finding


# ----------------------------------------------------------------------------- MMTM


def placements(ctx: Context) -> str:
    """The MMTM placement table in the paper's layout (``benchmarks/paper_counterparts.py``)."""
    from paper_counterparts import modules_table

    return (
        f"`python benchmarks/paper_counterparts.py {ctx.shown_dir}` (its first table):\n\n"
        + modules_table(ctx.records)
    )


def _gate_counts(ctx: Context, module: str) -> list:
    from vibench.plot.gate_counts import GateCount, merge_counts

    per_run = []
    for run in ctx.runs:
        if run.method != "mmtm" or not run.gates:
            continue
        per_run.append(
            [
                GateCount(
                    c["task"],
                    c["condition"],
                    c["modality"],
                    tuple(c["per_run"]),
                    c["channels"],
                    tuple(c["margins"]),
                )  # fmt: skip
                for c in run.gates.get(module, [])
            ]
        )
    return merge_counts(per_run)


def gate_counts(module: str = "mmtm3") -> Part:
    """A part: the gate counts as ``vibench report --paper`` (and paper_counterparts.py) print
    them, from each MMTM run's ``gates.summary.json``."""

    def part(ctx: Context) -> str:
        from vibench.plot.gate_counts import counts_markdown

        return (
            f"MMTM's {module} gates above 0.5 per test frame, `python benchmarks/paper_counterparts.py "
            f"{ctx.shown_dir}` (its last table):\n\n" + counts_markdown(_gate_counts(ctx, module))
        )

    return part


def gate_shares(module: str = "mmtm3") -> Finding:
    """Key sentences: per task, the share of each branch's channels above 0.5 on clean images
    and the range under the corruptions, and how far the gates are from 0.5."""

    def finding(ctx: Context) -> list[str]:
        counts = _gate_counts(ctx, module)
        out = []
        for task in dict.fromkeys(c.task for c in counts):
            parts = []
            for modality in ("visual", "inertial"):
                mine = [c for c in counts if c.task == task and c.modality == modality]
                clean = [c for c in mine if c.condition == "clean"]
                other = [100 * c.mean / c.channels for c in mine if c.condition != "clean"]
                if not clean:
                    continue
                share = 100 * clean[0].mean / clean[0].channels
                spread = f", {min(other):.1f}-{max(other):.1f} % under the corruptions" if other else ""
                parts.append(
                    f"{modality} {share:.1f} % of {clean[0].channels} channels clean{spread} "
                    f"(mean |sigmoid - 0.5| {clean[0].margin:.3f})"
                )
            out.append(f"{task}, {module} above 0.5: " + "; ".join(parts) + ".")
        return out

    return finding
