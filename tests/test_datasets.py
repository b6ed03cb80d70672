"""datasets.yaml, the dataset loaders, `vibench data check` and ground truth found by header."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import shared, write_euroc_sequence
from vibench.cli import app
from vibench.data.loaders import DatasetMissingError, make_loader, open_dataset
from vibench.data.registry import get_dataset, load_registry
from vibench.errors import InputFileError, UnknownNameError, VibenchError
from vibench.trajectory.sequence import SequenceWarning

runner = CliRunner()


def test_shipped_splits_follow_the_paper():
    reg = load_registry()
    assert set(reg) == {"euroc", "tumvi", "penncosyvio", "industryvi", "synthetic", "synthetic-euroc"}
    apr = reg["euroc"].split("apr")
    assert apr.train == ("MH_01", "MH_03", "MH_05") and apr.test == ("MH_02", "MH_04")
    rpr = reg["euroc"].split("rpr")
    assert rpr.train == ("MH_01", "MH_03", "MH_05", "V1_02", "V2_01", "V2_03")
    assert rpr.test == ("MH_02", "MH_04", "V1_01", "V1_03", "V2_02")
    assert reg["penncosyvio"].split("apr", "fast").train == ("af",)
    assert reg["penncosyvio"].split("rpr", "slow").test == ("bs",)
    assert set(reg["industryvi"].splits["apr"]) == {
        "train1-test1",
        "train1-test2",
        "train2-test1",
        "train2-test2",
    }
    for cfg in reg.values():
        for task in cfg.splits.values():
            for split in task.values():
                assert not set(split.test) & set(split.train)
                assert split.val_fraction == 0.1


def test_root_expansion_and_override(monkeypatch, tmp_path):
    monkeypatch.setenv("VIBENCH_DATA", str(tmp_path / "d"))
    assert get_dataset("euroc").root == tmp_path / "d" / "euroc"
    monkeypatch.delenv("VIBENCH_DATA")
    assert str(get_dataset("euroc").root).endswith(".vibench/data/euroc")
    assert get_dataset("euroc", data_root=tmp_path).root == tmp_path


def _user_file(tmp_path, text):
    path = tmp_path / "datasets.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "body,pattern",
    [
        ("datasets:\n  x: {sequences: [a]}\n", "lacks the required field 'loader'"),
        (
            "datasets:\n  x: {loader: euroc, sequences: [a], splits: {apr: {d: {train: [a], test: [b]}}}}\n",
            "unknown sequence in .*'b'",
        ),
        (
            "datasets:\n  x: {loader: euroc, sequences: [a, b], "
            "splits: {apr: {d: {train: [a], test: [a]}}}}\n",
            "a is in test and in train",
        ),
        (
            "datasets:\n  x: {loader: euroc, sequences: [a], splits: {aprr: {d: {train: [a], test: [a]}}}}\n",
            "did you mean 'apr'",
        ),
        ("datasets:\n  x: {loader: euroc, sequencs: [a]}\n", "did you mean 'sequences'"),
        ("datasets:\n  x: [\n", r"datasets.yaml:\d+: not valid YAML"),
    ],
)
def test_schema_errors_are_clear(tmp_path, body, pattern):
    path = _user_file(tmp_path, body)
    with pytest.raises(VibenchError, match=pattern):
        load_registry(path)


_E = "datasets:\n  x: {loader: euroc, sequences: [a, b], %s}\n"


@pytest.mark.parametrize(
    "body,message",
    [
        (_E % "rates: {camera: fast}", "datasets.x.rates.camera (Hz) must be a number, got 'fast'"),
        (_E % "rates: [20]", "datasets.x.rates must be a mapping, got a list"),
        (_E % "rates: {camera: -20}", "datasets.x.rates.camera (Hz) must be > 0, got -20"),
        (_E % "rates: {camera: .nan}", "datasets.x.rates.camera (Hz) must be > 0, got nan"),
        (_E % "rates: {imu: true}", "datasets.x.rates.imu (Hz) must be a number, got true/false"),
        (_E % "validation: 0.1", "datasets.x.validation must be a mapping, got float 0.1"),
        (_E % "validation: {fraction: lots}", "datasets.x.validation.fraction must be a number"),
        (_E % "validation: {fraction: 1.5}", "datasets.x.validation.fraction must be in [0, 1), got 1.5"),
        (_E % "validation: {fractoin: 0.2}", "did you mean 'fraction'"),
        (_E % "splits: [apr]", "datasets.x.splits must be a mapping, got a list"),
        (_E % "splits: {apr: [a]}", "datasets.x.splits.apr must map split names to train/test lists"),
        (_E % "splits: {apr: {d: [a]}}", "datasets.x.splits.apr.d needs 'train' and 'test' lists"),
        (
            _E % "splits: {apr: {d: {train: a, test: [{b: 1}]}}}",
            "datasets.x.splits.apr.d.test must be a list of sequence names, got a list",
        ),
        (
            _E % "splits: {apr: {d: {train: [a], test: 3.5}}}",
            "datasets.x.splits.apr.d.test must be a list of sequence names, got float 3.5",
        ),
        (
            _E % "splits: {apr: {d: {train: [a], test: [b], val_fraction: x}}}",
            "datasets.x.splits.apr.d.val_fraction must be a number, got 'x'",
        ),
        (_E % "splits: {apr: {d: {train: [a], test: [b], vall: [a]}}}", "did you mean 'val'"),
        (_E % "options: [1, 2]", "datasets.x.options must be a mapping, got a list"),
        (_E % "recipe: fast", "datasets.x.recipe must be a mapping, got 'fast'"),
        (_E % "summary: {a: 1}", "datasets.x.summary must be a name (text), got a mapping"),
        (_E % "root: [a]", "datasets.x.root must be a name (text), got a list"),
        ("datasets:\n  x: {loader: [euroc], sequences: [a]}\n", "datasets.x.loader must be a name"),
        (
            "datasets:\n  x: {loader: euroc, sequences: 3}\n",
            "datasets.x.sequences must be a non-empty mapping name -> folder",
        ),
        (
            "datasets:\n  x: {loader: euroc, sequences: {a: [f]}}\n",
            "datasets.x.sequences.a (its folder) must be a name (text), got a list",
        ),
        (
            "datasets:\n  x: {loader: euroc, sequences: {a: }}\n",
            "datasets.x.sequences.a (its folder) must be a name (text), got nothing",
        ),
        ("datasets:\n  x: 3\n", "datasets.x must be a mapping, got int 3"),
        ("datasets: [x]\n", "expected a top-level 'datasets:' mapping"),
        ("- a\n- b\n", "expected a top-level 'datasets:' mapping"),
        (
            "datasets:\n  x:\n    loader: euroc\n    loader: tum\n    sequences: [a]\n",
            r"datasets.yaml:4: not valid YAML: duplicate key 'loader'",
        ),
        (
            "datasets:\n  x: {loader: euroc, sequences: [a]}\n  x: {loader: tum, sequences: [b]}\n",
            r"datasets.yaml:3: not valid YAML: duplicate key 'x'",
        ),
        ("datasets:\n  x: {loader: euroc, sequences: {a: f, a: g}}\n", "duplicate key 'a'"),
    ],
)
def test_malformed_values_name_file_and_field(tmp_path, body, message):
    path = _user_file(tmp_path, body)
    with pytest.raises(InputFileError) as info:
        load_registry(path)
    text = str(info.value)
    assert text.startswith(str(path)) and message in text, text
    assert "\n" not in text
    # the CLI: one line, non-zero exit, no traceback
    res = runner.invoke(app, ["data", "check", "x", "--datasets", str(path)])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert res.stderr.strip().splitlines() == [f"error: {text}"]


def test_a_folder_or_a_binary_file_as_the_datasets_file(tmp_path):
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(InputFileError, match=r"dir.yaml: is a folder; `datasets`"):
        load_registry(tmp_path / "dir.yaml")
    (tmp_path / "bin.yaml").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(InputFileError, match=r"bin.yaml: not a text file"):
        load_registry(tmp_path / "bin.yaml")
    (tmp_path / "nul.yaml").write_bytes(b"datasets:\x00\n")
    with pytest.raises(InputFileError, match=r"nul.yaml: not a text file \(it holds NUL bytes\)"):
        load_registry(tmp_path / "nul.yaml")
    res = runner.invoke(app, ["data", "check", "x", "--datasets", str(tmp_path / "dir.yaml")])
    assert res.exit_code == 1 and res.stderr.count("\n") == 1 and "Traceback" not in res.output


def test_unknown_loader_errors_when_used(tmp_path):
    path = _user_file(tmp_path, "datasets:\n  x: {loader: eurok, sequences: [a]}\n")
    cfg = load_registry(path)["x"]
    with pytest.raises(UnknownNameError, match="did you mean 'euroc'"):
        make_loader(cfg)


def test_missing_dataset_says_where_and_how(tmp_path):
    loader = open_dataset("euroc", data_root=tmp_path / "nowhere")
    with pytest.raises(DatasetMissingError) as info:
        loader.prepare()
    msg = str(info.value)
    assert str(tmp_path / "nowhere") in msg and "VIBENCH_DATA" in msg
    assert "ethz" in msg and "'synthetic' dataset needs no download" in msg


def test_euroc_imu_and_camera_are_read_exactly():
    root = shared("euroc/V1_01_easy_imu").parent
    cfg = get_dataset("euroc", data_root=root)
    cfg.sequences["V1_01"] = "V1_01_easy_imu"
    seq = make_loader(cfg).sequence("V1_01")
    imu = seq.imu
    assert len(imu) == 29120 and imu.t_ns.dtype == np.int64
    assert imu.t_ns[0] == 1403715273262142976
    np.testing.assert_allclose(
        imu.gyro[0], [-0.0020943951023931952, 0.017453292519943295, 0.07749261878854824]
    )
    np.testing.assert_allclose(imu.accel[0], [9.0874956666666655, 0.13075533333333333, -3.6938381666666662])
    assert imu.rate_hz == 200 and imu.noise["gyroscope_noise_density"] == pytest.approx(1.6968e-4)
    cam = seq.camera
    assert len(cam) == 95 and cam.paths[0].name == "1403715273262142976.png"
    assert cam.intrinsics == (458.654, 457.296, 367.215, 248.375) and cam.resolution == (752, 480)
    assert cam.T_BS[0, 3] == pytest.approx(-0.0216401454975)
    with pytest.raises(InputFileError, match="state_groundtruth_estimate0/data.csv: no such file"):
        _ = seq.groundtruth


# ----------------------------------------------------------------------------- a tiny EuRoC dataset


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    root = tmp_path / "tiny"
    for name in ("s1", "s2"):
        write_euroc_sequence(root, name)
    path = _user_file(
        tmp_path,
        f"""
