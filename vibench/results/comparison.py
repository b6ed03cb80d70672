"""Every method of a table against one baseline, over seeds: gains, intervals, Holm, seeds needed.

:func:`compare` reduces each method (and the baseline) to one number per seed, the mean over the
table's sequences of that seed's values, and compares those numbers
(:mod:`vibench.results.stats`): a paired t-test when the method's runs started from the
baseline's runs of the same seeds (a fusion method and its baselines), else Welch's t-test. The
rows of one quantity are one family: significance is decided after Holm's correction over them.
A row that is not significant says how many seeds would detect its gain with 80 % power.

The renderers give Markdown, LaTeX and CSV; the caption says all of this in words.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from vibench.errors import VibenchError
from vibench.results.formats import (
    latex_escape,
    md_escape,
    md_row,
    metric_header,
    number_text,
)
from vibench.results.records import MISSING, NotInResultsError
from vibench.results.table import Cell, Table

NOT_SIGNIFICANT = "n.s."
#: the power a row's "seeds needed" is computed for
POWER = 0.8


@dataclass(frozen=True)
class Comparison:
    """Every method of a table against one baseline, per quantity (:func:`compare`)."""

    table: Table
    baseline: str
    methods: tuple[str, ...]
    results: dict[tuple[str, str], Any]  # (method, quantity) -> vibench.results.stats.Gain
    higher_is_better: bool
    level: float
    #: the gain "seeds needed" is computed for; None: each row's observed gain
    min_gain: float | None = None
    #: whether the tables show the raw and Holm-adjusted t p-values
    p_values: bool = False


def find_method(table: Table, name: str) -> str:
    """The method label ``name`` is: itself, or the one configuration of that method."""
    labels = table.method_labels
    if name in labels:
        return name
    matches = [x for x in labels if x.startswith(f"{name} (") or x.startswith(f"{name} [")]
    if len(matches) == 1:
        return matches[0]
    if len(matches) > 1:
        raise VibenchError(
            f"baseline {name}: the records hold several configurations of it ("
            + "; ".join(f"'{m}'" for m in matches)
            + "); give one of these labels"
        )
    raise NotInResultsError("method", name, labels, "records", "methods")


def method_name(label: str) -> str:
    """The method a label of the method axis names (``posenet (lr=0.001) [blur:3]`` -> posenet,
    ``mmtm@F--`` -> mmtm)."""
    return label.split(" (")[0].split(" [")[0].split("@")[0]


def per_seed(cells: list[Cell]) -> dict[Any, float] | None:
    """A method's number per seed: the mean over ``cells`` (one per sequence) of each seed's
    value, for the seeds every cell has. A cell of one run without a seed counts as seed None;
    None when seeds are unknown in a cell of several runs."""
    seeds = []
    for cell in cells:
        by = cell.by_seed()
        if by is None:
            if cell.n != 1:
                return None
            by = {None: cell.values[0]}
        seeds.append(by)
    common = set.intersection(*(set(s) for s in seeds)) if seeds else set()
    return {k: sum(s[k] for s in seeds) / len(seeds) for k in sorted(common, key=str)}


def paired(table: Table, method: str, baseline: str) -> bool:
    """Whether one of the two started from the other's runs (its seeds pair with theirs)."""
    return method_name(baseline) in table.starts.get(method, frozenset()) or method_name(
        method
    ) in table.starts.get(baseline, frozenset())


def compare_one(
    table: Table,
    method: str,
    baseline: str,
    quantity: str,
    *,
    higher_is_better: bool = False,
    level: float = 95.0,
) -> Any:
    """One method against the baseline on one quantity (a :class:`~vibench.results.stats.Gain`)
    over the sequences both have, before any correction."""
    from vibench.results import stats

    places = [
        o
        for o in table.other_labels
        if table.method_cell(method, o, quantity).n and table.method_cell(baseline, o, quantity).n
    ]
    m = per_seed([table.method_cell(method, o, quantity) for o in places]) or {}
    b = per_seed([table.method_cell(baseline, o, quantity) for o in places]) or {}
    if paired(table, method, baseline):
        common = sorted(set(m) & set(b), key=str)
        return stats.paired_gain(
            [m[s] for s in common], [b[s] for s in common], higher_is_better=higher_is_better, level=level
        )
    return stats.unpaired_gain(
        list(m.values()), list(b.values()), higher_is_better=higher_is_better, level=level
    )


