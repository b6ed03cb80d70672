"""The paper's tables laid over vibench's runs (``vibench table --paper``, ``vibench report
--paper``): which runs fill which published cell, what is listed as not run, the marks, and the
gate analysis counts."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from vibench.cli import app
from vibench.results import collect_records
from vibench.results.paper.published import published_tables
from vibench.results.paper.tables import paper_markdown, paper_tables


def _record(method, task, seq, metric, quantity, value, seed, scored="trajectory", split="default"):
    stat = "median" if metric in ("med", "rel") else "rmse"
    return {
        "method": method,
        "task": task,
        "dataset": "euroc",
        "split": split,
        "sequence": seq,
        "metric": metric,
        "quantity": quantity,
        "primary_stat": stat,
        stat: value,
        "seed": seed,
        "scored": scored,
        "corruption": None,
    }


#: the paper preset's engine values, as a run trained with it records them
PAPER_ENGINE = {
    "epochs": 1000,
    "batch_size": 50,
    "lr": 1e-4,
    "image_size": 224,
    "max_batches": 0,
    "samples_per_epoch": 0,
}
QUICK_ENGINE = {
    **PAPER_ENGINE,
    "epochs": 3,
    "batch_size": 16,
    "lr": 1e-3,
    "image_size": 64,
    "samples_per_epoch": 480,
}


def _run(
    root: Path,
    name: str,
    method: str,
    task: str,
    seed: int,
    options: dict,
    records: list,
    preset: str = "paper",
    engine: dict | None = None,
    paper_options: dict | None = None,
) -> Path:
    """A run folder: config.json (trained with ``preset``; by default the paper's values) and
    results.json holding ``records``."""
    run = root / name / f"seed-{seed}"
    run.mkdir(parents=True)
    config = {
        "method": method,
        "method_source": "vibench",
        "dataset": "euroc",
        "split": records[0]["split"],
        "task": task,
        "seed": seed,
        "preset": preset,
        "engine": engine or (PAPER_ENGINE if preset == "paper" else QUICK_ENGINE),
        "options": options,
        "paper_setup": {**PAPER_ENGINE, **(paper_options or {})},
        "dataset_fingerprint": "abc",
    }
    (run / "config.json").write_text(json.dumps(config))
    records = [{**r, "estimate": f"{run}/predictions/{r['sequence']}.tum"} for r in records]
    (run / "results.json").write_text(json.dumps({"records": records}))
    return run


@pytest.fixture
def bench(tmp_path):
    """PoseNet (2 seeds) and MMTM F-- / FFF (apr, EuRoC default), FlowNet rpr on both folds."""
    for seed, med in ((0, 0.8), (1, 1.0)):
        recs = [
            _record("posenet", "apr", s, "med", "position", med + k, seed)
            for k, s in enumerate(("MH_02", "MH_04"))
        ]
        recs += [_record("posenet", "apr", "MH_02", "med", "orientation", 3.0, seed)]
        _run(tmp_path, "posenet-a", "posenet", "apr", seed, {}, recs)
    for modules, base in (("F--", 0.7), ("FFF", 0.6)):
        for seed in (0, 1):
            recs = [
                _record("mmtm", "apr", "MH_02", "med", "position", base + 0.01 * seed, seed),
                _record("mmtm", "apr", "MH_02", "ate", "translation", 3.0 + seed, seed),
                _record("mmtm", "apr", "MH_02", "ate", "translation", 1.5, seed, scored="relative head"),
                _record("mmtm", "apr", "MH_02", "rel", "position", 0.02, seed, scored="relative head"),
            ]
            _run(tmp_path, f"mmtm-{modules}", "mmtm", "apr", seed, {"modules": modules}, recs)
    for split, seqs in (("default", ("MH_02", "V1_01")), ("default-swapped", ("MH_01", "V2_03"))):
        recs = [_record("flownet", "rpr", s, "ate", "translation", 2.0, 0, split=split) for s in seqs]
        recs += [_record("flownet", "rpr", s, "rel", "position", 0.016, 0, split=split) for s in seqs]
        _run(tmp_path, f"flownet-{split}", "flownet", "rpr", 0, {}, recs)
    return tmp_path


def test_runs_fill_the_cells_of_their_method_options_split_and_scoring(bench):
    tables = {t.label: t for t in paper_tables(collect_records([bench]))}
    t1 = tables["table_results1"]
    posenet = t1.rows[0]
    assert posenet.label == "APR_V: PoseNet"
    assert posenet.measured[0].values == (0.8, 1.0) and posenet.measured[4].values == (1.8, 2.0)
    assert posenet.measured[0].mean == pytest.approx(0.9) and posenet.measured[2] is None  # no Δ for PoseNet
    # MMTM (3 modules) is the FFF configuration, never the F-- one
    mmtm = t1.row_of("MMTM (3 modules)")
    assert mmtm.measured[0].values == (0.6, 0.61) and mmtm.measured[2].values == (0.02, 0.02)
    assert "MapNet" in t1.not_run and "APR_V: PoseNet" not in t1.not_run
    # the module table: absolute ATE from the trajectory, the relative ATE from the relative head
    modules = tables["table_results_mmtm_modules"]
    first = modules.row_of("(F - -)")
    assert first.measured[0].values == (0.7, 0.71)
    assert first.measured[1].values == (3.0, 4.0) and first.measured[5].values == (1.5, 1.5)
    assert modules.row_of("(- F -)").measured[0] is None
    # the cross-validated ATE table takes each sequence from the split that tests it
    cv = tables["table_results6"]
    flownet = cv.row_of("FlowNet")
    seqs = [c.sequence for c in cv.source.columns]
    assert flownet.measured[seqs.index("MH_01")].values == (2.0,)
    assert flownet.measured[seqs.index("MH_02")].values == (2.0,)
    assert flownet.measured[seqs.index("MH_03")] is None
    assert not tables["table_results2"].measured  # no PennCOSYVIO run


def test_markdown_marks_best_and_second_and_says_when_the_lead_is_not_significant(bench):
    tables = {t.label: t for t in paper_tables(collect_records([bench]))}
    text = paper_markdown(tables["table_results1"])
    # FFF 0.605 ± 0.007 beats PoseNet 0.900 ± 0.141 on MH_02 e_med,p: significant over 2 seeds?
    assert "**0.605 ± 0.007**" in text and "<u>0.900 ± 0.141</u> / 0.9249" in text
    assert "Not run here: RPR_I: IMUNet; MapNet;" in text
    assert "| APR_V: PoseNet | <u>0.900 ± 0.141</u> / 0.9249 |" in text
    best, second, loose = tables["table_results1"].marks()
    assert (
        tables["table_results1"].rows.index(tables["table_results1"].row_of("MMTM (3 modules)")),
        0,
    ) in best


def test_table_paper_cli_renders_the_tables_run_and_names_the_others(bench):
    res = CliRunner().invoke(app, ["table", str(bench), "--paper"])
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert "### table_results1:" in out and "### table_results6:" in out
    assert "### table_results2:" not in out
    assert "not run): table_results2, table_results3" in out
    # a table asked for is rendered even when nothing ran: every cell says so
    res = CliRunner().invoke(app, ["table", str(bench), "--paper-table", "table_results2"])
    assert res.exit_code == 0 and "not run / 1.8210" in res.stdout
    res = CliRunner().invoke(app, ["table", str(bench), "--paper", "--format", "latex"])
    assert res.exit_code == 0 and r"\begin{table*}" in res.stdout and r"\textbf{" in res.stdout
    res = CliRunner().invoke(app, ["table", str(bench), "--paper-table", "table_results9"])
    assert res.exit_code == 1 and "unknown table of the paper 'table_results9'" in res.stderr
    res = CliRunner().invoke(app, ["table", str(bench), "--paper", "--format", "csv"])
    assert res.exit_code == 1 and "--paper renders markdown or latex" in res.stderr


def _gates_run(
    root: Path, name: str, task: str, seed: int, visual: float, inertial: float, corrupt: bool = True
) -> Path:
    run = root / name / f"seed-{seed}"
    pred = run / "predictions"
    pred.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"method": "mmtm", "task": task, "seed": seed}))
    rng = np.random.default_rng(seed)
    for folder, shift in ((pred, 0.0), (pred / "corrupt-blur-3", 0.3))[: 2 if corrupt else 1]:
        folder.mkdir(exist_ok=True)
        (folder / "s.tum").write_text(
            ("# corruption: blur:3\n" if shift else "") + "0.0 0 0 0 0 0 0 1\n0.05 0 0 0 0 0 0 1\n"
        )
        frames = 50
        v = rng.uniform(0, 1, (frames, 8)) < visual - shift  # shares of sigmoids above 0.5
        i = rng.uniform(0, 1, (frames, 8)) < inertial + shift
        np.savez(  # MMTM's gates are 2 sigmoid: 1.8 is a sigmoid of 0.9, 0.9 one of 0.45
            folder / "s.gates.npz",
            t_ns=np.arange(frames),
            gate_mmtm3_visual=np.where(v, 1.8, 0.9),
            gate_mmtm3_imu=np.where(i, 1.8, 0.9),
            gate_mmtm1_visual=np.full((frames, 8), 1.8),
        )
    return run


def test_gate_counts_count_the_third_modules_gates_above_a_half(tmp_path):
    from vibench.plot.gate_counts import gate_counts, gate_counts_markdown
    from vibench.plot.inputs import find_runs

    for seed in (0, 1):
        _gates_run(tmp_path, "mmtm-apr", "apr", seed, visual=0.75, inertial=0.25)
    runs = find_runs(tmp_path)
    counts = {(c.task, c.condition, c.modality): c for c in gate_counts(runs)}
    assert set(counts) == {
        (t, cond, m) for t in ("apr",) for cond in ("clean", "blur:3") for m in ("visual", "inertial")
    }
    clean_v, blur_v = counts[("apr", "clean", "visual")], counts[("apr", "blur:3", "visual")]
    assert clean_v.channels == 8 and len(clean_v.per_run) == 2
    assert clean_v.mean == pytest.approx(6.0, abs=0.6)  # 0.75 of 8 channels
    assert blur_v.mean == pytest.approx(3.6, abs=0.6)  # 0.45 of 8 under blur
    assert counts[("apr", "blur:3", "inertial")].mean > counts[("apr", "clean", "inertial")].mean
    # how far the gates are from 0.5: sigmoids of 0.9 (0.4 away) and 0.45 (0.05 away)
    assert clean_v.margin == pytest.approx(0.75 * 0.4 + 0.25 * 0.05, abs=0.03)
    assert counts[("apr", "clean", "inertial")].margin == pytest.approx(0.25 * 0.4 + 0.75 * 0.05, abs=0.03)
    text = gate_counts_markdown(runs)
    assert "| apr | clean |" in text and " | 2 |" in text and "/ 8 |" in text
    assert f"| {clean_v.margin:.3f} |" in text
    res = CliRunner().invoke(app, ["plot", "activations", str(tmp_path), "--out", str(tmp_path / "g.png")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "g.png").read_bytes()[:4] == b"\x89PNG"
    res = CliRunner().invoke(
        app,
        [
            "plot",
            "activations",
            str(tmp_path / "mmtm-apr"),
            "--module",
            "mmtm2",
            "--out",
            str(tmp_path / "h.png"),
        ],
    )
    assert (
        res.exit_code == 1 and "no recorded mmtm2 gates" in res.stderr and not (tmp_path / "h.png").exists()
    )


def test_gate_counts_of_runs_merged_from_each_runs_own(tmp_path):
    """benchmarks/ keeps each run's gate counts beside its committed records: merged, they are
    the counts of all the runs together (values in run order, the conditions in that order)."""
    from dataclasses import asdict

    from vibench.plot.gate_counts import GateCount, counts_markdown, gate_counts, merge_counts
    from vibench.plot.inputs import find_runs

    _gates_run(tmp_path, "a-rpr", "rpr", 0, visual=0.6, inertial=0.4, corrupt=False)
    _gates_run(tmp_path, "b-apr", "apr", 0, visual=0.75, inertial=0.25)
    _gates_run(tmp_path, "b-apr", "apr", 1, visual=0.7, inertial=0.3)
    _gates_run(tmp_path, "c-rpr", "rpr", 1, visual=0.5, inertial=0.5)
    runs = find_runs(tmp_path)
    for module in ("mmtm3", "mmtm1"):
        whole = gate_counts(runs, module)
        # each run's counts as JSON keeps them (tuples become lists), and back
        kept = [[asdict(c) for c in gate_counts([r], module)] for r in runs]
        back = [
            [GateCount(**{**c, "per_run": tuple(c["per_run"]), "margins": tuple(c["margins"])}) for c in k]
            for k in kept
        ]
        assert merge_counts(back) == whole
        assert counts_markdown(merge_counts(back)) == counts_markdown(whole)
    assert [(c.task, c.condition) for c in gate_counts(runs)][::2] == [
        ("apr", "clean"),
        ("apr", "blur:3"),
        ("rpr", "clean"),
        ("rpr", "blur:3"),
    ]


def test_report_paper_adds_the_tables_and_writes_markdown_and_latex(bench, tmp_path):
    _gates_run(bench, "mmtm-gates", "rpr", 0, visual=0.6, inertial=0.4, corrupt=False)
    out = tmp_path / "out" / "report.html"
    out.parent.mkdir()
    res = CliRunner().invoke(app, ["report", str(bench), "--out", str(out), "--paper"])
    assert res.exit_code == 0, res.output
    page = out.read_text()
    assert "The paper&#x27;s tables" in page and "table_results_mmtm_modules" in page
    assert "Gate analysis" in page and "<svg" in page
    assert "How far the gates are from 0.5 on clean test frames" in page and "rpr visual 0." in page
    md = (tmp_path / "out" / "report.paper.md").read_text()
    assert "### table_results1:" in md and "| rpr | clean |" in md
    assert r"\begin{table*}" in (tmp_path / "out" / "report.paper.tex").read_text()


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex is not installed")
def test_the_papers_tables_in_latex_compile(bench, tmp_path):
    from conftest import compile_latex
    from vibench.results.paper.tables import paper_text

    body = paper_text(collect_records([bench]), "latex", sorted(published_tables()))
    compile_latex(body, tmp_path, "\\usepackage[margin=1cm,landscape]{geometry}\n")


# --------------------------------------------------------------------------------------------
# which runs may fill a cell: trained the paper's way, the row's own split, reproducible cells


def _posenet(root: Path, name: str, seed: int, value: float, **run: object) -> Path:
    recs = [_record("posenet", "apr", "MH_02", "med", "position", value, seed)]
    return _run(root, name, "posenet", "apr", seed, {}, recs, **run)  # type: ignore[arg-type]


def test_a_quick_run_never_fills_a_paper_cell_silently(tmp_path):
    _posenet(tmp_path, "posenet-paper", 0, 0.9)
    _posenet(tmp_path, "posenet-quick", 1, 0.5, preset="quick")  # a quick run: 3 epochs, 64 px
    recs = [_record("mmtm", "apr", "MH_02", "med", "position", 0.7, 0)]
    _run(tmp_path, "mmtm-quick", "mmtm", "apr", 0, {"modules": "FFF"}, recs, preset="quick")
    records = collect_records([tmp_path])
    with pytest.warns(UserWarning, match="2 row"):
        t1 = paper_tables(records, ["table_results1"])[0]
    # the paper-preset run alone fills PoseNet's cell; the quick MMTM run fills nothing
    assert t1.row_of("APR_V: PoseNet").measured[0].values == (0.9,)
    mmtm = t1.row_of("MMTM (3 modules)")
    assert mmtm.measured[0] is None and mmtm.left_out == ["preset quick, 3 epochs, 64 px input"]
    assert "MMTM (3 modules)" not in t1.not_run  # it was run, not the paper's way
    text = paper_markdown(t1)
    assert (
        "Left out, not trained the paper's way: APR_V: PoseNet (preset quick, 3 epochs, 64 px input)" in text
    )
    assert "MMTM (3 modules) (preset quick, 3 epochs, 64 px input)" in text
    assert "| MMTM (3 modules) | not run / 0.8356 |" in text
    assert "Every measured cell's runs were trained the paper's way (preset paper: 1000 epochs" in text
    assert "§" not in text.split("\n\n", 2)[2]  # no cell is marked


def test_any_preset_shows_the_other_runs_marked_and_names_their_setup(tmp_path):
    _posenet(tmp_path, "posenet-paper", 0, 0.9)
    recs = [_record("mmtm", "apr", "MH_02", "med", "position", 0.7, 0)]
    _run(tmp_path, "mmtm-quick", "mmtm", "apr", 0, {"modules": "FFF"}, recs, preset="quick")
    t1 = paper_tables(collect_records([tmp_path]), ["table_results1"], any_preset=True)[0]
    mmtm = t1.row_of("MMTM (3 modules)")
    assert mmtm.measured[0].values == (0.7,) and not mmtm.setups[0].paper
    assert t1.row_of("APR_V: PoseNet").setups[0].paper
    text = paper_markdown(t1)
    assert "| MMTM (3 modules) | **0.700 §** n.s. / 0.8356 |" in text
    assert "| APR_V: PoseNet | <u>0.900</u> / 0.9249 |" in text  # the paper's run: no mark
    assert "§: not trained the paper's way" in text
    assert "MMTM (3 modules): preset quick, 3 epochs, 64 px input." in text
    res = CliRunner().invoke(app, ["table", str(tmp_path), "--paper", "--any-preset"])
    assert res.exit_code == 0 and "0.700 §" in res.stdout
    # without the flag the command says what it left out, in its own words
    res = CliRunner().invoke(app, ["table", str(tmp_path), "--paper"])
    assert res.exit_code == 0 and "(--any-preset shows them, marked)" in res.stderr
    assert "0.700" not in res.stdout


def test_a_cell_of_runs_of_different_setups_is_refused(tmp_path):
    _posenet(tmp_path, "posenet-paper", 0, 0.9)
    _posenet(tmp_path, "posenet-quick", 1, 0.5, preset="quick")
    from vibench.results.paper.setup import MixedSetupError

    records = collect_records([tmp_path])
    with pytest.raises(MixedSetupError, match=r"table_results1, row 'APR_V: PoseNet', column MH_02 e_med,p"):
        paper_tables(records, ["table_results1"], any_preset=True)
    res = CliRunner().invoke(app, ["table", str(tmp_path), "--paper", "--any-preset"])
    assert res.exit_code == 1 and len(res.stderr.strip().splitlines()) == 1
    assert "2 training set-ups in one cell" in res.stderr and "--only preset=paper" in res.stderr
    # the paper's run alone, selected by the record field the message names
    res = CliRunner().invoke(
        app, ["table", str(tmp_path), "--paper", "--any-preset", "--only", "preset=paper"]
    )
    assert res.exit_code == 0 and "| APR_V: PoseNet | 0.900 / 0.9249 |" in res.stdout


def test_the_methods_paper_options_decide_too(tmp_path):
    """bnn in the paper preset but without the paper's aleatoric loss is not the paper's run."""
    from vibench.engine.config import paper_setup
    from vibench.registry import methods

    bnn = paper_setup(methods().get("bnn").load(), "apr")
    assert bnn["attenuate"] is True and bnn["epochs"] == 1000 and bnn["image_size"] == 224
    assert "attenuate" not in paper_setup(methods().get("mmtm").load(), "apr")
    recs = [_record("bnn", "apr", "MH_02", "med", "position", 0.8, 0)]
    options = {"attenuate": False, "var_fit": False}
    _run(tmp_path, "bnn", "bnn", "apr", 0, options, recs, paper_options={"attenuate": True, "var_fit": False})
    with pytest.warns(UserWarning):
        t1 = paper_tables(collect_records([tmp_path]), ["table_results1"])[0]
    assert t1.row_of("BNN + Late Fusion").left_out == [
        "preset paper, 1000 epochs, 224 px input; attenuate=false (paper: true)"
    ]
    # a run without paper_setup in its config.json (older than the field) is not taken on trust
    old = tmp_path / "old"
    run = _posenet(old, "posenet", 0, 0.9)
    cfg = json.loads((run / "config.json").read_text())
    del cfg["paper_setup"]
    (run / "config.json").write_text(json.dumps(cfg))
    with pytest.warns(UserWarning):
        t1 = paper_tables(collect_records([old]), ["table_results1"])[0]
    assert t1.row_of("APR_V: PoseNet").measured[0] is None
    assert "not recorded" in t1.row_of("APR_V: PoseNet").left_out[0]


def test_table1s_imunet_is_the_machine_hall_run_not_table4s(tmp_path):
    for split, value in (("default", 0.022), ("machine-hall", 0.028)):
        recs = [_record("imunet", "rpr", "MH_02", "rel", "position", value, 0, split=split)]
        _run(tmp_path, f"imunet-{split}", "imunet", "rpr", 0, {}, recs)
    t1, t4 = paper_tables(collect_records([tmp_path]), ["table_results1", "table_results4"])
    assert t1.row_of("RPR_I: IMUNet").measured[2].values == (0.028,)
    assert t4.row_of("RPR_I: IMUNet").measured[0].values == (0.022,)
    assert "trained on the machine hall's MH_01, MH_03, MH_05" in paper_markdown(t1)


def test_unreproducible_columns_and_ambiguous_splits_say_so(tmp_path):
    recs = [_record("imunet", "rpr", "test1", "rel", "position", 0.03, 0, split="train1-test1")]
    recs = [{**r, "dataset": "industryvi"} for r in recs]
    _run(tmp_path, "imunet-ivi", "imunet", "rpr", 0, {}, recs)
    for split in ("default", "loo-MH_02"):  # two readings of the cross-validated table test MH_02
        recs = [_record("flownet", "rpr", "MH_02", "ate", "translation", 2.0, 0, split=split)]
        _run(tmp_path, f"flownet-{split}", "flownet", "rpr", 0, {}, recs)
    recs = [_record("flownet", "rpr", "MH_01", "ate", "translation", 2.5, 0, split="default-swapped")]
    _run(tmp_path, "flownet-swapped", "flownet", "rpr", 0, {}, recs)
    t4, t6 = paper_tables(collect_records([tmp_path]), ["table_results4", "table_results6"])
    imunet = t4.row_of("RPR_I: IMUNet")
    assert imunet.measured[14] is None  # industryvi test1 Δe_med,p: the run exists, the cell is n/r
    text = paper_markdown(t4)
    assert "| n/r / 0.0295 |" in text.replace(" | n/r / 0.8100", "")
    assert "Not reproducible (n/r): industryvi test1 Δe_med,p [m]: the paper does not say" in text
    flownet = t6.row_of("FlowNet")
    seqs = [c.sequence for c in t6.source.columns]
    assert flownet.measured[seqs.index("MH_02")] is None and flownet.ambiguous == [
        "MH_02 (default, loo-MH_02)"
    ]
    assert flownet.measured[seqs.index("MH_01")].values == (2.5,)
    assert "Left blank, runs of several splits test the sequence" in paper_markdown(t6)


def test_runs_on_other_data_say_so(tmp_path):
    """A synthetic run relabelled as EuRoC fills a cell, and the caption says what it is."""
    run = _posenet(tmp_path, "posenet", 0, 0.9)
    cfg = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**cfg, "dataset": "synthetic"}))
    t1 = paper_tables(collect_records([tmp_path]), ["table_results1"])[0]
    assert "The runs were trained on synthetic, not on the paper's euroc" in paper_markdown(t1)
    # records on a dataset of no table: the output says nothing here is comparable
    plain = tmp_path / "synthetic"
    recs = [{**_record("posenet", "apr", "test_0", "med", "position", 0.9, 0), "dataset": "synthetic"}]
    _run(plain, "posenet", "posenet", "apr", 0, {}, recs, preset="quick")
    res = CliRunner().invoke(app, ["table", str(plain), "--paper"])
    assert res.exit_code == 0
    assert (
        "Their runs are on synthetic; the paper's tables are on euroc, industryvi, penncosyvio" in res.stdout
    )
