"""``vibench data check``: a dataset on disk validated, and how the check's findings read."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import cli_errors, console
from vibench.cli.options import (
    DataRoot,
    DatasetsFile,
    JsonAlias,
    ListFormat,
    Sequences,
    list_format,
    sequence_names,
)


def _fmt_rate(v: float | None) -> str:
    return "" if v is None else f"{v:.1f} Hz"


def _fmt_cov(v: float | None) -> str:
    return "" if v is None else f"{100 * v:.1f} %"


def _printable(text: str) -> str:
    from vibench.terminal.untrusted import printable

    return printable(text)


def _shown(text: str) -> str:
    """A report's text (it quotes files) as rich markup: printable, its brackets escaped."""
    from rich.markup import escape

    from vibench.terminal.untrusted import printable

    return escape(printable(text))


def _status(r: object, inputs: tuple[str, ...] | None) -> str:
    from vibench.data.check import KINDS

    if not r.ok:  # type: ignore[attr-defined]
        text = "[red]" + _shown("; ".join(r.errors)) + "[/red]"  # type: ignore[attr-defined]
    elif inputs is not None and not r.ok_for(inputs):  # type: ignore[attr-defined]
        text = "[red]not usable by this method[/red]"
    elif all(r.usable_by.values()):  # type: ignore[attr-defined]
        text = "[green]ok[/green]"
    else:
        kinds = [k for k in KINDS if r.usable_by.get(k)]  # type: ignore[attr-defined]
        text = "[yellow]ok for " + (", ".join(kinds) if kinds else "no") + " methods[/yellow]"
    if r.warnings:  # type: ignore[attr-defined]
        n = len(r.warnings)  # type: ignore[attr-defined]
        text += f" [yellow]({n} warning{'s' if n > 1 else ''}, below)[/yellow]"
    return text


def _absent(loader: Any, sequence: str, data_root: Path | None, datasets: Path | None) -> str:
    """What to do about a sequence that is not on disk: the fetch command that gets it, where the
    dataset's registry entry says where it is published."""
    import shlex

    cfg = loader.config
    if cfg.download is None or sequence not in cfg.download.files:
        return f"not present under {cfg.root}"
    where = "".join(
        f" {flag} {shlex.quote(str(value))}"
        for flag, value in (("--data-root", data_root), ("--datasets", datasets))
        if value is not None
    )
    return f"not downloaded: vibench data fetch {cfg.name} -s {sequence}{where}"


def _print_reports(
    loader: Any,
    reports: list[Any],
    inputs: tuple[str, ...] | None,
    data_root: Path | None,
    datasets: Path | None,
) -> None:
    """The sequences on disk as a table, then one line per sequence that is not (how to fetch it:
    a line of its own, never folded into a table cell), then the warnings."""
    from rich.table import Table

    out = console()
    title = _shown(f"{loader.config.name} at {loader.config.root}")
    present = [r for r in reports if r.present]
    if present:
        tab = Table(title=title, title_justify="left")
        for col in ("sequence", "camera", "imu", "ground truth", "duration", "gt covers", "status"):
            tab.add_column(col, overflow="fold")
        for r in present:
            tab.add_row(
                r.name,
                f"{r.camera_frames} @ {_fmt_rate(r.camera_rate)}" if r.camera_frames else "-",
                f"{r.imu_samples} @ {_fmt_rate(r.imu_rate)}" if r.imu_samples else "-",
                f"{r.gt_poses} @ {_fmt_rate(r.gt_rate)}" if r.gt_poses else "-",
                "" if r.duration_s is None else f"{r.duration_s:.1f} s",
                ", ".join(
                    f"{k} {_fmt_cov(v)}"
                    for k, v in (("cam", r.camera_coverage), ("imu", r.imu_coverage))
                    if v is not None
                ),
                _status(r, inputs),
            )
        out.print(tab)
    else:
        out.print(title)
    for r in reports:
        if not r.present:
            out.print(
                _printable(f"{r.name}: {_absent(loader, r.name, data_root, datasets)}"),
                soft_wrap=True,
                markup=False,
                highlight=False,
            )
    for r in reports:
        for w in r.warnings:
            out.print(f"[yellow]warning[/yellow]: {r.name}: {_shown(w)}", soft_wrap=True)


@cli_errors
def check_command(
    name: Annotated[str, typer.Argument(help="Dataset name from datasets.yaml.")],
    sequence: Sequences = None,
    method: Annotated[
        str | None,
        typer.Option("--method", "-m", help="Also fail when a sequence lacks the inputs this method needs."),
    ] = None,
    data_root: DataRoot = None,
    datasets: DatasetsFile = None,
    fmt: ListFormat = "table",
    as_json: JsonAlias = False,
) -> None:
    """Validate a dataset on disk: files present, images decode, monotonic timestamps, rates,
    ground-truth coverage, and which method kinds (visual, inertial, visual-inertial) it can feed."""
    from vibench.data.check import check_dataset
    from vibench.data.loaders import open_dataset

    as_json = list_format(fmt, as_json)
    sequence = sequence_names(sequence)

    inputs: tuple[str, ...] | None = None
    if method:
        from vibench import registry

        spec = registry.methods().get(method)
        inputs = tuple(spec.extra.get("inputs") or ())
    loader = open_dataset(name, data_root=data_root, user_file=datasets)
    reports = check_dataset(loader, sequence)
    if as_json:
        print(json.dumps([r.as_dict() for r in reports], indent=2))
    else:
        _print_reports(loader, reports, inputs, data_root, datasets)
    bad = [r for r in reports if r.present and not r.ok]
    absent = [r for r in reports if not r.present]
    if bad or absent:
        from vibench.cli._common import fail

        of = f"{len(reports)} sequences of '{name}'"
        said = [f"{len(bad)} of {of} have problems ({', '.join(r.name for r in bad)})"] if bad else []
        if absent:
            names = ", ".join(r.name for r in absent)
            said.append(f"{len(absent)} {'are' if bad else f'of {of} are'} not on disk ({names}; see above)")
        raise fail(" and ".join(said))
    unusable = [r for r in reports if inputs is not None and not r.ok_for(inputs)]
    if unusable:
        from vibench.cli._common import fail

        first = unusable[0]
        missing = {k: v for k, v in first.missing_inputs.items() if k in (inputs or ())}
        raise fail(
            f"method '{method}' needs {' and '.join(inputs or ())}: "
            f"{len(unusable)} of {len(reports)} sequences of '{name}' lack it "
            f"({', '.join(r.name for r in unusable)}; e.g. {first.name}: no "
            f"{', '.join(missing)} at {', '.join(missing.values())})"
        )
