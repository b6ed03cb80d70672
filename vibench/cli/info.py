"""``vibench info``: what trajectory files hold (evo_traj's check), and for two files their overlap."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import cli_errors, console

_OUTPUTS = ("table", "json")


def _num(value: float | None, unit: str = "", digits: int = 4) -> str:
    if value is None:
        return "-"
    return f"{value:.{digits}g}{unit}"


_FACTS = (
    "format",
    "poses",
    "start",
    "duration",
    "rate",
    "path length",
    "extent x y z",
    "duplicate stamps",
    "gaps",
    "orientation",
)


def _facts(info: Any) -> dict[str, str]:
    stamped = info.stamped
    facts = {
        "format": info.format,
        "poses": str(info.poses),
        "start": _num(info.start, " s", 16) if stamped else "no timestamps (poses matched by index)",
        "duration": _num(info.duration, " s"),
        "rate": _num(info.rate_hz, " Hz"),
        "path length": _num(info.path_length, " m"),
        "extent x y z": " ".join(_num(v, "", 3) for v in info.extent) + " m",
        "duplicate stamps": str(info.duplicate_stamps),
        "gaps": f"{info.gaps} (largest {_num(info.largest_gap, ' s')})" if info.gaps else "0",
        "orientation": info.convention,
    }
    facts.update({f"header {k}": v for k, v in info.meta.items()})
    # the duplicate-stamp warning is the row above; others (w-first, non-unit quaternions) stay
    notes = [w for w in info.warnings if "repeat the previous pose's timestamp" not in w]
    facts.update({f"warning {n + 1}": w for n, w in enumerate(notes)})
    return facts


@cli_errors
def info_command(
    files: Annotated[
        list[Path], typer.Argument(metavar="FILE", help="Trajectory files (one or more).", show_default=False)
    ],
    file_format: Annotated[
        str, typer.Option("--file-format", metavar="FORMAT", help="auto | tum | euroc | kitti | penncosyvio.")
    ] = "auto",
    max_diff: Annotated[
        float, typer.Option(metavar="SECONDS", help="Association window for two files' pairs (evo: 0.01).")
    ] = 0.01,
    fmt: Annotated[str, typer.Option("--format", "-f", metavar="FORMAT", help="table | json.")] = "table",
) -> None:
    """Check trajectory files: format, poses, duration, rate, path length, duplicate stamps, gaps,
    conventions, and for two files their overlap in time."""
    from vibench.errors import UnknownNameError
    from vibench.trajectory.info import inspect_files

    if fmt not in _OUTPUTS:
        raise UnknownNameError("format", fmt, _OUTPUTS)
    infos, pair = inspect_files(files, file_format, max_diff)
    if fmt == "json":
        import json

        doc: dict[str, Any] = {"files": [i.to_dict() for i in infos]}
        if pair is not None:
            doc["overlap"] = pair.to_dict()
        print(json.dumps(doc, indent=2))
        return
    from vibench.terminal.console import Column, print_table

    out = console()
    facts = [_facts(i) for i in infos]
    names = list(dict.fromkeys([*_FACTS, *(k for f in facts for k in f)]))
    columns = [Column("", key=True), *(Column(Path(i.path).name) for i in infos)]
    rows = [[name, *(f.get(name, "") for f in facts)] for name in names]
    print_table(out, columns, rows, caption=f"poses are {infos[0].frame}")
    if pair is not None:
        rows = [
            ["common span", _num(pair.duration, " s")],
            ["share of each", f"{100 * pair.share_of_first:.1f} % / {100 * pair.share_of_second:.1f} %"],
            ["pairs", f"{pair.pairs} within {pair.max_diff:g} s"],
            ["max time difference", _num(pair.max_time_difference, " s")],
        ]
        print_table(out, [Column("overlap", key=True), Column("")], rows)
