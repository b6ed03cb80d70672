"""Shared helpers of the command modules: error reporting, consoles, atomic output.

Kept import-light: rich is imported lazily, numpy never. Consoles and progress displays live in
:mod:`vibench.console`, which the library uses too; they are re-exported here for the commands.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer

from vibench.console import console  # noqa: F401  (re-exported for the commands)
from vibench.io_utils import write_text_atomic  # noqa: F401  (re-exported for the commands)

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print one error line on stderr and return the Exit to raise."""
    print(f"error: {message}", file=sys.stderr)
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


def cli_errors(func: F) -> F:
    """Turn :class:`vibench.errors.VibenchError` (and an ``OSError`` on a named path) into one stderr
    line and exit status 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from vibench.errors import VibenchError

        try:
            return func(*args, **kwargs)
        except VibenchError as exc:
            raise fail(str(exc)) from None
        except OSError as exc:  # a path that is a file, a folder, unreadable, a full disk, ...
            where = exc.filename or "output"
            raise fail(f"{where}: {exc.strerror or exc}") from None
        except KeyboardInterrupt:
            raise fail("interrupted", code=130) from None

    return wrapper  # type: ignore[return-value]

