"""User-facing errors.

Anything the user can fix (a bad file, an unknown name, an impossible alignment) raises a
:class:`VibenchError`. The command line prints its message as one line on stderr and exits with a
non-zero status; it never shows a traceback for these.

Messages speak the library's language, not the command line's: a setting is named as the library
calls it, in backticks (`lr`, `duplicates=first`), and an engine or method option as
"option `name`". The command line renders each as the flag of the running command
(:func:`vibench.cli._common.cli_text`: ``--lr``, ``--duplicates first``, ``--set name``).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable
from pathlib import Path


class VibenchError(Exception):
    """An error whose message is meant for the user, complete and on one line."""


class InputFileError(VibenchError):
    """A file that cannot be read as what it claims to be; names the file and line."""

    def __init__(self, path: str | Path, message: str, line: int | None = None) -> None:
        self.path = str(path)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class UnknownNameError(VibenchError):
    """An unknown metric, alignment, format, method, ...; suggests the closest known name."""

    def __init__(self, kind: str, name: str, known: Iterable[str]) -> None:
        known = sorted(set(known))
        self.kind, self.name, self.known = kind, name, known
        close = difflib.get_close_matches(name, known, n=1, cutoff=0.5)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        listing = ", ".join(known) if known else "none registered"
        super().__init__(f"unknown {kind} '{name}'{hint} (known: {listing})")


class OutputFileError(VibenchError):
    """A file that could not be written (a full disk, a quota, a read-only or forbidden folder);
    names the file and the cause."""

    def __init__(self, path: str | Path, message: str) -> None:
        self.path = str(path)
        super().__init__(f"{self.path}: {message}")


class DatasetMissingError(VibenchError):
    """Sequences of a dataset are not where its datasets.yaml entry (or the data root) says."""


#: How messages name a setting (see the module docstring): ```name``` or ```name=value```, after
#: "option " for an engine or method option. Groups: "option ", the name, "=value".
SETTING = re.compile(r"(option )?`([a-z][a-z0-9_]*)(=[^`\s]*)?`")


def field_text(message: str) -> str:
    """A settings message reworded for a field of a file (a run's config.json): the names of
    settings plain, as the file spells them (option `image_size` -> image_size)."""
    return SETTING.sub(lambda m: m.group(2) + (m.group(3) or ""), message)
