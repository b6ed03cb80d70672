"""Flat renderings of result records (one row per estimate, metric and quantity): the terminal
table, Markdown, LaTeX, CSV and JSON of ``vibench eval``.

Every table format shows the same columns (:func:`flat_table`): the estimate as
``method/seed-n/sequence`` (:func:`display_name`), metric, quantity, unit, alignment, the
alignment's ``scale`` where one was estimated (evo's "Scale correction"), ``pairs`` -- the pose
pairs the errors are over, as evo's "Compared N" counts them -- and the statistics, each metric's
primary statistic first and marked. Numbers keep one number of decimals per column.
"""

from __future__ import annotations

import csv
import io
import math
from typing import Any

from vibench.errors import UnknownNameError
from vibench.results.records import STAT_KEYS

#: The statistic columns of the flat tables (``sse`` only in csv/json).
STAT_COLUMNS = tuple(k for k in STAT_KEYS if k != "sse")
#: The identity columns every flat table starts with.
ID_COLUMNS = ("estimate", "metric", "quantity", "unit", "align")
#: Marks the metric's primary statistic: in the header when it is every row's, else in the cells.
PRIMARY_MARK = "*"
OUTPUT_FORMATS = ("table", "markdown", "latex", "csv", "json")
SUFFIX_FORMATS = {
    ".json": "json",
    ".csv": "csv",
    ".md": "markdown",
    ".markdown": "markdown",
    ".tex": "latex",
    ".txt": "markdown",
}
#: Significant digits of the terminal table and of the Markdown / LaTeX files.
TERMINAL_DIGITS = 4
FILE_DIGITS = 6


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


def column_numbers(values: list[float | None], digits: int) -> list[str]:
    """A column of numbers with one number of decimals, chosen so that its smallest magnitude
    keeps ``digits`` significant digits (0.02430 beside 0.01347, not 0.0243); a column spanning
    four decades or more, or holding magnitudes below 1e-4 or from 1e6 on, gives each number
    ``digits`` significant digits instead. ``None`` is an empty cell."""
    finite = [abs(v) for v in values if v is not None and math.isfinite(v) and v != 0]
    if finite:
        low, high = min(finite), max(finite)
        if low >= 1e-4 and high < 1e6 and high / low < 1e4:
            decimals = max(0, digits - 1 - math.floor(math.log10(low)))
            return ["" if v is None else f"{v:.{decimals}f}" for v in values]
    return ["" if v is None else f"{v:.{digits}g}" for v in values]


def compared(rec: dict[str, Any]) -> int | None:
    """The pose pairs a record's errors are over, as evo's "Compared N ... pose pairs" counts
    them: for relative metrics fewer than the associated poses (the record's ``pairs``)."""
    count = rec.get("count")
    return int(count) if count is not None else rec.get("pairs")


def stat_order(records: list[dict[str, Any]]) -> list[str]:
    """The statistic columns, the records' primary statistics first (in order of appearance)."""
    lead: list[str] = list(
        dict.fromkeys(str(r["primary_stat"]) for r in records if r.get("primary_stat") in STAT_COLUMNS)
    )
    return [*lead, *(k for k in STAT_COLUMNS if k not in lead)]


def is_scaled(rec: dict[str, Any]) -> bool:
    """Whether the record's alignment estimated a scale (sim3, scale)."""
    return rec.get("align") in ("sim3", "scale")


def display_name(rec: dict[str, Any]) -> str:
    """``method/seed-n/sequence`` when the estimate carries that metadata, else its file stem."""
    if rec.get("method") and rec.get("method") != rec.get("label"):
        seed = f"/seed-{rec['seed']}" if rec.get("seed") is not None else ""
        return f"{rec['method']}{seed}/{rec.get('sequence')}"
    return str(rec.get("label"))


