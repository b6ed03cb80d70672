"""Read the result tables of the paper's LaTeX source back into numbers (for the transcription
test of ``vibench/results/paper/published.yaml``): per table label, its data rows as (label, values), the
values ``None`` where the paper prints ``-`` or nothing."""

from __future__ import annotations

import re
from pathlib import Path

_WRAPPERS = re.compile(r"\\(?:textbf|underline|dotuline|textit|scriptsize)\s*")
_MULTICOLUMN = re.compile(r"^\\multicolumn\{\d+\}\{[^}]*\}\{(.*)\}$", re.S)


def _unwrap(cell: str) -> str:
    cell = cell.strip()
    match = _MULTICOLUMN.match(cell)
    if match:
        cell = match.group(1)
    cell = _WRAPPERS.sub("", cell)
    return cell.replace("{", "").replace("}", "").strip()


def _label(cell: str) -> str:
    """A row's first cell as plain text: ``$\\text{APR}_{\\text{V}}$: PoseNet~\\cite{x}`` ->
    ``APR_V: PoseNet``."""
    text = _MULTICOLUMN.sub(r"\1", cell.strip())
    text = re.sub(r"~?\s*\\cite\{[^}]*\}", "", text)
    text = re.sub(r"\$\\text\{(\w+)\}_\{\\text\{(\w+)\}\}\$", r"\1_\2", text)
    text = text.replace("$", "").replace("--", "-")
    text = _WRAPPERS.sub("", text).replace("{", "").replace("}", "")
    return re.sub(r"\s+", " ", text).strip()


def _value(cell: str) -> float | None:
    text = _unwrap(cell)
    if text in ("", "-"):
        return None
    return float(text)


def table_rows(tex: str | Path, label: str) -> list[tuple[str, list[float | None]]]:
    """The data rows (after the header's ``\\hline``) of the table labelled ``label``."""
    text = Path(tex).read_text(encoding="utf-8")
    start = text.index(f"\\label{{{label}}}")
    body = text[text.index("\\begin{tabular}", start) : text.index("\\end{tabular}", start)]
    body = body.split("\\hline")[-1] if label != "table_results6" else body.split("\\hline \\hline")[1:]
    rows = []
    chunks = [body] if isinstance(body, str) else body
    for chunk in chunks:
        for line in chunk.split("\\\\"):
            line = line.strip()
            if not line or "&" not in line:
                continue
            first, *cells = line.split("&")
            rows.append((_label(first), [_value(c) for c in cells]))
    return rows
