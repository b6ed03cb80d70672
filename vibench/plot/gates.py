"""``vibench plot gates``: SSF mask / MMTM excitation means per modality, clean against each
corruption severity -- the paper's robustness figure of the fusion gates.

Gates come from ``vibench predict RUN --record-gates`` (``predictions/<seq>.gates.npz``) and
``vibench predict RUN --record-gates --corrupt NAME:S`` (``predictions/corrupt-NAME-S/``). One
panel per gate module (``ssf``, ``mmtm1``, ...) and corruption: the mean gate of each modality
over every frame and channel against severity (0: clean), the band its std over frames of the
per-frame channel means.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vibench.errors import VibenchError
from vibench.plot import style as st
from vibench.plot.inputs import GateSet, Run, modalities, module_of, run_gates

MODALITY_STYLE = {"visual": ("#CC6677", "-", "o"), "inertial": ("#332288", "--", "s")}


def gate_summary(sets: list[GateSet]) -> dict[tuple[str, str], dict[str, list[tuple[float, float, float]]]]:
    """(module, corruption) -> modality -> [(severity, mean, std)], severity 0 the clean gates."""
    clean = [g for g in sets if g.condition.name is None]
    names = list(dict.fromkeys(g.condition.name for g in sets if g.condition.name is not None))
    out: dict[tuple[str, str], dict[str, list[tuple[float, float, float]]]] = {}
    for corruption in names or ["clean"]:
        chosen = clean + [g for g in sets if g.condition.name == corruption]
        for g in chosen:
            for name, gate in g.gates.items():
                for modality, channels in modalities(name, gate).items():
                    per_frame = channels.mean(axis=1)
                    out.setdefault((module_of(name), corruption), {}).setdefault(modality, []).append(
                        (g.condition.severity, float(per_frame.mean()), float(per_frame.std()))
                    )
    for panel in out.values():
        for series in panel.values():
            series.sort()
    return out


def gates_figure(run: Run, corrupt: str | None = None, plot_style: str = "default") -> Any:
    sets = run_gates(run)
    if not sets:
        raise VibenchError(
            f"{run.path}: no gates recorded (no predictions/*.gates.npz); predict the run with "
            "gates recorded (`record_gates`, also under corruptions) first; only fusion "
            "methods with gates (ssf, ssf-bilstm, mmtm) record them"
        )
    if corrupt is not None:
        known = sorted({g.condition.name for g in sets if g.condition.name})
        if corrupt not in known:
            from vibench.errors import UnknownNameError

            raise UnknownNameError(f"corruption with recorded gates in {run.path}", corrupt, known)
        sets = [g for g in sets if g.condition.name in (None, corrupt)]
    summary = gate_summary(sets)
    panels = list(summary)
    modules = list(dict.fromkeys(m for m, _ in panels))
    corruptions = list(dict.fromkeys(c for _, c in panels))
    fig, axes = st.figure(
        plot_style, len(modules), len(corruptions), aspect=0.8 if len(corruptions) > 1 else 0.55, sharey="row"
    )
    handles: dict[str, Any] = {}
    for (module, corruption), series in summary.items():
        ax = axes[modules.index(module)][corruptions.index(corruption)]
        for modality, points in series.items():
            sev, mean, std = (np.asarray(x) for x in zip(*points, strict=False))
            colour, ls, marker = MODALITY_STYLE.get(modality, ("0.3", "-", "o"))
            (h,) = ax.plot(sev, mean, color=colour, ls=ls, marker=marker, markersize=3, label=modality)
            ax.fill_between(sev, mean - std, mean + std, color=colour, alpha=0.15, lw=0)
            handles.setdefault(modality, h)
        ax.set_title(f"{module}: {corruption}")
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_xlabel("severity (0: clean)")
        if corruptions.index(corruption) == 0:
            ax.set_ylabel("mean gate")
        ax.grid(True, lw=0.3, alpha=0.5)
    st.legend(fig, list(handles.values()), list(handles), plot_style)
    fig.suptitle(run.label)
    return fig
