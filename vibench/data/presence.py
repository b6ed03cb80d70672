"""Whether a dataset is on disk, and the error that says where vibench looked and how to fix it.

Below both :mod:`vibench.api` (whose ``DatasetLoader.prepare`` calls :func:`require_present`) and
the built-in loaders: it knows loaders only by the methods the contract gives them
(``config``, ``is_present``, ``groundtruth_file``), so it imports neither.
"""

from __future__ import annotations

from typing import Any

from vibench.errors import VibenchError


class DatasetMissingError(VibenchError):
    """Sequences of a dataset are not where datasets.yaml (or --data-root) says."""


def require_present(loader: Any) -> None:
    """Raise :class:`DatasetMissingError` unless every sequence of ``loader.config`` is present."""
    cfg = loader.config
    missing = [s for s in cfg.sequences if not loader.is_present(s)]
    if not missing:
        return
    if not cfg.root.exists():
        where = f"its root {cfg.root} does not exist"
    else:
        where = f"{len(missing)} of {len(cfg.sequences)} sequences are missing under {cfg.root} " \
                f"(e.g. {missing[0]} -> {loader.groundtruth_file(missing[0])})"
    raise DatasetMissingError(
        f"dataset '{cfg.name}' is not on disk: {where}. Put it there, or set VIBENCH_DATA "
        f"(vibench looks in $VIBENCH_DATA/{cfg.name}) or pass --data-root DIR. "
        f"Source: {cfg.source or 'see README'}. The 'synthetic' dataset needs no download."
    )
