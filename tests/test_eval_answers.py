"""`vibench eval` answers as an evo user reads them (issue #32, first section): an estimate is never
scored against itself, `pairs` is evo's "Compared N", the Sim(3) scale is shown, each metric's
primary statistic leads, and every format names its rows as the terminal does."""

from __future__ import annotations

import json
import shutil

import pytest
from typer.testing import CliRunner

from conftest import shared
from vibench.cli import app
from vibench.evaluation import report

runner = CliRunner()


def run(*args, env=None):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False, env=env)


def _tum_folder(tmp_path, *names):
    folder = tmp_path / "tum"
    folder.mkdir()
    for name in names:
        shutil.copy(shared(f"tum/{name}"), folder / name)
    return folder


def test_an_estimate_in_the_ground_truth_folder_gets_the_other_file(tmp_path):
    folder = _tum_folder(tmp_path, "freiburg1_xyz-rgbdslam.txt", "freiburg1_xyz-groundtruth.txt")
    res = run("eval", folder / "freiburg1_xyz-rgbdslam.txt", "--gt", folder, "-f", "json")
    assert res.exit_code == 0, res.output
    rec = json.loads(res.stdout)[0]
    assert rec["reference"].endswith("freiburg1_xyz-groundtruth.txt")
    assert rec["rmse"] == pytest.approx(0.013470, abs=5e-7)  # evo_ape tum gt est -a


def test_an_estimate_that_is_the_only_candidate_is_refused_in_one_line(tmp_path):
    folder = _tum_folder(tmp_path, "freiburg1_xyz-rgbdslam.txt")
    res = run("eval", folder / "freiburg1_xyz-rgbdslam.txt", "--gt", folder)
    assert res.exit_code != 0
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "is this estimate itself" in lines[0], res.output
    # the same file named as the reference, and a copy of the same bytes under the sequence's name
    res = run("eval", folder / "freiburg1_xyz-rgbdslam.txt", "--gt", folder / "freiburg1_xyz-rgbdslam.txt")
    assert res.exit_code != 0 and "never scored against itself" in res.output
    other = tmp_path / "est"
    other.mkdir()
    shutil.copy(folder / "freiburg1_xyz-rgbdslam.txt", other / "freiburg1_xyz-rgbdslam.txt")
    res = run("eval", other / "freiburg1_xyz-rgbdslam.txt", "--gt", folder)
    assert res.exit_code != 0 and "is this estimate itself" in res.output


def test_a_folder_scored_against_itself_skips_its_references(tmp_path):
    folder = _tum_folder(
        tmp_path,
        "freiburg1_xyz-rgbdslam.txt",
        "freiburg1_xyz-groundtruth.txt",
        "freiburg1_xyz-ORB_kf_mono.txt",
    )
    res = run("eval", folder, "--gt", folder, "-f", "json", "--align", "sim3")
    assert res.exit_code == 0, res.output
    recs = {r["label"]: r for r in json.loads(res.stdout)}
    assert set(recs) == {"freiburg1_xyz-rgbdslam", "freiburg1_xyz-ORB_kf_mono"}
    assert recs["freiburg1_xyz-ORB_kf_mono"]["rmse"] == pytest.approx(0.009755, abs=5e-7)  # evo -as


def _evo_compared(delta, unit):
    from evo.core import metrics, sync
    from evo.tools import file_interface

    ref = file_interface.read_euroc_csv_trajectory(str(shared("euroc/V1_02_medium/V102_groundtruth.csv")))
    est = file_interface.read_tum_trajectory_file(str(shared("euroc/V1_02_medium/V102.txt")))
    ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta, unit, 0.1, all_pairs=False)
    rpe.process_data((ref, est))
    return len(rpe.error)


