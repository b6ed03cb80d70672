"""The synthetic counterparts of the paper's MMTM placement table, cross-validated ATE table and
gate analysis, as Markdown, from a bench folder of `experiments/synthetic-paper.yaml`:

    vibench bench experiments/synthetic-paper.yaml --out runs/bench/synthetic-paper
    python benchmarks/paper_counterparts.py runs/bench/synthetic-paper

Cells: mean ± std over seeds of each seed's mean over the test sequences (the per-seed inference
of `vibench table`); the gate counts as `vibench report --paper` counts them. On real data,
`vibench report DIR --paper` lays the same runs into the paper's own tables.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from vibench.plot.gate_counts import gate_counts_markdown
from vibench.plot.inputs import find_runs
from vibench.results import collect_records

#: the MMTM table's columns: (header, metric, quantity, scored)
MODULE_COLUMNS = [
    ("e_med,p [m]", "med", "position", "trajectory"),
    ("e_ATE [m]", "ate", "translation", "trajectory"),
    ("e_ATLE [m]", "atle", "translation", "trajectory"),
    ("e_med,q [deg]", "med", "orientation", "trajectory"),
    ("Δe_med,p [m]", "rel", "position", "relative head"),
    ("e_ATE rel. head [m]", "ate", "translation", "relative head"),
    ("e_ATLE rel. head [m]", "atle", "translation", "relative head"),
    ("Δe_med,q [deg]", "rel", "orientation", "relative head"),
]
PLACEMENTS = ["F--", "-F-", "--F", "FF-", "F-F", "-FF", "FFF"]


def _value(rec: dict) -> float:
    return float(rec[rec.get("primary_stat") or "median"])


def _cell(recs: list[dict]) -> str:
    by_seed: dict = {}
    for r in recs:
        by_seed.setdefault(r.get("seed"), []).append(_value(r))
    means = [statistics.fmean(v) for v in by_seed.values()]
    if not means:
        return "-"
    if len(means) == 1:
        return f"{means[0]:.3f}"
    return f"{statistics.fmean(means):.3f} ± {statistics.stdev(means):.3f}"


def _rows(records: list[dict], name: str, task: str, **match: object) -> list[dict]:
    return [
        r
        for r in records
        if r.get("method") == name
        and r.get("task") == task
        and not r.get("corruption")
        and all((r.get("config_values") or {}).get(k) == v for k, v in match.items())
    ]


def modules_table(records: list[dict]) -> str:
    lines = [
        "| MMTM | " + " | ".join(h for h, *_ in MODULE_COLUMNS) + " |",
        "|---|" + "---:|" * len(MODULE_COLUMNS),
    ]
    groups = [(f"({' '.join(p)})", _rows(records, "mmtm", "apr", modules=p)) for p in PLACEMENTS]
    groups.append(("PoseNet (no fusion)", _rows(records, "posenet", "apr")))
    for label, recs in groups:
        cells = [
            _cell([r for r in recs if (r["metric"], r["quantity"], r.get("scored")) == (m, q, s)])
            for _, m, q, s in MODULE_COLUMNS
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def cv_table(records: list[dict]) -> str:
    rpr = [r for r in records if r.get("task") == "rpr" and not r.get("corruption") and r["metric"] == "ate"]
    seqs = sorted({r["sequence"] for r in rpr})
    methods = list(dict.fromkeys(r["method"] for r in rpr))
    lines = ["| method | " + " | ".join(seqs) + " | mean |", "|---|" + "---:|" * (len(seqs) + 1)]
    for m in methods:
        mine = [r for r in rpr if r["method"] == m and r.get("split") in ("default", "default-swapped")]
        cells = [_cell([r for r in mine if r["sequence"] == s]) for s in seqs]
        lines.append(f"| {m} | " + " | ".join(cells) + f" | {_cell(mine)} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bench", type=Path, help="a bench folder of experiments/synthetic-paper.yaml")
    args = parser.parse_args()
    records = collect_records([args.bench])
    print("### MMTM placements (apr)\n")
    print(modules_table(records))
    print("### ATE [m] of every sequence, two folds (rpr)\n")
    print(cv_table(records))
    mmtm = [r for r in find_runs(args.bench) if r.method == "mmtm"]
    print("### MMTM's third-module gates above 0.5 per test frame\n")
    print(gate_counts_markdown(mmtm))


if __name__ == "__main__":
    main()
