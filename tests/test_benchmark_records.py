"""The generated blocks of benchmarks/README.md on records of real benches: a tiny bench of the
inertial experiment on tiny synthetic data, saved as committed records are (``--save``), gives
the tables ``vibench table`` prints, its pending block becomes generated, a hand edit is then
caught, and the parts read from ``metrics.csv`` show what the runs recorded; the slow test runs
tiny versions of every experiment behind the README and generates every block from them."""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import readme_blocks as blocks  # noqa: E402
import readme_parts as parts  # noqa: E402
import readme_prose as prose_check  # noqa: E402
import readme_records as records  # noqa: E402
import readme_specs as specs  # noqa: E402
from test_bench import PAPER_PARTS_DATA  # noqa: E402
from test_benchmark_tables import _edit_a_number, _text  # noqa: E402

# ----------------------------------------------------------------------------- a real tiny bench

#: the tiny dataset of tests/test_bench.py (16x16 images, a 4 s training sequence), two folds
TINY_DATA = PAPER_PARTS_DATA
#: a run of seconds on the tiny data
TINY_SET = {"epochs": 1, "samples_per_epoch": 16, "batch_size": 8, "image_size": 32, "eval_batch_size": 64}
#: the tiny experiment behind the "inertial tables" block (its methods, and zero motion for a
#: row without an ATE), two seeds
TINY_INERTIAL = {
    "name": "inertial",
    "preset": "quick",
    "seeds": 2,
    "datasets": {"synthetic": ["default"]},
    "set": TINY_SET,
    "methods": {
        m: {}
        for m in ("imunet", "imunet-residual", "gyro-integration", "gyro-calibrated", "constant-velocity")
    }
    | {"zero-motion": {}},
}


