"""What model selection may choose besides a trained epoch: the run's start (epoch 0).

Two kinds of start are validated before training and recorded as epoch 0 of ``metrics.csv``:

- ``trained weights`` (:meth:`~vibench.api.Method.initialised`: a fusion method from its
  baselines, a ``weights`` file): never a selection candidate, so a fusion row never silently
  copies its baselines; only with ``epochs`` 0 is it the result (``selected: epoch 0 = start``).
- ``physics`` (:attr:`~vibench.api.Method.physics_start`: the untrained model is a physics
  reference, e.g. ``imunet-residual``'s bias-calibrated gyroscope integration): a candidate like
  any epoch, so a trained epoch is reported only when it beats the start on validation; otherwise
  the records say ``selected: epoch 0 = physics start``.
"""

from __future__ import annotations

from typing import Any

from vibench.results.records import PHYSICS_START_SELECTED, START_SELECTED

TRAINED = "trained weights"
PHYSICS = "physics"


def start_role(method: Any) -> str | None:
    """How the engine treats ``method``'s start: :data:`TRAINED`, :data:`PHYSICS` or None (a
    random initialisation: not validated, not a candidate). Trained weights win over a declared
    physics start (the start is then no longer the physics)."""
    if method.initialised():
        return TRAINED
    if getattr(method, "physics_start", False):
        return PHYSICS
    return None


def start_selectable(role: str | None, epochs: int) -> bool:
    """Whether the start is a selection candidate: a physics start always, trained weights only
    when there is nothing else (``epochs`` 0)."""
    return role == PHYSICS or (role == TRAINED and epochs == 0)


def fit_start(method: Any, model: Any, train: Any, device: Any) -> dict[str, float]:
    """:meth:`~vibench.api.Method.fit_start` in eval mode, where the method overrides it."""
    from vibench.api import Method

    if type(method).fit_start is Method.fit_start:
        return {}
    model.eval()
    return dict(method.fit_start(model, train, device))


def selection_label(best_epoch: int | None, role: str | None) -> str | None:
    """``selected`` of a run's records: ``epoch N``, or the start's label for epoch 0."""
    if best_epoch is None:
        return None
    if best_epoch == 0:
        return PHYSICS_START_SELECTED if role == PHYSICS else START_SELECTED
    return f"epoch {best_epoch}"