def flat_table(records: list[dict[str, Any]], digits: int) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the flat tables (module docstring): what every format shows."""
    stats = stat_order(records)
    primaries = {r.get("primary_stat") for r in records}
    uniform = len(primaries) == 1
    scaled = any(is_scaled(r) for r in records)
    head = list(ID_COLUMNS) + (["scale"] if scaled else []) + ["pairs"]
    head += [f"{k}{PRIMARY_MARK}" if uniform and k in primaries else k for k in stats]
    columns: list[list[str]] = [[display_name(r) for r in records]]
    columns += [[_fmt(r.get(c)) for r in records] for c in ID_COLUMNS[1:]]
    if scaled:
        columns.append([f"{r['scale']:.5g}" if is_scaled(r) else "" for r in records])
    columns.append([_fmt(compared(r)) for r in records])
    units = [r.get("unit") for r in records]
    for k in stats:
        texts = [""] * len(records)
        for unit in dict.fromkeys(units):  # one number of decimals per unit within a column
            rows = [i for i, u in enumerate(units) if u == unit]
            for i, text in zip(rows, column_numbers([records[i].get(k) for i in rows], digits), strict=True):
                texts[i] = text
        if not uniform:
            texts = [
                t + PRIMARY_MARK if r.get("primary_stat") == k else t
                for t, r in zip(texts, records, strict=True)
            ]
        columns.append(texts)
    return head, [list(row) for row in zip(*columns, strict=True)]


def caption(records: list[dict[str, Any]]) -> str:
    """:func:`caption_lines` as one line (Markdown, LaTeX)."""
    return "; ".join(caption_lines(records))


def caption_lines(records: list[dict[str, Any]]) -> list[str]:
    """What applies to these records, and nothing else: the association (a time window only for
    timestamp association), a time offset, the relative metrics' pairs, the scale, the mark."""
    parts: list[str] = []
    syncs = {
        "by index" if r["sync"] == "index" else f"{r['sync']} within {r['max_diff']:g} s" for r in records
    }
    if syncs:
        parts.append("association: " + ", ".join(sorted(syncs)))
    offsets = sorted({r["t_offset"] for r in records if r.get("t_offset")})
    if offsets:
        parts.append("estimate time offset " + ", ".join(f"{t:+g} s" for t in offsets))
    parts += sorted(
        {
            f"{r['metric']}: delta {r['delta']:g} {r['delta_unit']}, "
            f"{'all' if r.get('all_pairs') else 'consecutive'} pairs "
            f"on the {r.get('pairs_from') or 'estimate'}"
            for r in records
            if r.get("delta") is not None
        }
    )
    if any(is_scaled(r) for r in records):
        parts.append("scale: the alignment's scale correction")
    if records:
        parts.append(f"pairs: pose pairs compared; {PRIMARY_MARK} the metric's primary statistic")
    return parts


def to_markdown(records: list[dict[str, Any]]) -> str:
    head, rows = flat_table(records, FILE_DIGITS)
    rule = "|" + "|".join("---" if i < len(ID_COLUMNS) else "---:" for i in range(len(head))) + "|"
    lines = ["| " + " | ".join(head) + " |", rule]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join([*lines, "", f"_{caption(records)}_"]) + "\n"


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
    head, rows = flat_table(records, FILE_DIGITS)
    spec = "l" * len(ID_COLUMNS) + "r" * (len(head) - len(ID_COLUMNS))
    lines = [
        "% requires \\usepackage{booktabs}",
        "\\begin{table}[t]",
        "\\centering",
        f"\\caption{{{_tex(caption(records))}}}",
        f"\\begin{{tabular}}{{{spec}}}",
        "\\toprule",
        " & ".join(_tex(c) for c in head) + " \\\\",
        "\\midrule",
    ]
    lines += [" & ".join(_tex(cell) for cell in row) + " \\\\" for row in rows]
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


def print_rich(records: list[dict[str, Any]], out: Any) -> None:
    """The records as a terminal table that fits the console: numbers never wrap, estimate names
    are shortened from the left, and where even that does not fit, the statistics other than the
    primary ones are left out from the right (the caption names them) before the table splits."""
    from vibench.terminal.console import Column, print_table

    head, rows = flat_table(records, TERMINAL_DIGITS)
    lead = {r.get("primary_stat") for r in records}
    columns = [Column(head[0], key=True, shorten="left")]
    for name in head[1:]:
        base = name.rstrip(PRIMARY_MARK)
        columns.append(
            Column(
                name,
                key=name in ("metric", "quantity"),
                numeric=name not in ID_COLUMNS,
                optional=base in STAT_COLUMNS and base not in lead,
            )
        )
    print_table(out, columns, rows, caption="\n".join(caption_lines(records)))
