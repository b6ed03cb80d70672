"""How the runs behind a cell of the paper's tables were trained, against how the paper trained.

A run is trained *the paper's way* when its ``config.json`` says preset ``paper`` and every value
of its ``paper_setup`` (:func:`vibench.engine.config.paper_setup`: the paper preset's epochs,
batch size, rate and input size, the full budget, and the method's own paper values such as
bnn's ``attenuate=true``) is the value the run trained with. :func:`setup_of` reads that from a
record (the fields :func:`vibench.results.records.collect_records` adds from ``config.json``);
:class:`Setup` names it in a caption (``preset quick, 3 epochs, 64 px input``).

:class:`MixedSetupError` refuses a cell whose runs were trained in different set-ups: a mean over
a quick run and a paper run is neither's number. Plain Python.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from vibench.errors import VibenchError

PAPER_PRESET = "paper"
#: the mark of a cell whose runs were not trained the paper's way (shown with ``any_preset``)
OFF_PAPER = "§"
#: the text of a cell the paper does not describe well enough to reproduce
NOT_REPRODUCIBLE = "n/r"
#: what a caption names of every set-up (besides its preset)
NAMED = ("epochs", "image_size")


class MixedSetupError(VibenchError):
    """Runs of different training set-ups would share one cell of a paper table."""


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value) if isinstance(value, (dict, list)) else str(value)


@dataclass(frozen=True)
class Setup:
    """A run's training set-up as far as the paper's tables care."""

    preset: str  # "paper", "quick", ... ; "?" where the records do not say
    values: tuple[tuple[str, Any], ...]  # the NAMED values the run trained with
    deviations: tuple[str, ...]  # why it is not the paper's; () when it is
    dataset: str | None = None  # the dataset the run trained on (its config.json)

    @property
    def paper(self) -> bool:
        return not self.deviations

    def text(self) -> str:
        """``preset quick, 3 epochs, 64 px input`` and whatever else differs from the paper."""
        if not self.values:  # nothing recorded: say that
            return "; ".join(self.deviations)
        named = dict(self.values)
        parts = [f"preset {self.preset}"]
        if named.get("epochs") is not None:
            parts.append(f"{_text(named['epochs'])} epochs")
        if named.get("image_size") is not None:
            parts.append(f"{_text(named['image_size'])} px input")
        # another preset says the rest by its name; under the paper's, name what was changed
        extra = [
            d
            for d in self.deviations
            if self.preset == PAPER_PRESET and not d.startswith(tuple(f"{k}=" for k in NAMED))
        ]
        return ", ".join(parts) + ("; " + "; ".join(extra) if extra else "")


def setup_of(rec: dict[str, Any]) -> Setup:
    """The set-up of the run a record comes from (see the module docstring)."""
    values = rec.get("config_values")
    preset = str(rec.get("preset") or "?")
    if not isinstance(values, dict):
        return Setup(preset, (), ("no run configuration (records outside a run folder)",))
    named = tuple((k, values.get(k)) for k in NAMED)
    deviations: list[str] = []
    if preset != PAPER_PRESET:
        deviations.append(f"preset {preset}")
    paper = rec.get("paper_setup")
    if not isinstance(paper, dict):
        deviations.append("the paper's values for its method not recorded (a run older than paper_setup)")
    else:
        for key, want in paper.items():
            got = values.get(key)
            if got != want:
                deviations.append(f"{key}={_text(got)} (paper: {_text(want)})")
    dataset = values.get("dataset")
    return Setup(preset, named, tuple(deviations), dataset if isinstance(dataset, str) else None)


def paper_budget_text() -> str:
    """The paper's set-up in words, for captions (the engine's ``paper`` preset; plain Python)."""
    from vibench.presets import PRESETS

    p = PRESETS[PAPER_PRESET]
    return (
        f"preset paper: {p['epochs']} epochs, batch {p['batch_size']}, Adam at {p['lr']:g}, "
        f"{p['image_size']} px input, every sample, the method's paper options"
    )
