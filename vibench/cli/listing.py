"""``vibench plugins``, ``methods``, ``datasets``, ``metrics``: what is installed and registered;
``vibench plugins new``: a new plugin package (:mod:`vibench.scaffold`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, TypedDict

import typer

from vibench.cli._common import check_output_folder, cli_errors, console
from vibench.cli.options import DatasetsFile, JsonAlias, ListFormat, list_format


class _OptionRow(TypedDict):
    """One row of ``vibench methods NAME``: an option (or engine key) and its search space."""

    name: str
    default: Any
    engine: bool
    search: str | None


def _print_table(title: str, columns: list[str], rows: list[list[Any]], empty: str) -> None:
    from rich.table import Table

    out = console()
    if not rows:
        out.print(empty)
        return
    tab = Table(title=title, title_justify="left")
    for col in columns:
        tab.add_column(col, overflow="fold")
    for row in rows:
        tab.add_row(*("" if v is None else str(v) for v in row))
    out.print(tab)


plugins_app = typer.Typer(
    help="List loaded plugins (built-in and installed), their versions, hooks and load errors; "
    "`vibench plugins new NAME` writes a new plugin package.",
    invoke_without_command=True,
    no_args_is_help=False,
)


@plugins_app.callback(invoke_without_command=True)
def plugins_group(ctx: typer.Context, fmt: ListFormat = "table", as_json: JsonAlias = False) -> None:
    """List loaded plugins (built-in and installed), their versions, hooks and load errors."""
    if ctx.invoked_subcommand is None:
        plugins_command(fmt, as_json)


@plugins_app.command("new")
@cli_errors
def new_command(
    name: Annotated[str, typer.Argument(help="Distribution name, e.g. vibench-mymethod.")],
    directory: Annotated[Path, typer.Option("--dir", help="Folder to create the package in.")] = Path("."),
) -> None:
    """Write a working method-plugin package NAME (pyproject, hook, method, test, README)."""
    from vibench.scaffold import PluginNames, new_plugin

    check_output_folder(directory, "--dir", "the plugin package")
    target = new_plugin(name, directory)
    names = PluginNames.of(name)
    print(f"wrote {target} (module {names.module}, method {names.method})")
    print(f"next: pip install -e {target} && vibench methods && python -m pytest {target}/tests")


@cli_errors
def plugins_command(fmt: ListFormat = "table", as_json: JsonAlias = False) -> None:
    """List loaded plugins (built-in and installed), their versions, hooks and load errors."""
    from vibench import registry

    as_json = list_format(fmt, as_json)
    from vibench.plugins import get_plugins

    loaded = get_plugins()
    for kind in registry.KINDS:  # run the hooks so hook failures show up as errors too
        registry.registry(kind)
    infos = loaded.infos
    if as_json:
        print(json.dumps([i.as_dict() for i in infos], indent=2))
        return
    rows = [
        [
            i.name,
            i.version,
            i.module,
            "built-in" if i.builtin else "installed",
            i.status if not i.error else f"error: {i.error}",
            ", ".join(i.hooks),
        ]
        for i in infos
    ]
    _print_table(
        "vibench plugins",
        ["plugin", "version", "module", "kind", "status", "hooks"],
        rows,
        "no plugins loaded",
    )


def _specs(kind: str) -> list[Any]:
    from vibench import registry

    return registry.registry(kind).specs()


def _tasks_cell(tasks: tuple[str, ...]) -> str:
    """``apr*, rpr``: the default task (the first declared) starred when there is a choice."""
    tasks = tuple(tasks)
    if len(tasks) < 2:
        return ", ".join(tasks)
    return ", ".join([tasks[0] + "*", *tasks[1:]])


def _method_detail(name: str, as_json: bool) -> None:
    """One method's options (defaults) and ``vibench tune`` search space."""
    from vibench.engine.config import ENGINE_DEFAULTS
    from vibench.engine.factory import method_class
    from vibench.tune.space import format_value, method_space

    spec, cls = method_class(name)
    space = method_space(cls, spec.name)
    options = dict(cls.options)
    names = [*options, *(n for n in space if n not in options)]
    rows: list[_OptionRow] = [
        {
            "name": n,
            "default": options.get(n, ENGINE_DEFAULTS.get(n)),
            "engine": n not in options,
            "search": space[n].describe() if n in space else None,
        }
        for n in names
    ]
    if as_json:
        print(json.dumps({**spec.as_dict(), "options": rows}, indent=2, default=str))
        return
    _print_table(
        f"{spec.name}: options (--set) and search space (vibench tune)",
        ["option", "default", "search space"],
        [
            [r["name"] + (" (engine)" if r["engine"] else ""), format_value(r["default"]), r["search"] or ""]
            for r in rows
        ],
        f"method '{spec.name}' has no options",
    )


