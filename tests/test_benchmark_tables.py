"""The reproduction tables in benchmarks/README.md are the ones the committed records give:
``python benchmarks/reproduce_paper.py --readme`` regenerates them, and a stale or hand-edited
table fails here."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _reproduce_paper():
    spec = importlib.util.spec_from_file_location(
        "reproduce_paper", ROOT / "benchmarks" / "reproduce_paper.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_tables_are_generated_from_the_committed_records() -> None:
    rp = _reproduce_paper()
    assert (rp.RECORDS / "provenance.json").exists()
    readme = rp.README.read_text(encoding="utf-8")
    assert readme.count(rp.BEGIN) == 1 and readme.count(rp.END) == 1
    generated = rp.readme_tables(rp.RECORDS)
    start = readme.index(rp.BEGIN)
    shown = readme[start : readme.index(rp.END) + len(rp.END) + 1]
    assert shown == generated, (
        "benchmarks/README.md's reproduction tables differ from the "
        "records; run python benchmarks/reproduce_paper.py --readme"
    )


def test_a_hand_edited_number_is_caught(tmp_path: Path) -> None:
    rp = _reproduce_paper()
    readme = rp.README.read_text(encoding="utf-8")
    start, end = readme.index(rp.BEGIN), readme.index(rp.END)
    row = next(line for line in readme[start:end].splitlines() if line.startswith("| posenet |"))
    edited = tmp_path / "README.md"
    edited.write_text(readme.replace(row, row.replace("±", "+-", 1)), encoding="utf-8")
    assert rp.stale(edited) and not rp.stale(rp.README)
