"""benchmarks/README.md's accuracy tables are the committed records' own: every generated block
(``benchmarks/readme_specs.py``) is what ``python benchmarks/reproduce_paper.py --readme`` makes
of ``benchmarks/results/<experiment>/``, a block whose records are absent is listed as pending by
name, a hand edit in a block fails here, and a number in a generated section's prose must be one
of the generated numbers about a method its sentence names.

The machinery on records of real (tiny) benches: tests/test_benchmark_records.py."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import readme_blocks as blocks  # noqa: E402
import readme_prose as prose_check  # noqa: E402
import readme_records as records  # noqa: E402
import readme_specs as specs  # noqa: E402
import reproduce_paper  # noqa: E402

README = blocks.README


def _text() -> str:
    return README.read_text(encoding="utf-8")


# ----------------------------------------------------------------------------- the README as committed


def test_every_generated_block_is_what_its_committed_records_give() -> None:
    text = _text()
    assert blocks.regenerated(text, specs.BLOCKS) == text, (
        f"benchmarks/README.md's generated blocks differ from the records "
        f"({', '.join(blocks.stale_blocks(text, specs.BLOCKS))}); "
        "run python benchmarks/reproduce_paper.py --readme"
    )
    assert reproduce_paper.problems() == []


def test_pending_is_exactly_the_blocks_whose_records_are_absent() -> None:
    """Committing records without regenerating (or the other way round) fails here: PENDING,
    the README's pending markers and the records folders on disk (and in git) must agree."""
    absent = {b.name for b in specs.BLOCKS if not b.present()}
    assert set(specs.PENDING) == absent, "readme_specs.PENDING must name exactly the blocks without records"
    assert len(specs.PENDING) == len(set(specs.PENDING))
    text = _text()
    for block in specs.BLOCKS:
        assert blocks.region(text, block)[2] == (block.name in specs.PENDING), block.name
        sec = blocks.section_text(text, block.section)
        assert blocks.begin(block.name, block.records, block.name in specs.PENDING) in sec, block.name
    # every section with accuracy tables has its blocks (the paper's missing experiments three)
    sections = [b.section for b in specs.BLOCKS]
    assert set(sections) == {
        specs.REPRO,
        specs.INERTIAL,
        specs.PHYSICS,
        specs.ABLATION,
        specs.FUSION,
        specs.PAPER,
    }
    assert sections.count(specs.PAPER) == 3
    if shutil.which("git") and (ROOT / ".git").exists():
        for block in specs.BLOCKS:
            if block.present():
                tracked = subprocess.run(
                    [
                        "git",
                        "ls-files",
                        "--error-unmatch",
                        f"benchmarks/results/{block.records}/provenance.json",
                    ],
                    cwd=ROOT,
                    capture_output=True,
                )
                assert tracked.returncode == 0, f"benchmarks/results/{block.records} is not committed"


def _edit_a_number(text: str, start: int, stop: int) -> str:
    """``text`` with the first number of a table row in [start, stop) changed (the first gain of
    a key sentence where the block has no table)."""
    m = re.compile(r"^\|.*?(\d+\.\d+)", re.M).search(text, start, stop)
    m = m or re.compile(r"^- .*?(\d+\.\d+)x", re.M).search(text, start, stop)
    assert m is not None
    old, d = m.group(1), len(m.group(1).partition(".")[2])
    new = f"{float(old) + 10**-d:.{d}f}"
    return text[: m.start(1)] + new + text[m.end(1) :]


def test_a_hand_edit_in_each_generated_block_is_caught(tmp_path: Path) -> None:
    text = _text()
    present = [b for b in specs.BLOCKS if b.present()]
    assert {b.name for b in present} >= {"reproduction tables", "reproduction key numbers"}
    for block in present:
        start, stop, _ = blocks.region(text, block)
        edited = _edit_a_number(text, start, stop)
        assert blocks.stale_blocks(edited, specs.BLOCKS) == [block.name]
        path = tmp_path / "README.md"
        path.write_text(edited, encoding="utf-8")
        assert any(f"block '{block.name}'" in p for p in reproduce_paper.problems(path))