@cli_errors
def methods_command(
    name: Annotated[
        str | None, typer.Argument(help="A method: list its options and tune search space.")
    ] = None,
    fmt: ListFormat = "table",
    as_json: JsonAlias = False,
) -> None:
    """List training methods, their tasks (default first), inputs and source plugin; with NAME,
    that method's options and search space."""
    as_json = list_format(fmt, as_json)
    if name is not None:
        _method_detail(name, as_json)
        return
    specs = _specs("method")
    if as_json:
        print(json.dumps([s.as_dict() for s in specs], indent=2))
        return
    rows = [
        [
            s.name,
            _tasks_cell(s.extra.get("tasks", ())),
            ", ".join(s.extra.get("inputs", ())),
            s.source,
            s.summary,
        ]
        for s in specs
    ]
    _print_table(
        "methods",
        ["method", "tasks (* default)", "inputs", "plugin", "summary"],
        rows,
        "no methods registered yet (install a method plugin, or see `vibench plugins`)",
    )


@cli_errors
def datasets_command(
    fmt: ListFormat = "table",
    as_json: JsonAlias = False,
    datasets: DatasetsFile = None,
) -> None:
    """List the datasets of datasets.yaml: loader, whether present on disk, sequences and splits."""
    from vibench.data.registry import load_registry

    as_json = list_format(fmt, as_json)
    from vibench.data.loaders import make_loader

    rows: list[dict[str, Any]] = []
    for name, cfg in load_registry(datasets).items():
        try:
            loader = make_loader(cfg)
            present = [s for s in cfg.sequences if loader.is_present(s)]
            status = f"{len(present)}/{len(cfg.sequences)}"
        except Exception as exc:  # an unknown loader is shown, not fatal
            present, status = [], f"error: {exc}"
        rows.append(
            {
                "name": name,
                "loader": cfg.loader,
                "root": str(cfg.root),
                "present": status,
                "sequences": list(cfg.sequences),
                "present_sequences": present,
                "splits": {task: list(s) for task, s in cfg.splits.items()},
                "summary": cfg.summary,
                "source": cfg.source,
                "fetchable": cfg.download is not None,
            }
        )
    if as_json:
        print(json.dumps(rows, indent=2))
        return
    table_rows = [
        [
            r["name"],
            r["loader"],
            r["present"],
            r["root"],
            ", ".join(r["sequences"]),
            "; ".join(f"{t}: {', '.join(n)}" for t, n in r["splits"].items()),
        ]
        for r in rows
    ]
    _print_table(
        "datasets",
        ["dataset", "loader", "on disk", "root", "sequences", "splits"],
        table_rows,
        "no datasets configured",
    )
    loaders = _specs("dataset")
    _print_table(
        "dataset loaders",
        ["loader", "plugin", "summary"],
        [[s.name, s.source, s.summary] for s in loaders],
        "no dataset loaders registered",
    )


@cli_errors
def metrics_command(fmt: ListFormat = "table", as_json: JsonAlias = False) -> None:
    """List metrics with their unit, default alignment and reported statistic."""
    as_json = list_format(fmt, as_json)
    specs = _specs("metric")
    rows: list[dict[str, Any]] = []
    for s in specs:
        row = s.as_dict()
        try:
            target = s.load()
            row["default_align"] = getattr(target, "default_align", None)
            row["primary_stat"] = getattr(target, "primary_stat", None)
        except Exception as exc:  # a broken plugin metric is listed, not fatal
            row["default_align"] = row["primary_stat"] = None
            row["error"] = str(exc)
        rows.append(row)
    if as_json:
        print(json.dumps(rows, indent=2))
        return
    table_rows = [
        [
            r["name"],
            r.get("unit"),
            r.get("default_align"),
            r.get("primary_stat"),
            r["source"],
            r.get("error") or r["summary"],
        ]
        for r in rows
    ]
    _print_table(
        "metrics",
        ["metric", "unit", "align", "stat", "plugin", "summary"],
        table_rows,
        "no metrics registered",
    )
