"""The engine's training step and the settings of its speed: layout, inference mode, bf16 autocast.

Numerically neutral settings must give the numbers of the reference path; settings that change
the numbers (``--set amp=true``) are checked, and refused where they cannot help."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from conftest import TINY_SETS  # noqa: E402
from vibench.engine import step as engine_step  # noqa: E402
from vibench.engine.loop import image_channels  # noqa: E402
from vibench.engine.session import RunRequest, open_session  # noqa: E402
from vibench.engine.train import _loader, build_training_data, train  # noqa: E402
from vibench.errors import UnknownNameError, VibenchError  # noqa: E402

CPU = torch.device("cpu")


def _setup(method: str, task: str | None = None):
    req = RunRequest(method=method, dataset="tiny", task=task, sets=list(TINY_SETS), quiet=True,
                     evaluate=False)
    session = open_session(req)
    train_set, _, stats = build_training_data(session)
    batch = next(iter(_loader(train_set, 4, shuffle=True, seed=0, epoch=0, workers=0, pin=False)))
    return session, stats, image_channels(train_set), batch


def _model(session, stats, channels, memory_format):
    torch.manual_seed(0)
    net = session.method.build(session.model_context(stats, channels))
    return engine_step.prepare_model(net, CPU, memory_format)


@pytest.mark.parametrize("method,task", [("posenet", None), ("flownet", None), ("mmtm", "apr")])
def test_channels_last_step_gives_the_loss_of_contiguous(tiny, method, task):
    """The same weights and batch give the same training loss in either layout, to the rounding
    of summing in another order (measured: 2.6e-5 relative on PoseNet's 22-layer trunk, whose loss
    weights q errors by e^3). Later steps drift apart as any reordering makes Adam's steps drift,
    so only the step at equal weights is compared. Per-parameter gradient norms agree less tightly
    (measured up to 0.87 % on mmtm apr with 2 threads; within 1e-3 with 1 thread), so they are held
    to 2 %."""
    session, stats, channels, batch = _setup(method, task)
    session.method.epoch = int(session.method.opts.get("pretrain_epochs", 0) or 0)
    losses, grads = {}, {}
    for fmt in engine_step.MEMORY_FORMATS:
        model = _model(session, stats, channels, fmt)
        model.train()
        opt = session.method.configure_optimizer(model, 1e-3)
        torch.manual_seed(1)  # dropout masks alike
        losses[fmt] = engine_step.train_step(session.method, model, batch, opt, CPU,
                                             memory_format=fmt)["loss"]
        grads[fmt] = [p.grad.norm().item() for p in model.parameters() if p.grad is not None]
        conv = next(p for p in model.parameters() if p.dim() == 4)
        assert conv.is_contiguous(memory_format=torch.channels_last) == (fmt == "channels_last")
    assert losses["channels_last"] == pytest.approx(losses["contiguous"], rel=1e-4)
    assert grads["channels_last"] == pytest.approx(grads["contiguous"], rel=2e-2, abs=1e-6)


def test_prepare_batch_changes_layout_not_values(tiny):
    _, _, _, batch = _setup("flownet")
    batch["frame"] = batch["images"][:, 0]  # a 4-D image batch next to the 5-D pair
    out = engine_step.prepare_batch(batch, CPU, "channels_last")
    assert out["frame"].is_contiguous(memory_format=torch.channels_last)
    assert not batch["frame"].is_contiguous(memory_format=torch.channels_last)
    for key, value in batch.items():
        assert torch.equal(out[key], value)
    assert out["t_ns"].dtype == torch.int64
    with pytest.raises(UnknownNameError, match="memory_format"):
        engine_step.prepare_batch(batch, CPU, "nhwc")


@pytest.mark.parametrize("method", ["posenet", "imunet"])
def test_inference_mode_predictions_equal_no_grad(tiny, method):
    session, stats, channels, batch = _setup(method)
    model = _model(session, stats, channels, engine_step.MEMORY_FORMAT).eval()
    with torch.no_grad():
        ref = session.method.predict(model, batch)
    with torch.inference_mode():
        fast = session.method.predict(model, batch)
    assert set(ref) == set(fast)
    for key in ref:
        assert torch.equal(ref[key], fast[key])


def test_amp_is_refused_on_a_cpu_without_native_bf16(tiny, monkeypatch):
    monkeypatch.setattr(engine_step, "cpu_has_bf16", lambda: False)
    assert engine_step.check_amp(False, CPU) is False
    with pytest.raises(VibenchError, match="no native bf16"):
        engine_step.check_amp(True, CPU)
    req = RunRequest(method="posenet", dataset="tiny", epochs=1, batch_size=4,
                     sets=[*TINY_SETS, "amp=true"], out=tiny / "runs", quiet=True)
    with pytest.raises(VibenchError, match="amp=true"):
        train(req)
    assert not (tiny / "runs").exists()  # refused before anything was written


@pytest.mark.skipif(not engine_step.cpu_has_bf16(), reason="this CPU has no native bf16")
def test_amp_runs_the_step_in_bf16_and_trains(tiny):
    session, stats, channels, batch = _setup("posenet")
    model = _model(session, stats, channels, engine_step.MEMORY_FORMAT)
    model.train()
    seen = []
    conv = next(m for m in model.modules() if isinstance(m, torch.nn.Conv2d))
    conv.register_forward_hook(lambda _m, _i, out: seen.append(out.dtype))
    opt = session.method.configure_optimizer(model, 1e-3)
    amp = engine_step.check_amp(True, CPU)
    losses = [engine_step.train_step(session.method, model, batch, opt, CPU, amp=amp)["loss"]
              for _ in range(3)]
    assert seen == [torch.bfloat16] * 3
    assert all(p.dtype == torch.float32 for p in model.parameters())  # weights stay float32
    assert losses[2] < losses[0]
    # without amp the same conv runs in float32
    engine_step.train_step(session.method, model, batch, opt, CPU)
    assert seen[-1] == torch.float32


@pytest.mark.skipif(not engine_step.cpu_has_bf16(), reason="this CPU has no native bf16")
def test_train_with_amp_on_cpu_records_it_and_predicts_in_float32(tiny):
    import json

    req = RunRequest(method="posenet", dataset="tiny", epochs=1, batch_size=4,
                     sets=[*TINY_SETS, "amp=true"], out=tiny / "runs", quiet=True)
    result = train(req)
    config = json.loads((result.run_dir / "config.json").read_text())
    assert config["engine"]["amp"] is True
    assert result.best_epoch == 1
    lines = (result.run_dir / "predictions" / "s2.tum").read_text().splitlines()
    values = [float(x) for x in next(ln for ln in lines if not ln.startswith("#")).split()[1:4]]
    # float32 predictions: bf16 would round positions to 8 significant bits
    assert any(abs(v - float(torch.tensor(v).bfloat16())) > 0 for v in values)
