"""``imunet-residual``: IMUNet with the gyroscope integration inside the model. Untrained it is
gyro integration, exactly, on real EuRoC samples; from its first step both corrections (the
learned bias and the residual rotation) receive gradients."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import shared  # noqa: E402
from vibench import geometry  # noqa: E402
from vibench.data import samples as S  # noqa: E402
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
