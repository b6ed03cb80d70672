"""``datasets.yaml``: parsing, validation and lookup of dataset entries.

The registry shipped with vibench (``vibench/datasets.yaml``) is merged with a user file named by
``VIBENCH_DATASETS`` (or ``--datasets``); user entries replace shipped ones of the same name.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from vibench.data.fetch.sources import DownloadSpec, parse_download
from vibench.data.names import path_component
from vibench.data.splits import Split
from vibench.errors import InputFileError, UnknownNameError, VibenchError
from vibench.tasks import TASKS

SHIPPED_REGISTRY = "vibench/datasets.yaml"  # the origin recorded for the shipped entries
_KNOWN_KEYS = {
    "loader",
    "summary",
    "source",
    "root",
    "rates",
    "sequences",
    "splits",
    "validation",
    "recipe",
    "options",
    "cross_validation",
    "download",
}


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
    download: DownloadSpec | None = None  # where its files are published (vibench data fetch)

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


def expand_path(text: str) -> Path:
    """A path as datasets.yaml writes it: ``$VAR`` / ``${VAR}`` from the environment
    (``VIBENCH_DATA``: the data home, set or not) and ``~``; unknown variables stay as written."""

    def sub(m: re.Match[str]) -> str:
        var = m.group(1) or m.group(2)
        if var == "VIBENCH_DATA":
            return str(default_data_home())
        return os.environ.get(var, m.group(0))

    return Path(re.sub(r"\$\{(\w+)\}|\$(\w+)", sub, text)).expanduser()


def _err(origin: str, msg: str) -> InputFileError:
    return InputFileError(origin, msg)


def _unknown(origin: str, what: str, name: str, known: Any) -> InputFileError:
    """An unknown field/task/sequence: the file first, then the suggestion of UnknownNameError."""
    return InputFileError(origin, str(UnknownNameError(what, name, known)))


def _scalar_text(value: Any, origin: str, where: str) -> str:
    """A YAML scalar that reads as text (strings, and numbers written without quotes)."""
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise _err(origin, f"{where} must be a name (text), got {_kind(value)}")
    return str(value)


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    return {dict: "a mapping", list: "a list", bool: "true/false", str: f"'{value}'"}.get(
        type(value), f"{type(value).__name__} {value!r}"
    )


def _mapping(value: Any, origin: str, where: str) -> dict[Any, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _err(origin, f"{where} must be a mapping, got {_kind(value)}")
    return value


def _number(
    value: Any,
    origin: str,
    where: str,
    *,
    low: float,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = True,
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(origin, f"{where} must be a number, got {_kind(value)}")
    x = float(value)
    too_low = x <= low if low_open else x < low
    too_high = high is not None and (x >= high if high_open else x > high)
    if not math.isfinite(x) or too_low or too_high:
        span = (
            f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
            if high is not None
            else f"{'>' if low_open else '>='} {low:g}"
        )
        raise _err(origin, f"{where} must be {'in ' if high is not None else ''}{span}, got {value!r}")
    return x


def _names(value: Any, origin: str, where: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(
        isinstance(v, (str, int)) and not isinstance(v, bool) for v in value
    ):
        raise _err(origin, f"{where} must be a list of sequence names, got {_kind(value)}")
    return tuple(str(v) for v in value)


def _sequences(raw: Any, origin: str, where: str) -> dict[str, str]:
    if isinstance(raw, list):
        raw = {s: s for s in raw} if all(not isinstance(s, (dict, list)) for s in raw) else raw
    if not isinstance(raw, dict) or not raw:
        raise _err(
            origin,
            f"{where} must be a non-empty mapping name -> folder (or a list of names), got {_kind(raw)}",
        )
    seqs = {}
    for key, folder in raw.items():
        name = _scalar_text(key, origin, f"{where} (a sequence name)")
        w = f"{where}.{name}"
        path_component(name, f"{w}: sequence name", origin)
        seqs[name] = path_component(_scalar_text(folder, origin, f"{w} (its folder)"), f"{w}: folder", origin)
    return seqs


_SPLIT_KEYS = {"train", "test", "val", "val_fraction"}


def _split(
    task: str, split_name: Any, body: Any, seqs: dict[str, str], fraction: float, origin: str, where: str
) -> Split:
    name = path_component(
        _scalar_text(split_name, origin, f"{where} (a split name)"), f"{where}: split name", origin
    )
    sw = f"{where}.{name}"
    if not isinstance(body, dict) or "train" not in body or "test" not in body:
        raise _err(origin, f"{sw} needs 'train' and 'test' lists")
    unknown = set(body) - _SPLIT_KEYS
    if unknown:
        raise _unknown(origin, f"field in {sw}", sorted(map(str, unknown))[0], _SPLIT_KEYS)
    split = Split(
        name=name,
        task=task,
        train=_names(body["train"], origin, f"{sw}.train"),
        test=_names(body["test"], origin, f"{sw}.test"),
        val=_names(body.get("val", []), origin, f"{sw}.val"),
        val_fraction=_number(
            body.get("val_fraction", fraction), origin, f"{sw}.val_fraction", low=0.0, high=1.0
        ),
    )
    for part in ("train", "test", "val"):
        for seq in getattr(split, part):
            if seq not in seqs:
                raise _unknown(origin, f"sequence in {sw}.{part}", seq, seqs)
    overlap = set(split.test) & (set(split.train) | set(split.val))
    if overlap:
        raise _err(
            origin,
            f"{sw}: {', '.join(sorted(overlap))} is in test and in "
            "train/val (test sequences are never used for training or selection)",
        )
    return split


def parse_entry(name: str, raw: Any, origin: str) -> DatasetConfig:
    where = f"datasets.{name}"
    path_component(name, f"{where}: dataset name", origin)
    if not isinstance(raw, dict):
        raise _err(origin, f"{where} must be a mapping, got {_kind(raw)}")
    unknown = set(map(str, raw)) - _KNOWN_KEYS
    if unknown:
        raise _unknown(origin, f"field in {where}", sorted(unknown)[0], _KNOWN_KEYS)
    for key in ("loader", "sequences"):
        if key not in raw:
            raise _err(origin, f"{where} lacks the required field '{key}'")
    seqs = _sequences(raw["sequences"], origin, f"{where}.sequences")
    root = raw.get("root")
    root_text = (
        _scalar_text(root, origin, f"{where}.root") if root not in (None, "") else f"${{VIBENCH_DATA}}/{name}"
    )
    val_cfg = _mapping(raw.get("validation"), origin, f"{where}.validation")
    if set(map(str, val_cfg)) - {"fraction"}:
        raise _unknown(
            origin,
            f"field in {where}.validation",
            sorted(set(map(str, val_cfg)) - {"fraction"})[0],
            ("fraction",),
        )
    fraction = _number(
        val_cfg.get("fraction", 0.1), origin, f"{where}.validation.fraction", low=0.0, high=1.0
    )
    splits: dict[str, dict[str, Split]] = {}
    for task, named in _mapping(raw.get("splits"), origin, f"{where}.splits").items():
        if task not in TASKS:
            raise _unknown(origin, f"task in {where}.splits", str(task), TASKS)
        if not isinstance(named, dict) or not named:
            raise _err(origin, f"{where}.splits.{task} must map split names to train/test lists")
        splits[task] = {}
        for split_name, body in named.items():
            split = _split(task, split_name, body, seqs, fraction, origin, f"{where}.splits.{task}")
            splits[task][split.name] = split
    for task, spec in _mapping(raw.get("cross_validation"), origin, f"{where}.cross_validation").items():
        from vibench.data.cross_validation import generate_splits

        if task not in TASKS:
            raise _unknown(origin, f"task in {where}.cross_validation", str(task), TASKS)
        typed = splits.setdefault(str(task), {})
        typed.update(
            generate_splits(
                str(task), spec, list(seqs), typed, fraction, origin, f"{where}.cross_validation.{task}"
            )
        )
    rates = {}
    for key, value in _mapping(raw.get("rates"), origin, f"{where}.rates").items():
        label = _scalar_text(key, origin, f"{where}.rates (a stream name)")
        rates[label] = _number(value, origin, f"{where}.rates.{label} (Hz)", low=0.0, low_open=True)
    return DatasetConfig(
        name=name,
        loader=_scalar_text(raw["loader"], origin, f"{where}.loader"),
        root=expand_path(root_text),
        sequences=seqs,
        rates=rates,
        splits=splits,
        summary=_scalar_text(raw.get("summary", ""), origin, f"{where}.summary"),
        source=_scalar_text(raw.get("source", ""), origin, f"{where}.source"),
        recipe=dict(_mapping(raw.get("recipe"), origin, f"{where}.recipe")),
        options=dict(_mapping(raw.get("options"), origin, f"{where}.options")),
        origin=origin,
        download=parse_download(raw.get("download"), seqs, origin, f"{where}.download"),
    )


def _unique_key_loader() -> Any:
    """A ``yaml.SafeLoader`` that refuses duplicate keys (PyYAML silently keeps the last)."""
    import yaml

    class UniqueKeyLoader(yaml.SafeLoader):
        pass

    def construct_mapping(loader: Any, node: Any, deep: bool = False) -> Any:
        loader.flatten_mapping(node)
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = loader.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # unhashable key: let the base constructor report it
                break
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)

    UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_mapping)
    return UniqueKeyLoader


def _load_file(text: str, origin: str) -> dict[str, DatasetConfig]:
    import yaml

    try:
        data = yaml.load(text, Loader=_unique_key_loader()) or {}  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise InputFileError(
            origin, f"not valid YAML: {getattr(exc, 'problem', exc)}", None if mark is None else mark.line + 1
        ) from None
    if not isinstance(data, dict) or not isinstance(data.get("datasets", {}), (dict, type(None))):
        raise InputFileError(origin, "expected a top-level 'datasets:' mapping")
    return {str(n): parse_entry(str(n), raw, origin) for n, raw in (data.get("datasets") or {}).items()}


def read_registry_file(path: Path) -> str:
    """The text of a user datasets.yaml, or one clear error (missing, a folder, not text)."""
    if not path.exists():
        raise InputFileError(path, "no such file (named by `datasets` / VIBENCH_DATASETS)")
    if path.is_dir():
        raise InputFileError(path, "is a folder; `datasets` / VIBENCH_DATASETS names a YAML file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputFileError(path, f"cannot be read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputFileError(path, "not a text file (a datasets.yaml is UTF-8 YAML)") from None
    if "\0" in text:
        raise InputFileError(path, "not a text file (it holds NUL bytes)")
    return text


def load_registry(user_file: str | Path | None = None) -> dict[str, DatasetConfig]:
    """All dataset entries: the shipped ones, then the user file's (``VIBENCH_DATASETS``)."""
    shipped = resources.files("vibench").joinpath("datasets.yaml").read_text(encoding="utf-8")
    entries = _load_file(shipped, SHIPPED_REGISTRY)
    user = user_file or os.environ.get("VIBENCH_DATASETS")
    if user:
        path = Path(user)
        entries.update(_load_file(read_registry_file(path), str(path)))
    return entries


def get_dataset(
    name: str, *, data_root: str | Path | None = None, user_file: str | Path | None = None
) -> DatasetConfig:
    entries = load_registry(user_file)
    if name not in entries:
        raise UnknownNameError("dataset", name, entries)
    cfg = entries[name]
    if data_root is not None:
        cfg.root = Path(data_root).expanduser()
    return cfg