datasets:
  tiny:
    loader: euroc
    root: {root}
    rates: {{camera: 20, imu: 200, groundtruth: 200}}
    sequences: [s1, s2]
    splits: {{apr: {{default: {{train: [s1], test: [s2]}}}}}}
""",
    )
    monkeypatch.setenv("VIBENCH_DATASETS", str(path))
    return root


def test_data_check_passes_on_a_good_dataset(tiny):
    res = runner.invoke(app, ["data", "check", "tiny", "-f", "json"])
    assert res.exit_code == 0, res.output
    reports = json.loads(res.stdout)
    assert [r["ok"] for r in reports] == [True, True]
    assert reports[0]["camera_frames"] == 80 and reports[0]["imu_samples"] == 800
    assert reports[0]["imu_rate"] == pytest.approx(200.0)
    assert reports[0]["camera_coverage"] == 1.0


@pytest.mark.parametrize(
    "problem,pattern",
    [
        (dict(drop_image=3), "1 of 80 images listed in data.csv are missing"),
        (dict(imu_rate=100.0), "IMU rate 100.0 Hz is far from the declared 200 Hz"),
        (dict(gt_offset=100.0), "ground truth does not cover any camera timestamp"),
    ],
)
def test_data_check_finds_problems(tiny, problem, pattern):
    shutil.rmtree(tiny / "s2")
    write_euroc_sequence(tiny, "s2", **problem)
    res = runner.invoke(app, ["data", "check", "tiny"])
    assert res.exit_code == 1
    assert pattern in res.stdout.replace("\n", " ") or pattern in res.stdout
    assert "1 of 2 sequences of 'tiny' have problems (s2)" in res.stderr


def test_data_check_says_which_method_kinds_a_sequence_can_feed(tiny):
    for seq in ("s1", "s2"):
        shutil.rmtree(tiny / seq / "mav0" / "imu0")
    expected = tiny / "s1" / "mav0" / "imu0" / "data.csv"
    res = runner.invoke(app, ["data", "check", "tiny", "-f", "json"])
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout)[0]
    assert rep["usable_by"] == {"visual": True, "inertial": False, "visual-inertial": False}
    assert rep["missing_inputs"] == {"imu": str(expected)} and rep["imu_samples"] == 0
    res = runner.invoke(app, ["data", "check", "tiny"])
    assert res.exit_code == 0, res.output
    out = " ".join(res.stdout.split())
    assert "ok for visual methods" in out and "[green]" not in out
    assert "no IMU data (expected" in out and "not usable by inertial or visual-inertial methods" in out
    assert "imu0/data.csv" in out.replace(" ", "")
    res = runner.invoke(app, ["data", "check", "tiny", "--method", "imunet"])
    assert res.exit_code == 1
    assert res.stderr.strip().splitlines() == [
        f"error: method 'imunet' needs imu: 2 of 2 sequences of 'tiny' lack it (s1, s2; e.g. s1: "
        f"no imu at {expected})"
    ]
    assert runner.invoke(app, ["data", "check", "tiny", "--method", "posenet"]).exit_code == 0
    shutil.rmtree(tiny / "s2" / "mav0" / "cam0")
    res = runner.invoke(app, ["data", "check", "tiny", "--method", "ssf", "-f", "json"])
    assert res.exit_code == 1 and "needs camera and imu" in res.stderr
    assert json.loads(res.stdout)[1]["usable_by"] == {
        "visual": False,
        "inertial": False,
        "visual-inertial": False,
    }


def test_data_check_decodes_a_sample_of_the_images(tiny):
    frames = sorted((tiny / "s2" / "mav0" / "cam0" / "data").iterdir())
    frames[-1].write_bytes(b"\x89PNG\r\n\x1a\n but then nothing")
    res = runner.invoke(app, ["data", "check", "tiny", "-f", "json"])
    assert res.exit_code == 1
    reports = json.loads(res.stdout)
    assert reports[0]["ok"] and reports[0]["images_decoded"] == 5
    assert reports[1]["errors"] == [f"image {frames[-1]} cannot be decoded (corrupt or not an image)"]
    assert "1 of 2 sequences of 'tiny' have problems (s2)" in res.stderr


def test_data_check_shows_warnings_without_json(tiny):
    shutil.rmtree(tiny / "s2")
    write_euroc_sequence(tiny, "s2", gt_offset=1.0)  # ground truth starts 0.9 s after the camera
    res = runner.invoke(app, ["data", "check", "tiny"])
    assert res.exit_code == 0, res.output
    out = " ".join(res.stdout.split())
    assert "18 camera stamps outside the ground truth (dropped when loading)" in out
    assert "180 IMU stamps outside the ground truth" in out


def test_bad_csv_row_names_file_and_line(tiny):
    csv = tiny / "s1" / "mav0" / "imu0" / "data.csv"
    lines = csv.read_text().splitlines()
    lines[5] = "1403715273287142976,0.1,0.2"
    csv.write_text("\n".join(lines) + "\n")
    seq = open_dataset("tiny").sequence("s1")
    with pytest.raises(InputFileError, match=r"imu0/data.csv:6: expected 7 columns"):
        _ = seq.imu


def test_frames_outside_ground_truth_are_dropped_with_a_count(tmp_path):
    root = tmp_path / "d"
    write_euroc_sequence(root, "s", gt_offset=2.0)
    from vibench.data.euroc import load_sequence

    seq = load_sequence("d", "s", root / "s")
    with pytest.warns(SequenceWarning, match=r"\d+ of 80 camera frames lie outside"):
        idx = seq.frame_index
    assert 0 < len(idx) < 80
    poses = seq.frame_poses
    assert len(poses) == len(idx)
    # interpolated ground truth at the frame stamps (linear position between 200 Hz poses)
    gt = seq.groundtruth
    k = np.searchsorted(gt.t_ns, poses.t_ns[0])
    frac = (poses.t_ns[0] - gt.t_ns[k - 1]) / (gt.t_ns[k] - gt.t_ns[k - 1])
    np.testing.assert_allclose(poses.xyz[0], gt.xyz[k - 1] + frac * (gt.xyz[k] - gt.xyz[k - 1]))


def test_sequence_without_camera_loads_for_inertial_methods(tmp_path):
    root = tmp_path / "d"
    mav0 = write_euroc_sequence(root, "s")
    shutil.rmtree(mav0 / "cam0")
    from vibench.data.euroc import load_sequence

    seq = load_sequence("d", "s", root / "s")
    assert seq.camera is None and not seq.has_camera and seq.has_imu
    assert len(seq.imu_poses) == 800


def test_eval_finds_ground_truth_from_header(tiny, tmp_path):
    from vibench.trajectory import write_tum

    seq = open_dataset("tiny").sequence("s2")
    est = seq.groundtruth.subset(slice(0, None, 10))
    est = est.with_poses(est.xyz + 0.01, est.q)
    est.meta = {}
    write_tum(tmp_path / "pred.tum", est, {"dataset": "tiny", "sequence": "s2", "method": "x"})
    res = runner.invoke(app, ["eval", str(tmp_path / "pred.tum"), "--format", "json", "--align", "none"])
    assert res.exit_code == 0, res.output
    (rec,) = json.loads(res.stdout)
    assert rec["reference"].endswith("s2/mav0/state_groundtruth_estimate0/data.csv")
    assert rec["rmse"] == pytest.approx(np.sqrt(3) * 0.01)


# ----------------------------------------------------------------------------- PennCOSYVIO


def test_penncosyvio_layout(tmp_path):
    pose = shared("penncosyvio/af/pose.txt")
    root = tmp_path / "pc"
    (root / "ground_truth" / "af").mkdir(parents=True)
    shutil.copy(pose, root / "ground_truth" / "af" / "pose.txt")
    vi = root / "visensor" / "af"
    vi.mkdir(parents=True)
    t = np.arange(0.0, 10.0, 0.005)
    imu = np.column_stack(
        [
            t,
            np.full_like(t, 1.0),
            np.full_like(t, 2.0),
            np.full_like(t, 9.8),
            np.full_like(t, 0.1),
            np.full_like(t, 0.2),
            np.full_like(t, 0.3),
        ]
    )
    np.savetxt(vi / "imu.txt", imu)
    (vi / "timestamps_cameras.txt").write_text("\n".join(f"{k + 1} {k * 0.05:.3f}" for k in range(40)))
    seq = open_dataset("penncosyvio", data_root=root).sequence("af")
    assert len(seq.groundtruth) == 2885 and seq.groundtruth.t_ns[0] == 18278000
    np.testing.assert_allclose(seq.imu.accel[0], [1.0, 2.0, 9.8])  # accelerometer first in the file
    np.testing.assert_allclose(seq.imu.gyro[0], [0.1, 0.2, 0.3])
    assert seq.imu.rate_hz == pytest.approx(200.0)
    assert len(seq.camera) == 40 and seq.camera.paths[1].name == "frame_0002.png"
    assert seq.camera.t_ns[1] == 50_000_000
    np.testing.assert_array_equal(seq.imu.T_BS, np.eye(4))  # no imu.yaml: the identity
    # imu.yaml beside imu.txt gives the VI sensor's IMU -> rig extrinsic (the ground truth's frame)
    (vi / "imu.yaml").write_text(
        "T_BS:\n  cols: 4\n  rows: 4\n  data: [0, -1, 0, 0.1, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
    )
    seq = open_dataset("penncosyvio", data_root=root).sequence("af")
    np.testing.assert_array_equal(seq.imu.T_BS[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert seq.imu.T_BS[0, 3] == 0.1


def test_data_synth_cli_writes_a_dataset_that_passes_check(tmp_path):
    out = tmp_path / "synthetic"
    res = runner.invoke(app, ["data", "synth", "--out", str(out), "--size", "16x16", "--duration", "2", "-q"])
    assert res.exit_code == 0, res.output
    assert "6 sequence(s)" in res.stdout
    res = runner.invoke(app, ["data", "check", "synthetic", "--data-root", str(out), "-f", "json"])
    assert res.exit_code == 0, res.output
    reports = json.loads(res.stdout)
    assert all(r["ok"] for r in reports) and reports[0]["camera_frames"] == 40
    res = runner.invoke(app, ["data", "synth", "--out", str(out), "--size", "16by16"])
    assert res.exit_code == 1 and "--size expects WxH" in res.stderr
    res = runner.invoke(app, ["data", "synth", "euroc"])
    assert res.exit_code == 1 and "not 'synthetic'" in res.stderr


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("[leave-one-in]", "datasets.d.cross_validation.rpr: unknown generator 'leave-one-in'"),
        ("[swap other]", "swap names split 'other', which rpr does not have (it has: default)"),
        ("[swap default, swap default]", None),
        ("{a: 1}", "expected a list of generators"),
    ],
)
def test_cross_validation_generators_are_checked(spec, message):
    import yaml

    from vibench.data.registry import parse_entry

    raw = yaml.safe_load(
        "loader: euroc\nsequences: {a: a, b: b, c: c}\n"
        f"splits: {{rpr: {{default: {{train: [a, b], test: [c]}}}}}}\ncross_validation: {{rpr: {spec}}}\n"
    )
    if message is None:  # the same generator twice makes the same split: harmless
        cfg = parse_entry("d", raw, "mine.yaml")
        assert set(cfg.splits["rpr"]) == {"default", "default-swapped"}
        assert cfg.splits["rpr"]["default-swapped"].train == ("c",)
        return
    with pytest.raises(InputFileError, match="mine.yaml") as err:
        parse_entry("d", raw, "mine.yaml")
    assert message in str(err.value)


def test_vibench_datasets_lists_the_generated_splits():
    res = CliRunner().invoke(app, ["datasets", "-f", "json"])
    assert res.exit_code == 0, res.output
    (euroc,) = [d for d in json.loads(res.stdout) if d["name"] == "euroc"]
    assert "default-swapped" in json.dumps(euroc) and "loo-V2_03" in json.dumps(euroc)
