"""Help text that reads as words: ``PATH...``, ``NAME``, ``N``, ``KEY=VALUE``.

Typer's plain help formatter shows Python types (``{paths}... <list[Path]>``, ``--gt <path>``,
``--set <list[str]>``). :class:`ReadableGroup`, the class of the root command and of every command
group, gives each parameter without an explicit ``metavar`` a word and renders usage lines and
argument rows with it, for every command, without touching the command modules.
"""

from __future__ import annotations

from typing import Any, get_args, get_origin

from typer.core import TyperArgument, TyperCommand, TyperGroup, TyperOption

#: Words for parameters whose name says more than their type.
NAMED = {
    "sets": "KEY=VALUE",
    "method": "NAME",
    "dataset": "NAME",
    "metric": "NAME",
    "split": "NAME",
    "sequence": "NAME",
    "name": "NAME",
    "corrupt": "NAME[:SEVERITY]",
    "perturb": "NAME=VALUE",
    "paths": "PATH",
    "datasets": "FILE",
    "rows": "FIELD",
    "cols": "FIELD",
    "fmt": "FORMAT",
    "align": "MODE",
    "sync": "MODE",
    "baseline": "NAME",
    "max_diff": "SECONDS",
    "storage": "URL",
    "timeout": "DURATION",
    "old_split": "PART",
    "old_sequences": "NAME[,NAME...]",
}


def word(param: Any) -> str:
    """The metavar shown for ``param``: its own, else by name, else by type."""
    if param.metavar is not None:
        return str(param.metavar)
    name = param.name or ""
    if name in NAMED:
        return NAMED[name]
    if isinstance(param, TyperArgument):
        return name.upper()
    desc = param.type_descriptor
    if desc.is_path:
        return str(desc.path_type).upper()  # FILE, DIR or PATH
    if desc.is_choice:
        return "|".join(map(str, desc.choices or ()))
    element = desc.annotation
    if get_origin(element) is list:
        element = get_args(element)[0]
    if element is int:
        return "N"
    if element is float:
        return "NUMBER"
    return name.rpartition("_")[2].upper()  # --delta-unit UNIT, --est-format FORMAT


def _name_words(cmd: Any) -> None:
    for param in cmd.params:
        if isinstance(param, TyperOption) and param.is_flag:
            continue
        if isinstance(param, (TyperArgument, TyperOption)):
            param.metavar = word(param)


class ReadableCommand(TyperCommand):
    """A command whose usage line and argument rows use the words of :func:`word`."""

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if isinstance(param, TyperArgument):
                piece = word(param) if param.required else f"[{word(param)}]"
                pieces.append(piece + ("..." if param.nargs != 1 else ""))
        return pieces

    def format_options(self, ctx: Any, formatter: Any) -> None:
        args, opts = [], []
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            if isinstance(param, TyperArgument):
                args.append((word(param) + ("..." if param.nargs != 1 else ""), record[1]))
            else:
                opts.append(record)
        if args:
            with formatter.section("Arguments"):
                formatter.write_dl(args)
        if opts:
            with formatter.section("Options"):
                formatter.write_dl(opts)


def summary(cmd: Any) -> str:
    """A command's summary in a command list: the first sentence of its help, whole (click cuts
    it at 45 characters with "..."; the list wraps it at the terminal's width instead)."""
    if cmd.short_help:
        return str(cmd.short_help)
    text = " ".join((cmd.help or "").split("\n\n")[0].split())
    end = text.find(". ")
    return text if end < 0 else text[: end + 1]


class ReadableGroup(TyperGroup):
    """A command group whose commands (and sub-groups) get readable help; its command list
    shows each command's whole first sentence (:func:`summary`)."""

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        rows = []
        for name in self.list_commands(ctx):
            cmd = self.get_command(ctx, name)
            if cmd is None or cmd.hidden:
                continue
            rows.append((name, summary(cmd)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        cmd = super().get_command(ctx, cmd_name)
        if type(cmd) is TyperCommand:
            cmd.__class__ = ReadableCommand  # same state, the help methods above
        if isinstance(cmd, (ReadableCommand, TyperGroup)):
            _name_words(cmd)
        return cmd
