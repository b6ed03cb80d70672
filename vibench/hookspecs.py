"""The vibench plugin hooks.

Hooks only *register* things; they never run behaviour. Each receives a ``register`` callback and
calls it once per name it provides. ``target`` is a ``"package.module:Attribute"`` string that
vibench imports only when the name is used, so listing plugins never imports torch.

Signatures of the callbacks:

- ``register_methods(register)`` with
  ``register(name, target, *, summary, tasks, inputs, aliases=())``
- ``register_datasets(register)`` with ``register(name, target, *, summary)``
- ``register_metrics(register)`` with
  ``register(name, target, *, summary, unit, higher_is_better=False)``
"""

from __future__ import annotations

from typing import Any

import pluggy

PROJECT = "vibench"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def register_methods(register: Any) -> None:
    """Register training methods: ``register(name, target, *, summary, tasks, inputs, aliases=())``.

    ``tasks`` is a tuple of task names (``"apr"``, ``"rpr"``); the first is the default task.
    ``inputs`` is a tuple of the modalities the method consumes (``"camera"``, ``"imu"``).
    """


@hookspec
def register_datasets(register: Any) -> None:
    """Register dataset loaders: ``register(name, target, *, summary)``.

    The name is what ``loader:`` refers to in ``datasets.yaml``.
    """


@hookspec
def register_metrics(register: Any) -> None:
    """Register metrics: ``register(name, target, *, summary, unit, higher_is_better=False)``.

    ``target`` names a :class:`vibench.api.Metric` subclass (or instance).
    """
