"""Numeric text files: fast parsing (pandas' C parser) and, on failure, the first bad line named.

Shared by the trajectory readers and the dataset readers (EuRoC csv, PennCOSYVIO text), so that
every malformed file gets the same one-line error naming the file and line.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from vibench.errors import InputFileError


def check_file(path: Path) -> None:
    if not path.exists():
        raise InputFileError(path, "no such file")
    if path.is_dir():
        raise InputFileError(path, "is a folder, expected a trajectory file")
    if path.stat().st_size == 0:
        raise InputFileError(path, "file is empty")


def data_lines(path: Path, delimiter: str | None) -> Iterator[tuple[int, list[str]]]:
    """Yield ``(line_number, fields)`` of the data lines (slow path, used to locate errors)."""
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            if delimiter is None:
                yield lineno, text.split()
            else:
                yield lineno, [f.strip() for f in text.split(delimiter)]


def _diagnose(path: Path, delimiter: str | None, ncols: tuple[int, ...], what: str) -> InputFileError:
    """Find the first bad line of a file the fast parser rejected, and describe it."""
    count = 0
    for lineno, fields in data_lines(path, delimiter):
        count += 1
        if delimiter is not None and fields and fields[-1] == "":
            return InputFileError(path, "trailing delimiter at the end of the line", lineno)
        if len(fields) not in ncols:
            want = " or ".join(str(n) for n in ncols)
            hint = ""
            if delimiter is None and any("," in f for f in fields):
                hint = (
                    "; the line is comma-separated, but this format is space-separated "
                    "(convert the commas to spaces, or name the format with `est_format`/`gt_format`)"
                )
            return InputFileError(
                path, f"expected {want} columns ({what}), found {len(fields)}{hint}", lineno
            )
        for col, token in enumerate(fields, start=1):
            try:
                value = float(token)
            except ValueError:
                return InputFileError(path, f"column {col}: '{token}' is not a number", lineno)
            if not np.isfinite(value):
                return InputFileError(path, f"column {col}: {token} is not a finite number", lineno)
    if count == 0:
        return InputFileError(path, "no data lines (only comments or blank lines)")
    return InputFileError(path, f"cannot be parsed as {what}")


def line_of_row(path: Path, delimiter: str | None, row: int) -> int | None:
    """The 1-based line number of data row ``row`` (comments and blank lines skipped); None for
    what is not a text file (a bag's topic)."""
    if not path.is_file():
        return None
    for i, (lineno, _) in enumerate(data_lines(path, delimiter)):
        if i == row:
            return lineno
    return None


def read_matrix(path: Path, delimiter: str | None, ncols: tuple[int, ...], what: str) -> np.ndarray:
    """Parse a numeric text matrix of ``ncols`` columns fast (pandas' C parser); on failure raise an
    :class:`InputFileError` naming the first bad line (``what`` describes the expected layout)."""
    import pandas as pd

    check_file(path)
    try:
        frame = pd.read_csv(
            path,
            sep=r"\s+" if delimiter is None else delimiter,
            comment="#",
            header=None,
            dtype=np.float64,
            engine="c",
            skip_blank_lines=True,
            skipinitialspace=delimiter is not None,
        )
    except Exception:
        raise _diagnose(path, delimiter, ncols, what) from None
    mat = frame.to_numpy(dtype=np.float64, copy=False)
    if mat.ndim != 2 or mat.shape[0] == 0 or mat.shape[1] not in ncols or not np.isfinite(mat).all():
        raise _diagnose(path, delimiter, ncols, what)
    return mat


def header_meta(path: Path) -> dict[str, str]:
    """``# key: value`` lines at the top of a file."""
    meta: dict[str, str] = {}
    pattern = re.compile(r"^#\s*([A-Za-z_][\w.-]*)\s*:\s*(.*?)\s*$")
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            stripped = line.strip()
            if not stripped:
                continue
            if not stripped.startswith("#"):
                break
            m = pattern.match(stripped)
            if m:
                meta[m.group(1).lower()] = m.group(2)
    return meta
