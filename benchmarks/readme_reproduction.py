"""The reproduction's blocks of benchmarks/README.md (records: ``benchmarks/results/synthetic``):
its tables -- per task, metric and baseline, the "average over sequences" column of ``vibench
table --ci 95 --baseline B`` in one compact table -- and the key numbers its prose draws on."""

from __future__ import annotations

from typing import Any

from readme_blocks import Context, gains_sentence

#: The README's tables: (title, task, metric, statistic, {quantity: baselines compared with}).
README_TABLES = (
    (
        "apr: e_med,p [m] and e_med,q [deg] against PoseNet",
        "apr",
        "med",
        "median",
        {"position": ("posenet",), "orientation": ("posenet",)},
    ),
    (
        "apr: Δe_med,p [m] and Δe_med,q [deg] against PoseNet (the fusion methods' own relative heads)",
        "apr",
        "rel",
        "median",
        {"position": ("posenet",), "orientation": ("posenet",)},
    ),
    (
        "rpr: Δe_med,p [m] and Δe_med,q [deg] against IMUNet",
        "rpr",
        "rel",
        "median",
        {"position": ("imunet",), "orientation": ("imunet",)},
    ),
    (
        "rpr: the same against the references (FlowNet on Δp, gyroscope integration on Δq)",
        "rpr",
        "rel",
        "median",
        {"position": ("flownet",), "orientation": ("gyro-integration",)},
    ),
    (
        "rpr: ATE [m] (RMSE, SE(3)-aligned) against IMUNet and constant velocity",
        "rpr",
        "ate",
        "rmse",
        {"translation": ("imunet", "constant-velocity")},
    ),
)
#: What a row's label must say beside the method's name.
NOTES = {"bnn": "bnn (poses = ssf-bilstm's, by construction)"}


def _label(table: Any, method: str) -> str:
    """The row's label as ``vibench table`` marks it (†, ‡), with the note it must carry."""
    from vibench.results.comparison import method_name
    from vibench.results.formats import method_label

    label, name = method_label(table, method), method_name(method)
    return label.replace(name, NOTES[name], 1) if name in NOTES else label


def pivoted(
    records: list[dict[str, Any]], task: str, metric: str, stat: str, quantities: tuple[str, ...]
) -> Any:
    """The table of one of :data:`README_TABLES`: ``task``'s records of ``quantities``, with the
    average over sequences and 95 % t-intervals."""
    from vibench.results.table import pivot

    recs = [r for r in records if r.get("task") == task and r.get("quantity") in quantities]
    return pivot(recs, metric=metric, stat=stat, ci=95.0, average=True)


def readme_table(
    records: list[dict[str, Any]], task: str, metric: str, stat: str, baselines: dict[str, tuple[str, ...]]
) -> str:
    """One README table: per method, the average over test sequences (mean ± std over seeds
    [95% t-interval]) of each quantity, its gain over each baseline (Holm over the rows) and
    the seeds a gain that is not significant would need."""
    from vibench.results import comparison, formats

    table = pivoted(records, task, metric, stat, tuple(baselines))
    avg = table.average
    comps = {
        (q, b): comparison.compare(table, b, level=95.0) for q, bases in baselines.items() for b in bases
    }
    best, worst = formats.table_marks(table, 4)
    header = ["method", "seeds"]
    for q, bases in baselines.items():
        header.append(f"{q}: mean ± std [95% CI]")
        for b in bases:
            header += [f"vs {b}", "seeds needed"]
    lines = ["| " + " | ".join(header) + " |", "|:---|" + "|".join(["---:"] * (len(header) - 1)) + "|"]
    for m in sorted(table.method_labels):
        seeds = max((table.cell(m, avg, q).n for q in baselines), default=0)
        cells = [formats.md_escape(_label(table, m)), str(seeds)]
        for q, bases in baselines.items():
            text = formats.cell_text(table.cell(m, avg, q), table.aggregate, 4, table.ci)
            key = (m, avg, q)
            cells.append(f"**{text}**" if key in best else f"_{text}_" if key in worst else text)
            for b in bases:
                comp = comps[(q, b)]
                if m == comp.baseline:
                    cells += ["1 (baseline)", ""]
                    continue
                r = comp.results[(m, q)]
                cells += [comparison.gain_text(r, 2), comparison.needed_text(r)]
        lines.append("| " + " | ".join(cells) + " |")
    note = formats.undefined_note(table)  # why a row has no number (e.g. zero motion's ATE)
    return "\n".join(lines) + "\n" + (f"\n{formats.md_escape(note)}\n" if note else "")


