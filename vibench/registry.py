"""Name -> spec -> lazily imported target, for methods, datasets and metrics.

Each hook implementation is called on its own, with a ``register`` callback bound to the plugin it
belongs to, so every spec knows which distribution provided it. Two plugins may register the same
name: that is an error only when the name is used, and the message names both sources; the
qualified form ``distribution:name`` picks one.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from vibench.errors import UnknownNameError, VibenchError
from vibench.plugins import (
    PLUGIN_ERRORS,
    LoadedPlugins,
    PluginInfo,
    describe,
    get_plugins,
    mark_broken,
    normalize_dist_name,
    strict,
)

KINDS = {"method": "register_methods", "dataset": "register_datasets", "metric": "register_metrics"}


@dataclass
class Spec:
    kind: str
    name: str
    target: Any
    summary: str
    source: str  # distribution name, "vibench" for built-ins
    version: str
    extra: dict[str, Any] = field(default_factory=dict)
    _loaded: Any = field(default=None, repr=False)

    @property
    def qualified_name(self) -> str:
        return f"{self.source}:{self.name}"

    def load(self) -> Any:
        """Import the target on first use and return it."""
        if self._loaded is not None:
            return self._loaded
        if not isinstance(self.target, str):
            self._loaded = self.target
            return self._loaded
        module_name, _, attr = self.target.partition(":")
        try:
            obj: Any = importlib.import_module(module_name)
            for part in attr.split(".") if attr else []:
                obj = getattr(obj, part)
        except PLUGIN_ERRORS as exc:
            raise VibenchError(
                f"{self.kind} '{self.name}' from plugin '{self.source}' cannot be loaded "
                f"({self.target}): {describe(exc)}"
            ) from exc
        self._loaded = obj
        return obj

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "kind": self.kind,
            "summary": self.summary,
            "source": self.source,
            "version": self.version,
            "target": self.target if isinstance(self.target, str) else repr(self.target),
        }
        out.update({k: list(v) if isinstance(v, tuple) else v for k, v in self.extra.items()})
        return out


def _callback(kind: str, info: PluginInfo, sink: list[Spec]) -> Callable[..., None]:
    def _check_common(name: object, target: object, summary: object) -> None:
        if not isinstance(name, str) or not name or ":" in name:
            raise VibenchError(f"plugin '{info.name}' registered an invalid {kind} name {name!r}")
        if isinstance(target, str) and ":" not in target:
            raise VibenchError(
                f"plugin '{info.name}': {kind} '{name}' target {target!r} is not 'module:Attribute'"
            )
        if not isinstance(target, str) and not callable(target):
            raise VibenchError(
                f"plugin '{info.name}': {kind} '{name}' target {target!r} is neither "
                "'module:Attribute' nor a class"
            )
        if not isinstance(summary, str):
            raise VibenchError(f"plugin '{info.name}': {kind} '{name}' summary must be a string")

    def _names(name: str, field_name: str, value: object, empty_ok: bool = True) -> tuple[str, ...]:
        if (
            isinstance(value, str)
            or not isinstance(value, (tuple, list))
            or not all(isinstance(v, str) and v for v in value)
            or (not value and not empty_ok)
        ):
            raise VibenchError(
                f"plugin '{info.name}': {kind} '{name}' {field_name} must be a "
                f"{'' if empty_ok else 'non-empty '}tuple of names, not {value!r}"
            )
        return tuple(value)

    if kind == "method":

        def register_method(
            name: str,
            target: Any,
            *,
            summary: str,
            tasks: tuple[str, ...] | list[str],
            inputs: tuple[str, ...] | list[str],
            aliases: tuple[str, ...] | list[str] = (),
            **extra: Any,
        ) -> None:
            _check_common(name, target, summary)
            if not tasks:
                raise VibenchError(f"plugin '{info.name}': method '{name}' declares no tasks")
            data = {
                "tasks": _names(name, "tasks", tasks, empty_ok=False),
                "inputs": _names(name, "inputs", inputs),
                "aliases": _names(name, "aliases", aliases),
            }
            data.update(extra)
            sink.append(Spec(kind, name, target, summary, info.name, info.version, data))

        return register_method
    if kind == "dataset":

        def register_dataset(name: str, target: Any, *, summary: str, **extra: Any) -> None:
            _check_common(name, target, summary)
            sink.append(Spec(kind, name, target, summary, info.name, info.version, dict(extra)))

        return register_dataset

    def register_metric(
        name: str,
        target: Any,
        *,
        summary: str,
        unit: str,
        higher_is_better: bool = False,
        **extra: Any,
    ) -> None:
        _check_common(name, target, summary)
        if not isinstance(unit, str):
            raise VibenchError(f"plugin '{info.name}': metric '{name}' unit must be a string")
        if not isinstance(higher_is_better, bool):
            raise VibenchError(
                f"plugin '{info.name}': metric '{name}' higher_is_better must be "
                f"True or False, not {higher_is_better!r}"
            )
        data = {"unit": unit, "higher_is_better": higher_is_better}
        data.update(extra)
        sink.append(Spec(kind, name, target, summary, info.name, info.version, data))

    return register_metric


class Registry:
    """All specs of one kind, collected from every loaded plugin."""

    def __init__(self, kind: str, specs: list[Spec]) -> None:
        self.kind = kind
        self._specs = specs

    def specs(self) -> list[Spec]:
        return sorted(self._specs, key=lambda s: (s.name, s.source != "vibench", s.source))

    def names(self) -> list[str]:
        return sorted({s.name for s in self._specs})

    def _matches(self, name: str) -> list[Spec]:
        exact = [s for s in self._specs if s.name == name]
        if exact:
            return exact
        return [s for s in self._specs if name in s.extra.get("aliases", ())]

    def get(self, name: str) -> Spec:
        """Look a name up; ``distribution:name`` selects among plugins that share a name."""
        if ":" in name:
            source, _, bare = name.partition(":")
            found = [
                s for s in self._matches(bare) if normalize_dist_name(s.source) == normalize_dist_name(source)
            ]
            if not found:
                raise UnknownNameError(self.kind, name, [s.qualified_name for s in self._specs])
            return found[0]
        found = self._matches(name)
        if not found:
            raise UnknownNameError(self.kind, name, self.names())
        if len(found) > 1:
            found = sorted(found, key=lambda s: (s.source != "vibench", s.source))
            sources = " and ".join(f"'{s.source}' ({s.qualified_name})" for s in found)
            raise VibenchError(
                f"{self.kind} '{name}' is registered by {sources}; "
                f"pick one with the qualified name, e.g. '{found[-1].qualified_name}'"
            )
        return found[0]

    def load(self, name: str) -> Any:
        return self.get(name).load()


_CACHE: dict[str, Registry] = {}
#: The plugin manager the cached registries were collected from.
_SOURCE: list[LoadedPlugins] = []


def _collect(kind: str, loaded: LoadedPlugins) -> Registry:
    hook = getattr(loaded.manager.hook, KINDS[kind])
    specs: list[Spec] = []
    # pluggy returns implementations last-registered-first; reverse so built-ins come first.
    for impl in reversed(hook.get_hookimpls()):
        info = loaded.source_of(impl.plugin)
        local: list[Spec] = []
        try:
            returned = impl.function(register=_callback(kind, info, local))
            if returned is not None:
                raise VibenchError(
                    f"returned {type(returned).__name__} {returned!r:.60}; hooks call "
                    "register(...) and return None"
                )
        except PLUGIN_ERRORS as exc:
            if strict():
                raise
            if isinstance(exc, VibenchError):  # our own message, which names the plugin already
                what = str(exc).removeprefix(f"plugin '{info.name}': ")
                what = what.removeprefix(f"plugin '{info.name}' ")
            else:
                what = describe(exc)
            mark_broken(info, f"{KINDS[kind]}: {what}", consequence=f"registers no {kind}s")
            continue
        specs.extend(local)
    return Registry(kind, specs)


def registry(kind: str) -> Registry:
    """The registry of ``kind`` ("method", "dataset" or "metric"), built on first use."""
    if kind not in KINDS:
        raise ValueError(kind)
    loaded = get_plugins()
    if not _SOURCE or _SOURCE[0] is not loaded:
        reset()
        _SOURCE.append(loaded)
    if kind not in _CACHE:
        _CACHE[kind] = _collect(kind, loaded)
    return _CACHE[kind]


def methods() -> Registry:
    return registry("method")


def datasets() -> Registry:
    return registry("dataset")


def metrics() -> Registry:
    return registry("metric")


def reset() -> None:
    """Forget the collected registries (they are rebuilt on next use)."""
    _CACHE.clear()
    _SOURCE.clear()