@pytest.fixture(scope="module")
def tiny_env(tmp_path_factory: pytest.TempPathFactory):
    """The tiny dataset under the name ``synthetic``, its cache, and this checkout for the
    bench's child processes."""
    pytest.importorskip("torch")
    root = tmp_path_factory.mktemp("tiny")
    (root / "datasets.yaml").write_text(TINY_DATA.format(root=root / "synthetic"))
    env = {
        "VIBENCH_DATASETS": str(root / "datasets.yaml"),
        "VIBENCH_CACHE": str(root / "cache"),
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    mp = pytest.MonkeyPatch()
    for k, v in env.items():
        mp.setenv(k, v)
    yield root
    mp.undo()


def _bench(path: Path, out: Path) -> None:
    from typer.testing import CliRunner

    from vibench.cli import app

    res = CliRunner().invoke(app, ["bench", str(path), "--out", str(out), "--plain"])
    assert res.exit_code == 0, res.output


def _table_cli(folder: Path, cmd: blocks.TableCommand, out: Path) -> str:
    from typer.testing import CliRunner

    from vibench.cli import app

    res = CliRunner().invoke(app, ["table", str(folder), *cmd.args(), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def tiny_inertial(tiny_env: Path) -> tuple[Path, Path]:
    """(bench folder, results root): a tiny bench of the inertial experiment, saved as
    committed records are (``--save inertial --from BENCH``)."""
    import yaml

    exp = tiny_env / "experiments" / "inertial.yaml"
    exp.parent.mkdir()
    exp.write_text(yaml.safe_dump(TINY_INERTIAL))
    bench = tiny_env / "bench-inertial"
    _bench(exp, bench)
    # a finished run of a setting the experiment no longer has (a folder of another hash)
    run = next(bench.glob("imunet-*/synthetic/default/rpr/imunet/seed-0"))
    older = bench / "imunet-0000000000" / "synthetic" / "default" / "rpr" / "imunet" / "seed-0"
    shutil.copytree(run, older)
    results = tiny_env / "results"
    saved = records.save_records(
        "inertial", bench, results / "inertial", experiment_file=exp, allow_dirty=True
    )
    assert saved == 12
    prov = json.loads((results / "inertial" / "provenance.json").read_text())
    assert prov["left_out"] == ["imunet-0000000000/synthetic/default/rpr/imunet/seed-0"]
    assert prov["planned_runs"] == 12 and not (results / "inertial" / "imunet-0000000000").exists()
    shutil.rmtree(bench / "imunet-0000000000")
    return bench, results


def test_saved_tiny_bench_gives_the_tables_vibench_table_gives(tiny_inertial, tmp_path: Path) -> None:
    """Each table of the inertial block is what ``vibench table`` prints for its command, on
    the saved records and on the bench folder itself; the records hold no machine path."""
    bench, results = tiny_inertial
    block = specs.block("inertial tables")
    assert block.present(results)
    text = blocks.generate(block, results)
    cmds = [p.cmd for p in block.parts if isinstance(p, blocks.VibenchTable)]
    assert len(cmds) == 3
    for i, cmd in enumerate(cmds):
        on_records = _table_cli(results / "inertial", cmd, tmp_path / f"r{i}.md")
        assert f"`{cmd.shown('benchmarks/results/inertial')}`:\n\n{on_records}" in text
        assert _table_cli(bench, cmd, tmp_path / f"b{i}.md") == on_records
    for path in (results / "inertial").rglob("*"):
        if path.is_file():
            assert str(bench) not in path.read_text() and str(tiny_inertial[0].parent) not in path.read_text()
    # zero motion's ATE is NaN (degenerate alignment): its cells say so, with the note
    assert "| zero-motion | n/a § | n/a § | n/a § |" in text
    assert "§ n/a: runs without a number (NaN): degenerate alignment" in text
    assert "zero-motion n/a §" in text  # the key sentence of the ATE comparison


def test_a_pending_block_becomes_generated_and_a_hand_edit_is_then_caught(tiny_inertial) -> None:
    _, results = tiny_inertial
    text = _text()
    block = specs.block("inertial tables")
    start, stop, pending = blocks.region(text, block)
    assert pending
    new = blocks.regenerated(text, specs.BLOCKS, results)
    s2, e2, pending2 = blocks.region(new, block)
    assert not pending2 and new[s2:e2] == blocks.generate(block, results)
    # the blocks whose records are absent there keep their text, pending
    other = specs.block("inertial-fusion tables")
    a, b, p = blocks.region(text, other)
    a2, b2, p2 = blocks.region(new, other)
    assert p and p2 and text[a:b] == new[a2:b2]
    assert blocks.stale_blocks(new, specs.BLOCKS, results) == []
    edited = _edit_a_number(new, s2, e2)
    assert blocks.stale_blocks(edited, specs.BLOCKS, results) == ["inertial tables"]
    # and back: without the records, the block is pending again, its text kept
    assert blocks.region(blocks.regenerated(new, specs.BLOCKS), block)[2] is True


def _with_prose(text: str, heading: str, prose: str) -> str:
    """``text`` with the "What it means" of section ``heading`` replaced by ``prose``."""
    sec = blocks.section_text(text, heading)
    at = text.index(sec) + sec.index(prose_check.MEANING) + len(prose_check.MEANING)
    return text[:at] + "\n\n" + prose + "\n\n" + text[text.index(sec) + len(sec) :]


def _key_sentences(generated: str) -> list[str]:
    return [line[2:] for line in generated.splitlines() if line.startswith("- ")]


def test_the_prose_check_on_generated_sentences(tiny_inertial) -> None:
    """A section whose prose quotes the generated key numbers passes; an edited number, or
    numbers said of a method other than the one they are about, fail."""
    _, results = tiny_inertial
    block = specs.block("inertial tables")
    ctx = blocks.Context("inertial", results)
    generated = blocks.generate(block, results, ctx)
    sentences = _key_sentences(generated)
    assert len(sentences) == len(block.findings)
    text = blocks.regenerated(_text(), specs.BLOCKS, results)
    prose = prose_check.Prose(specs.INERTIAL, ("inertial tables",))

    def check(prose_text: str) -> list[str]:
        readme = _with_prose(text, specs.INERTIAL, prose_text)
        return prose_check.prose_problems(readme, prose, specs.BLOCKS, generated, ctx.names)

    assert check("\n\n".join(sentences)) == []
    gain = re.search(r"imunet-residual (\d+\.\d+)x", "\n\n".join(sentences))
    assert gain is not None
    bad = "\n\n".join(sentences).replace(gain.group(0), "imunet-residual 987.65x", 1)
    assert any("987.65x" in p for p in check(bad))
    # the ATE sentence said of zero motion (which has no ATE) instead of the methods it lists
    ate = next(s for s in sentences if s.startswith("ATE"))
    said = "Zero motion's ATE: " + re.sub(
        r"\b(imunet-residual|imunet|gyro-\w+|constant-velocity)\b", "it", ate
    )
    assert check(said) != []


def test_validation_and_physics_start_parts_read_the_runs_metrics(tiny_inertial) -> None:
    """The parts from metrics.csv show the selected epoch's validation errors of each run."""
    import csv

    bench, results = tiny_inertial
    ctx = blocks.Context("inertial", results)
    rows = (parts.Row("imunet-residual", "imunet-residual"), parts.Row("start", "imunet-residual", epoch=0))
    table = parts.validation("method", rows, (parts.VAL_DQ,))(ctx)
    runs = sorted(bench.glob("imunet-residual-*/synthetic/default/rpr/imunet-residual/seed-*"))
    assert len(runs) == 2
    selected, first = [], []
    for run in runs:
        best = json.loads((run / "results.json").read_text())["best_epoch"]
        metrics = list(csv.DictReader((run / "metrics.csv").open()))
        selected.append(float(next(r for r in metrics if r["epoch"] == str(best))["val_dq_median_deg"]))
        first.append(float(next(r for r in metrics if r["epoch"] == "0")["val_dq_median_deg"]))
    assert f"| imunet-residual | {sum(selected) / 2:.4f} | 2 |" in table
    assert f"| start | {sum(first) / 2:.4f} | 2 |" in table
    seeds = parts.start_seeds(ctx, "imunet-residual", "gyro-calibrated")
    assert [s.seed for s in seeds] == [0, 1] and all(s.outcome in ("better", "tie", "worse") for s in seeds)
    (sentence,) = parts.physics_start_outcomes()(ctx)
    n = {k: sum(s.outcome == k for s in seeds) for k in ("better", "tie", "worse")}
    assert f"in {n['better']} of 2 seeds, ties it in {n['tie']} and loses in {n['worse']}" in sentence
    text = parts.physics_start()(ctx)
    assert text.count("\n| 0 |") == 1 and "| mean ± std |" in text


# ----------------------------------------------------------------------------- every experiment, tiny


def _tiny_copy(src: Path, dest: Path, seeds: int = 1) -> Path:
    """``src`` (an experiment file, and the files it includes) in ``dest`` with ``seeds`` seeds
    and the tiny budget added to its settings (variants keep their own), a visual encoder at a
    quarter of its width."""
    import yaml

    data = yaml.safe_load(src.read_text())
    for inc in data.get("include", []):
        _tiny_copy(src.parent / inc, dest, seeds)
    if "methods" in data:
        from vibench.registry import methods

        data["seeds"] = seeds
        data["set"] = {**(data.get("set") or {}), **TINY_SET}
        for name, entry in data["methods"].items():  # a quarter of a visual encoder's channels
            if "width" in getattr(methods().get(name).load(), "options", {}):
                entry["set"] = {**(entry.get("set") or {}), "width": 0.25}
    (dest / src.name).write_text(yaml.safe_dump(data))
    return dest / src.name


@pytest.mark.slow
def test_every_block_from_tiny_benches_of_every_experiment(tiny_env: Path, tmp_path: Path) -> None:
    """Tiny benches of every experiment behind the README's blocks, saved with ``--save``: no
    block is pending, each is what its records give, each ``vibench table`` part is the
    command's output, the placements and gates parts are paper_counterparts.py's, and a hand
    edit in any block is caught."""
    from paper_counterparts import modules_table

    from vibench.plot.gate_counts import gate_counts_markdown
    from vibench.plot.inputs import find_runs
    from vibench.results import collect_records

    exps = tmp_path / "experiments"
    exps.mkdir()
    results = tmp_path / "results"
    shutil.copytree(records.RESULTS / "synthetic", results / "synthetic")
    benches = {}
    for name in sorted({b.records for b in specs.BLOCKS} - {"synthetic"}):
        exp = _tiny_copy(ROOT / "experiments" / f"{name}.yaml", exps)
        benches[name] = tmp_path / f"bench-{name}"
        _bench(exp, benches[name])
        records.save_records(name, benches[name], results / name, experiment_file=exp, allow_dirty=True)
    assert all(b.present(results) for b in specs.BLOCKS)
    text = blocks.regenerated(_text(), specs.BLOCKS, results)
    assert blocks.stale_blocks(text, specs.BLOCKS, results) == []
    for block in specs.BLOCKS:
        start, stop, pending = blocks.region(text, block)
        assert not pending
        shown = text[start:stop]
        for part in block.parts:
            if isinstance(part, blocks.VibenchTable):
                out = _table_cli(results / block.records, part.cmd, tmp_path / "t.md")
                assert out in shown, (block.name, part.cmd)
        if block.build is None:  # the reproduction's blocks are checked on the real records
            found = [s for f in block.findings for s in f(blocks.Context(block.records, results))]
            assert shown.count("\n- ") == len(found) > 0
            assert blocks.stale_blocks(_edit_a_number(text, start, stop), specs.BLOCKS, results) == [
                block.name
            ]
    # each section's prose, made of its generated key sentences, passes the prose check
    for prose in specs.PROSE[1:]:
        mine = [specs.block(n) for n in prose.blocks]
        ctx = blocks.Context(mine[0].records, results)
        generated = "".join(blocks.generate(b, results, ctx) for b in mine)
        readme = _with_prose(text, prose.section, "\n\n".join(_key_sentences(generated)))
        assert prose_check.prose_problems(readme, prose, specs.BLOCKS, generated, ctx.names) == []
    paper = text[slice(*blocks.region(text, specs.block("placements tables"))[:2])]
    assert modules_table(collect_records([benches["synthetic-paper"]])) in paper
    mmtm = [r for r in find_runs(benches["synthetic-paper"]) if r.method == "mmtm"]
    gates = text[slice(*blocks.region(text, specs.block("gates table"))[:2])]
    assert gate_counts_markdown(mmtm) in gates and "| apr | blur:3 |" in gates
