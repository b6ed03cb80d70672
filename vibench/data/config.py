"""``datasets.yaml``: parsing, validation and lookup of dataset entries.

The registry shipped with vibench (``vibench/datasets.yaml``) is merged with a user file named by
``VIBENCH_DATASETS`` (or ``--datasets``); user entries replace shipped ones of the same name.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError, UnknownNameError, VibenchError

TASKS = ("apr", "rpr")
_KNOWN_KEYS = {"loader", "summary", "source", "root", "rates", "sequences", "splits", "validation",
               "recipe", "options"}


@dataclass(frozen=True)
class Split:
    name: str
    task: str
    train: tuple[str, ...]
    test: tuple[str, ...]
    val: tuple[str, ...] = ()  # empty: carve val_fraction out of every training sequence
    val_fraction: float = 0.1


@dataclass
class DatasetConfig:
    name: str
    loader: str
    root: Path
    sequences: dict[str, str]  # vibench name -> folder
    rates: dict[str, float] = field(default_factory=dict)
    splits: dict[str, dict[str, Split]] = field(default_factory=dict)  # task -> name -> split
    summary: str = ""
    source: str = ""
    recipe: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    origin: str = ""  # file the entry came from

    def folder(self, sequence: str) -> Path:
        if sequence not in self.sequences:
            raise UnknownNameError(f"sequence of dataset '{self.name}'", sequence, self.sequences)
        return self.root / self.sequences[sequence]

    def split(self, task: str, name: str | None = None) -> Split:
        if task not in self.splits:
            raise VibenchError(
                f"dataset '{self.name}' defines no splits for task '{task}' "
                f"(it has: {', '.join(self.splits) or 'none'})"
            )
        splits = self.splits[task]
        if name is None:
            name = "default" if "default" in splits else next(iter(splits))
        if name not in splits:
            raise UnknownNameError(f"split of dataset '{self.name}' for task '{task}'", name, splits)
        return splits[name]


def default_data_home() -> Path:
    return Path(os.environ.get("VIBENCH_DATA") or Path.home() / ".vibench" / "data").expanduser()


def _expand(text: str, name: str) -> Path:
    def sub(m: re.Match[str]) -> str:
        var = m.group(1) or m.group(2)
        if var == "VIBENCH_DATA":
            return str(default_data_home())
        return os.environ.get(var, m.group(0))

    return Path(re.sub(r"\$\{(\w+)\}|\$(\w+)", sub, text)).expanduser()


def _err(origin: str, msg: str) -> InputFileError:
    return InputFileError(origin, msg)


def _names(value: Any, origin: str, where: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise _err(origin, f"{where} must be a list of sequence names")
    return tuple(value)


def parse_entry(name: str, raw: Any, origin: str) -> DatasetConfig:
    where = f"datasets.{name}"
    if not isinstance(raw, dict):
        raise _err(origin, f"{where} must be a mapping")
    unknown = set(raw) - _KNOWN_KEYS
    if unknown:
        raise UnknownNameError(f"field in {origin} {where}", sorted(unknown)[0], _KNOWN_KEYS)
    for key in ("loader", "sequences"):
        if key not in raw:
            raise _err(origin, f"{where} lacks the required field '{key}'")
    seqs = raw["sequences"]
    if isinstance(seqs, list):
        seqs = {s: s for s in seqs}
    if not isinstance(seqs, dict) or not seqs:
        raise _err(origin, f"{where}.sequences must be a non-empty mapping name -> folder")
    seqs = {str(k): str(v) for k, v in seqs.items()}
    root_text = str(raw.get("root") or f"${{VIBENCH_DATA}}/{name}")
    val_cfg = raw.get("validation") or {}
    fraction = float(val_cfg.get("fraction", 0.1)) if isinstance(val_cfg, dict) else 0.1
    if not 0.0 <= fraction < 1.0:
        raise _err(origin, f"{where}.validation.fraction must be in [0, 1), got {fraction}")
    splits: dict[str, dict[str, Split]] = {}
    for task, named in (raw.get("splits") or {}).items():
        if task not in TASKS:
            raise UnknownNameError(f"task in {origin} {where}.splits", str(task), TASKS)
        if not isinstance(named, dict) or not named:
            raise _err(origin, f"{where}.splits.{task} must map split names to train/test lists")
        splits[task] = {}
        for split_name, body in named.items():
            sw = f"{where}.splits.{task}.{split_name}"
            if not isinstance(body, dict) or "train" not in body or "test" not in body:
                raise _err(origin, f"{sw} needs 'train' and 'test' lists")
            split = Split(
                name=str(split_name),
                task=task,
                train=_names(body["train"], origin, f"{sw}.train"),
                test=_names(body["test"], origin, f"{sw}.test"),
                val=_names(body.get("val", []), origin, f"{sw}.val"),
                val_fraction=float(body.get("val_fraction", fraction)),
            )
            for part in ("train", "test", "val"):
                for seq in getattr(split, part):
                    if seq not in seqs:
                        raise UnknownNameError(f"sequence in {origin} {sw}.{part}", seq, seqs)
            overlap = set(split.test) & (set(split.train) | set(split.val))
            if overlap:
                raise _err(origin, f"{sw}: {', '.join(sorted(overlap))} is in test and in "
                                   "train/val (test sequences are never used for training or selection)")
            splits[task][str(split_name)] = split
    rates = raw.get("rates") or {}
    if not isinstance(rates, dict):
        raise _err(origin, f"{where}.rates must be a mapping")
    return DatasetConfig(
        name=name,
        loader=str(raw["loader"]),
        root=_expand(root_text, name),
        sequences=seqs,
        rates={str(k): float(v) for k, v in rates.items()},
        splits=splits,
        summary=str(raw.get("summary", "")),
        source=str(raw.get("source", "")),
        recipe=dict(raw.get("recipe") or {}),
        options=dict(raw.get("options") or {}),
        origin=origin,
    )


def _load_file(text: str, origin: str) -> dict[str, DatasetConfig]:
    import yaml

    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise InputFileError(origin, f"not valid YAML: {getattr(exc, 'problem', exc)}",
                             None if mark is None else mark.line + 1) from None
    if not isinstance(data, dict) or not isinstance(data.get("datasets", {}), dict):
        raise InputFileError(origin, "expected a top-level 'datasets:' mapping")
    return {str(n): parse_entry(str(n), raw, origin) for n, raw in (data.get("datasets") or {}).items()}


def load_registry(user_file: str | Path | None = None) -> dict[str, DatasetConfig]:
    """All dataset entries: the shipped ones, then the user file's (``VIBENCH_DATASETS``)."""
    shipped = resources.files("vibench").joinpath("datasets.yaml").read_text(encoding="utf-8")
    entries = _load_file(shipped, "vibench/datasets.yaml")
    user = user_file or os.environ.get("VIBENCH_DATASETS")
    if user:
        path = Path(user)
        if not path.exists():
            raise InputFileError(path, "no such file (named by --datasets / VIBENCH_DATASETS)")
        entries.update(_load_file(path.read_text(encoding="utf-8"), str(path)))
    return entries


def get_dataset(name: str, *, data_root: str | Path | None = None,
                user_file: str | Path | None = None) -> DatasetConfig:
    entries = load_registry(user_file)
    if name not in entries:
        raise UnknownNameError("dataset", name, entries)
    cfg = entries[name]
    if data_root is not None:
        cfg.root = Path(data_root).expanduser()
    return cfg