def compare(
    table: Table,
    baseline: str,
    higher_is_better: bool = False,
    level: float | None = None,
    *,
    min_gain: float | None = None,
    p_values: bool = False,
) -> Comparison:
    """Each method against ``baseline`` per quantity: the gain (> 1: better) and its t-interval,
    significance after Holm's correction over the methods of each quantity, the exact p, and for
    rows that are not significant the seeds needed (for ``min_gain``, else the observed gain).
    The average column/row of the table is not a sequence."""
    from vibench.results import stats

    level = stats.check_level(95.0 if level is None else level)
    if min_gain is not None and not (math.isfinite(min_gain) and min_gain > 0 and min_gain != 1):
        raise VibenchError(f"min gain must be a ratio above 0 other than 1, not {min_gain:g}")
    base = find_method(table, baseline)
    methods = tuple(m for m in table.method_labels if m != base)
    results: dict[tuple[str, str], Any] = {}
    for q in table.quantities:
        column = {
            (m, q): compare_one(table, m, base, q, higher_is_better=higher_is_better, level=level)
            for m in methods
        }
        for key, result in stats.adjust(column).items():
            results[key] = stats.with_seeds_needed(result, min_gain, POWER)
    return Comparison(table, base, methods, results, higher_is_better, level, min_gain, p_values)


# --------------------------------------------------------------------------------------------
# text


#: the most decimals a significant gain is printed with so that its interval visibly excludes 1
_GAIN_EXTRA_DECIMALS = 6


def gain_decimals(low: float, high: float, decimals: int) -> int:
    """``decimals``, or more where the interval [low, high] excludes 1 but would print touching
    it ("1.00x [1.00, 1.01]" reads as no change): the fewest decimals at which the printed bound
    nearer 1 is no longer 1 (at most ``decimals`` + 6)."""
    if not (math.isfinite(low) and math.isfinite(high)) or low <= 1.0 <= high:
        return decimals
    near = low if low > 1.0 else high
    for d in range(decimals, decimals + _GAIN_EXTRA_DECIMALS + 1):
        if float(f"{near:.{d}f}") != 1.0:
            return d
    return decimals + _GAIN_EXTRA_DECIMALS


def gain_text(result: Any, decimals: int) -> str:
    """``1.07x [1.05, 1.09]``, with `` n.s.`` where not significant; ``-`` without seeds."""
    if not result.seeds or not result.baseline_seeds or not math.isfinite(result.gain):
        return MISSING
    if not math.isfinite(result.low):
        return f"{result.gain:.{decimals}f}x {NOT_SIGNIFICANT}"
    d = gain_decimals(result.low, result.high, decimals) if result.significant else decimals
    text = f"{result.gain:.{d}f}x [{result.low:.{d}f}, {result.high:.{d}f}]"
    return text if result.significant else f"{text} {NOT_SIGNIFICANT}"


def p_text(p: float) -> str:
    if not math.isfinite(p):
        return MISSING
    return "<0.001" if p < 0.001 else f"{p:.3f}" if p < 0.1 else f"{p:.2f}"


def seeds_text(result: Any) -> str:
    if result.design == "paired":
        return f"{result.seeds} paired"
    return f"{result.seeds} vs {result.baseline_seeds}"


def needed_text(result: Any) -> str:
    """Seeds needed for a row that is not significant; blank for a significant one."""
    from vibench.results.stats import MAX_SEEDS

    if result.significant:
        return ""
    if result.needed is None:
        return MISSING
    return f">{MAX_SEEDS}" if result.needed > MAX_SEEDS else str(result.needed)


