"""``imunet-residual``: IMUNet with the gyroscope integration inside the model. Untrained it is
gyro integration, exactly, on real EuRoC samples; from its first step both corrections (the
learned bias and the residual rotation) receive gradients."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import shared  # noqa: E402
from vibench import geometry  # noqa: E402
from vibench import samples as S  # noqa: E402
from vibench.data.euroc import load_sequence  # noqa: E402
from vibench.engine.factory import create_method  # noqa: E402


def _real_batch():
    """Every frame interval of the real first 4.7 s of EuRoC V1_01 as one rpr_i batch with the
    preintegrated gyroscope (the samples the method asks for)."""
    seq = load_sequence("euroc", "V1_01_easy_micro", shared("euroc/V1_01_easy_micro"))
    data = S.SequenceData(seq, images=None)
    method = create_method("imunet-residual", "rpr", preset="paper", sets=["width=0.25"]).method
    spec = method.sample_spec()
    assert spec.kind == "rpr_i" and spec.options["gyro_rotation"] is True
    ds = S.RprInertialSamples(data, stats=S.NormStats.identity(), **spec.options)
    batch = torch.utils.data.default_collate([ds[i] for i in range(len(ds))])
    return method, data, batch


def _build(method):
    ctx = type("Ctx", (), {"stats": S.NormStats.identity(), "image_channels": 1, "config": {}})()
    torch.manual_seed(0)
    return method.build(ctx)


def test_the_untrained_model_is_gyro_integration_on_real_samples():
    method, data, batch = _real_batch()
    model = _build(method).eval()
    with torch.no_grad():
        out = method.predict(model, batch)
    assert out["dq"].shape == (len(data.gyro_rotations), 4)
    err = geometry.angle_between(out["dq"].double().numpy(), data.gyro_rotations)
    assert err.max() < 1e-6  # float32 of the same rotation: the physics, unchanged
    _, dq = data.consecutive
    raw = np.degrees(geometry.angle_between(out["dq"].double().numpy(), dq))
    assert np.median(raw) == pytest.approx(0.230, abs=0.01)  # the raw gyroscope's error (its bias)


def test_both_corrections_get_gradients_from_the_first_step():
    method, _, batch = _real_batch()
    model = _build(method).train()
    loss, logs = method.loss(model, batch)
    loss.backward()
    assert {"loss_p", "loss_q"} <= set(logs)
    net = model.net
    assert net.gyro_bias.grad.abs().min() > 0  # the bias moves toward the device's
    assert net.fc_r.weight.grad.abs().sum() > 0  # the residual rotation learns from the window
    assert net.fc_p.weight.grad.abs().sum() > 0  # IMUNet's Δp head, as IMUNet's
    # the bias alone, fitted by gradient steps on these 94 real intervals, approaches the
    # least-squares fit (about 0.08 rad/s, mostly about z)
    opt = torch.optim.Adam([net.gyro_bias], lr=1e-2)
    for _ in range(20):
        opt.zero_grad()
        method.loss(model, batch)[0].backward()
        opt.step()
    assert float(net.gyro_bias.detach()[2]) > 0.05, net.gyro_bias


# -- the fusion methods' inertial branch on the physics (``--set gyro_residual=true``)


def _real_fusion(name: str, task: str, tmp_path, *sets: str):
    """The fusion samples of the real micro sequence (its 752x480 grayscale images at 32 px)
    that ``name`` asks for with ``gyro_residual``, as one batch, and the built method."""
    seq = load_sequence("euroc", "V1_01_easy_micro", shared("euroc/V1_01_easy_micro"))
    data = S.SequenceData(seq, images=S.ImageOptions(size=32, cache_dir=tmp_path))
    method = create_method(
        name, task, preset="paper", sets=["width=0.25", "gyro_residual=true", *sets]
    ).method
    spec = method.sample_spec()
    assert spec.kind == "fusion" and spec.options["gyro_rotation"] is True
    ds = S.FusionSamples(data, stats=S.NormStats.identity(), **spec.options)
    batch = torch.utils.data.default_collate([ds[i] for i in range(len(ds))])
    ctx = type("Ctx", (), {"stats": S.NormStats.identity(), "image_channels": 1, "config": {}})()
    torch.manual_seed(0)
    return method, method.build(ctx), data, batch


@pytest.mark.parametrize(("name", "sets"), [("concat", ()), ("mmtm", ("residual=true",))])
def test_a_fusion_network_on_the_gyro_starts_at_integration_on_real_samples(name, sets, tmp_path):
    method, model, data, batch = _real_fusion(name, "rpr", tmp_path, *sets)
    model.eval()
    with torch.no_grad():
        out = method.predict(model, batch)
    # interval m of each tuple, (k, k+1); a tuple clamped at the sequence's start repeats its
    # first frame there (no motion: the identity)
    m = (method.steps - 1) // 2
    ks = batch["index"].numpy()
    k, step = ks[:, m], ks[:, m + 1] == ks[:, m] + 1
    err = geometry.angle_between(out["dq"].double().numpy()[step], data.gyro_rotations[k[step]])
    assert step.sum() >= 90 and err.max() < 1e-6
    assert np.allclose(out["dq"].numpy()[~step], [0.0, 0.0, 0.0, 1.0], atol=1e-6)
    # and the same network without the option regresses Δq from the features: far from it
    plain = create_method(name, "rpr", preset="paper", sets=["width=0.25", *sets]).method
    torch.manual_seed(0)
    ctx = type("Ctx", (), {"stats": S.NormStats.identity(), "image_channels": 1, "config": {}})()
    with torch.no_grad():
        other = plain.predict(plain.build(ctx).eval(), batch)
    assert (
        geometry.angle_between(other["dq"].double().numpy()[step], data.gyro_rotations[k[step]]).min() > 1e-4
    )


def test_apr_fusion_on_the_gyro_predicts_the_interval_ending_at_each_frame(tmp_path):
    method, model, data, batch = _real_fusion("concat", "apr", tmp_path)
    assert batch["gyro_dq"].shape[1] == method.steps  # one per frame; the first the identity
    assert torch.allclose(batch["gyro_dq"][:, 0], torch.tensor([0.0, 0.0, 0.0, 1.0]))
    out = model.eval()(batch["images"], batch["gyro"], batch["accel"], batch["gyro_dq"], batch["gyro_dq_jac"])
    ks = batch["index"].numpy()
    inner = ks[:, 1] == ks[:, 0] + 1  # tuples not clamped at the sequence's start
    err = geometry.angle_between(
        out["dq"][:, 1].detach().double().numpy()[inner], data.gyro_rotations[ks[inner, 0]]
    )
    assert inner.sum() > 80 and err.max() < 1e-6


def test_the_fusion_gyro_branch_learns_and_starts_from_an_imunet_residual_run(tmp_path):
    method, model, _, batch = _real_fusion("concat", "rpr", tmp_path, "residual=true")
    model.train()
    loss, _ = method.loss(model, batch)
    loss.backward()
    net = model.net
    assert net.gyro_bias.grad.abs().min() > 0
    assert net.rel_head.fc_q.weight.grad.abs().sum() > 0 and net.rel_head.fc_q.out_features == 3
    # init_imu from an imunet-residual state: encoder, Δp head, residual rotation and bias
    source = create_method("imunet-residual", "rpr", preset="paper", sets=["width=0.25"]).method
    ctx = type("Ctx", (), {"stats": S.NormStats.identity(), "image_channels": 1, "config": {}})()
    trained = source.build(ctx)
    with torch.no_grad():
        trained.net.gyro_bias.copy_(torch.tensor([0.01, -0.02, 0.08]))
        trained.net.fc_r.bias.fill_(0.003)
    path = tmp_path / "imunet-residual.pt"
    torch.save({f"net.{k}": v for k, v in trained.net.state_dict().items()}, path)
    started = create_method(
        "concat",
        "rpr",
        preset="paper",
        sets=["width=0.25", "gyro_residual=true", "residual=true", f"init_imu={path}"],
    ).method.build(ctx)
    s = started.net
    assert torch.equal(s.gyro_bias.detach(), trained.net.gyro_bias.detach())
    assert torch.equal(s.base_rel.fc_q.bias.detach(), trained.net.fc_r.bias.detach())
    assert torch.equal(s.base_rel.fc_p.weight.detach(), trained.net.fc_p.weight.detach())
    own, theirs = s.inertial.state_dict(), trained.net.encoder.state_dict()
    assert own.keys() == theirs.keys() and all(torch.equal(own[k], theirs[k]) for k in own)


def test_the_imu_window_length_is_an_option_checked_at_creation():
    from vibench.errors import VibenchError

    for name in ("imunet", "imunet-residual"):
        with pytest.raises(VibenchError, match="`window=10`: IMUNet reads at least 23 IMU samples"):
            create_method(name, "rpr", preset="paper", sets=["window=10"])
    method = create_method("imunet-residual", "rpr", preset="paper", sets=["window=50", "width=0.25"]).method
    seq = load_sequence("euroc", "V1_01_easy_micro", shared("euroc/V1_01_easy_micro"))
    ds = S.RprInertialSamples(
        S.SequenceData(seq, images=None), stats=S.NormStats.identity(), **method.sample_spec().options
    )
    sample = ds[40]
    assert sample["gyro"].shape == (50, 3) and sample["gyro_dq"].shape == (4,)
    # the paper's 200 is not written into the sample spec (its identity is unchanged)
    assert "window" not in create_method("imunet", "rpr", preset="paper").method.sample_spec().options
    model = _build(method).eval()
    with torch.no_grad():
        out = method.predict(model, torch.utils.data.default_collate([sample]))
    assert out["dq"].shape == (1, 4)
