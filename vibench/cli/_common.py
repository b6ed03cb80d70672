"""Shared helpers of the command modules: error reporting, consoles, atomic output.

Kept import-light: rich is imported lazily, numpy never.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import typer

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


def console(stderr: bool = False) -> Any:
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    width: int | None = int(os.environ["TERMINAL_WIDTH"]) if os.environ.get("TERMINAL_WIDTH") else None
    if width is None and not stream.isatty():
        width = 160  # piped output: do not squeeze tables into 80 columns
    return Console(stderr=stderr, width=width, highlight=False)


from vibench.io_utils import write_text_atomic  # noqa: E402  (re-exported for commands)
