"""``vibench example``: write a small synthetic evaluation example to try the evaluator on."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from vibench.cli._common import check_output_folder, cli_errors


@cli_errors
def example_command(
    folder: Annotated[Path, typer.Argument(help="Folder to write gt/ and predictions/ into.")] = Path(
        "vibench-example"
    ),
) -> None:
    """Write synthetic ground truth and estimates of three methods x three seeds x two sequences."""
    from vibench.examples import write_example

    check_output_folder(folder, "FOLDER", "the example")
    files = write_example(folder)
    print(f"wrote {len(files)} estimates under {folder}/predictions and ground truth in {folder}/gt")
    print(
        f"next: vibench eval {folder}/predictions --gt {folder}/gt -m ate -m med --out {folder}/results.json"
    )
    print(f"      vibench table {folder}/results.json --metric ate")