@pytest.mark.parametrize("delta, unit", [("1", "frames"), ("10", "m")])
def test_rpe_pairs_are_evos_compared_count_in_every_table(delta, unit):
    from evo.core.metrics import Unit

    expected = _evo_compared(float(delta), Unit.frames if unit == "frames" else Unit.meters)
    assert expected == (797 if unit == "frames" else 7)
    args = [
        "eval",
        shared("euroc/V1_02_medium/V102.txt"),
        "--gt",
        shared("euroc/V1_02_medium/V102_groundtruth.csv"),
    ]
    args += ["-m", "rpe", "--delta", delta, "--delta-unit", unit]
    table = run(*args, env={"TERMINAL_WIDTH": "80"})
    assert table.exit_code == 0, table.output
    row = next(ln for ln in table.stdout.splitlines() if ln.startswith("V102"))
    head = next(ln for ln in table.stdout.splitlines() if ln.startswith("estimate"))
    assert row.split()[head.split().index("pairs")] == str(expected), table.stdout
    md = run(*args, "-f", "markdown").stdout.splitlines()
    cells = [c.strip() for c in md[2].split("|")[1:-1]]
    assert cells[md[0].split("|")[1:-1].index(" pairs ")] == str(expected)
    assert json.loads(run(*args, "-f", "json").stdout)[0]["count"] == expected


def test_sim3_scale_is_in_the_table():
    args = [
        "eval",
        shared("euroc/V1_02_medium/V102.txt"),
        "--gt",
        shared("euroc/V1_02_medium/V102_groundtruth.csv"),
    ]
    res = run(*args, "--align", "sim3", env={"TERMINAL_WIDTH": "80"})
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    head = next(ln for ln in lines if ln.startswith("estimate")).split()
    row = next(ln for ln in lines if ln.startswith("V102")).split()
    assert row[head.index("scale")] == "0.9797"  # evo_ape -as: scale correction 0.97970
    assert row[head.index("rmse*")] == "0.08384"  # evo: 0.083841
    assert "scale: the alignment's scale correction" in res.stdout
    assert max(len(ln) for ln in lines) <= 80, res.stdout
    # without a scale, no scale column
    plain = run(*args, env={"TERMINAL_WIDTH": "80"}).stdout
    assert "scale" not in plain


def test_each_metrics_primary_statistic_leads_and_footers_say_only_what_applies():
    args = ["eval", shared("kitti/KITTI_00_ORB.txt"), "--gt", shared("kitti/KITTI_00_gt.txt"), "-m", "kitti"]
    md = run(*args, "-f", "markdown").stdout.splitlines()
    head = [c.strip() for c in md[0].split("|")[1:-1]]
    first = head.index("pairs") + 1
    assert head[first] == "mean*" and "rmse" in head[first + 1 :]
    assert "association: by index" in md[-1] and "within" not in md[-1]
    row = [c.strip() for c in md[2].split("|")[1:-1]]
    assert row[head.index("quantity")] == "translation"
    assert float(row[first]) == pytest.approx(0.6997, abs=1e-4)  # the KITTI devkit's mean t_rel (%)


def test_mixed_primary_statistics_are_marked_per_cell():
    args = [
        "eval",
        shared("euroc/V1_02_medium/V102.txt"),
        "--gt",
        shared("euroc/V1_02_medium/V102_groundtruth.csv"),
    ]
    md = run(*args, "-m", "ate", "-m", "med", "-f", "markdown").stdout.splitlines()
    head = [c.strip() for c in md[0].split("|")[1:-1]]
    first = head.index("pairs") + 1
    assert head[first : first + 2] == ["rmse", "median"]
    rows = [[c.strip() for c in ln.split("|")[1:-1]] for ln in md[2:5]]
    assert rows[0][first].endswith("*") and not rows[0][first + 1].endswith("*")  # ate: rmse
    assert rows[1][first + 1].endswith("*") and not rows[1][first].endswith("*")  # med: median


def test_markdown_and_latex_keep_row_identity(tmp_path):
    res = run("example", tmp_path / "demo")
    assert res.exit_code == 0, res.output
    demo = tmp_path / "demo"
    md = run("eval", demo / "predictions", "--gt", demo / "gt", "-f", "markdown").stdout
    tex = run("eval", demo / "predictions", "--gt", demo / "gt", "-f", "latex").stdout
    names = [ln.split("|")[1].strip() for ln in md.splitlines()[2:] if ln.startswith("| ")]
    assert len(names) == len(set(names)) >= 6, names  # no two rows read alike
    assert all(name.count("/") == 2 and "/seed-" in name for name in names), names
    for name in names:
        assert report._tex(name) in tex


