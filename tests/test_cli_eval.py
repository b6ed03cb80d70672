"""End-to-end tests of `vibench eval` (and the listing commands) through the real CLI."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import perturb, shared, smooth_trajectory, write
from vibench.cli import app
from vibench.trajectory import Trajectory

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def test_eval_json_records(pair_files):
    ref, est = pair_files
    res = run("eval", est, "--gt", ref, "-m", "ate", "-m", "are", "--format", "json")
    assert res.exit_code == 0, res.output
    recs = json.loads(res.stdout)
    assert [(r["metric"], r["quantity"], r["unit"]) for r in recs] == [
        ("ate", "translation", "m"),
        ("are", "rotation", "deg"),
    ]
    for key in (
        "estimate",
        "reference",
        "metric",
        "quantity",
        "unit",
        "align",
        "scale",
        "pairs",
        "max_diff",
        "rmse",
        "mean",
        "median",
        "std",
        "min",
        "max",
    ):
        assert key in recs[0]
    assert recs[0]["align"] == "se3" and recs[0]["max_diff"] == 0.01 and recs[0]["pairs"] == 400


@pytest.mark.parametrize(
    "fmt,marker",
    [("markdown", "| estimate |"), ("latex", "\\toprule"), ("csv", "estimate,reference"), ("table", "rmse")],
)
def test_eval_formats(pair_files, fmt, marker):
    ref, est = pair_files
    res = run("eval", est, "--gt", ref, "--format", fmt)
    assert res.exit_code == 0, res.output
    assert marker in res.stdout


def test_eval_out_file_format_from_suffix(pair_files, tmp_path):
    ref, est = pair_files
    for name, check in (
        ("r.json", lambda t: json.loads(t)[0]["metric"] == "ate"),
        ("r.csv", lambda t: t.startswith("estimate,")),
        ("r.tex", lambda t: "\\bottomrule" in t),
        ("r.md", lambda t: t.startswith("| estimate")),
    ):
        res = run("eval", est, "--gt", ref, "--out", tmp_path / name, "--quiet")
        assert res.exit_code == 0, res.output
        assert check((tmp_path / name).read_text())


def test_gt_folder_matched_by_sequence_header_and_stem(tmp_path):
    gt_dir = tmp_path / "gt"
    gt_dir.mkdir()
    est_dir = tmp_path / "pred"
    seqs = {}
    for k, seq in enumerate(["MH_02", "MH_04"]):
        ref = smooth_trajectory(n=300, seed=k)
        seqs[seq] = ref
        write(gt_dir, f"{seq}.txt", ref)
        est_dir.mkdir(exist_ok=True)
        write(est_dir, f"pred{k}.tum", perturb(ref, seed=k), {"sequence": seq, "method": "m"})
    res = run("eval", est_dir, "--gt", gt_dir, "--format", "json")
    assert res.exit_code == 0, res.output
    recs = json.loads(res.stdout)
    assert sorted(r["sequence"] for r in recs) == ["MH_02", "MH_04"]
    assert all(r["reference"].endswith(f"{r['sequence']}.txt") for r in recs)
    assert all(r["method"] == "m" for r in recs)


def test_gt_folder_in_euroc_layout(tmp_path):
    src = shared("euroc/V1_02_medium/V102_groundtruth.csv")
    gt_dir = tmp_path / "euroc" / "V102" / "mav0" / "state_groundtruth_estimate0"
    gt_dir.mkdir(parents=True)
    shutil.copy(src, gt_dir / "data.csv")
    res = run(
        "eval",
        shared("euroc/V1_02_medium/V102.txt"),
        "--gt",
        tmp_path / "euroc",
        "--duplicates",
        "first",
        "--format",
        "json",
    )
    assert res.exit_code == 0, res.output
    (rec,) = json.loads(res.stdout)
    assert rec["pairs"] == 794 and rec["reference"].endswith("data.csv")
    assert "dropped 4 pose(s) with a duplicate timestamp" in res.stderr


def test_save_results_zips_are_read_by_evo_res(pair_files, tmp_path):
    ref, est = pair_files
    out = tmp_path / "zips"
    res = run("eval", est, "--gt", ref, "-m", "ate", "-m", "rpe", "--save-results", out, "--quiet")
    assert res.exit_code == 0, res.output
    zips = sorted(out.glob("*.zip"))
    assert [z.name for z in zips] == ["est__est__ate-translation.zip", "est__est__rpe-translation.zip"]
    with zipfile.ZipFile(zips[0]) as zf:
        names = set(zf.namelist())
        assert {
            "info.json",
            "stats.json",
            "error_array.npy",
            "timestamps.npy",
            "alignment_transformation_sim3.npy",
        } <= names
    from evo.tools import file_interface

    loaded = file_interface.load_res_file(str(zips[0]))
    rec = json.loads(run("eval", est, "--gt", ref, "--format", "json").stdout)[0]
    assert loaded.stats["rmse"] == pytest.approx(rec["rmse"], rel=1e-12)
    assert len(loaded.np_arrays["error_array"]) == rec["pairs"]
    evo_res = shutil.which("evo_res")
    if evo_res is None:
        pytest.skip("evo_res not on PATH")
    table = tmp_path / "table.csv"
    proc = subprocess.run(
        [evo_res, str(zips[0]), "--save_table", str(table), "--no_warnings"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, proc.stderr
    assert f"{rec['rmse']:.6f}"[:6] in table.read_text()


def test_posyaw_and_align_frames_from_cli(pair_files):
    ref, est = pair_files
    res = run("eval", est, "--gt", ref, "--align", "posyaw", "--align-frames", "50", "--format", "json")
    assert res.exit_code == 0, res.output
    rec = json.loads(res.stdout)[0]
    assert rec["align"] == "posyaw" and rec["align_frames"] == 50


def test_many_files_one_call(tmp_path):
    ref = smooth_trajectory(n=2000, rate=200.0)
    ref_p = write(tmp_path, "ref.txt", ref)
    pred = tmp_path / "pred"
    for k in range(25):
        write(pred, f"run{k:02d}.txt", perturb(ref.subset(slice(0, None, 10)), seed=k))
    res = run("eval", pred, "--gt", ref_p, "--format", "json")
    assert res.exit_code == 0, res.output
    assert len(json.loads(res.stdout)) == 25


# ----------------------------------------------------------------------------- bad input


def _bad(*args):
    res = run(*args)
    assert res.exit_code == 1, res.output
    lines = [ln for ln in res.stderr.strip().splitlines() if not ln.startswith("vibench: warning")]
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.output
    return lines[0]


def test_bad_inputs_give_one_line_and_no_output_file(pair_files, tmp_path):
    ref, est = pair_files
    out = tmp_path / "r.json"
    bad = tmp_path / "bad.txt"
    bad.write_text("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n")
    assert "bad.txt:2: expected 8 columns" in _bad("eval", bad, "--gt", ref, "--out", out)
    assert "no such file" in _bad("eval", tmp_path / "missing.txt", "--gt", ref, "--out", out)
    assert "did you mean 'ate'" in _bad("eval", est, "--gt", ref, "-m", "aet", "--out", out)
    assert "did you mean 'sim3'" in _bad("eval", est, "--gt", ref, "--align", "sim4", "--out", out)
    assert "did you mean 'json'" in _bad("eval", est, "--gt", ref, "--format", "jsn")
    assert "did you mean 'interpolate'" in _bad("eval", est, "--gt", ref, "--sync", "interp")
    msg = _bad("eval", est, "--gt", ref, "--align-frames", "2", "--out", out)
    assert "--align-frames 2: an alignment is estimated from at least 3 pose pairs" in msg
    # a batch where the second file is bad writes nothing at all
    assert "bad.txt" in _bad("eval", est, bad, "--gt", ref, "--out", out, "--save-results", tmp_path / "zips")
    assert not out.exists() and not (tmp_path / "zips").exists()
    assert not list(tmp_path.glob(".r.json*"))


def test_no_overlap_reports_both_ranges(tmp_path):
    ref = smooth_trajectory(n=100)
    est = ref.subset(slice(None))
    est.t = est.t * 1e9
    ref_p, est_p = write(tmp_path, "ref.txt", ref), write(tmp_path, "est.txt", est)
    msg = _bad("eval", est_p, "--gt", ref_p)
    assert "no matching timestamps" in msg and "nanoseconds" in msg and "[1403715524" in msg


def test_missing_ground_truth_is_explained(pair_files):
    _, est = pair_files
    assert "no ground truth given" in _bad("eval", est)


# ----------------------------------------------------------------------------- listings


def test_metrics_listing_json():
    res = run("metrics", "-f", "json")
    assert res.exit_code == 0
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    assert set(rows) == {"ate", "are", "med", "rel", "rpe", "rre", "atle", "kitti"}
    assert rows["med"]["default_align"] == "none" and rows["ate"]["default_align"] == "se3"
    assert all(r["source"] == "vibench" for r in rows.values())


def test_version_and_listings():
    from vibench import __version__

    assert run("--version").stdout.strip() == f"vibench {__version__}"
    for cmd in ("plugins", "methods", "datasets", "metrics"):
        res = run(cmd)
        assert res.exit_code == 0, res.output
    assert "ate" in run("metrics").stdout
    rows = {
        line.split("│")[1].strip(): line for line in run("methods").stdout.splitlines() if line.count("│") > 3
    }
    assert "apr*, rpr" in rows["mmtm"] and "apr*" not in rows["posenet"]  # the default task starred


def test_python_dash_m_entry_point(pair_files):
    ref, est = pair_files
    proc = subprocess.run(
        [sys.executable, "-m", "vibench", "eval", str(est), "--gt", str(ref), "--format", "json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)[0]["pairs"] == 400


# ----------------------------------------------------------------------------- evo's inputs


def _euroc_gt_tree(root):
    """``root/V1_02_medium/mav0/state_groundtruth_estimate0/data.csv`` (the real folder name)."""
    gt_dir = root / "V1_02_medium" / "mav0" / "state_groundtruth_estimate0"
    gt_dir.mkdir(parents=True)
    (gt_dir / "data.csv").symlink_to(shared("euroc/V1_02_medium/V102_groundtruth.csv"))
    return gt_dir / "data.csv"


def test_readme_v102_example_runs_as_written_with_evos_number(tmp_path, monkeypatch):
    """README: `vibench eval V102.txt --gt V1_02_medium/mav0/... -m ate -m are`."""
    (tmp_path / "V102.txt").symlink_to(shared("euroc/V1_02_medium/V102.txt"))
    _euroc_gt_tree(tmp_path)
    monkeypatch.chdir(tmp_path)
    res = run(
        "eval",
        "V102.txt",
        "--gt",
        "V1_02_medium/mav0/state_groundtruth_estimate0/data.csv",
        "-m",
        "ate",
        "-m",
        "are",
        "--format",
        "json",
    )
    assert res.exit_code == 0, res.output
    ate, are = json.loads(res.stdout)
    assert ate["pairs"] == are["pairs"] == 798
    assert ate["rmse"] == pytest.approx(0.0917271152, abs=5e-11)
    assert res.stderr.splitlines() == [
        "vibench: warning: V102.txt: 4 pose(s) repeat the previous pose's timestamp; kept every "
        "pose, as evo does (--duplicates first keeps the first of each, --duplicates error refuses)"
    ]


@pytest.mark.parametrize("how", ["header", "stem"])
def test_gt_folder_finds_euroc_sequences_by_their_folder_names(tmp_path, how):
    """V1_02 -> V1_02_medium/mav0/... through datasets.yaml's sequence map."""
    data = _euroc_gt_tree(tmp_path / "euroc")
    body = shared("euroc/V1_02_medium/V102.txt").read_text()
    if how == "header":
        est = tmp_path / "pred" / "whatever.tum"
        est.parent.mkdir()
        est.write_text("# sequence: V1_02\n# method: orb\n" + body)
    else:
        est = tmp_path / "pred" / "V1_02.txt"
        est.parent.mkdir()
        est.write_text(body)
    res = run("eval", est, "--gt", tmp_path / "euroc", "--format", "json")
    assert res.exit_code == 0, res.output
    (rec,) = json.loads(res.stdout)
    assert rec["reference"] == str(data) and rec["sequence"] == "V1_02" and rec["pairs"] == 798
    assert rec["rmse"] == pytest.approx(0.0917271152, abs=5e-11)
    miss = _bad("eval", est, "--gt", tmp_path / "euroc" / "V1_02_medium")
    assert "no ground truth for sequence 'V1_02'" in miss and "V1_02_medium/mav0/..." in miss


