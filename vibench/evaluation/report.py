"""Flat renderings of result records (one row per estimate, metric and quantity)."""

from __future__ import annotations

import csv
import io
from typing import Any

from vibench.errors import UnknownNameError
from vibench.results.records import STAT_KEYS

FLAT_COLUMNS = (
    "label",
    "metric",
    "quantity",
    "unit",
    "align",
    "pairs",
    *(k for k in STAT_KEYS if k != "sse"),
)
OUTPUT_FORMATS = ("table", "markdown", "latex", "csv", "json")
SUFFIX_FORMATS = {
    ".json": "json",
    ".csv": "csv",
    ".md": "markdown",
    ".markdown": "markdown",
    ".tex": "latex",
    ".txt": "markdown",
}


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def format_from_suffix(path: str) -> str:
    from pathlib import Path

    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIX_FORMATS:
        raise UnknownNameError("output file suffix", suffix or "(none)", SUFFIX_FORMATS)
    return SUFFIX_FORMATS[suffix]


def caption(records: list[dict[str, Any]]) -> str:
    syncs = sorted({f"{r['sync']} within {r['max_diff']:g} s" for r in records})
    return "association: " + "; ".join(syncs) if syncs else ""


def to_markdown(records: list[dict[str, Any]]) -> str:
    head = "| " + " | ".join(FLAT_COLUMNS) + " |"
    rule = (
        "|"
        + "|".join(
            "---" if c in ("label", "metric", "quantity", "unit", "align") else "---:" for c in FLAT_COLUMNS
        )
        + "|"
    )
    rows = ["| " + " | ".join(_fmt(r.get(c)) for c in FLAT_COLUMNS) + " |" for r in records]
    return "\n".join([head, rule, *rows, "", f"_{caption(records)}_"]) + "\n"


_TEX = {
    "\\": r"\textbackslash{}",
    "_": r"\_",
    "%": r"\%",
    "&": r"\&",
    "#": r"\#",
    "$": r"\$",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\^{}",
}


def _tex(text: str) -> str:
    return "".join(_TEX.get(ch, ch) for ch in text)


def to_latex(records: list[dict[str, Any]]) -> str:
    spec = "l" * 5 + "r" * (len(FLAT_COLUMNS) - 5)
    lines = [
        "% requires \\usepackage{booktabs}",
        "\\begin{table}[t]",
        "\\centering",
        f"\\caption{{{_tex(caption(records))}}}",
        f"\\begin{{tabular}}{{{spec}}}",
        "\\toprule",
        " & ".join(_tex(c) for c in FLAT_COLUMNS) + " \\\\",
        "\\midrule",
    ]
    lines += [" & ".join(_tex(_fmt(r.get(c))) for c in FLAT_COLUMNS) + " \\\\" for r in records]
    lines += ["\\bottomrule", "\\end{tabular}", "\\end{table}"]
    return "\n".join(lines) + "\n"


def to_csv(records: list[dict[str, Any]]) -> str:
    from vibench.results.records import FIELDS

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(FIELDS), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in records:
        writer.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in FIELDS})
    return buf.getvalue()


def render(records: list[dict[str, Any]], fmt: str) -> str:
    from vibench.results.records import to_json

    if fmt == "json":
        return to_json(records)
    if fmt == "markdown":
        return to_markdown(records)
    if fmt == "latex":
        return to_latex(records)
    if fmt == "csv":
        return to_csv(records)
    raise UnknownNameError("format", fmt, OUTPUT_FORMATS)


def display_name(rec: dict[str, Any]) -> str:
    """``method/seed-n/sequence`` when the estimate carries that metadata, else its file stem."""
    if rec.get("method") and rec.get("method") != rec.get("label"):
        seed = f"/seed-{rec['seed']}" if rec.get("seed") is not None else ""
        return f"{rec['method']}{seed}/{rec.get('sequence')}"
    return str(rec.get("label"))


def print_rich(records: list[dict[str, Any]], out: Any) -> None:
    """The records as a terminal table: numbers never wrap, estimate names fold."""
    from vibench.console import Column, print_table

    columns = [Column("estimate", key=True)]
    columns += [
        Column(c, key=c in ("metric", "quantity"), numeric=c not in FLAT_COLUMNS[:5])
        for c in FLAT_COLUMNS[1:]
    ]
    rows = [
        [display_name(r)]
        + [f"{v:.4g}" if isinstance(v := r.get(c), float) else _fmt(v) for c in FLAT_COLUMNS[1:]]
        for r in records
    ]
    print_table(out, columns, rows, caption=caption(records))
