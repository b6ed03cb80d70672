"""The identity of a run's configuration: every resolved value that decides its results.

A run's ``config.json`` (:meth:`vibench.engine.session.Session.config_record`) records what the
run was and what it ran on. Its *identity* is the part that decides the numbers: method (and the
plugin that provides it), dataset, split, task, the sequences of each part, the sample spec, every
engine value and method option after presets and ``--set``, and the dataset fingerprint. Left out:
the seed (seeds of one configuration are aggregated; it is a folder level of its own), the preset's
name (its values are in ``engine`` and ``options``), the normalisation statistics (computed by the
run), versions and the git commit (a new commit does not make a finished grid stale). A run folder
given as an option (``init_visual=.../seed-3``, the baseline a fusion run starts from) counts
without its seed folder: seed n of a fusion method starts from seed n of its baseline, and its
seeds are still one configuration.

Plain Python (json, hashlib): :mod:`vibench.results.records` imports it to tell configurations
apart, and :mod:`vibench.bench` to name run folders.
"""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any

#: The seed folder at the end of a run path given as an option (``init_visual=.../seed-3``).
_SEED_DIR = re.compile(r"([/\\]|^)seed-\d+[/\\]?$")

#: Fields of config.json that make up the identity of a configuration.
IDENTITY_FIELDS = (
    "method",
    "method_source",
    "dataset",
    "split",
    "task",
    "train_sequences",
    "val_sequences",
    "val_fraction",
    "test_sequences",
    "samples",
    "engine",
    "options",
    "dataset_fingerprint",
)


def identity(config: dict[str, Any]) -> dict[str, Any]:
    """The identity fields of a config record, as JSON would give them back."""
    picked = json.loads(json.dumps({k: config.get(k) for k in IDENTITY_FIELDS}, default=str))
    options = picked.get("options")
    if isinstance(options, dict):
        picked["options"] = {
            k: _SEED_DIR.sub(r"\1seed-*", v) if isinstance(v, str) else v for k, v in options.items()
        }
    return picked


def config_hash(config: dict[str, Any], length: int = 10) -> str:
    """A short, stable hash of :func:`identity` (hex)."""
    text = json.dumps(identity(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def flat_values(config: dict[str, Any]) -> dict[str, Any]:
    """``engine`` and ``options`` of a config merged into one ``key -> value`` mapping (after
    task, dataset, split and the data fingerprint as ``data``): the values that can tell two
    configurations apart in a label."""
    ident = identity(config)
    flat: dict[str, Any] = {
        "task": ident.get("task"),
        "dataset": ident.get("dataset"),
        "split": ident.get("split"),
        "data": ident.get("dataset_fingerprint"),
    }
    for part in ("engine", "options"):
        flat.update(ident.get(part) or {})
    return flat