def _run_folder(root, method, seed, seqs, refs):
    """A vibench run folder as `train`/`predict` leave it (predictions with their side files)."""
    run_dir = root / "tiny" / "default" / "apr" / method / f"seed-{seed}"
    pred = run_dir / "predictions"
    (run_dir / "checkpoints").mkdir(parents=True)
    pred.mkdir()
    (run_dir / "config.json").write_text(json.dumps({"method": method, "seed": seed}))
    (run_dir / "metrics.csv").write_text("epoch,train_loss,val_loss\n1,0.5,0.6\n")
    (run_dir / "results.json").write_text("{}")
    (run_dir / "checkpoints" / "best.pt").write_bytes(b"\x80\x02not a trajectory")
    for k, seq in enumerate(seqs):
        est = perturb(refs[seq], seed=seed * 10 + k, transform=False)
        write(
            pred,
            f"{seq}.tum",
            est,
            {
                "dataset": "tiny",
                "sequence": seq,
                "method": method,
                "task": "apr",
                "kind": "absolute",
                "seed": seed,
            },
        )
        (pred / f"{seq}.relative.txt").write_text("# relative\n1 2 0 0 0 0 0 0 1\n")
        (pred / f"{seq}.variance.txt").write_text("# t_ns var_x var_y var_z\n1 0.1 0.1 0.1\n")
        np.savez(pred / f"{seq}.gates.npz", t_ns=np.arange(3))
    return run_dir