def comparison_headers(comp: Comparison) -> list[str]:
    heads = [f"gain vs {comp.baseline}", "p exact", "wins", "seeds", "seeds needed"]
    return heads + (["p (t)", "p (Holm)"] if comp.p_values else [])


def comparison_cells(comp: Comparison, method: str, quantity: str, decimals: int = 2) -> list[str]:
    """The texts of one method and quantity, in the order of the table's sub-columns."""
    r = comp.results[(method, quantity)]
    if not r.seeds or not r.baseline_seeds:
        return [MISSING] * len(comparison_headers(comp))
    cells = [gain_text(r, decimals), p_text(r.p_exact), f"{r.wins}/{r.trials}", seeds_text(r), needed_text(r)]
    return cells + ([p_text(r.p), p_text(r.p_adjusted)] if comp.p_values else [])


def comparison_caption(comp: Comparison) -> str:
    t = comp.table
    what = metric_header(t) if len(t.quantities) == 1 else t.metric.upper()
    stats_used = "/".join(dict.fromkeys(t.stats.values()))
    ratio = f"method / {comp.baseline}" if comp.higher_is_better else f"{comp.baseline} / method"
    over = t.cols if t.method_axis == "rows" else t.rows
    level = number_text(comp.level)
    alpha = number_text(round(100.0 - comp.level, 6))
    designs = {r.design for r in comp.results.values() if r.seeds}
    how = []
    if "paired" in designs:
        how.append(
            "paired t-test (n - 1 degrees of freedom) where the method's runs started from "
            f"{comp.baseline}'s runs of the same seeds ('paired')"
        )
    if "welch" in designs:
        how.append("Welch's t-test where the runs are independent ('n vs m' seeds)")
    target = f"a gain of {number_text(comp.min_gain)}x" if comp.min_gain is not None else "its observed gain"
    return (
        f"Comparison with {comp.baseline} on {what} ({stats_used}) over seeds, the unit of "
        f"replication: each seed's value is the mean over the {over}s; gain = {ratio} "
        f"(> 1 is better), the geometric mean over seeds, with its {level}% t-interval, by a "
        + " and a ".join(how or ["t-test"])
        + f". {NOT_SIGNIFICANT}: not significant at {alpha}% after Holm's correction over the "
        f"{len(comp.methods)} rows of each column (the interval is the row's own, uncorrected). "
        "p exact: the exact sign-flip (paired) or permutation (independent) p-value, which needs "
        "no normality but cannot be below 2/2^n (0.25 at 3 paired seeds, 0.0625 at 5), so it is a "
        "check beside the t-test, not the rule. wins: seeds (paired) or seed pairs where the "
        f"method is better. seeds needed: per method, to detect {target} with "
        f"{round(POWER * 100)}% power at the row's per-seed spread, two-sided at the level "
        f"Holm's correction holds the row to ({alpha}% / (rows - the row's rank by p)), the "
        "level of its verdict."
    )


