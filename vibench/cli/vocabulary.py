"""The option vocabulary of the command line: one meaning per name, written down once.

Every option name that more than one command takes, and every short letter, is here with its one
meaning and the words its value is shown with; docs/terminal.md holds :func:`markdown` of it, and
``tests/test_vocabulary.py`` reads every command's options and fails on a name outside it, a
second meaning (another metavar, another long name behind a letter), or an old spelling that is
not listed under :data:`DEPRECATED`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Term:
    """One option name: what it means, and the words (metavars) its value is shown with
    (``flag`` for an option without a value)."""

    meaning: str
    values: tuple[str, ...]


#: Names more than one command takes.
TERMS: dict[str, Term] = {
    "--any-preset": Term(
        "with --paper: runs not trained the paper's way too, each such cell marked", ("flag",)
    ),
    "--address": Term("the Ray cluster to run on (with `--executor ray`)", ("ADDRESS",)),
    "--align": Term("alignment of estimate to reference: none, origin, se3, sim3, scale, posyaw", ("MODE",)),
    "--baseline": Term("the method the others are compared with, over seeds", ("NAME",)),
    "--corrupt": Term(
        "an image corruption, NAME[:SEVERITY] (predict applies it; plot gates shows it)", ("NAME[:SEVERITY]",)
    ),
    "--data-root": Term(
        "the dataset's folder, over datasets.yaml's root (data fetch: also `--root`)", ("DIR",)
    ),
    "--dataset": Term("a dataset of datasets.yaml", ("NAME",)),
    "--datasets": Term("an extra datasets.yaml merged over the shipped one ($VIBENCH_DATASETS)", ("FILE",)),
    "--device": Term("auto, cpu or cuda", ("DEVICE",)),
    "--dpi": Term("resolution of PNG figures", ("NUMBER",)),
    "--dry-run": Term("say what would be done, do nothing", ("flag",)),
    "--duplicates": Term("duplicate timestamps: keep (as evo), first, error", ("POLICY",)),
    "--executor": Term("where jobs run: local processes or ray", ("EXECUTOR",)),
    "--format": Term(
        "the output's format (table, json, markdown, latex, csv: what the command offers)", ("FORMAT",)
    ),
    "--gt": Term("ground truth: a file, or a folder matched by sequence name", ("PATH",)),
    "--jobs": Term("jobs at once (runs, trials); each gets cores // jobs threads", ("N",)),
    "--log": Term(
        "where training also logs its epochs: tensorboard, csv (metrics.csv, always written); "
        "repeatable, or comma-separated",
        ("LOGGER[,LOGGER...]",),
    ),
    "--max-diff": Term("association window in seconds (evo: 0.01)", ("SECONDS",)),
    "--method": Term("a method of `vibench methods`", ("NAME",)),
    "--metric": Term("a metric of `vibench metrics`", ("NAME",)),
    "--only": Term(
        "a selection: FIELD=VALUE[,VALUE...][,FIELD=VALUE...], repeatable (any value, all fields)", ("ONLY",)
    ),
    "--out": Term(
        "where the command writes: a file (eval, table, report, plot) or a folder (runs, studies, data)",
        ("FILE", "PATH"),
    ),
    "--paper": Term("the paper's tables in its layout, measured beside published", ("flag",)),
    "--plane": Term("the plane of a trajectory figure: xy, xz, yz (or 3d)", ("PLANE",)),
    "--preset": Term("a training preset: quick or paper", ("PRESET",)),
    "--quantity": Term("one quantity of the metric (translation, rotation, ...)", ("QUANTITY",)),
    "--quiet": Term("no progress output", ("flag",)),
    "--seed": Term("the seed of what the command makes (a training run; a synthetic scene)", ("N",)),
    "--sequence": Term("some of a dataset's sequences: repeatable, or comma-separated", ("NAME[,NAME...]",)),
    "--set": Term("a method or engine option, KEY=VALUE (repeatable)", ("KEY=VALUE",)),
    "--split": Term("a split of datasets.yaml (the training/test partition)", ("NAME",)),
    "--stat": Term(
        "a statistic: rmse, mean, median, std, min, max (default: the metric's primary)", ("STAT",)
    ),
    "--storage": Term("the Optuna storage URL of a study", ("URL",)),
    "--style": Term("figure style: default or paper (one LaTeX column)", ("STYLE",)),
    "--sync": Term("association: nearest or interpolate", ("MODE",)),
    "--task": Term("apr or rpr", ("TASK",)),
    "--timeout": Term(
        "give up after this long (data fetch: a stalled transfer; tune: the study)", ("SECONDS", "DURATION")
    ),
}

#: Short letters: the long names each stands for. Two letters stand for two names, never in one
#: command: ``-m`` (commands that train take a method, commands that score a metric) and ``-s``
#: (data commands' sequences; ``eval``'s scale correction, as evo's ``-s``).
SHORT: dict[str, tuple[str, ...]] = {
    "-a": ("-a",),  # eval: evo's -a (SE(3) alignment); it has no long name, --align takes a MODE
    "-d": ("--dataset",),
    "-f": ("--format",),
    "-h": ("--help",),
    "-j": ("--jobs",),
    "-m": ("--method", "--metric"),
    "-o": ("--out",),
    "-q": ("--quiet",),
    "-s": ("--sequence", "--correct-scale"),
    "-v": ("--verbose",),
}

#: Old spellings that still work for one release, each printing one deprecation line.
DEPRECATED: dict[str, str] = {
    "--json": "--format json",
    "--sequences": "-s/--sequence (data fetch)",
    "--split": "--part (predict's part of the run's split: test, val, train)",
    "--preset": "--motion (data synth's motion of the camera)",
}


def markdown() -> str:
    """The vocabulary as the Markdown tables of docs/terminal.md."""
    lines = ["| option | value | meaning |", "|---|---|---|"]
    for name, term in sorted(TERMS.items()):
        value = "" if term.values == ("flag",) else " / ".join(f"`{v}`" for v in term.values)
        lines.append(f"| `{name}` | {value} | {term.meaning} |")
    lines += ["", "| letter | stands for |", "|---|---|"]
    for letter, names in sorted(SHORT.items()):
        lines.append(f"| `{letter}` | {', '.join(f'`{n}`' for n in names)} |")
    lines += ["", "| old spelling (one more release) | now |", "|---|---|"]
    for old, new in sorted(DEPRECATED.items()):
        lines.append(f"| `{old}` | {new} |")
    return "\n".join(lines) + "\n"