def test_eval_of_a_run_folder_and_a_runs_tree_scores_predictions_only(tmp_path):
    gt = tmp_path / "gt"
    refs = {seq: smooth_trajectory(n=200, seed=k) for k, seq in enumerate(["s1", "s2"])}
    for seq, ref in refs.items():
        write(gt, f"{seq}.txt", ref)
    runs = tmp_path / "runs"
    one = _run_folder(runs, "posenet", 0, ["s1", "s2"], refs)
    _run_folder(runs, "mapnet", 1, ["s1", "s2"], refs)
    res = run("eval", one, "--gt", gt, "--format", "json")
    assert res.exit_code == 0, res.output
    recs = json.loads(res.stdout)
    assert [(r["method"], r["sequence"], r["seed"]) for r in recs] == [
        ("posenet", "s1", 0),
        ("posenet", "s2", 0),
    ]
    res = run("eval", runs, "--gt", gt, "--format", "json")
    assert res.exit_code == 0, res.output
    recs = json.loads(res.stdout)
    assert sorted((r["method"], r["sequence"]) for r in recs) == [
        ("mapnet", "s1"),
        ("mapnet", "s2"),
        ("posenet", "s1"),
        ("posenet", "s2"),
    ]
    assert all(r["estimate"].endswith(".tum") and "/predictions/" in r["estimate"] for r in recs)
    assert all(0.0 < r["rmse"] < 0.2 for r in recs)


