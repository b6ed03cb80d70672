"""``vibench data fetch``: a dataset's published files, downloaded, verified, unpacked, in place
(the library's :mod:`vibench.data.fetch`); the dry run's table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from vibench.cli._common import cli_errors, cli_text, command_flags, console
from vibench.cli.data.check import _printable, _shown, check_command
from vibench.cli.options import DatasetsFile, Sequences, deprecated, sequence_names


def _byte_counts(done: int, total: int | None) -> str:
    from vibench.data.fetch.download import size_text

    return size_text(done) + ("" if not total else f" / {size_text(total)}")


def _planned_size(fp: Any) -> str:
    """A planned download's size as the registry gives it: its own, else (a file fetched alone
    out of a remote zip) "part of" the zip's, else unknown."""
    from vibench.data.fetch.download import size_text

    if fp.size is not None:
        return size_text(fp.size)
    if fp.ranged and fp.bundle is not None and fp.bundle.size is not None:
        return f"part of {size_text(fp.bundle.size)}"
    return "unknown"


def _print_plan(name: str, root: Path, plans: list[Any]) -> None:
    """The dry run: a table of the files (no network: sizes are the registry's), then each URL
    whole on a line of its own, numbered as the table's files name it (``[1]``), so that no URL is
    broken across lines: each can be copied (or fetched by hand into a ``--from`` folder)."""
    from rich.table import Table

    from vibench.data.fetch.download import size_text

    rows: list[tuple[str, str, str, str, str]] = []
    urls: dict[str, int] = {}
    pending: dict[Path, int | None] = {}
    for sp in plans:
        for fp in sp.files:
            if not sp.present:
                pending[fp.download] = fp.remaining
            what = fp.file.name if fp.bundle is None or fp.file.is_archive else fp.file.path + "/"
            held = "" if fp.bundle is None else f" in {fp.bundle.name}"
            ref = urls.setdefault(fp.url, len(urls) + 1)
            disk = "present" if sp.present else size_text(fp.on_disk) if fp.on_disk else "-"
            rows.append((sp.sequence, f"{what}{held} [{ref}]", _planned_size(fp), disk, fp.check))
    with_disk = any(row[3] != "-" for row in rows)  # a column of dashes says nothing
    tab = Table(title=_shown(f"{name} into {root}"), title_justify="left")
    for col in ("sequence", "file", "size", *(("on disk",) if with_disk else ()), "verified by"):
        tab.add_column(col, no_wrap=col in ("sequence", "size", "on disk"), overflow="fold")
    for row in rows:
        tab.add_row(*(_shown(cell) for i, cell in enumerate(row) if with_disk or i != 3))
    out = console()
    out.print(tab)
    for url, n in urls.items():  # whole, never wrapped: a terminal shows a long one on two rows
        out.print(f"[{n}] {_printable(url)}", soft_wrap=True, markup=False, highlight=False)
    sizes = {row[2].split(" ", 1)[0] for row in rows}
    if "part" in sizes:
        out.print(
            "part of: only the file's bytes are fetched out of that zip; its own size is read from "
            "the zip's directory when fetching (--whole-bundles downloads the whole zip)",
            markup=False,
        )
    if "unknown" in sizes:
        out.print("unknown: the registry gives no size for that file", markup=False)
    todo = [sp for sp in plans if not sp.present]
    known = sum(s for s in pending.values() if s is not None)
    parts = sum(pending[fp.download] is None for sp in todo for fp in sp.files if fp.ranged)
    unsized = sum(s is None for s in pending.values()) - parts
    left = []
    if known or not (unsized or parts):
        left.append(f"{size_text(known)} left to download")
    if unsized:
        left.append(f"{unsized} of unknown size")
    if parts:
        left.append(f"{parts} out of remote zips (sized when fetched)")
    out.print(
        f"would fetch {len(pending)} file(s) for {len(todo)} sequence(s), {' and '.join(left)}; "
        f"{len(plans) - len(todo)} present",
        markup=False,
    )


@cli_errors
def fetch_command(
    name: Annotated[str, typer.Argument(help="Dataset name from datasets.yaml.")],
    sequence: Sequences = None,
    old_sequences: Annotated[
        str | None, typer.Option("--sequences", hidden=True, help="Deprecated: -s/--sequence.")
    ] = None,
    root: Annotated[
        Path | None,
        typer.Option("--root", "--data-root", metavar="DIR", help="Dataset folder (default: its root)."),
    ] = None,
    mirror: Annotated[
        str | None,
        typer.Option(
            "--from",
            metavar="URL_OR_DIR",
            help="Fetch from this base URL or local folder (files looked up by their published name).",
        ),
    ] = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="List what would be fetched, and its size.")
    ] = False,
    keep_archives: Annotated[
        bool, typer.Option("--keep-archives", help="Keep the downloaded archives after unpacking.")
    ] = False,
    retries: Annotated[
        int,
        typer.Option(
            "--retries",
            min=0,
            help="Tries again after a dropped connection or a busy server, from where it stopped.",
        ),
    ] = 3,
    timeout: Annotated[
        float,
        typer.Option(
            "--timeout",
            min=0.1,
            metavar="SECONDS",
            help="Stop a transfer that brings less than 1 kB/s over this many seconds (or nothing at "
            "all), keeping its part: tried again as a dropped connection is (--retries), else one line.",
        ),
    ] = 60.0,
    whole_bundles: Annotated[
        bool,
        typer.Option(
            "--whole-bundles",
            help="Download whole multi-sequence archives (checked against the publisher's md5) instead "
            "of only the wanted sequences' files out of them (byte ranges, CRC-checked).",
        ),
    ] = False,
    datasets: DatasetsFile = None,
) -> None:
    """Download a dataset's published files, verify their size and checksum, unpack them safely
    into its root, then check it. Interrupted downloads resume where they stopped."""
    from vibench.data import fetch
    from vibench.data.loaders import config_of, open_dataset
    from vibench.terminal.console import Bar, note

    loader = open_dataset(name, data_root=root, user_file=datasets)
    if old_sequences is not None:
        deprecated("--sequences", "-s/--sequence")
    wanted = sequence_names([*(sequence or []), *([old_sequences] if old_sequences else [])])
    plans = fetch.plan(loader, wanted, mirror, whole_bundles)
    if dry_run:
        _print_plan(name, loader.config.root, plans)
        return
    spec = config_of(loader).download
    if spec is not None and spec.about:
        note(f"{name}: {spec.about}")
    fetched = fetch.fetch(
        loader,
        plans,
        keep_archives=keep_archives,
        say=lambda line: note(cli_text(line, command_flags(fetch_command))),
        bar=lambda label, total: Bar(label, total or 0, counts=_byte_counts),
        retries=retries,
        timeout_s=timeout,
    )
    note(f"{len(fetched)} sequence(s) fetched into {loader.config.root}; checking them")
    check_command(
        name, sequence=[sp.sequence for sp in plans], data_root=loader.config.root, datasets=datasets
    )
