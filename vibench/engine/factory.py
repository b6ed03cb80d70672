"""One call from a method's name to a ready method: :func:`create_method` (timm's
``create_model`` is the model).

The registry gives the method's class (imported only now) and the tasks and inputs its plugin
registered; the configuration resolves the engine values and method options (defaults, preset,
``key=value`` options, explicit overrides), and the class is instantiated for the task. Training,
prediction, tuning, ``vibench methods NAME`` and the conformance check all build methods here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vibench.api import Method
from vibench.engine import config as cfgmod
from vibench.errors import VibenchError
from vibench.registry import Spec


def method_class(name: str) -> tuple[Spec, type[Method]]:
    """The registration of method ``name`` (or ``plugin:name``) and its class, checked to be a
    :class:`~vibench.api.Method`."""
    from vibench import registry

    spec = registry.methods().get(name)
    cls = spec.load()
    if not (isinstance(cls, type) and issubclass(cls, Method)):
        raise VibenchError(
            f"method '{spec.name}' from plugin '{spec.source}' is not a "
            f"vibench.api.Method subclass ({spec.target})"
        )
    return spec, cls


def method_tasks(spec: Spec) -> tuple[str, ...]:
    """The tasks a method's plugin registered for it; the first is its default."""
    return tuple(spec.extra["tasks"])


def method_task(spec: Spec, task: str | None) -> str:
    """``task``, or the method's default (its first), checked against the tasks it supports."""
    tasks = method_tasks(spec)
    task = task or tasks[0]
    if task not in tasks:
        raise VibenchError(
            f"method '{spec.name}' does not support task '{task}' (it supports: {', '.join(tasks)})"
        )
    return task


@dataclass
class CreatedMethod:
    """A method ready to build its model: its registration, the instance for ``task``, and the
    engine values and options it was configured with."""

    spec: Spec
    method: Method
    task: str
    engine: dict[str, Any]
    options: dict[str, Any]


def create_method(
    name: str,
    task: str | None = None,
    *,
    preset: str = "quick",
    sets: list[str] | None = None,
    overrides: dict[str, Any] | None = None,
    options: dict[str, Any] | None = None,
) -> CreatedMethod:
    """The method ``name`` for ``task`` (default: its first), configured.

    Without ``options``: engine values and options resolved from the defaults, ``preset``, the
    ``key=value`` strings of ``sets`` and the explicit engine ``overrides`` (``epochs``,
    ``batch_size``, ``lr``; None values are ignored). With ``options`` (a run's saved options):
    they are checked against the method's declared ones and used as they are, on the engine
    defaults updated with ``overrides``.
    """
    spec, cls = method_class(name)
    task = method_task(spec, task)
    if options is None:
        engine, opts = cfgmod.resolve(cls, preset=preset, sets=sets, task=task, cli=dict(overrides or {}))
    else:
        cfgmod.check_options(options, getattr(cls, "options", {}))
        engine = {**cfgmod.ENGINE_DEFAULTS, **(overrides or {})}
        opts = dict(options)
    return CreatedMethod(spec, cls(task, opts), task, engine, opts)