def test_info_checks_real_files_and_their_overlap():
    v102, gt = shared("euroc/V1_02_medium/V102.txt"), shared("euroc/V1_02_medium/V102_groundtruth.csv")
    res = run("info", v102, gt, "-f", "json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    est, ref = doc["files"]
    assert (est["format"], est["poses"], est["duplicate_stamps"]) == ("tum", 807, 4)
    assert (ref["format"], ref["poses"], ref["duplicate_stamps"]) == ("euroc", 16702, 0)
    assert ref["rate_hz"] == pytest.approx(200.0, rel=1e-3) and est["rate_hz"] == pytest.approx(
        10.0, rel=0.01
    )
    assert ref["duration"] == pytest.approx(83.5, abs=0.05)
    assert "wxyz" in ref["convention"] and "xyzw" in est["convention"]
    assert any("repeat the previous pose's timestamp" in w for w in est["warnings"])
    assert doc["overlap"]["pairs"] == 798  # evo: 798 pairs within 0.01 s
    assert doc["overlap"]["max_time_difference"] < 0.01
    mono = run("info", shared("tum/freiburg1_xyz-ORB_kf_mono.txt"), "-f", "json")
    keyframes = json.loads(mono.stdout)["files"][0]
    assert keyframes["poses"] == 32 and keyframes["gaps"] > 0  # keyframes: irregular by nature
    kitti = json.loads(run("info", shared("kitti/KITTI_00_gt.txt"), "-f", "json").stdout)["files"][0]
    assert kitti["path_length"] == pytest.approx(3724.19, abs=0.01) and kitti["stamped"]
    table = run("info", v102, gt, env={"TERMINAL_WIDTH": "80"})
    assert table.exit_code == 0 and max(len(ln) for ln in table.stdout.splitlines()) <= 80
    assert "798 within 0.01 s" in table.stdout


def test_evo_order_short_options_verbose_detail_and_plot(tmp_path):
    from vibench.plot import style as st

    gt, est = shared("euroc/V1_02_medium/V102_groundtruth.csv"), shared("euroc/V1_02_medium/V102.txt")
    figure = tmp_path / "traj.png"
    res = run("eval", "euroc", gt, est, "-as", "-v", "-f", "json", "--plot", figure, "--plane", "xz")
    assert res.exit_code == 0, res.output
    rec = json.loads(res.stdout)[0]
    assert rec["estimate"] == str(est) and rec["reference"] == str(gt)  # evo's order: ref, est
    assert rec["align"] == "sim3" and rec["scale"] == pytest.approx(0.97970, abs=5e-6)
    assert rec["rmse"] == pytest.approx(0.083841, abs=5e-7)
    assert "evo's order: reference first" in res.stderr
    detail = next(ln for ln in res.stderr.splitlines() if ln.startswith("V102.txt vs V102_groundtruth.csv"))
    assert "798 pairs (nearest within 0.01 s, max time difference" in detail
    assert "sim3 alignment: scale 0.97970" in detail and "rotation" in detail and "translation" in detail
    assert figure.stat().st_size > 10_000 and st.format_of(figure) == "png"
    for flags, mode in ((["-a"], "se3"), (["-s"], "scale"), (["-a", "--correct-scale"], "sim3")):
        res = run("eval", est, "--gt", gt, *flags, "-f", "json")
        assert json.loads(res.stdout)[0]["align"] == mode
    res = run("eval", est, "--gt", gt, "-a", "--align", "posyaw")
    assert res.exit_code != 0 and "not both" in res.stderr
    res = run("eval", est, "--gt", gt, "--plot", tmp_path / "t.gif")
    assert res.exit_code != 0 and ".gif" in res.stderr and not (tmp_path / "t.gif").exists()