def test_rpg_layout_uses_its_stamped_groundtruth_and_does_not_score_it(tmp_path):
    folder = tmp_path / "rpg" / "laptop" / "vio" / "laptop_vio_MH_01"
    ref = smooth_trajectory(n=300, rate=200.0)
    gt_file = write(folder, "stamped_groundtruth.txt", ref)
    write(folder, "stamped_traj_estimate.txt", perturb(ref.subset(slice(0, None, 10))))
    for args in ([], ["--gt", gt_file]):
        res = run("eval", tmp_path / "rpg", *args, "--format", "json")
        assert res.exit_code == 0, res.output
        (rec,) = json.loads(res.stdout)
        assert rec["estimate"].endswith("stamped_traj_estimate.txt")
        assert rec["reference"] == str(gt_file) and rec["pairs"] == 30


def test_degenerate_alignment_is_a_nan_record_and_the_batch_goes_on(tmp_path):
    gt = tmp_path / "gt"
    moving = smooth_trajectory(n=200)
    static = Trajectory(moving.t, np.zeros((200, 3)), moving.q)  # a zero-motion reference
    write(gt, "still.txt", static)
    write(gt, "moving.txt", moving)
    pred = tmp_path / "pred"
    write(pred, "a.tum", perturb(static, transform=False), {"sequence": "still"})
    write(pred, "b.tum", perturb(moving, transform=False), {"sequence": "moving"})
    out = tmp_path / "r.json"
    res = run(
        "eval", pred, "--gt", gt, "-m", "ate", "-m", "are", "-m", "med", "--out", out, "--format", "json"
    )
    assert res.exit_code == 0, res.output
    recs = {(r["sequence"], r["metric"]): r for r in json.loads(res.stdout)}
    assert recs["still", "ate"]["rmse"] is None and recs["still", "are"]["rmse"] is None  # NaN
    assert "static or collinear" in recs["still", "ate"]["note"]
    assert np.isfinite(recs["still", "med"]["median"])  # med does not align: it is scored
    assert np.isfinite(recs["moving", "ate"]["rmse"]) and "note" not in recs["moving", "ate"]
    warns = [ln for ln in res.stderr.splitlines() if ln.startswith("vibench: warning")]
    assert len(warns) == 1  # one line per file and alignment, not per metric
    assert warns[0].startswith(f"vibench: warning: {pred / 'a.tum'}: degenerate alignment")
    assert warns[0].endswith("its se3-aligned records are NaN")
    assert len(json.loads(out.read_text())) == 8  # ate, are, med (position, orientation) x 2