def tables(ctx: Context) -> str:
    """The reproduction tables' block (between its markers): where the numbers come from, then
    every table of :data:`README_TABLES`."""
    from readme_records import code_text

    prov = ctx.provenance
    parts = [
        f"From {prov['runs']} runs' records in `{ctx.shown_dir}/` (experiment "
        f"`{prov['experiment']}`, code {', '.join(map(code_text, prov['code_commits']))}). "
        "Every number is on the test split; each row's mean ± std is over its seeds of the "
        'mean over the two test sequences, with its 95 % t-interval; "vs B" is the gain '
        "over B (> 1: better) with its 95 % t-interval, paired where the method started from "
        "B's runs of the same seeds, else Welch; n.s.: not significant after Holm's "
        "correction over the rows of that column; seeds needed: per method, to detect the "
        "observed gain with 80 % power at its per-seed spread.",
        "",
    ]
    for title, task, metric, stat, baselines in README_TABLES:
        parts += [f"### {title}", "", readme_table(ctx.records, task, metric, stat, baselines)]
    return "\n".join(parts)


# ----------------------------------------------------------------------------- key numbers

#: the key numbers: (title, task, metric, stat, quantity, baseline, methods or None for all)
KEY_GAINS = (
    ("apr e_med,p", "apr", "med", "median", "position", "mean-pose", ("posenet",)),
    ("apr e_med,q", "apr", "med", "median", "orientation", "mean-pose", ("posenet",)),
    ("rpr Δe_med,p", "rpr", "rel", "median", "position", "zero-motion", ("imunet", "flownet")),
    ("rpr Δe_med,p", "rpr", "rel", "median", "position", "constant-velocity", ("imunet", "flownet")),
    ("apr e_med,p", "apr", "med", "median", "position", "posenet", None),
    ("apr e_med,q", "apr", "med", "median", "orientation", "posenet", None),
    ("apr Δe_med,p (relative heads)", "apr", "rel", "median", "position", "posenet", None),
    ("apr Δe_med,q (relative heads)", "apr", "rel", "median", "orientation", "posenet", None),
    ("rpr Δe_med,p", "rpr", "rel", "median", "position", "imunet", None),
    ("rpr Δe_med,q", "rpr", "rel", "median", "orientation", "imunet", None),
    ("rpr Δe_med,p", "rpr", "rel", "median", "position", "flownet", None),
    ("rpr Δe_med,q", "rpr", "rel", "median", "orientation", "gyro-integration", None),
    ("rpr ATE", "rpr", "ate", "rmse", "translation", "imunet", None),
    ("rpr ATE", "rpr", "ate", "rmse", "translation", "constant-velocity", None),
)  # fmt: skip


def key_numbers(ctx: Context) -> str:
    """The reproduction's key numbers' block: each comparison the prose quotes, with the raw
    and Holm p of every row (on the same tables as the reproduction tables)."""
    from vibench.results import comparison

    quantities = {(task, metric): tuple(b) for _, task, metric, _, b in README_TABLES}
    lines = [
        f"Key numbers of the tables above, generated from the same records (`{ctx.shown_dir}/`): "
        "each method's gain over the baseline named, 95 % t-interval, the t-test's p and its "
        "Holm-adjusted p over the rows of that comparison, the seeds (paired) or seed pairs "
        "where it is better, and for a gain that is not significant the seeds that would "
        "detect it.",
        "",
    ]
    for title, task, metric, stat, quantity, baseline, methods in KEY_GAINS:
        key = ("pivot", task, metric, stat)
        if key not in ctx.cache:
            ctx.cache[key] = pivoted(ctx.records, task, metric, stat, quantities[(task, metric)])
        comp = comparison.compare(ctx.cache[key], baseline, level=95.0)
        lines.append(f"- {gains_sentence(title, comp, quantity, methods)}")
    return "\n".join(lines) + "\n"