def _reproduction_check() -> tuple[prose_check.Prose, str, set[str]]:
    prose = specs.PROSE[0]
    ctx = blocks.Context("synthetic")
    generated = "".join(blocks.generate(specs.block(n), ctx=ctx) for n in prose.blocks)
    return prose, generated, ctx.names


@pytest.mark.parametrize(
    ("old", "what"),
    [
        ("(1.13x, better on all 5 seeds", "gain"),
        ("its own test p 0.035", "p"),
        ("PoseNet's own seeds spread widely (1.02", "value"),
        ("would take 17 (APR-RPR+PGO)", "seeds"),
    ],
)
def test_an_edited_prose_number_is_caught(old: str, what: str) -> None:
    """Editing "1.13x ... p 0.035" in the reproduction's prose fails the check (the number is
    changed to one that no generated row of the methods its sentence names holds)."""
    prose, generated, names = _reproduction_check()
    text = _text()
    assert (
        text.count(old) == 1 and prose_check.prose_problems(text, prose, specs.BLOCKS, generated, names) == []
    )
    known = prose_check.pool(generated, names)
    number = prose_check.numbers(old)[0]
    d = number.decimals
    for k in range(1, 50):
        new = f"{float(number.text) + k * 10**-d:.{d}f}"
        if not any((number.kind, d, new) in v for v in known.values()):
            break
    edited = text.replace(old, old.replace(number.text, new, 1))
    found = prose_check.prose_problems(edited, prose, specs.BLOCKS, generated, names)
    assert len(found) == 1 and new in found[0], found


def test_quoted_and_given_numbers_are_checked_too() -> None:
    prose, generated, names = _reproduction_check()
    text = _text()
    # a number quoted from bench_bnn.py's section must be there
    edited = text.replace("to 6.5 m² at level 5", "to 7.5 m² at level 5")
    found = prose_check.prose_problems(edited, prose, specs.BLOCKS, generated, names)
    assert any("quoted phrase" in p for p in found) and any("7.5" in p for p in found)
    # a given phrase must be in the prose, and it covers only its own numbers
    given = prose_check.Prose(prose.section, prose.blocks, prose.aliases, ("no such phrase 3",), prose.quotes)
    assert prose_check.prose_problems(text, given, specs.BLOCKS, generated, names) == [
        f"{prose.section}: the given phrase 'no such phrase 3' is not in its prose"
    ]


def test_the_number_reader_tells_gains_intervals_p_values_and_names_apart() -> None:
    got = [
        (n.text, n.kind) for n in prose_check.numbers("MMTM 1.20x [1.08, 1.35] (p 0.035, Holm 0.18), 20-34x")
    ]
    assert got == [
        ("1.20", "gain"),
        ("1.08", "ci"),
        ("1.35", "ci"),
        ("0.035", "p"),
        ("0.18", "p"),
        ("20", "gain"),
        ("34", "gain"),
    ]
    assert prose_check.numbers("V1_01 table_results6 seed-0 synth38 e_med,p") == []
    # a whole value is quoted only as itself; a gain may be rounded to a whole number
    quotable = prose_check.pool("| a | 5.4 | 15.16x |\n", {"a"})["a"]
    assert ("value", 0, "5") not in quotable and ("gain", 0, "15") in quotable
    assert ("value", 1, "5.4") in quotable


# ----------------------------------------------------------------------------- saving records


def _fake_run(bench: Path, data: Path, key: str, commit: str, init: str | None = None) -> Path:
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
    corrupt = {
        **rec,
        "corruption": "blur:3",
        "estimate": str(run / "predictions" / "corrupt-blur-3" / "t.tum"),
    }
    (run / "results.corrupt-blur-3.json").write_text(json.dumps({"run": str(run), "records": [corrupt]}))
    (run / "metrics.csv").write_text("epoch,val_loss\n1,0.5\n")
    return run


