"""Search spaces of ``vibench tune``: what a method declares, what ``--space FILE`` overrides.

A method declares ``search_space`` (a class attribute of :class:`vibench.api.Method`)::

    search_space = {
        "lr": ("float", 1e-5, 1e-2, True),      # (kind, low, high, log): a range
        "dropout": ("float", 0.0, 0.6, False),
        "hard": [False, True],                  # a list: categorical choices
    }

A ``--space`` YAML file uses mappings with the same meaning and replaces the method's space::

    lr: {low: 1.0e-5, high: 1.0e-2, log: true}   # kind from the default's type (float / int)
    pgo_window: {type: int, low: 3, high: 11}
    hard: {choices: [false, true]}

Every name must be an engine key or an option of the method, and its values must have the
type of the default, so each sampled value is a valid ``--set key=value``. Optuna-free.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vibench.engine.config import format_value
from vibench.errors import InputFileError, VibenchError


def shown_value(value: Any) -> str:
    """A sampled value as people read it (``0.0003162``, not ``0.00031622776601683794``); the
    preset file and ``--set`` keep the exact :func:`format_value`."""
    if isinstance(value, float) and not isinstance(value, bool):
        return f"{value:.4g}"
    return format_value(value)


KINDS = ("float", "int", "categorical")


class SpaceError(ValueError):
    """A bad parameter declaration; ``field`` names the parameter."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"field '{field}': {message}")


@dataclass(frozen=True)
class Param:
    name: str
    kind: str  # "float" | "int" | "categorical"
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple[Any, ...] = ()

    def describe(self) -> str:
        if self.kind == "categorical":
            return "one of " + ", ".join(format_value(c) for c in self.choices)
        scale = ", log scale" if self.log else ""
        return f"{self.kind} in [{format_value(self.low)}, {format_value(self.high)}]{scale}"

    def suggest(self, trial: Any) -> Any:
        """The value an Optuna trial samples for this parameter."""
        if self.kind == "categorical":
            return trial.suggest_categorical(self.name, list(self.choices))
        low, high = self.low, self.high
        if low is None or high is None:  # a numeric parameter has both (from parse_range)
            raise SpaceError(self.name, f"is a {self.kind} parameter without a range")
        if self.kind == "int":
            return trial.suggest_int(self.name, int(low), int(high), log=self.log)
        return trial.suggest_float(self.name, float(low), float(high), log=self.log)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _same_type(value: Any, default: Any) -> bool:
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, float):
        return _is_number(value)
    if isinstance(default, int):
        return isinstance(value, int)
    return isinstance(value, str)


def _range(name: str, kind: str, low: Any, high: Any, log: Any, default: Any) -> Param:
    if kind not in ("float", "int"):
        raise SpaceError(name, f"unknown kind {kind!r} (expected float or int)")
    if not (_is_number(low) and _is_number(high)):
        raise SpaceError(name, f"low and high must be numbers, got {low!r} and {high!r}")
    if not isinstance(log, bool):
        raise SpaceError(name, f"log must be true or false, got {log!r}")
    if kind == "int" and not (isinstance(low, int) and isinstance(high, int)):
        raise SpaceError(name, f"an int range needs whole-number bounds, got {low!r} and {high!r}")
    if not low < high:
        raise SpaceError(name, f"low ({low}) must be below high ({high})")
    if log and low <= 0:
        raise SpaceError(name, f"a log-scale range needs low > 0, got {low}")
    if isinstance(default, bool) or not _is_number(default):
        raise SpaceError(
            name,
            f"a range cannot set a {type(default).__name__} parameter (default {default!r}); use choices",
        )
    if kind == "float" and not isinstance(default, float):
        raise SpaceError(name, f"is an int parameter (default {default!r}); use type: int")
    if kind == "int" and not isinstance(default, int):
        raise SpaceError(name, f"is a float parameter (default {default!r}); use a float range")
    return Param(
        name, kind, float(low) if kind == "float" else low, float(high) if kind == "float" else high, log
    )


