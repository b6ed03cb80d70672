"""The preset file a study writes (``best.yaml``) and ``--set @FILE`` reads: a YAML mapping of
``--set`` keys to values. Optuna-free and torch-free."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError, VibenchError
from vibench.io_utils import write_text_atomic
from vibench.tune.space import format_value


def write_preset(path: Path, params: dict[str, Any], comments: list[str]) -> None:
    """``params`` as YAML (floats written exactly), ``comments`` as ``#`` lines above them."""
    import yaml

    head = "".join(f"# {line}\n" for line in comments)
    write_text_atomic(path, head + yaml.safe_dump(params, sort_keys=False, default_flow_style=False))


def read_preset(path: str | Path, parse: Callable[[list[str]], dict[str, Any]]) -> dict[str, Any]:
    """Values of a preset file, typed by ``parse`` (``parse_sets`` with the run's known keys);
    a bad file or value is one error naming the file."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputFileError(path, f"cannot read the --set file ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise InputFileError(path, "not valid YAML", None if mark is None else mark.line + 1) from None
    if not isinstance(data, dict):
        raise InputFileError(path, "expected a mapping of --set keys to values")
    sets = []
    for key, value in data.items():
        if not isinstance(value, (str, int, float, bool)):
            raise InputFileError(path, f"field '{key}': expected a single value, got {value!r}")
        sets.append(f"{key}={format_value(value)}")
    try:
        return parse(sets)
    except VibenchError as exc:
        raise InputFileError(path, str(exc)) from None
