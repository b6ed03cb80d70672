"""Run configuration: engine defaults, presets, method options and ``--set key=value``."""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeGuard

from vibench.errors import InputFileError, UnknownNameError, VibenchError
from vibench.presets import ENGINE_DEFAULTS, LR_SCHEDULES, PAPER_BUDGET, PRESETS  # noqa: E402, F401


def paper_setup(method_cls: Any, task: str) -> dict[str, Any]:
    """The values a run of ``method_cls`` for ``task`` holds when it is trained the paper's way:
    the ``paper`` preset's engine values (epochs, batch size, rate, input size), the full budget
    and the method's own ``paper`` preset values (``attenuate=true`` for bnn). A run's
    ``config.json`` keeps them (``paper_setup``), so that a table of the paper's numbers can tell
    the runs made the paper's way from the others without importing the method."""
    presets = getattr(method_cls, "presets", {})
    own = {**presets.get("paper", {}), **presets.get(f"paper:{task}", {})}
    return {**PRESETS["paper"], **PAPER_BUDGET, **own}


def default_preset(dataset: str) -> str:
    return "quick" if dataset == "synthetic" else "paper"


def _coerce(key: str, text: str, default: Any) -> Any:
    """Parse ``text`` to the type of ``default``."""
    kind = type(default)
    try:
        if kind is bool:
            low = text.strip().lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError(text)
        if kind is int:
            return int(text)
        if kind is float:
            return float(text)
        if kind in (list, tuple):
            return kind(p.strip() for p in text.split(",") if p.strip())
        return text
    except ValueError:
        raise VibenchError(f"option `{key}={text}`: expected {kind.__name__} (default {default!r})") from None


def parse_sets(items: list[str] | None, known: dict[str, Any]) -> dict[str, Any]:
    """``["lr=0.001", "modules=F-F"]`` -> typed values, checked against ``known`` defaults;
    ``@FILE`` reads a YAML mapping of such values (a preset ``vibench tune`` wrote)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if item.startswith("@"):
            out.update(read_preset(item[1:], lambda sets: parse_sets(sets, known)))
            continue
        if "=" not in item:
            raise VibenchError(f"an option is key=value, got '{item}'")
        key, _, value = item.partition("=")
        key = key.strip()
        if key not in known:
            raise UnknownNameError("option", key, known)
        out[key] = _coerce(key, value, known[key])
    return out


def resolve(
    method_cls: Any,
    *,
    preset: str,
    cli: dict[str, Any],
    sets: list[str] | None,
    task: str | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Engine values and method options, in increasing priority: defaults, preset (engine's, then
    the method's ``presets[preset]``, then its task-specific ``presets["<preset>:<task>"]``),
    ``--set``, explicit CLI flags. Returns (engine, options)."""
    if preset not in PRESETS:
        raise UnknownNameError("preset", preset, PRESETS)
    engine = dict(ENGINE_DEFAULTS)
    options = dict(getattr(method_cls, "options", {}))
    presets = getattr(method_cls, "presets", {})
    method_preset = dict(presets.get(preset, {}))
    if task is not None:
        method_preset.update(presets.get(f"{preset}:{task}", {}))
    engine.update(PRESETS[preset])
    for key, value in method_preset.items():
        (engine if key in engine else options)[key] = value
    known = {**engine, **options}
    clash = set(ENGINE_DEFAULTS) & set(getattr(method_cls, "options", {}))
    if clash:
        raise VibenchError(f"method options shadow engine keys: {', '.join(sorted(clash))}")
    for key, value in parse_sets(sets, known).items():
        (engine if key in engine else options)[key] = value
    for key, value in cli.items():
        if value is not None:
            engine[key] = value
    check_engine(engine)
    check_options(options, getattr(method_cls, "options", {}))
    return engine, options


#: Engine keys that must be whole numbers, with their least allowed value.
_INT_MIN = {
    "epochs": 0,
    "batch_size": 1,
    "eval_batch_size": 1,
    "image_size": 1,
    "num_workers": 0,
    "max_batches": 0,
    "samples_per_epoch": 0,
}