def comparison_markdown(comp: Comparison, decimals: int = 2) -> str:
    qs = comp.table.quantities
    header = ["method"]
    for q in qs:
        prefix = "" if len(qs) == 1 else f"{q} "
        header += [f"{prefix}{h}" for h in comparison_headers(comp)]
    lines = [
        md_escape(comparison_caption(comp)),
        "",
        md_row(header),
        "|" + "|".join([":---"] + ["---:"] * (len(header) - 1)) + "|",
    ]
    for m in comp.methods:
        cells = [md_escape(m)]
        for q in qs:
            cells += [md_escape(c) for c in comparison_cells(comp, m, q, decimals)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def comparison_latex(comp: Comparison, decimals: int = 2) -> str:
    qs = comp.table.quantities
    width = len(comparison_headers(comp))
    n = width * len(qs)
    lines = [
        r"\begin{table}[t]",
        r"\centering",
        r"\caption{" + latex_escape(comparison_caption(comp)) + "}",
        rf"\begin{{tabular}}{{l{'r' * n}}}",
        r"\toprule",
    ]
    if len(qs) > 1:
        lines.append(
            " & " + " & ".join(rf"\multicolumn{{{width}}}{{c}}{{{latex_escape(q)}}}" for q in qs) + r" \\"
        )
    sub = comparison_headers(comp) * len(qs)
    lines += [" & ".join(["method", *map(latex_escape, sub)]) + r" \\", r"\midrule"]
    for m in comp.methods:
        cells = [latex_escape(m)]
        for q in qs:
            cells += [latex_escape(c) for c in comparison_cells(comp, m, q, decimals)]
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


#: the CSV's fields per quantity: (column suffix, attribute of the result)
CSV_FIELDS = (
    ("gain", "gain"),
    ("low", "low"),
    ("high", "high"),
    ("p", "p"),
    ("p_holm", "p_adjusted"),
    ("p_exact", "p_exact"),
    ("design", "design"),
    ("seeds", "seeds"),
    ("baseline_seeds", "baseline_seeds"),
    ("wins", "wins"),
    ("trials", "trials"),
    ("seeds_needed", "needed"),
    ("significant", "significant"),
)


def comparison_csv(comp: Comparison) -> str:
    import pandas as pd

    data: dict[str, Any] = {}
    for q in comp.table.quantities:
        for name, attr in CSV_FIELDS:
            data[f"{q}/{name}"] = [getattr(comp.results[(m, q)], attr) for m in comp.methods]
        # a count: an integer column with empty cells where unknown, never "5.0"
        data[f"{q}/seeds_needed"] = pd.array(data[f"{q}/seeds_needed"], dtype="Int64")
    frame = pd.DataFrame(data, index=pd.Index(list(comp.methods), name="method"))
    return str(frame.to_csv(lineterminator="\n"))


def render_comparison(comp: Comparison, fmt: str = "markdown", decimals: int = 2) -> str:
    if fmt == "csv":
        return comparison_csv(comp)
    if fmt == "latex":
        return comparison_latex(comp, decimals)
    return comparison_markdown(comp, decimals)


# --------------------------------------------------------------------------------------------
# how many seeds a finished grid would need


@dataclass(frozen=True)
class SeedAdvice:
    """One method against a run it started from, on one quantity, with the seeds it needs."""

    task: str
    metric: str
    method: str
    baseline: str
    quantity: str
    result: Any  # vibench.results.stats.Gain


#: the metric (and statistic) each task's methods are compared on first, as in the paper's tables
MAIN_METRIC = {"apr": ("med", "median"), "rpr": ("rel", "median")}


def seed_advice(
    records: list[dict[str, Any]], min_gain: float | None = None, level: float = 95.0
) -> list[SeedAdvice]:
    """For each task's main metric (:data:`MAIN_METRIC`) on the clean test split, every method
    against each method its runs started from (a fusion method against its baselines), per
    quantity: the comparison of :func:`compare` with its seeds needed. Tasks or metrics the
    records lack are skipped."""
    from vibench.results.table import pivot

    out: list[SeedAdvice] = []
    for task, (metric, stat) in MAIN_METRIC.items():
        recs = [
            r
            for r in records
            if r.get("task") == task and r.get("metric") == metric and not r.get("corruption")
        ]  # the clean test split: what the runs were for
        if not recs:
            continue
        table = pivot(recs, metric=metric, stat=stat, average=True)
        bases = sorted(
            {b for m in table.method_labels for b in table.starts.get(m, ())}
            & set(map(method_name, table.method_labels))
        )
        for base in bases:
            comp = compare(table, base, level=level, min_gain=min_gain)
            for (m, q), result in comp.results.items():
                if method_name(comp.baseline) in table.starts.get(m, ()):
                    out.append(SeedAdvice(task, metric, m, comp.baseline, q, result))
    return out
