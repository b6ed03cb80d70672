"""The physics references ``gyro-integration`` and ``gyro-calibrated``: gyroscope integration on
hand-built IMU streams (exact where the rate is linear between samples; degraded by exactly the
bias it does not know), its bias Jacobian and the least-squares bias fit, on the generator's
noise-free and biased IMU, on real EuRoC samples, and end to end through ``vibench train``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from conftest import SMALL_SYNTHETIC, shared
from vibench import geometry
from vibench import samples as S
from vibench.data.euroc import load_sequence
from vibench.data.synth import SynthRecipe, generate
from vibench.inertial import (
    apply_bias,
    bias_normal_equations,
    integrate_gyro,
    integrate_gyro_jacobian,
    solve_bias,
)

T0 = 1_403_715_524_000_000_000  # EuRoC-like ns clock (beyond float64 integer precision)
PERIOD = 5_000_000  # 200 Hz


def _stream(n: int = 400) -> np.ndarray:
    return T0 + PERIOD * np.arange(n, dtype=np.int64)


def _frames() -> tuple[np.ndarray, np.ndarray]:
    """20 Hz frame intervals whose stamps fall between IMU samples (ends interpolated)."""
    t_a = T0 + 2_300_000 + 50_000_000 * np.arange(30, dtype=np.int64)
    return t_a, t_a + 50_000_000


def test_linear_rate_about_a_fixed_axis_integrates_exactly():
    imu_t = _stream()
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    s = (imu_t - T0) / 1e9
    speed = 0.4 + 1.5 * s  # rad/s, linear in time: the piecewise-linear model is exact
    t_a, t_b = _frames()
    got = integrate_gyro(imu_t, speed[:, None] * axis, t_a, t_b)
    sa, sb = (t_a - T0) / 1e9, (t_b - T0) / 1e9
    angle = 0.4 * (sb - sa) + 0.75 * (sb**2 - sa**2)
    want = geometry.canonical(Rotation.from_rotvec(angle[:, None] * axis).as_quat())
    assert np.abs(geometry.angle_between(got, want)).max() < 1e-12
    np.testing.assert_allclose(got, want, atol=1e-13)
    # a constant rate with a turning body is exact too, and compositions chain
    rate = np.tile([0.2, -0.7, 1.1], (len(imu_t), 1))
    got = integrate_gyro(imu_t, rate, t_a, t_b)
    want = Rotation.from_rotvec(np.outer((t_b - t_a) / 1e9, rate[0])).as_quat()
    assert np.abs(geometry.angle_between(got, want)).max() < 1e-12
    whole = integrate_gyro(imu_t, rate, t_a[:1], t_b[1:2])[0]
    chained = geometry.mul(got[0], got[1])
    assert geometry.angle_between(whole, chained) < 1e-12


def test_empty_reversed_and_out_of_stream_intervals():
    imu_t = _stream(50)
    rate = np.tile([0.0, 0.0, 1.0], (50, 1))
    q = integrate_gyro(imu_t, rate, np.array([imu_t[10], imu_t[20]]), np.array([imu_t[10], imu_t[5]]))
    np.testing.assert_array_equal(q, [[0, 0, 0, 1], [0, 0, 0, 1]])
    # beyond the stream's end the last rate is held
    after = integrate_gyro(imu_t, rate, imu_t[-1:] + 10_000_000, imu_t[-1:] + 60_000_000)
    assert geometry.angle(after)[0] == pytest.approx(0.05, abs=1e-12)
    assert integrate_gyro(imu_t[:0], rate[:0], imu_t[:2], imu_t[2:4]).tolist() == [[0, 0, 0, 1]] * 2


def test_an_unknown_gyro_bias_costs_its_integral():
    imu_t = _stream()
    t_a, t_b = _frames()
    dt = (t_b - t_a) / 1e9
    s = ((imu_t - T0) / 1e9)[:, None]
    true = np.column_stack([0.3 * np.sin(2 * s[:, 0]), 0.2 * np.cos(3 * s[:, 0]), 0.5 + 0 * s[:, 0]])
    truth = integrate_gyro(imu_t, true, t_a, t_b)
    # EuRoC's ADIS16448 gyro bias (V1_02 ground truth), |b| = 0.0786 rad/s
    bias = np.array([-0.0022, 0.0208, 0.0758])
    biased = integrate_gyro(imu_t, true + bias, t_a, t_b)
    err = geometry.angle_between(biased, truth)
    np.testing.assert_allclose(err, np.linalg.norm(bias) * dt, rtol=0.02)  # 0.0039 rad per 50 ms
    # no true motion: the error is exactly the bias' rotation
    still = integrate_gyro(imu_t, np.zeros_like(true) + bias, t_a, t_b)
    np.testing.assert_allclose(geometry.angle(still), np.linalg.norm(bias) * dt, rtol=1e-12)


def _largest_angle(q1: np.ndarray, q2: np.ndarray) -> float:
    """The largest rotation-vector component of ``q1^-1 q2`` over the intervals (rad)."""
    return float(np.abs(geometry.so3_log(geometry.mul(geometry.conj(q1), q2))).max())


def test_the_bias_jacobian_is_the_first_order_change_and_the_fit_recovers_the_bias():
    """A turning body (rates of ~1 rad/s whose axis wanders): subtracting V1_01's bias (0.08
    rad/s) from the samples changes each interval's rotation by exp(J b) to 4e-7 rad (the change
    itself is 4e-3 rad), and the normal equations over the intervals give the bias back."""
    rng = np.random.default_rng(0)
    imu_t = _stream(2000)
    rate = np.cumsum(rng.normal(0, 0.05, (2000, 3)), axis=0) + np.array([0.5, -0.3, 0.8])
    t_a = T0 + 2_300_000 + 50_000_000 * np.arange(180, dtype=np.int64)
    t_b = t_a + 50_000_000
    q0, jac = integrate_gyro_jacobian(imu_t, rate, t_a, t_b)
    np.testing.assert_allclose(q0, integrate_gyro(imu_t, rate, t_a, t_b))
    bias = np.array([-0.0022, 0.0215, 0.077])  # V1_01's ground-truth gyroscope bias
    exact = integrate_gyro(imu_t, rate - bias, t_a, t_b)
    moved, first_order = _largest_angle(exact, q0), _largest_angle(exact, apply_bias(q0, jac, bias))
    assert moved > 3e-3 and first_order < 1e-6, (moved, first_order)
    # without rotation J is -dt I; the turning body makes it differ by O(rate * dt)
    assert np.abs(jac + 0.05 * np.eye(3)).max() > 1e-4
    jtj, jtr = bias_normal_equations(q0, jac, exact)
    np.testing.assert_allclose(solve_bias(jtj, jtr), bias, atol=1e-5)  # one Gauss-Newton step


def test_the_calibrated_reference_recovers_the_real_euroc_bias():
    """The real first 4.7 s of EuRoC V1_01 (ADIS16448 at 200 Hz, 20 Hz frames): the bias fitted
    to the ground-truth rotations of its frame intervals is the ground-truth file's own estimate
    (columns b_w) to a few mrad/s, and removing it cuts the integration error several-fold."""
    seq = load_sequence("euroc", "V1_01_easy_micro", shared("euroc/V1_01_easy_micro"))
    data = S.SequenceData(seq, images=None)
    q_int, jac = data.gyro_preintegration
    _, dq = data.consecutive
    jtj, jtr = bias_normal_equations(q_int, jac, dq)
    fitted = solve_bias(jtj, jtr)
    gt = np.loadtxt(shared("euroc/V1_01_easy_micro/mav0/state_groundtruth_estimate0/data.csv"), delimiter=",")
    b_w = gt[:, 11:14].mean(axis=0)
    assert np.linalg.norm(b_w) > 0.07  # the bias is large: 0.08 rad/s, 0.23 degrees per frame
    assert np.abs(fitted - b_w).max() < 5e-3, (fitted, b_w)
    raw = np.degrees(geometry.angle_between(q_int, dq))
    calibrated = np.degrees(geometry.angle_between(apply_bias(q_int, jac, fitted), dq))
    assert np.median(calibrated) < 0.2 * np.median(raw), (np.median(calibrated), np.median(raw))


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """One 6 s synthetic pass twice: with a perfect IMU and with the default (biased) IMU."""
    root = tmp_path_factory.mktemp("refs")
    out = {}
    for noise in (False, True):
        recipe = SynthRecipe(
            seed=3, sequences={"a": {"seed": 1, "duration_s": 6.0}}, width=16, height=12, imu_noise=noise
        )
        out[noise] = generate(root / str(noise), recipe)[0]
    return out


def test_noise_free_synthetic_imu_recovers_the_relative_rotation(synthetic):
    data = S.SequenceData(load_sequence("synthetic", "a", synthetic[False]), images=None)
    _, dq = data.consecutive
    err = np.degrees(geometry.angle_between(data.gyro_rotations, dq))
    motion = np.degrees(geometry.angle(dq))
    assert np.median(motion) > 1.0  # the body does turn (median 1.7 degrees per frame)
    # the generator's rates are smooth, not linear between the 200 Hz samples: that is the floor
    assert np.median(err) < 5e-5 and err.max() < 5e-4
    ds = S.RprInertialSamples(data, stats=S.NormStats.identity(), gyro_rotation=True)
    item = ds[17]
    np.testing.assert_allclose(item["gyro_dq"].numpy(), data.gyro_rotations[17], atol=1e-7)
    assert "gyro_dq" not in S.RprInertialSamples(data, stats=S.NormStats.identity())[17]


def _mounted(seq, R_BS: np.ndarray, applied: bool):
    """``seq`` with its IMU turned by ``R_BS`` on the body: the rates it measures are
    ``w_S = R_BS^T w_B``; its ``T_BS`` says so (``applied``) or is left at the identity."""
    import dataclasses

    imu = seq.imu
    T_BS = np.eye(4)
    if applied:
        T_BS[:3, :3] = R_BS
    turned = dataclasses.replace(imu, gyro=imu.gyro @ R_BS, accel=imu.accel @ R_BS, T_BS=T_BS)
    return dataclasses.replace(seq, load_imu=lambda: turned)


def test_the_imu_extrinsic_turns_the_gyro_integration_into_the_groundtruth_frame(synthetic):
    """An IMU mounted at 90 deg about x and 30 deg about z (not the identity): with its T_BS the
    integration is the ground truth's rotation again; without, it is the analytic conjugate
    ``q_BS^-1 dq q_BS``, degrees away from the labels."""
    seq = load_sequence("synthetic", "a", synthetic[False])
    R_BS = Rotation.from_euler("xz", [90.0, 30.0], degrees=True)
    q_BS = R_BS.as_quat()
    applied = S.SequenceData(_mounted(seq, R_BS.as_matrix(), True), images=None)
    _, dq = applied.consecutive
    err = np.degrees(geometry.angle_between(applied.gyro_rotations, dq))
    assert np.median(err) < 5e-5 and err.max() < 5e-4  # as good as the IMU in the body frame
    raw = S.SequenceData(_mounted(seq, R_BS.as_matrix(), False), images=None)
    wrong = np.degrees(geometry.angle_between(raw.gyro_rotations, dq))
    assert np.median(wrong) > 0.5  # the frames differ: the body turns 1.7 deg a frame
    conj = geometry.mul(geometry.mul(np.tile(geometry.conj(q_BS[None]), (len(dq), 1)), dq), q_BS[None])
    np.testing.assert_allclose(np.degrees(geometry.angle_between(raw.gyro_rotations, conj)), 0.0, atol=5e-4)
    # the references' samples carry the applied integration
    item = S.RprInertialSamples(applied, stats=S.NormStats.identity(), gyro_rotation=True)[17]
    assert geometry.angle_between(item["gyro_dq"].double().numpy(), dq[17]) < 1e-5


def test_body_rates_rotate_by_the_extrinsic_and_leave_the_identity_alone():
    from vibench.inertial import body_rates

    w = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 0.0]])
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("x", 90, degrees=True).as_matrix()  # sensor z -> body -y
    np.testing.assert_allclose(body_rates(w, T), [[0.0, -1.0, 0.0], [0.5, 0.0, 0.0]], atol=1e-15)
    assert np.array_equal(body_rates(w, np.eye(4)), w)
    assert np.array_equal(body_rates(w, None), w)


def test_biased_synthetic_imu_degrades_by_the_groundtruth_bias(synthetic):
    seq = load_sequence("synthetic", "a", synthetic[True])
    data = S.SequenceData(seq, images=None)
    _, dq = data.consecutive
    err = geometry.angle_between(data.gyro_rotations, dq)
    gt = np.loadtxt(
        synthetic[True] / "mav0" / "state_groundtruth_estimate0" / "data.csv", delimiter=",", comments="#"
    )
    bias = np.linalg.norm(gt[:, 11:14].mean(0))
    assert bias == pytest.approx(0.0786, abs=0.01)  # the device bias, turn-on offset aside
    # per 50 ms interval the error is the bias' integral, white noise aside
    assert np.median(err) == pytest.approx(bias * 0.05, rel=0.05)


def _records(run) -> dict[tuple[str, str], float]:
    records = json.loads((run / "results.json").read_text())["records"]
    return {(r["metric"], r["quantity"]): r["median"] for r in records}


@pytest.mark.parametrize("noise", [False, True])
def test_gyro_integration_end_to_end(tmp_path, monkeypatch, noise):
    import csv

    from vibench.cli import app

    user = tmp_path / "datasets.yaml"
    user.write_text(
        SMALL_SYNTHETIC.format(root=tmp_path / "synthetic") + f"      imu_noise: {str(noise).lower()}\n"
    )
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    runs = tmp_path / "runs"
    folder = runs / "synthetic" / "default" / "rpr"
    methods = ("gyro-integration", "gyro-calibrated", "constant-velocity")
    for method in methods:
        res = CliRunner().invoke(
            app,
            ["train", "-m", method, "-d", "synthetic", "-q", "--out", str(runs), "--set", "image_size=16"],
        )
        assert res.exit_code == 0, res.output
    gyro, calibrated, cv = (_records(folder / m / "seed-0") for m in methods)
    fitted = np.array(
        [float(list(csv.DictReader(open(folder / "gyro-calibrated" / "seed-0" / "metrics.csv")))[-1][k])
         for k in ("gyro_bias_x", "gyro_bias_y", "gyro_bias_z")]
    )  # fmt: skip
    config = json.loads((folder / "gyro-calibrated" / "seed-0" / "config.json").read_text())
    assert config["options"]["bias"] == "train"
    # the run says what training the paper's way would have been (its method's paper preset:
    # one "epoch" of averaging), for the paper's tables to tell its set-up from the paper's
    assert config["preset"] == "quick" and config["paper_setup"]["epochs"] == 1
    assert config["paper_setup"]["image_size"] == 224 and config["engine"]["image_size"] == 16
    if noise:  # the unknown bias costs 0.0786 rad/s * 50 ms = 0.225 degrees per interval
        assert gyro[("rel", "orientation")] == pytest.approx(0.225, rel=0.1)
        # the fitted bias is the training pass's (device bias + its turn-on offset); the test
        # pass has its own offset (2e-3 rad/s std) and white noise: 10x less error, not zero
        gt = np.loadtxt(
            tmp_path / "synthetic" / "train_0" / "mav0" / "state_groundtruth_estimate0" / "data.csv",
            delimiter=",",
        )
        np.testing.assert_allclose(fitted, gt[:, 11:14].mean(axis=0), atol=1e-3)
        assert calibrated[("rel", "orientation")] < 0.1 * gyro[("rel", "orientation")]
    else:
        assert gyro[("rel", "orientation")] < 1e-3
        assert np.abs(fitted).max() < 1e-4  # a perfect IMU has no bias to find
        assert calibrated[("rel", "orientation")] < 1e-3
    assert cv[("rel", "orientation")] > 0.5
    # Δp is constant velocity's: the same training mean for every interval
    rel = {m: np.loadtxt(folder / m / "seed-0" / "predictions" / "test_0.relative.txt") for m in methods}
    np.testing.assert_allclose(rel["gyro-integration"][:, 2:5], rel["constant-velocity"][:, 2:5])
    np.testing.assert_allclose(rel["gyro-calibrated"][:, 2:5], rel["constant-velocity"][:, 2:5])
    assert gyro[("rel", "position")] == pytest.approx(cv[("rel", "position")])


def test_an_unknown_bias_mode_is_refused_naming_the_option():
    from vibench.engine.factory import create_method
    from vibench.errors import VibenchError

    with pytest.raises(VibenchError, match="option `bias`"):
        create_method("gyro-integration", "rpr", preset="paper", sets=["bias=fitted"])


def test_the_first_order_bias_model_holds_over_the_whole_real_v1_01_imu_stream():
    """The whole real V1_01 IMU recording (ADIS16448, 200 Hz, 145 s of a flying MAV): over every
    20 Hz interval of it, removing V1_01's bias through the Jacobian agrees with integrating the
    corrected samples to 1e-6 rad, where the bias itself turns each interval by 4e-3 rad; and the
    normal equations against the corrected integration return that bias."""
    from vibench.data.euroc import read_imu

    imu = read_imu(shared("euroc/V1_01_easy_imu/mav0/imu0"))
    assert len(imu) == 29120 and imu.rate_hz == pytest.approx(200.0, rel=0.01)
    t_a = np.arange(imu.t_ns[0] + 1_000_000, imu.t_ns[-1] - 50_000_000, 50_000_000, dtype=np.int64)
    t_b = t_a + 50_000_000
    q0, jac = integrate_gyro_jacobian(imu.t_ns, imu.gyro, t_a, t_b)
    bias = np.array([-0.0022, 0.0215, 0.077])
    exact = integrate_gyro(imu.t_ns, imu.gyro - bias, t_a, t_b)
    moved, first_order = _largest_angle(exact, q0), _largest_angle(exact, apply_bias(q0, jac, bias))
    assert len(t_a) > 2800 and moved > 3e-3 and first_order < 1e-6, (len(t_a), moved, first_order)
    np.testing.assert_allclose(solve_bias(*bias_normal_equations(q0, jac, exact)), bias, atol=2e-5)
