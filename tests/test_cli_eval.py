"""End-to-end tests of `vibench eval` (and the listing commands) through the real CLI."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import perturb, shared, smooth_trajectory, write
from vibench.cli import app

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def test_eval_json_records(pair_files):
    ref, est = pair_files
    res = run("eval", est, "--gt", ref, "-m", "ate", "-m", "are", "--format", "json")
    assert res.exit_code == 0, res.output
    recs = json.loads(res.stdout)
    assert [(r["metric"], r["quantity"], r["unit"]) for r in recs] == [
        ("ate", "translation", "m"), ("are", "rotation", "deg")]
    for key in ("estimate", "reference", "metric", "quantity", "unit", "align", "scale", "pairs",
                "max_diff", "rmse", "mean", "median", "std", "min", "max"):
        assert key in recs[0]
    assert recs[0]["align"] == "se3" and recs[0]["max_diff"] == 0.01 and recs[0]["pairs"] == 400


@pytest.mark.parametrize("fmt,marker", [("markdown", "| label |"), ("latex", "\\toprule"),
                                        ("csv", "estimate,reference"), ("table", "rmse")])
def test_eval_formats(pair_files, fmt, marker):
    ref, est = pair_files
    res = run("eval", est, "--gt", ref, "--format", fmt)
    assert res.exit_code == 0, res.output
    assert marker in res.stdout


def test_eval_out_file_format_from_suffix(pair_files, tmp_path):
    ref, est = pair_files
    for name, check in (("r.json", lambda t: json.loads(t)[0]["metric"] == "ate"),
                        ("r.csv", lambda t: t.startswith("estimate,")),
                        ("r.tex", lambda t: "\\bottomrule" in t),
                        ("r.md", lambda t: t.startswith("| label"))):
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
    res = run("eval", shared("euroc/V1_02_medium/V102.txt"), "--gt", tmp_path / "euroc",
              "--duplicates", "first", "--format", "json")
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
        assert {"info.json", "stats.json", "error_array.npy", "timestamps.npy",
                "alignment_transformation_sim3.npy"} <= names
    from evo.tools import file_interface

    loaded = file_interface.load_res_file(str(zips[0]))
    rec = json.loads(run("eval", est, "--gt", ref, "--format", "json").stdout)[0]
    assert loaded.stats["rmse"] == pytest.approx(rec["rmse"], rel=1e-12)
    assert len(loaded.np_arrays["error_array"]) == rec["pairs"]
    evo_res = shutil.which("evo_res")
    if evo_res is None:
        pytest.skip("evo_res not on PATH")
    table = tmp_path / "table.csv"
    proc = subprocess.run([evo_res, str(zips[0]), "--save_table", str(table), "--no_warnings"],
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, proc.stderr
    assert f"{rec['rmse']:.6f}"[:6] in table.read_text()


def test_posyaw_and_align_frames_from_cli(pair_files):
    ref, est = pair_files
    res = run("eval", est, "--gt", ref, "--align", "posyaw", "--align-frames", "50", "--format",
              "json")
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
    assert "--align-frames 2: se3 alignment needs at least 3 pose pairs" in msg
    # a batch where the second file is bad writes nothing at all
    assert "bad.txt" in _bad("eval", est, bad, "--gt", ref, "--out", out,
                             "--save-results", tmp_path / "zips")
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
    res = run("metrics", "--json")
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
    rows = {line.split("│")[1].strip(): line for line in run("methods").stdout.splitlines()
            if line.count("│") > 3}
    assert "apr*, rpr" in rows["mmtm"] and "apr*" not in rows["posenet"]  # the default task starred


def test_python_dash_m_entry_point(pair_files):
    ref, est = pair_files
    proc = subprocess.run([sys.executable, "-m", "vibench", "eval", str(est), "--gt", str(ref),
                           "--format", "json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)[0]["pairs"] == 400