def test_one_degenerate_file_asked_for_is_one_file_failed(tmp_path):
    """A 2-pose estimate cannot be SE(3)-aligned (evo refuses it): named alone it fails with one
    line and a non-zero exit; in a folder of estimates it is a NaN record and the batch goes on."""
    moving = smooth_trajectory(n=200)
    gt = write(tmp_path / "gt", "moving.txt", moving)
    short = write(tmp_path / "pred", "short.tum", moving.subset(slice(10, 12)), {"sequence": "moving"})
    write(tmp_path / "pred", "full.tum", perturb(moving, transform=False), {"sequence": "moving"})
    res = run("eval", short, "--gt", gt)
    assert res.exit_code == 1 and res.stdout == ""
    assert res.stderr.strip().splitlines() == [
        f"error: {short}: se3 alignment needs at least 3 matched pose pairs, got 2 between {short} and {gt}"
    ]
    res = run("eval", tmp_path / "pred", "--gt", gt, "--format", "json")
    assert res.exit_code == 0, res.output
    recs = {Path(r["estimate"]).name: r for r in json.loads(res.stdout)}
    assert recs["short.tum"]["rmse"] is None and np.isfinite(recs["full.tum"]["rmse"])


def test_settings_are_checked_in_the_library_too():
    """score_run and the plots build EvalSettings as vibench eval does: the same refusals."""
    from vibench.api import MetricOptions
    from vibench.errors import UnknownNameError, VibenchError
    from vibench.evaluation.evaluate import EvalSettings

    with pytest.raises(VibenchError, match=r"^`max_diff` must be 0 or more, got -1$"):
        EvalSettings(max_diff=-1)
    with pytest.raises(VibenchError, match=r"^`delta` must be greater than 0, got 0$"):
        EvalSettings(options=MetricOptions(delta=0))
    with pytest.raises(UnknownNameError, match="unknown sync mode 'nearst'; did you mean 'nearest'"):
        EvalSettings(sync="nearst")
    with pytest.raises(UnknownNameError, match="unknown alignment 'se4'"):
        EvalSettings(align="se4")


def test_out_says_where_it_wrote_and_short_options(pair_files, tmp_path):
    ref, est = pair_files
    out, zips = tmp_path / "sub" / "r.json", tmp_path / "zips"
    res = run(
        "eval", est, "--gt", ref, "-m", "ate", "-m", "are", "-o", out, "--save-results", zips, "--quiet"
    )
    assert res.exit_code == 0, res.output
    assert len(json.loads(out.read_text())) == 2
    assert res.stderr.splitlines() == [
        f"vibench: wrote 2 evo result zip(s) to {zips}",
        f"vibench: wrote 2 record(s) to {out}",
    ]


