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
