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


def _fake_run(bench: Path, data: Path, key: str, commit: str, init: str | None = None) -> Path:
    import json

    run = bench / key
    run.mkdir(parents=True)
    options = {"init_visual": str(bench / init)} if init else {}
    config = {
        "method": key.split("/")[-2],
        "data_root": str(data),
        "seed": 0,
        "options": options,
        "git_commit": commit,
        "code": {
            "vibench": {
                "version": "0.1.0",
                "commit": commit.removesuffix("-dirty"),
                "dirty": commit.endswith("-dirty"),
            }
        },
    }
    (run / "config.json").write_text(json.dumps(config))
    rec = {
        "estimate": str(run / "predictions" / "test_0.tum"),
        "reference": str(data / "test_0" / "mav0" / "state_groundtruth_estimate0" / "data.csv"),
        "metric": "ate",
        "quantity": "translation",
        "rmse": 0.5,
    }
    (run / "results.json").write_text(json.dumps({"run": str(run), "records": [rec]}))
    return run


def test_saved_records_hold_relative_paths_and_say_clean_or_dirty(tmp_path: Path) -> None:
    import json

    import pytest

    rp = _reproduce_paper()
    bench, data, dest = tmp_path / "machine" / "bench", tmp_path / "machine" / "data", tmp_path / "records"
    clean = "a" * 40
    _fake_run(bench, data, "posenet-1/synthetic/default/apr/posenet/seed-0", clean)
    fusion = "mmtm-2/synthetic/default/apr/mmtm/seed-0"
    _fake_run(bench, data, fusion, clean, init="posenet-1/synthetic/default/apr/posenet/seed-0")
    assert rp.save_records(bench, dest) == 2
    prov = json.loads((dest / "provenance.json").read_text())
    assert prov["clean"] is True and prov["code"] == [{"commit": clean, "dirty": False}]
    for path in dest.rglob("*.json"):
        assert str(tmp_path) not in path.read_text(), path  # no machine's absolute path
    saved = json.loads((dest / fusion / "results.json").read_text())
    assert saved["run"] == fusion
    assert saved["records"][0]["estimate"] == f"{fusion}/predictions/test_0.tum"
    assert saved["records"][0]["reference"] == "test_0/mav0/state_groundtruth_estimate0/data.csv"
    cfg = json.loads((dest / fusion / "config.json").read_text())
    assert cfg["options"]["init_visual"] == "posenet-1/synthetic/default/apr/posenet/seed-0"
    assert cfg["data_root"] == "."
    # a run of code with uncommitted changes: refused, or kept and said to be dirty
    _fake_run(bench, data, "ssf-3/synthetic/default/apr/ssf/seed-0", "b" * 40 + "-dirty")
    with pytest.raises(rp.DirtyRecords, match="uncommitted changes"):
        rp.save_records(bench, dest)
    rp.save_records(bench, dest, allow_dirty=True)
    prov = json.loads((dest / "provenance.json").read_text())
    assert prov["clean"] is False and {"commit": "b" * 40, "dirty": True} in prov["code"]
    assert "with uncommitted changes (dirty)" in rp._code_text(prov["code_commits"][-1])
