"""The engine's training step and the settings of its speed: layout, inference mode, bf16 autocast.

Numerically neutral settings must give the numbers of the reference path; settings that change
the numbers (``--set amp=true``) are checked, and refused where they cannot help."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from conftest import tiny_sets  # noqa: E402
from vibench.engine import step as engine_step  # noqa: E402
from vibench.engine.batches import image_channels  # noqa: E402
from vibench.engine.session import RunRequest, open_session  # noqa: E402
from vibench.engine.train import build_training_data, epoch_loader, train  # noqa: E402
from vibench.errors import UnknownNameError, VibenchError  # noqa: E402

CPU = torch.device("cpu")


def _setup(method: str, task: str | None = None):
    req = RunRequest(
        method=method, dataset="tiny", task=task, sets=tiny_sets(method), quiet=True, evaluate=False
    )
    session = open_session(req)
    train_set, _, stats = build_training_data(session)
    batch = next(iter(epoch_loader(train_set, 4, shuffle=True, seed=0, epoch=0, workers=0, pin=False)))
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
        losses[fmt] = engine_step.train_step(session.method, model, batch, opt, CPU, memory_format=fmt)[
            "loss"
        ]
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
    req = RunRequest(
        method="posenet",
        dataset="tiny",
        epochs=1,
        batch_size=4,
        sets=tiny_sets("posenet", "amp=true"),
        out=tiny / "runs",
        quiet=True,
    )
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
    losses = [
        engine_step.train_step(session.method, model, batch, opt, CPU, amp=amp)["loss"] for _ in range(3)
    ]
    assert seen == [torch.bfloat16] * 3
    assert all(p.dtype == torch.float32 for p in model.parameters())  # weights stay float32
    assert losses[2] < losses[0]
    # without amp the same conv runs in float32
    engine_step.train_step(session.method, model, batch, opt, CPU)
    assert seen[-1] == torch.float32


@pytest.mark.skipif(not engine_step.cpu_has_bf16(), reason="this CPU has no native bf16")
def test_train_with_amp_on_cpu_records_it_and_predicts_in_float32(tiny):
    import json

    req = RunRequest(
        method="posenet",
        dataset="tiny",
        epochs=1,
        batch_size=4,
        sets=tiny_sets("posenet", "amp=true"),
        out=tiny / "runs",
        quiet=True,
    )
    result = train(req)
    config = json.loads((result.run_dir / "config.json").read_text())
    assert config["engine"]["amp"] is True
    assert result.best_epoch == 1
    lines = (result.run_dir / "predictions" / "s2.tum").read_text().splitlines()
    values = [float(x) for x in next(ln for ln in lines if not ln.startswith("#")).split()[1:4]]
    # float32 predictions: bf16 would round positions to 8 significant bits
    assert any(abs(v - float(torch.tensor(v).bfloat16())) > 0 for v in values)


#: the two cases that took 13-18 s each (MMTM and SSF on apr tuples): run with -m slow
_SLOW_CASES = {("mmtm", "apr"), ("ssf", "apr")}


def _method_tasks():
    from vibench import registry

    return [
        pytest.param(spec.name, task, marks=[pytest.mark.slow] if (spec.name, task) in _SLOW_CASES else [])
        for spec in registry.methods().specs()
        for task in spec.extra["tasks"]
    ]


@pytest.mark.parametrize("method,task", _method_tasks())
def test_validation_shares_one_forward_and_gives_the_same_figures(tiny, method, task, monkeypatch):
    """validate() runs predict and loss on one forward pass per batch (shared_forward); its
    figures equal those of running the model twice, for every registered method."""
    import contextlib
    import math

    from vibench.engine import train as engine_train

    req = RunRequest(
        method=method, dataset="tiny", task=task, sets=tiny_sets(method), quiet=True, evaluate=False
    )
    session = open_session(req)
    _, val, stats = build_training_data(session)
    model = _model(session, stats, image_channels(val), engine_step.MEMORY_FORMAT)
    session.method.epoch = int(session.method.opts.get("pretrain_epochs", 0) or 0)
    shared = engine_train.validate(session, model, val, CPU)
    caches = []

    def counting(m):
        caches.append(engine_step.shared_forward(m))
        return caches[-1]

    monkeypatch.setattr(engine_train, "shared_forward", counting)
    engine_train.validate(session, model, val, CPU)
    monkeypatch.setattr(engine_train, "shared_forward", lambda m: contextlib.nullcontext())
    twice = engine_train.validate(session, model, val, CPU)
    assert set(shared) == set(twice)
    for key in shared:
        a, b = shared[key], twice[key]
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-6, abs=1e-9), key
    from vibench.methods.references import _Reference

    if not isinstance(session.method, _Reference):  # references fit an average, no network
        batches = -(-len(val) // int(session.engine["eval_batch_size"]))
        assert caches[0].hits == batches, "predict and loss did not share the forward pass"
    assert "forward" not in vars(model)  # the class's forward is back


def test_shared_forward_reuses_only_the_same_arguments():
    calls = []

    class Net(torch.nn.Module):
        def forward(self, x, *, scale=1.0):
            calls.append(x)
            return {"y": x * scale}

    net = Net().eval()
    a, b = torch.ones(2), torch.ones(2)
    with torch.inference_mode(), engine_step.shared_forward(net) as cache:
        first = net(a)
        first["extra"] = 1  # a caller changing its dict does not reach the next caller
        again = net(a)
        assert "extra" not in again and again["y"] is first["y"]
        net(b)  # equal values, another tensor: runs again
        net(b, scale=2.0)  # another keyword value: runs again
        net(b, scale=2.0)
    assert len(calls) == 3 and cache.hits == 2
    net(a)
    assert len(calls) == 4  # outside the block nothing is cached


def test_adam_is_fused_on_cpu_and_steps_as_torch_default_adam():
    from vibench.api import adam

    torch.manual_seed(0)
    ref = torch.nn.Sequential(torch.nn.Linear(8, 16), torch.nn.ReLU(), torch.nn.Linear(16, 3))
    net = torch.nn.Sequential(torch.nn.Linear(8, 16), torch.nn.ReLU(), torch.nn.Linear(16, 3))
    net.load_state_dict(ref.state_dict())
    groups = [{"params": net[0].parameters(), "lr": 1e-2}, {"params": net[2].parameters()}]
    fast = adam(groups, 1e-3)  # generators of parameters are fine, as for torch.optim.Adam
    slow = torch.optim.Adam(
        [{"params": ref[0].parameters(), "lr": 1e-2}, {"params": ref[2].parameters()}], lr=1e-3, foreach=False
    )
    assert fast.defaults["fused"] is True and [g["lr"] for g in fast.param_groups] == [1e-2, 1e-3]
    x, y = torch.randn(64, 8), torch.randn(64, 3)
    start = [p.detach().clone() for p in net.parameters()]
    for _ in range(20):
        for model, opt in ((net, fast), (ref, slow)):
            opt.zero_grad()
            torch.nn.functional.mse_loss(model(x), y).backward()
            opt.step()
    assert (
        min((a - b).abs().max() for a, b in zip(net.parameters(), start, strict=False)) > 1e-3
    )  # it trained
    for a, b in zip(ref.parameters(), net.parameters(), strict=False):
        assert torch.allclose(a, b, rtol=1e-5, atol=1e-6)  # float32 rounding apart
    assert adam(net.parameters(), 1e-3, fused=False).defaults["fused"] in (None, False)
    # a parameter torch cannot fuse (not floating point) falls back to the default implementation
    assert adam([torch.zeros(2, dtype=torch.float64), torch.zeros(2)], 1e-3).defaults["fused"] is True
    odd = torch.nn.Parameter(torch.zeros(2, dtype=torch.complex64))
    assert not adam([odd], 1e-3).defaults.get("fused")
