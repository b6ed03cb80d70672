"""The preset file a study writes (``best.yaml``; ``--set @FILE`` reads it with
:func:`vibench.engine.config.read_preset`): a YAML mapping of ``--set`` keys to values.
Optuna-free and torch-free."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vibench.engine.config import format_value, read_preset  # noqa: F401 (re-exported)
from vibench.files.atomic import write_text_atomic


def write_preset(path: Path, params: dict[str, Any], comments: list[str]) -> None:
    """``params`` as YAML (floats written exactly), ``comments`` as ``#`` lines above them."""
    import yaml

    head = "".join(f"# {line}\n" for line in comments)
    write_text_atomic(path, head + yaml.safe_dump(params, sort_keys=False, default_flow_style=False))
