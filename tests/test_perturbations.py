"""``vibench predict --perturb``: IMU biases added to the test sequences' samples, predictions
in their own folder, scored there; the physics reference degrades by exactly the added bias."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import SMALL_SYNTHETIC
from vibench.errors import VibenchError
from vibench.samples.perturbations import ImuPerturbation, parse_perturbations, perturb_sequence
from vibench.trajectory.sequence import ImuStream, Sequence

runner = CliRunner()


def _sequence() -> Sequence:
    imu = ImuStream(np.arange(5, dtype=np.int64), np.ones((5, 3)), np.full((5, 3), 9.81))
    return Sequence("d", "s", None, lambda: None, load_imu=lambda: imu)  # type: ignore[arg-type]


def test_a_perturbation_adds_to_every_axis_and_leaves_the_original_alone():
    p = parse_perturbations(["gyro_bias=0.05", "accel_bias=-0.2"])
    assert p == ImuPerturbation(gyro_bias=0.05, accel_bias=-0.2)
    assert p.label == "gyro_bias-0.05_accel_bias--0.2"
    seq = _sequence()
    moved = perturb_sequence(seq, p)
    np.testing.assert_allclose(moved.imu.gyro, 1.05)
    np.testing.assert_allclose(moved.imu.accel, 9.61)
    np.testing.assert_allclose(seq.imu.gyro, 1.0)  # the original stream is untouched
    assert moved.meta["perturbation"] == p.label
    assert perturb_sequence(seq, parse_perturbations([])) is seq


def test_gravity_tilt_rotates_the_accelerometer_and_keeps_its_norm():
    p = parse_perturbations(["gravity_tilt=10", "accel_bias=0.0"])
    assert p.label == "gravity_tilt-10"
    seq = _sequence()  # accel (9.81, 9.81, 9.81)
    a = perturb_sequence(seq, p).imu.accel
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), np.linalg.norm(seq.imu.accel, axis=1))
    np.testing.assert_allclose(a[:, 0], 9.81)  # about x: x unchanged
    cos = np.dot(a[0, 1:], seq.imu.accel[0, 1:]) / np.linalg.norm(a[0, 1:]) ** 2
    assert np.degrees(np.arccos(cos)) == pytest.approx(10.0)
    np.testing.assert_allclose(perturb_sequence(seq, p).imu.gyro, 1.0)  # the gyroscope untouched


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("gyro_bias", "a perturbation is NAME=VALUE"),
        ("gyro_drift=0.1", "unknown perturbation 'gyro_drift'"),
        ("gyro_bias=fast", "perturbation 'gyro_bias' must be a number"),
        ("accel_bias=nan", "perturbation 'accel_bias' must be finite"),
    ],
)
def test_a_bad_perturbation_is_refused_by_name(item, message):
    with pytest.raises(VibenchError, match=message):
        parse_perturbations([item])


def test_predict_perturb_writes_its_own_folder_and_gyro_integration_degrades_by_the_bias(
    tmp_path, monkeypatch
):
    """On a perfect synthetic IMU, raw gyro integration is exact; with 0.02 rad/s added to each
    axis its per-interval error is |b| dt = 0.0346 rad/s x 50 ms = 0.0992 degrees."""
    from vibench.cli import app

    user = tmp_path / "datasets.yaml"
    user.write_text(SMALL_SYNTHETIC.format(root=tmp_path / "synthetic") + "      imu_noise: false\n")
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    runs = tmp_path / "runs"
    res = runner.invoke(app, ["train", "-m", "gyro-integration", "-d", "synthetic", "-q", "--out", str(runs)])
    assert res.exit_code == 0, res.output
    run = runs / "synthetic" / "default" / "rpr" / "gyro-integration" / "seed-0"
    res = runner.invoke(app, ["predict", str(run), "--perturb", "gyro_bias=0.02"])
    assert res.exit_code == 0, res.output
    folder = run / "predictions" / "perturb-gyro_bias-0.02"
    assert (folder / "test_0.tum").exists() and "perturbation: gyro_bias-0.02" in (
        folder / "test_0.tum"
    ).read_text()
    from vibench.engine.predict import score_run

    records = {(r["metric"], r["quantity"]): r["median"] for r in score_run(run, folder=folder)}
    clean = {
        (r["metric"], r["quantity"]): r["median"]
        for r in json.loads((run / "results.json").read_text())["records"]
    }
    assert clean[("rel", "orientation")] < 1e-3
    assert records[("rel", "orientation")] == pytest.approx(np.degrees(0.02 * np.sqrt(3) * 0.05), rel=0.02)
    res = runner.invoke(app, ["predict", str(run), "--perturb", "gyro_drift=1"])
    assert res.exit_code == 1 and "unknown perturbation 'gyro_drift'" in res.stderr
    assert "Traceback" not in res.output