def _is_number(value: Any) -> TypeGuard[float]:
    """An int or a float, not a bool (``float`` here: mypy's float admits int)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_engine(engine: dict[str, Any]) -> None:
    """Refuse engine values no run can use (before any work is done), one message per value."""
    for key, low in _INT_MIN.items():
        value = engine.get(key, ENGINE_DEFAULTS[key])
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise VibenchError(f"{_flag(key)} must be a whole number >= {low}, got {value!r}")
    lr = engine.get("lr")
    if not _is_number(lr) or not math.isfinite(lr) or lr <= 0:
        raise VibenchError(f"`lr` must be a finite number > 0, got {lr!r}")
    clip = engine.get("grad_clip", 0.0)
    if not _is_number(clip) or not math.isfinite(clip) or clip < 0:
        raise VibenchError(f"option `grad_clip` must be a finite number >= 0 (0: no clipping), got {clip!r}")
    frac = engine.get("val_fraction", ENGINE_DEFAULTS["val_fraction"])
    if not _is_number(frac) or not 0.0 < frac < 1.0:
        raise VibenchError(f"option `val_fraction` must be in (0, 1), got {frac!r}")
    if not isinstance(engine.get("amp", False), bool):
        raise VibenchError(f"option `amp` must be true or false, got {engine.get('amp')!r}")
    if engine.get("lr_schedule", "constant") not in LR_SCHEDULES:
        raise UnknownNameError("lr_schedule", str(engine["lr_schedule"]), LR_SCHEDULES)
    warmup, final = engine.get("warmup", 0.0), engine.get("lr_final", 0.05)
    if not (_is_number(warmup) and _is_number(final) and 0.0 <= warmup < 1.0 and 0.0 <= final <= 1.0):
        raise VibenchError("option `warmup` must be in [0, 1) and option `lr_final` in [0, 1]")


def _flag(key: str) -> str:
    return f"`{key}`" if key in ("epochs", "batch_size", "lr") else f"option `{key}`"


def check_options(options: dict[str, Any], defaults: dict[str, Any]) -> None:
    """Method options have their default's type; dropout rates are probabilities in [0, 1)."""
    for key, value in options.items():
        default = defaults.get(key)
        if key in defaults and default is not None and not _same_kind(value, default):
            raise VibenchError(
                f"option `{key}` must be {type(default).__name__} (default {default!r}), got {value!r}"
            )
        if key == "dropout" or key.endswith("_dropout"):
            if not _is_number(value) or not 0.0 <= value < 1.0:
                raise VibenchError(f"option `{key}` must be in [0, 1), got {value!r}")


def _same_kind(value: Any, default: Any) -> bool:
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, float):
        return _is_number(value)
    if isinstance(default, (list, tuple)):
        return isinstance(value, (list, tuple))
    return isinstance(value, type(default))


def close_key(key: str, known: dict[str, Any]) -> str | None:
    m = difflib.get_close_matches(key, known, n=1)
    return m[0] if m else None


def format_value(value: Any) -> str:
    """A value as ``--set key=value`` spells it (booleans lower case, floats exact)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def read_preset(path: str | Path, parse: Callable[[list[str]], dict[str, Any]]) -> dict[str, Any]:
    """Values of a preset file, typed by ``parse`` (``parse_sets`` with the run's known keys);
    a bad file or value is one error naming the file."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputFileError(path, f"cannot read the options file ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise InputFileError(path, "not valid YAML", None if mark is None else mark.line + 1) from None
    if not isinstance(data, dict):
        raise InputFileError(path, "expected a mapping of option keys to values")
    sets = []
    for key, value in data.items():
        if not isinstance(value, (str, int, float, bool)):
            raise InputFileError(path, f"field '{key}': expected a single value, got {value!r}")
        sets.append(f"{key}={format_value(value)}")
    try:
        return parse(sets)
    except VibenchError as exc:
        raise InputFileError(path, str(exc)) from None