def test_bad_options_and_output_paths_are_one_line_errors(pair_files, tmp_path):
    ref, est = pair_files
    a_file = tmp_path / "plain.txt"
    a_file.write_text("x")
    cases = {
        ("--delta-tol", "0"): "--delta-tol must be greater than 0, got 0",
        ("--delta-tol", "-0.1"): "--delta-tol must be greater than 0, got -0.1",
        ("--max-diff", "-1"): "--max-diff must be 0 or more, got -1",
        ("--max-diff", "nan"): "--max-diff must be a number, got nan",
        ("--t-offset", "nan"): "--t-offset must be a number, got nan",
        ("--t-offset", "inf"): "--t-offset must be finite, got inf",
        ("--delta", "0"): "--delta must be greater than 0, got 0",
        ("--align-frames", "0"): "--align-frames 0: an alignment is estimated from at least 3 pose pairs",
        ("--align-frames", "1"): "--align-frames 1: an alignment is estimated from at least 3 pose pairs",
        ("--out", str(tmp_path)): f"--out {tmp_path}: is a folder; name a file",
        ("--out", str(a_file / "r.json")): f"--out {a_file / 'r.json'}: {a_file} is a file, not a folder",
        ("-o", str(tmp_path / "r.xyz")): "unknown output file suffix '.xyz'",
        ("--save-results", str(a_file)): f"--save-results {a_file}: is a file; name a folder",
        ("--save-results", str(a_file / "z")): f"--save-results {a_file / 'z'}: {a_file} is a file",
    }
    before = sorted(p.name for p in tmp_path.rglob("*"))
    for args, message in cases.items():
        assert message in _bad("eval", est, "--gt", ref, *args), args
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written, no *.tmp


# ----------------------------------------------------------------------------- evo interop


def _two_methods_two_sequences(tmp_path):
    gt = tmp_path / "gt"
    pred = tmp_path / "runs"
    for k, seq in enumerate(["MH_02", "MH_04"]):
        ref = smooth_trajectory(n=400, rate=200.0, seed=k)
        write(gt, f"{seq}.txt", ref)
        for j, method in enumerate(["posenet", "mmtm"]):
            est = perturb(ref.subset(slice(0, None, 10)), seed=10 * k + j, pos_noise=0.02 * (j + 1))
            # vibench names every prediction <sequence>.tum: only the header tells them apart
            write(
                pred / method / "seed-0" / "predictions",
                f"{seq}.tum",
                est,
                {"sequence": seq, "method": method, "seed": 0, "kind": "absolute"},
            )
    return gt, pred


def test_result_zips_carry_unique_readable_estimate_names(tmp_path):
    gt, pred = _two_methods_two_sequences(tmp_path)
    zips = tmp_path / "zips"
    res = run("eval", pred, "--gt", gt, "-m", "ate", "-m", "rpe", "--save-results", zips, "-q")
    assert res.exit_code == 0, res.output
    names = {}
    for z in sorted(zips.glob("*.zip")):
        with zipfile.ZipFile(z) as zf:
            info = json.loads(zf.read("info.json"))
        names.setdefault(info["title"].split()[0], []).append(info["est_name"])
    assert names == {
        m: ["mmtm, MH_02, seed 0", "mmtm, MH_04, seed 0", "posenet, MH_02, seed 0", "posenet, MH_04, seed 0"]
        for m in ("APE", "RPE")
    }


