"""Shared helpers of the command modules: error reporting, consoles, atomic output.

Kept import-light: rich is imported lazily, numpy never. Consoles and progress displays live in
:mod:`vibench.console`, which the library uses too; they are re-exported here for the commands.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import typer

from vibench.console import console  # noqa: F401  (re-exported for the commands)
from vibench.io_utils import write_text_atomic  # noqa: F401  (re-exported for the commands)

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print one error line on stderr and return the Exit to raise."""
    print(f"error: {message}", file=sys.stderr)
    return typer.Exit(code)


def cli_errors(func: F) -> F:
    """Turn :class:`vibench.errors.VibenchError` into one stderr line and exit status 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from vibench.errors import VibenchError

        try:
            return func(*args, **kwargs)
        except VibenchError as exc:
            raise fail(str(exc)) from None
        except KeyboardInterrupt:
            raise fail("interrupted", code=130) from None

    return wrapper  # type: ignore[return-value]

