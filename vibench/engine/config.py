"""Run configuration: engine defaults, presets, method options and ``--set key=value``."""

from __future__ import annotations

import difflib
from typing import Any

from vibench.errors import UnknownNameError, VibenchError

#: Engine keys, their defaults and meaning (``vibench train --set`` accepts these and the method's).
ENGINE_DEFAULTS: dict[str, Any] = {
    "epochs": 1000,
    "batch_size": 50,
    "lr": 1e-4,
    "image_size": 224,  # square input side in pixels (width = height)
    "val_fraction": 0.1,
    "num_workers": 0,  # DataLoader workers; 0 loads in the main process (fast from the cache)
    "amp": False,  # bf16 autocast on CUDA
    "max_batches": 0,  # >0: stop each epoch after that many batches (smoke tests)
    "samples_per_epoch": 0,  # >0: each epoch draws that many training samples (seeded), 0: all
    "eval_batch_size": 128,
    "grad_clip": 0.0,  # >0: clip the gradient norm
    "lr_schedule": "constant",  # "constant" | "cosine" (per step, from lr down to lr * lr_final)
    "lr_final": 0.05,  # cosine: the last step's rate as a fraction of lr
    "warmup": 0.0,  # share of the run's steps with a linear warm-up from 0 (both schedules)
}

LR_SCHEDULES = ("constant", "cosine")

#: The paper's set-up, and a CPU-sized one that keeps the architectures.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"epochs": 1000, "batch_size": 50, "lr": 1e-4, "image_size": 224},
    "quick": {"epochs": 5, "batch_size": 32, "lr": 3e-4, "image_size": 64, "lr_schedule": "cosine"},
}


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
        raise VibenchError(
            f"--set {key}={text}: expected {kind.__name__} (default {default!r})"
        ) from None


def parse_sets(items: list[str] | None, known: dict[str, Any]) -> dict[str, Any]:
    """``["lr=0.001", "modules=F-F"]`` -> typed values, checked against ``known`` defaults;
    ``@FILE`` reads a YAML mapping of such values (a preset ``vibench tune`` wrote)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if item.startswith("@"):
            from vibench.tune.preset import read_preset

            out.update(read_preset(item[1:], lambda sets: parse_sets(sets, known)))
            continue
        if "=" not in item:
            raise VibenchError(f"--set expects key=value, got '{item}'")
        key, _, value = item.partition("=")
        key = key.strip()
        if key not in known:
            raise UnknownNameError("--set key", key, known)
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
    if engine["epochs"] < 0 or engine["batch_size"] < 1 or engine["lr"] <= 0:
        raise VibenchError("epochs must be >= 0, batch size >= 1 and lr > 0")
    if engine["lr_schedule"] not in LR_SCHEDULES:
        raise UnknownNameError("lr_schedule", engine["lr_schedule"], LR_SCHEDULES)
    if not (0.0 <= engine["warmup"] < 1.0 and 0.0 <= engine["lr_final"] <= 1.0):
        raise VibenchError("--set warmup must be in [0, 1) and lr_final in [0, 1]")
    return engine, options


def close_key(key: str, known: dict[str, Any]) -> str | None:
    m = difflib.get_close_matches(key, known, n=1)
    return m[0] if m else None