def test_evo_res_reads_the_zips_of_two_methods_over_two_sequences(tmp_path):
    evo_res = shutil.which("evo_res")
    if evo_res is None:
        pytest.skip("evo_res (evo's command line) not on PATH")
    gt, pred = _two_methods_two_sequences(tmp_path)
    zips = tmp_path / "zips"
    res = run("eval", pred, "--gt", gt, "--save-results", zips, "--format", "json", "-q")
    assert res.exit_code == 0, res.output
    recs = {f"{r['method']}, {r['sequence']}, seed 0": r for r in json.loads(res.stdout)}
    table = tmp_path / "table.csv"
    proc = subprocess.run(
        [evo_res, *map(str, sorted(zips.glob("*.zip"))), "--save_table", str(table), "--no_warnings"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import pandas as pd

    stats = pd.read_csv(table, index_col=0)
    assert sorted(stats.index) == sorted(recs)  # legends: method, sequence, seed; no flags needed
    for name, rec in recs.items():
        assert stats.loc[name, "rmse"] == pytest.approx(rec["rmse"], rel=1e-9)


def _evo_traj_names(evo_traj, files, ref):
    """The names ``evo_traj tum FILES --ref REF`` gives the trajectories (its "name:" lines: the
    labels of its plot legend, evo.cli.traj.to_compact_name), estimates first."""
    proc = subprocess.run(
        [evo_traj, "tum", *map(str, files), "--ref", str(ref), "--no_warnings"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return [ln.split("\t", 1)[1] for ln in proc.stdout.splitlines() if ln.startswith("name:")]


def test_saved_trajectories_give_evo_traj_distinct_legends(tmp_path):
    from vibench.trajectory import read_tum

    gt, pred = _two_methods_two_sequences(tmp_path)
    out = tmp_path / "evo"
    res = run("eval", pred, "--gt", gt, "-m", "ate", "-m", "rpe", "--save-trajectories", out, "-q")
    assert res.exit_code == 0, res.output
    assert "wrote 4 estimate(s) and their ground truth for evo_traj" in res.stderr
    assert sorted(p.name for p in out.glob("*.tum")) == [
        "mmtm-MH_02-seed0.tum",
        "mmtm-MH_04-seed0.tum",
        "posenet-MH_02-seed0.tum",
        "posenet-MH_04-seed0.tum",
    ]  # once per estimate, however many metrics scored it
    assert sorted(p.name for p in (out / "groundtruth").iterdir()) == ["MH_02.tum", "MH_04.tum"]
    for method in ("posenet", "mmtm"):  # the same poses, exact stamps and header lines
        src = read_tum(pred / method / "seed-0" / "predictions" / "MH_04.tum")
        saved = read_tum(out / f"{method}-MH_04-seed0.tum")
        assert saved.meta == src.meta and np.array_equal(saved.t_ns, src.t_ns)
        assert np.array_equal(saved.xyz, src.xyz)
        # the reader normalises quaternions: a second reading may move the last bit
        assert np.allclose(saved.q, src.q, rtol=0, atol=1e-15)
    ref = read_tum(out / "groundtruth" / "MH_04.tum")
    assert np.array_equal(ref.xyz, read_tum(gt / "MH_04.txt").xyz)

    evo_traj = shutil.which("evo_traj")
    if evo_traj is None:
        pytest.skip("evo_traj (evo's command line) not on PATH")
    originals = sorted(pred.glob("*/seed-0/predictions/MH_02.tum"))
    assert _evo_traj_names(evo_traj, originals, gt / "MH_02.txt") == ["MH_02"] * 3  # the clash
    saved = sorted(out.glob("*-MH_02-*.tum"))
    assert _evo_traj_names(evo_traj, saved, out / "groundtruth" / "MH_02.tum") == [
        "mmtm-MH_02-seed0",
        "posenet-MH_02-seed0",
        "MH_02",
    ]


def test_saved_trajectory_names_are_unique_and_file_safe():
    from vibench.evaluation.evo_trajectories import trajectory_stem

    assert (
        trajectory_stem({"method": "posenet (blur:3)", "sequence": "MH_01", "seed": 2, "label": "MH_01"})
        == "posenet_blur_3-MH_01-seed2"
    )
    assert (
        trajectory_stem({"method": "orb", "sequence": "orb", "seed": None, "label": "orb"}) == "orb"
    )  # a file without header lines: its stem


def test_saved_trajectories_of_one_name_twice_are_numbered(tmp_path):
    gt, pred = _two_methods_two_sequences(tmp_path)
    copy = tmp_path / "copy"
    shutil.copytree(pred / "posenet", copy / "posenet")  # a second tree, the same headers
    out = tmp_path / "evo"
    res = run("eval", pred / "posenet", copy / "posenet", "--gt", gt, "--save-trajectories", out, "-q")
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.glob("*.tum")) == [
        "posenet-MH_02-seed0-2.tum",
        "posenet-MH_02-seed0.tum",
        "posenet-MH_04-seed0-2.tum",
        "posenet-MH_04-seed0.tum",
    ]
    blocker = tmp_path / "file"
    blocker.write_text("x")
    msg = _bad("eval", pred, "--gt", gt, "--save-trajectories", blocker)
    assert msg == f"error: --save-trajectories {blocker}: is a file; name a folder for the trajectory files"


@pytest.mark.parametrize("name", ["../../etc/passwd", "a/b", "..", "a\\b"])
def test_sequence_headers_cannot_name_paths_outside_the_gt_folder(tmp_path, name):
    gt = tmp_path / "gt"
    ref = smooth_trajectory(n=100)
    write(gt, "s.txt", ref)
    write(tmp_path, "escape.txt", ref)  # what "../escape" would reach from gt/
    est = write(tmp_path / "pred", "e.tum", perturb(ref), {"sequence": name})
    msg = _bad("eval", est, "--gt", gt)
    assert msg == (
        f"error: {est}: header 'sequence: {name}' is not a plain name (no path "
        "separators, '.' or '..'): it names a ground-truth file"
    )