def _choices(name: str, choices: Any, default: Any) -> Param:
    if not isinstance(choices, (list, tuple)) or len(choices) < 2:
        raise SpaceError(name, f"choices must be a list of at least two values, got {choices!r}")
    for c in choices:
        if not _same_type(c, default):
            raise SpaceError(
                name, f"choice {c!r} is not a {type(default).__name__} like the default {default!r}"
            )
    if len(set(choices)) != len(choices):
        raise SpaceError(name, f"choices repeat a value: {list(choices)!r}")
    return Param(name, "categorical", choices=tuple(choices))


def parse_param(name: str, value: Any, default: Any) -> Param:
    """One declaration (tuple range, list of choices, or mapping) checked against its default."""
    if isinstance(value, tuple):
        if len(value) not in (3, 4):
            raise SpaceError(name, f"a range is (kind, low, high[, log]), got {value!r}")
        return _range(name, value[0], value[1], value[2], value[3] if len(value) == 4 else False, default)
    if isinstance(value, list):
        return _choices(name, value, default)
    if isinstance(value, dict):
        unknown = set(value) - {"type", "low", "high", "log", "choices"}
        if unknown:
            raise SpaceError(
                name,
                f"unknown key(s) {', '.join(sorted(map(str, unknown)))} "
                "(expected low, high, log, type or choices)",
            )
        if "choices" in value:
            if set(value) - {"choices"}:
                raise SpaceError(name, "choices cannot be combined with low/high/log/type")
            return _choices(name, value["choices"], default)
        if "low" not in value or "high" not in value:
            raise SpaceError(name, "needs low and high (a range) or choices")
        kind = value.get(
            "type", "int" if isinstance(default, int) and not isinstance(default, bool) else "float"
        )
        return _range(name, kind, value["low"], value["high"], value.get("log", False), default)
    raise SpaceError(name, f"expected a range or choices, got {value!r}")


def parse_space(declared: dict[str, Any], known: dict[str, Any]) -> dict[str, Param]:
    """Declarations -> parameters; ``known`` maps the settable names to their defaults."""
    if not isinstance(declared, dict):
        raise SpaceError("(top level)", "a search space is a mapping of parameter names")
    out: dict[str, Param] = {}
    for name, value in declared.items():
        if not isinstance(name, str) or name not in known:
            import difflib

            close = difflib.get_close_matches(str(name), list(known), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise SpaceError(str(name), f"not an engine key or option of the method{hint}")
        out[name] = parse_param(name, value, known[name])
    return out


def settable(method_cls: Any) -> dict[str, Any]:
    """Names ``--set`` accepts for a method, with their defaults (engine keys and options)."""
    from vibench.engine.config import ENGINE_DEFAULTS

    return {**ENGINE_DEFAULTS, **getattr(method_cls, "options", {})}


def method_space(method_cls: Any, name: str) -> dict[str, Param]:
    """The space a method declares; a bad declaration is the plugin's error, named."""
    try:
        return parse_space(dict(getattr(method_cls, "search_space", {}) or {}), settable(method_cls))
    except SpaceError as exc:
        raise VibenchError(f"method '{name}' declares a bad search_space: {exc}") from None


def read_space_file(path: str | Path, method_cls: Any) -> dict[str, Param]:
    """A ``--space`` YAML file (``yaml.safe_load``), validated against the method."""
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputFileError(path, f"cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputFileError(path, "not a text file (binary, or not UTF-8); expected YAML") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        raise InputFileError(path, "not valid YAML", None if line is None else line + 1) from None
    if not isinstance(data, dict) or not data:
        raise InputFileError(path, "expected a mapping of parameter names to ranges or choices")
    try:
        return parse_space(data, settable(method_cls))
    except SpaceError as exc:
        raise InputFileError(path, str(exc)) from None
