"""Shared helpers of the command modules: error reporting, consoles, atomic output.

Kept import-light: rich is imported lazily, numpy never. Consoles and progress displays live in
:mod:`vibench.terminal.console`, which the library uses too; they are re-exported here for the commands.
"""

from __future__ import annotations

import functools
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer

from vibench.files.atomic import write_text_atomic  # noqa: F401  (re-exported for the commands)
from vibench.terminal.console import console  # noqa: F401  (re-exported for the commands)

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print one error line on stderr (any control character from outside escaped) and return the
    Exit to raise."""
    from vibench.terminal.untrusted import printable

    print(f"error: {printable(message)}", file=sys.stderr)
    return typer.Exit(code)


def _blocking_ancestor(path: Path) -> Path | None:
    """The first existing ancestor of ``path`` that is not a folder (so nothing can be made there)."""
    for parent in path.absolute().parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def check_output_file(path: Path, option: str, kinds: str = "a file") -> None:
    """Raise a one-line error unless ``path`` can become a file (not a folder, no file above it)."""
    from vibench.errors import VibenchError

    if path.is_dir():
        raise VibenchError(f"{option} {path}: is a folder; name {kinds}")
    blocker = _blocking_ancestor(path)
    if blocker is not None:
        raise VibenchError(f"{option} {path}: {blocker} is a file, not a folder")


def check_output_folder(path: Path, option: str, what: str = "the output") -> None:
    """Raise a one-line error unless ``path`` is, or can become, a folder."""
    from vibench.errors import VibenchError

    if path.exists() and not path.is_dir():
        raise VibenchError(f"{option} {path}: is a file; name a folder for {what}")
    blocker = _blocking_ancestor(path)
    if blocker is not None:
        raise VibenchError(f"{option} {path}: {blocker} is a file, not a folder")


@functools.cache
def command_flags(func: Callable[..., Any]) -> dict[str, str]:
    """A command function's options by parameter name, from its typer annotations:
    ``{"est_format": "--est-format", "sets": "--set", ...}`` (arguments are left out)."""
    import typing

    try:
        hints = typing.get_type_hints(func, include_extras=True)
    except Exception:  # an annotation that does not resolve: no flags rather than no error line
        return {}
    flags: dict[str, str] = {}
    for name, hint in hints.items():
        if name == "return":
            continue
        infos = [m for m in getattr(hint, "__metadata__", ()) if hasattr(m, "param_decls")]
        if any(type(m).__name__ == "ArgumentInfo" for m in infos):
            continue
        # in an Annotated typer.Option("--set"), the first flag sits in ``default``
        names = [
            n
            for m in infos
            for n in (m.default, *(m.param_decls or ()))
            if isinstance(n, str) and n.startswith("-")
        ]
        decls = [d for n in names for d in n.split("/")]
        longs = [d for d in decls if d.startswith("--") and not d.startswith("--no-")]
        flags[name] = longs[0] if longs else "--" + name.replace("_", "-")
    return flags


def cli_text(message: str, flags: dict[str, str]) -> str:
    """A library message in the command line's words: each setting it names becomes the flag
    that sets it among ``flags`` (:func:`command_flags`): `lr` -> ``--lr``,
    `est_format`/`gt_format` -> ``--est-format/--gt-format``, `executor=ray` -> ``--executor
    ray``, option `amp=true` -> ``--set amp=true``; names without a flag stay as they are."""
    if not flags:
        return message

    def render(match: re.Match[str]) -> str:
        option, name, value = match.group(1), match.group(2), match.group(3) or ""
        if option:
            return f"--set {name}{value}" if "--set" in flags.values() else f"option {name}{value}"
        if name in flags:
            return flags[name] + (f" {value[1:]}" if value else "")
        return match.group(0)

    from vibench.errors import SETTING

    return SETTING.sub(render, message)


def cli_errors(func: F) -> F:
    """Turn :class:`vibench.errors.VibenchError` (and an ``OSError`` on a named path) into one stderr
    line and exit status 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        import warnings

        from vibench.errors import VibenchError

        def show(
            message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None
        ) -> None:
            from vibench.terminal.console import warn

            warn(cli_text(str(message), command_flags(func)))

        try:
            with warnings.catch_warnings():
                warnings.showwarning = show  # one line each, in the command's words
                return func(*args, **kwargs)
        except VibenchError as exc:
            raise fail(cli_text(str(exc), command_flags(func))) from None
        except OSError as exc:  # a path that is a file, a folder, unreadable, a full disk, ...
            where = exc.filename or "output"
            raise fail(f"{where}: {exc.strerror or exc}") from None
        except KeyboardInterrupt:
            raise fail("interrupted", code=130) from None

    return wrapper  # type: ignore[return-value]
