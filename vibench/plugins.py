"""The plugin manager: vibench's default plugins plus every entry point in the ``vibench`` group.

Loading rules:

- Default plugins (the built-in metrics, datasets and methods) are registered first, through the same
  hooks a third-party plugin implements.
- Entry points of the group ``vibench`` are scanned once per process (README, "Writing a plugin").
  A plugin that cannot take part is reported with one warning line on stderr, listed with status
  ``error`` and skipped; the rest keeps working. That covers an import that raises anything,
  ``SystemExit`` (``sys.exit``) and ``KeyboardInterrupt`` included, hooks pluggy refuses
  (``PluginValidationError``: a misspelled hook name, wrong arguments), and a plugin without any
  hook; :mod:`vibench.registry` does the same for hooks that raise or return something.
  ``VIBENCH_STRICT_PLUGINS=1`` re-raises the error instead (for plugin development and CI).
- ``VIBENCH_LOAD_PLUGINS`` selects third-party distributions: unset loads all, an empty value loads
  none, a comma-separated list loads only those distributions.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import pluggy

from vibench import hookspecs
from vibench.terminal.console import warn

#: What a plugin may raise at import without taking the command line down: SystemExit (sys.exit)
#: and KeyboardInterrupt raised by the plugin's own code are reported like any other error.
PLUGIN_ERRORS: tuple[type[BaseException], ...] = (Exception, SystemExit, KeyboardInterrupt)

#: The hooks of :mod:`vibench.hookspecs`.
HOOK_NAMES: tuple[str, ...] = ("register_methods", "register_datasets", "register_metrics")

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


def strict() -> bool:
    """Whether ``VIBENCH_STRICT_PLUGINS`` asks broken plugins to raise instead of being skipped."""
    return os.environ.get("VIBENCH_STRICT_PLUGINS", "").strip() not in ("", "0", "false", "no")


def describe(exc: BaseException) -> str:
    """``Type: message`` of an exception, on one line."""
    text = " ".join(str(exc).split())
    if isinstance(exc, SystemExit):
        text = f"sys.exit({exc.code!r})" if exc.code is not None else "sys.exit()"
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def mark_broken(info: PluginInfo, message: str, consequence: str = "skipped") -> None:
    """Record ``message`` as the plugin's error and print it as one warning line."""
    info.status = "error"
    info.error = message
    warn(f"plugin '{info.name}' ({info.module}) {consequence}: {message}")


def _hook_names(module: ModuleType | object) -> list[str]:
    return [n for n in HOOK_NAMES if callable(getattr(module, n, None))]


def _hook_problem(pm: pluggy.PluginManager, plugin: object) -> str | None:
    """Why a registered plugin cannot be used, or None: hooks with no spec (a misspelled name, so
    pluggy's ``check_pending`` would fail every command) or no hook implementation at all."""
    callers = pm.get_hookcallers(plugin) or []
    for caller in callers:
        own = [impl for impl in caller.get_hookimpls() if impl.plugin is plugin]
        if caller.spec is None and any(not impl.optionalhook for impl in own):
            close = difflib.get_close_matches(caller.name, HOOK_NAMES, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            return f"unknown hook '{caller.name}'{hint} (hooks: {', '.join(HOOK_NAMES)})"
    if not callers:
        unmarked = _hook_names(plugin)
        if unmarked:
            return f"{', '.join(unmarked)} not decorated with @vibench.hookimpl, so never called"
        return f"no hook implementations (hooks: {', '.join(HOOK_NAMES)})"
    return None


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
        except PLUGIN_ERRORS as exc:
            if strict():
                raise
            infos.append(info)
            mark_broken(info, f"failed to load: {describe(exc)}")
            continue
        if pm.is_registered(plugin):  # a second entry point naming the same module
            continue
        infos.append(info)
        name = f"{dist_name}:{ep.name}"
        try:
            pm.register(plugin, name=name)
        except (pluggy.PluginValidationError, ValueError) as exc:
            if strict():
                raise
            if pm.is_registered(plugin):  # pluggy may have added some hooks before refusing one
                pm.unregister(plugin)
            mark_broken(info, f"invalid hook: {describe(exc)}")
            continue
        problem = _hook_problem(pm, plugin)
        if problem is not None:
            if strict():
                pm.check_pending()  # pluggy's own error for a misspelled hook
                raise pluggy.PluginValidationError(plugin, f"plugin '{dist_name}': {problem}")
            pm.unregister(plugin)
            mark_broken(info, problem)
            continue
        info.hooks = [c.name for c in pm.get_hookcallers(plugin) or []]
        by_plugin[id(plugin)] = info
    pm.check_pending()
    return LoadedPlugins(pm, infos, by_plugin)


_LOADED: LoadedPlugins | None = None


def get_plugins() -> LoadedPlugins:
    """The process-wide plugin manager, built on first use (a new object after :func:`reset`, which
    is how :mod:`vibench.registry` knows to rebuild its registries)."""
    global _LOADED
    if _LOADED is None:
        _LOADED = build_plugin_manager()
    return _LOADED


def reset() -> None:
    """Forget the loaded plugins (tests; after installing a plugin in-process)."""
    global _LOADED
    _LOADED = None
    importlib.invalidate_caches()
