"""Options several commands share, declared once so that their flag, help and environment
variable are the same everywhere."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

DatasetsFile = Annotated[
    Path | None,
    typer.Option(
        "--datasets",
        metavar="FILE",
        envvar="VIBENCH_DATASETS",
        help="Extra datasets.yaml merged over the shipped one.",
    ),
]
DataRoot = Annotated[
    Path | None,
    typer.Option(
        "--data-root",
        metavar="DIR",
        help="Dataset root (overrides datasets.yaml; also where '# dataset:' headers are resolved).",
    ),
]
Device = Annotated[str, typer.Option(help="auto | cpu | cuda.")]
#: ``--log`` of the commands that train (``train``, ``tune``): loggers besides metrics.csv,
#: repeatable and comma-separated like every list.
Loggers = Annotated[
    list[str] | None,
    typer.Option(
        "--log",
        metavar="LOGGER[,LOGGER...]",
        help="Also log the epochs to: tensorboard (<run>/tensorboard/; the tensorboard extra) or csv "
        "(metrics.csv, always written). Repeatable, or comma-separated.",
        show_default=False,
    ),
]

#: ``-f/--format`` of the listing commands (``methods``, ``datasets``, ``metrics``, ``plugins``,
#: ``data check``, ``tune show``): a table, or JSON.
ListFormat = Annotated[str, typer.Option("--format", "-f", metavar="FORMAT", help="table | json.")]
#: The old spelling of ``--format json``: kept for one release, with a deprecation line.
JsonAlias = Annotated[bool, typer.Option("--json", hidden=True, help="Deprecated: --format json.")]
#: ``-s/--sequence`` wherever a command works on some of a dataset's sequences: repeatable, and
#: each value may list several, comma-separated (``-s V1_01,V1_02`` = ``-s V1_01 -s V1_02``).
Sequences = Annotated[
    list[str] | None,
    typer.Option(
        "--sequence",
        "-s",
        metavar="NAME[,NAME...]",
        help="Only these sequences (repeatable, or comma-separated). [default: all]",
        show_default=False,
    ),
]


def deprecated(old: str, new: str) -> None:
    """One warning line for an old spelling that still works for this release."""
    import sys

    print(f"vibench: warning: {old} is deprecated and goes in the next release; use {new}", file=sys.stderr)


def list_format(fmt: str, as_json: bool) -> bool:
    """Whether a listing command prints JSON (``-f json``, or the deprecated ``--json``)."""
    from vibench.errors import UnknownNameError

    if fmt not in ("table", "json"):
        raise UnknownNameError("format", fmt, ("table", "json"))
    if as_json:
        deprecated("--json", "--format json")
    return as_json or fmt == "json"


def sequence_names(values: list[str] | None) -> list[str] | None:
    """``-s`` values as names: repeated and comma-separated forms alike; None for all."""
    if not values:
        return None
    names = [part.strip() for value in values for part in value.split(",") if part.strip()]
    return list(dict.fromkeys(names)) or None
