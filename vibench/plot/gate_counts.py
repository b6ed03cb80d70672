"""The paper's gate analysis: how many of an MMTM module's sigmoid gates are above 0.5, for the
visual and the inertial branch, on clean test images and under each image corruption.

The paper (its "Network Activation Mask Evaluation" figure) counts, for the third MMTM module,
the sigmoid activations higher than 0.5 of the visual (APR_V / RPR_V) and the inertial (RPR_I)
excitation, per image corruption, for apr and rpr fusion: the inertial count rising as the images
degrade means the network leans on the IMU. MMTM's gates are ``2 sigmoid(.)`` (MMTM's
excitation, in (0, 2), 1 at the identity), so the sigmoid counted is the gate halved: above
0.5 means a channel the module amplifies. Counts here are per frame -- the mean over test frames
of the number of channels above the threshold (out of the module's channels) -- so that sequences
of different lengths compare; over several runs (seeds) the mean and its spread. Beside each count,
how far the gates are from the threshold, the mean over frames and channels of ``|sigmoid - 0.5|``
(:attr:`GateCount.margin`): gates that have hardly left 0.5 make a count that measures the sign of
tiny drifts, not what the module learned (an identity-started MMTM has every gate at 0.5 before
training).

Gates come from predictions with gates recorded (``vibench predict --record-gates``, also with
``--corrupt``; ``record_gates: true`` in an experiment file makes ``vibench bench`` record them).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vibench.errors import VibenchError
from vibench.plot import style as st
from vibench.plot.inputs import Run, modalities, module_of, run_gates

MODALITY_COLOURS = {"visual": "#4477AA", "inertial": "#EE7733"}  # the paper's blue and orange
THRESHOLD = 0.5


@dataclass(frozen=True)
class GateCount:
    task: str
    condition: str  # "clean" or the corruption (blur:3, ...)
    modality: str  # visual | inertial
    per_run: tuple[float, ...]  # mean channels above the threshold per frame, one per run
    channels: int
    margins: tuple[float, ...] = ()  # mean |sigmoid - threshold| over frames and channels, per run

    @property
    def margin(self) -> float:
        """How far the gates are from the threshold: the mean over runs of :attr:`margins`."""
        return float(np.mean(self.margins)) if self.margins else float("nan")

    @property
    def mean(self) -> float:
        return float(np.mean(self.per_run))

    @property
    def std(self) -> float:
        return float(np.std(self.per_run, ddof=1)) if len(self.per_run) > 1 else float("nan")


def gate_counts(runs: list[Run], module: str = "mmtm3", threshold: float = THRESHOLD) -> list[GateCount]:
    """Per (task, condition, modality): the counts of ``module``'s gates above ``threshold``
    over the runs that recorded them (clean first, then the corruptions in recorded order)."""
    found: dict[tuple[str, str, str], list[float]] = {}
    margins: dict[tuple[str, str, str], list[float]] = {}
    channels: dict[tuple[str, str, str], int] = {}
    for run in runs:
        task = str(run.config.get("task", "?"))
        for gate_set in run_gates(run):
            condition = gate_set.condition.text if gate_set.condition.name else "clean"
            for name, gate in gate_set.gates.items():
                if module_of(name) != module:
                    continue
                sigmoid = gate / 2.0 if name.startswith("mmtm") else gate  # MMTM: 2 sigmoid(.)
                for modality, values in modalities(name, sigmoid).items():
                    key = (task, condition, modality)
                    found.setdefault(key, []).append(float((values > threshold).sum(axis=1).mean()))
                    margins.setdefault(key, []).append(float(np.abs(values - threshold).mean()))
                    channels[key] = values.shape[1]
    ordered = sorted(found, key=lambda k: (k[0], k[1] != "clean", list(found).index(k)))
    return [GateCount(*k, tuple(found[k]), channels[k], tuple(margins[k])) for k in ordered]


def merge_counts(per_run: Iterable[list[GateCount]]) -> list[GateCount]:
    """The counts :func:`gate_counts` gives for several runs, from each run's own counts
    (``gate_counts([run])``, e.g. kept as JSON beside committed records): the runs' values of
    each (task, condition, modality) joined in run order, in :func:`gate_counts`'s order."""
    found: dict[tuple[str, str, str], list[GateCount]] = {}
    for counts in per_run:
        for c in counts:
            found.setdefault((c.task, c.condition, c.modality), []).append(c)
    ordered = sorted(found, key=lambda k: (k[0], k[1] != "clean", list(found).index(k)))
    return [
        GateCount(
            *k,
            tuple(v for c in found[k] for v in c.per_run),
            found[k][0].channels,
            tuple(v for c in found[k] for v in c.margins),
        )
        for k in ordered
    ]