def test_saved_records_hold_relative_paths_and_say_clean_or_dirty(tmp_path: Path) -> None:
    bench, data, dest = tmp_path / "machine" / "bench", tmp_path / "machine" / "data", tmp_path / "records"
    (bench).mkdir(parents=True)
    (bench / "bench.json").write_text(json.dumps({"name": "grid", "jobs": 2, "runs": [{}, {}]}))
    experiment = tmp_path / "grid.yaml"
    experiment.write_text("name: grid\n")
    clean = "a" * 40
    _fake_run(bench, data, "posenet-1/synthetic/default/apr/posenet/seed-0", clean)
    fusion = "mmtm-2/synthetic/default/apr/mmtm/seed-0"
    _fake_run(bench, data, fusion, clean, init="posenet-1/synthetic/default/apr/posenet/seed-0")
    # a stale run's old files (.stale-1/) are not records
    _fake_run(bench, data, "posenet-1/synthetic/default/apr/posenet/seed-0/.stale-1", "c" * 40 + "-dirty")
    assert records.save_records("grid", bench, dest, experiment_file=experiment, planned_only=False) == 2
    prov = json.loads((dest / "provenance.json").read_text())
    assert prov["clean"] is True and prov["code"] == [{"commit": clean, "dirty": False}]
    assert prov["experiment"] == "grid.yaml" and prov["experiment_text"] == "name: grid\n"
    assert prov["command"] == "vibench bench grid.yaml --jobs 2" and prov["planned_runs"] == 2
    assert prov["included"] == {} and prov["left_out"] == []
    for path in dest.rglob("*"):
        if path.is_file():
            assert str(tmp_path) not in path.read_text(), path  # no machine's absolute path
    saved = json.loads((dest / fusion / "results.json").read_text())
    assert saved["run"] == fusion
    assert saved["records"][0]["estimate"] == f"{fusion}/predictions/test_0.tum"
    assert saved["records"][0]["reference"] == "test_0/mav0/state_groundtruth_estimate0/data.csv"
    corrupt = json.loads((dest / fusion / "results.corrupt-blur-3.json").read_text())
    assert corrupt["records"][0]["estimate"] == f"{fusion}/predictions/corrupt-blur-3/t.tum"
    assert (dest / fusion / "metrics.csv").read_text() == "epoch,val_loss\n1,0.5\n"
    cfg = json.loads((dest / fusion / "config.json").read_text())
    assert cfg["options"]["init_visual"] == "posenet-1/synthetic/default/apr/posenet/seed-0"
    assert cfg["data_root"] == "."
    # another experiment's bench is refused
    with pytest.raises(records.NotABench, match="a bench of experiment 'grid', not 'other'"):
        records.save_records("other", bench, dest)
    # a run of code with uncommitted changes: refused, or kept and said to be dirty
    _fake_run(bench, data, "ssf-3/synthetic/default/apr/ssf/seed-0", "b" * 40 + "-dirty")
    with pytest.raises(records.DirtyRecords, match="uncommitted changes"):
        records.save_records("grid", bench, dest, experiment_file=experiment, planned_only=False)
    records.save_records(
        "grid", bench, dest, experiment_file=experiment, allow_dirty=True, planned_only=False
    )
    prov = json.loads((dest / "provenance.json").read_text())
    assert prov["clean"] is False and {"commit": "b" * 40, "dirty": True} in prov["code"]
    assert "with uncommitted changes (dirty)" in records.code_text(prov["code_commits"][-1])


def test_the_save_command_needs_the_bench_folder(tmp_path: Path) -> None:
    script = ROOT / "benchmarks" / "reproduce_paper.py"
    done = subprocess.run([sys.executable, str(script), "--save", "inertial"], capture_output=True, text=True)
    assert done.returncode == 2 and "--save EXPERIMENT needs --from BENCH_DIR" in done.stderr
    done = subprocess.run(
        [sys.executable, str(script), "--save", "inertial", "--from", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 1 and "no finished run" in done.stderr
