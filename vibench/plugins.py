"""The plugin manager: vibench's default plugins plus every entry point in the ``vibench`` group.

Loading rules:

- Default plugins (the built-in metrics, datasets and methods) are registered first, through the same
  hooks a third-party plugin implements.
- Entry points of the group ``vibench`` are scanned once per process (README, "Writing a plugin"). A plugin whose import fails is
  reported with one line on stderr and listed with status ``error``; the rest keeps working.
  ``VIBENCH_STRICT_PLUGINS=1`` re-raises the error instead (for plugin development and CI).
- ``VIBENCH_LOAD_PLUGINS`` selects third-party distributions: unset loads all, an empty value loads
  none, a comma-separated list loads only those distributions.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import re
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import pluggy

from vibench import hookspecs

#: Modules holding vibench's own hook implementations, registered before any entry point.
DEFAULT_PLUGINS: tuple[str, ...] = (
    "vibench.default_plugins.metrics",
    "vibench.default_plugins.datasets",
    "vibench.default_plugins.methods",
)

BUILTIN_SOURCE = "vibench"


@dataclass
class PluginInfo:
    """What ``vibench plugins`` shows for one plugin."""

    name: str  # distribution name ("vibench" for the built-ins)
    version: str
    module: str
    builtin: bool
    status: str = "ok"  # "ok" | "error"
    error: str = ""
    hooks: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "version": self.version,
            "module": self.module,
            "builtin": self.builtin,
            "status": self.status,
            "error": self.error,
            "hooks": self.hooks,
        }


@dataclass
class LoadedPlugins:
    manager: pluggy.PluginManager
    infos: list[PluginInfo]
    #: plugin object -> PluginInfo, so each hook implementation can be attributed to its source.
    by_plugin: dict[int, PluginInfo]

    def source_of(self, plugin: object) -> PluginInfo:
        return self.by_plugin[id(plugin)]


def normalize_dist_name(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _entry_points() -> Iterable[importlib.metadata.EntryPoint]:
    """Seam for tests: the entry points of the ``vibench`` group."""
    return importlib.metadata.entry_points(group=hookspecs.PROJECT)


def _selected_distributions() -> set[str] | None:
    raw = os.environ.get("VIBENCH_LOAD_PLUGINS")
    if raw is None:
        return None
    return {normalize_dist_name(part) for part in raw.split(",") if part.strip()}


def _strict() -> bool:
    return os.environ.get("VIBENCH_STRICT_PLUGINS", "").strip() not in ("", "0", "false", "no")


def _hook_names(module: ModuleType | object) -> list[str]:
    names = ("register_methods", "register_datasets", "register_metrics")
    return [n for n in names if callable(getattr(module, n, None))]


def warn(message: str) -> None:
    print(f"vibench: warning: {message}", file=sys.stderr)


def build_plugin_manager() -> LoadedPlugins:
    """Create a fresh manager with the default plugins and the selected entry points."""
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    infos: list[PluginInfo] = []
    by_plugin: dict[int, PluginInfo] = {}
    from vibench import __version__

    for modname in DEFAULT_PLUGINS:
        module = importlib.import_module(modname)
        pm.register(module, name=modname)
        info = PluginInfo(BUILTIN_SOURCE, __version__, modname, True, hooks=_hook_names(module))
        infos.append(info)
        by_plugin[id(module)] = info

    selected = _selected_distributions()
    seen: set[tuple[str, str]] = set()
    for ep in _entry_points():
        dist = getattr(ep, "dist", None)
        dist_name = dist.metadata["Name"] if dist is not None else ep.name
        version = dist.version if dist is not None else "?"
        key = (normalize_dist_name(dist_name), ep.name)
        if key in seen:  # the same distribution seen twice on sys.path (e.g. lib64 -> lib)
            continue
        seen.add(key)
        if selected is not None and normalize_dist_name(dist_name) not in selected:
            continue
        info = PluginInfo(dist_name, version, ep.value, False)
        try:
            plugin = ep.load()
            if pm.is_registered(plugin):
                continue
            pm.register(plugin, name=f"{dist_name}:{ep.name}")
            info.hooks = _hook_names(plugin)
            by_plugin[id(plugin)] = info
        except Exception as exc:
            if _strict():
                raise
            info.status = "error"
            info.error = f"{type(exc).__name__}: {exc}"
            warn(f"plugin '{dist_name}' ({ep.value}) failed to load: {info.error}")
        infos.append(info)
    pm.check_pending()
    return LoadedPlugins(pm, infos, by_plugin)


_LOADED: LoadedPlugins | None = None


def get_plugins() -> LoadedPlugins:
    """The process-wide plugin manager, built on first use."""
    global _LOADED
    if _LOADED is None:
        _LOADED = build_plugin_manager()
    return _LOADED


def reset() -> None:
    """Forget the loaded plugins (tests; after installing a plugin in-process)."""
    global _LOADED
    _LOADED = None
    importlib.invalidate_caches()
    from vibench import registry

    registry.reset()