def gate_counts_figure(runs: list[Run], module: str = "mmtm3", plot_style: str = "default") -> Any:
    """Bars of the visual and inertial counts per condition, one panel per task, as shares of
    each branch's channels (the visual and inertial maps have different widths)."""
    counts = gate_counts(runs, module)
    if not counts:
        raise VibenchError(
            f"no recorded {module} gates in these runs: predict MMTM runs with the gates recorded "
            "(`record_gates`, clean and under each corruption; in an experiment file, "
            "record_gates: true)"
        )
    return counts_figure(counts, module, plot_style)


def counts_figure(counts: list[GateCount], module: str = "mmtm3", plot_style: str = "default") -> Any:
    """:func:`gate_counts_figure` of counts already made."""
    tasks = list(dict.fromkeys(c.task for c in counts))
    fig, axes = st.figure(plot_style, 1, len(tasks), aspect=0.9)
    for ax, task in zip(axes[0], tasks, strict=False):
        mine = [c for c in counts if c.task == task]
        conditions = list(dict.fromkeys(c.condition for c in mine))
        x = np.arange(len(conditions))
        for k, modality in enumerate(("visual", "inertial")):
            bars = {c.condition: c for c in mine if c.modality == modality}
            means = [100 * bars[c].mean / bars[c].channels if c in bars else np.nan for c in conditions]
            errs = [100 * bars[c].std / bars[c].channels if c in bars else np.nan for c in conditions]
            ax.bar(
                x + (k - 0.5) * 0.4, means, 0.4, yerr=errs, color=MODALITY_COLOURS[modality], label=modality
            )
        ax.set_xticks(x, conditions, rotation=30, ha="right")
        width = {c.modality: c.channels for c in mine}
        ax.set_ylabel(f"sigmoid > {THRESHOLD:g} [% of channels]")
        ax.set_title(
            f"{task}: {module} ({width.get('visual', '?')} visual, {width.get('inertial', '?')} inertial)"
        )
        ax.grid(True, axis="y", lw=0.3, alpha=0.5)
    handles, labels = axes[0][0].get_legend_handles_labels()
    st.legend(fig, handles, labels, plot_style)
    return fig


def gate_counts_markdown(runs: list[Run], module: str = "mmtm3", decimals: int = 1) -> str:
    """The counts as a Markdown table: task, condition, visual and inertial (mean ± std, runs)."""
    return counts_markdown(gate_counts(runs, module), decimals)


def counts_markdown(counts: list[GateCount], decimals: int = 1) -> str:
    """:func:`gate_counts_markdown` of counts already made."""
    rows: dict[tuple[str, str], dict[str, GateCount]] = {}
    for c in counts:
        rows.setdefault((c.task, c.condition), {})[c.modality] = c
    lines = [
        f"| task | condition | visual sigmoid > {THRESHOLD:g} | inertial sigmoid > {THRESHOLD:g} "
        f"| visual mean abs(sigmoid - {THRESHOLD:g}) | inertial mean abs(sigmoid - {THRESHOLD:g}) | runs |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for (task, condition), by in rows.items():
        cells, moved = [], []
        for modality in ("visual", "inertial"):
            got = by.get(modality)
            if got is None:
                cells.append("-")
                moved.append("-")
                continue
            spread = "" if np.isnan(got.std) else f" ± {got.std:.{decimals}f}"
            cells.append(f"{got.mean:.{decimals}f}{spread} / {got.channels}")
            moved.append(f"{got.margin:.3f}")
        n = max(len(g.per_run) for g in by.values())
        lines.append(f"| {task} | {condition} | {cells[0]} | {cells[1]} | {moved[0]} | {moved[1]} | {n} |")
    return "\n".join(lines) + "\n"
