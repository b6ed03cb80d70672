"""Fusion methods end to end on tiny data: gates, variances, PGO at inference, AuxiLearn's
bi-level step, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from typer.testing import CliRunner  # noqa: E402

from conftest import tiny_sets  # noqa: E402
from vibench.cli import app  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402
from vibench.errors import VibenchError  # noqa: E402
from vibench.trajectory import read_trajectory  # noqa: E402

runner = CliRunner()


def run(tiny, method, task, *sets, out="runs"):
    req = RunRequest(
        method=method,
        dataset="tiny",
        task=task,
        epochs=1,
        batch_size=4,
        sets=tiny_sets(method, *sets),
        out=tiny / out,
        quiet=True,
    )
    return train(req).run_dir


@pytest.mark.slow
@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_record_gates_writes_ssf_masks_and_mmtm_excitations(tiny, task):
    d = run(tiny, "mmtm", task, "modules=F-F")
    res = runner.invoke(app, ["predict", str(d), "--record-gates"])
    assert res.exit_code == 0, res.output
    gates = np.load(d / "predictions" / "s2.gates.npz")
    assert set(gates.files) == {
        "t_ns",
        "gate_mmtm1_visual",
        "gate_mmtm1_imu",
        "gate_mmtm3_visual",
        "gate_mmtm3_imu",
    }
    rows = 80 if task == "apr" else 79
    # the channels of the taps at the suite's width 0.25 (the paper's 1024 and 256)
    assert gates["gate_mmtm3_visual"].shape == (rows, 256)
    assert gates["gate_mmtm1_imu"].shape == (rows, 64)
    # written per test frame as predicted: not constant over the sequence
    assert gates["gate_mmtm1_visual"].std(0).mean() > 0  # the identity start would be exactly 1
    d = run(tiny, "ssf", task, "hard=true", out="hard")
    runner.invoke(app, ["predict", str(d), "--record-gates"])
    mask = np.load(d / "predictions" / "s2.gates.npz")["gate_ssf"]
    assert mask.shape == (rows, 256 if task == "apr" else 128)
    assert set(np.unique(mask)) <= {0.0, 1.0}


def _relative_residual(traj, rel_path) -> float:
    """Median distance between the relative translations of ``traj``'s poses (in frame a) and
    those of a ``.relative.txt`` file, over its pairs."""
    from scipy.spatial.transform import Rotation

    from vibench.engine.predict import read_relative

    t_ns, dp, _ = read_relative(rel_path)
    stamps = traj.t_ns if traj.t_ns is not None else np.round(traj.t * 1e9).astype(np.int64)

    def frame(t: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(stamps, t), 1, len(stamps) - 1)
        return np.where(np.abs(stamps[i - 1] - t) <= np.abs(stamps[i] - t), i - 1, i)

    a, b = frame(t_ns[:, 0]), frame(t_ns[:, 1])
    assert np.abs(stamps[a] - t_ns[:, 0]).max() < 1_000_000  # the same frames, within 1 ms
    rot = Rotation.from_quat(traj.q[a])
    moved = rot.inv().apply(traj.xyz[b] - traj.xyz[a])
    return float(np.median(np.linalg.norm(moved - dp, axis=1)))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["apr-rpr-pgo", "mapnet-pgo"])
def test_pgo_options_at_inference(tiny, method):
    d = run(tiny, method, "apr")
    assert json.loads((d / "config.json").read_text())["options"]["pgo"] == "window"
    with_pgo = read_trajectory(d / "predictions" / "s2.tum")
    res = runner.invoke(app, ["predict", str(d), "--set", "pgo=none"])
    assert res.exit_code == 0, res.output
    raw = read_trajectory(d / "predictions" / "set-pgo-none" / "s2.tum")
    assert raw.meta["options"] == "pgo=none"
    assert len(raw) == len(with_pgo) == 80  # PGO's effect on the error: test_fusion_trust.py
    assert read_trajectory(d / "predictions" / "s2.tum").xyz.tolist() == with_pgo.xyz.tolist()
    res = runner.invoke(app, ["predict", str(d), "--set", "pgo=full", "--set", "pgo_sigma_rel_t=0.01"])
    assert res.exit_code == 0, res.output
    full = read_trajectory(d / "predictions" / "set-pgo-full_pgo_sigma_rel_t-0.01" / "s2.tum")
    # the options change the poses: PGO moves them away from the network's absolute predictions,
    # and a full graph with tight relative factors moves them differently than the window
    assert len(full) == len(raw)
    assert np.abs(with_pgo.xyz - raw.xyz).max() > 1e-6
    assert np.abs(full.xyz - with_pgo.xyz).max() > 1e-6
    rel = d / "predictions" / "s2.relative.txt"
    if method == "apr-rpr-pgo":  # its relative head: the graph's relative factors
        # PGO pulls the trajectory toward its relative factors: the tighter they are, the closer
        # the poses' relative translations come to them (raw > window > full with sigma 0.01)
        residual = {
            name: _relative_residual(traj, rel)
            for name, traj in (("raw", raw), ("window", with_pgo), ("full", full))
        }
        assert residual["raw"] > residual["window"] > residual["full"], residual
    res = runner.invoke(app, ["predict", str(d), "--set", "pgo=fast"])
    assert res.exit_code == 1 and "pgo" in res.stderr and "Traceback" not in res.output
    res = runner.invoke(app, ["predict", str(d), "--set", "nosuch=1"])
    assert res.exit_code == 1 and "nosuch" in res.stderr


def test_auxilearn_hypergradient_updates_the_auxiliary_network(tiny):
    from vibench.engine.session import open_session
    from vibench.engine.train import build_training_data, image_channels

    req = RunRequest(
        method="auxilearn",
        dataset="tiny",
        task="apr",
        epochs=1,
        batch_size=8,
        sets=tiny_sets("auxilearn", "hypergrad_every=1", "aux_every=2"),
        out=tiny / "runs",
        quiet=True,
    )
    session = open_session(req)
    session.loader.prepare()
    train_set, _, stats = build_training_data(session)
    method = session.method
    model = method.build(session.model_context(stats, image_channels(train_set)))
    opt = method.configure_optimizer(model, 1e-3)
    before = [p.detach().clone() for p in model.auxnet.parameters()]
    batch = torch.utils.data.default_collate([train_set[i] for i in range(8)])
    assert method.aux_mask(batch).any() and (~method.aux_mask(batch)).any()
    logs = method.training_step(model, batch, opt)
    assert np.isfinite(logs["loss"]) and logs["hypergrad_norm"] > 0
    after = list(model.auxnet.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=False))
    assert all((p >= 0).all() for n, p in model.auxnet.named_parameters() if n.endswith(("v", "g")))
    state = opt.state_dict()
    assert set(state) == {"primary", "meta"}
    opt.load_state_dict(state)


def test_auxilearn_hypergradient_is_the_implicit_gradient_of_the_auxiliary_loss():
    """On a problem small enough to solve exactly -- a 2-D weight w trained on auxnet(three
    quadratic losses) -- the meta gradient AuxiLearn writes into the auxiliary network is the
    gradient of the auxiliary-set loss at the trained w, L_A(w*(phi)), found by finite
    differences (scaled by 1 / hpo_lr, the Neumann series' step). Its sign decides whether the
    meta step helps the main task at all."""
    from types import SimpleNamespace

    from torch import nn

    from vibench.methods.auxilearn import AuxiLearn
    from vibench.nn.fusion import MonoNonlinearAuxNet

    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(1)

    def targets(n, shift):
        return {
            k: torch.randn(n, 2, generator=gen, dtype=torch.float64) + shift * j for j, k in enumerate("tur")
        }

    train_batch, aux_batch = targets(16, 0.7), targets(8, 0.7)
    aux_batch["t"] = aux_batch["t"] + torch.tensor([0.5, -0.3], dtype=torch.float64)

    class Toy(nn.Module):
        def __init__(self):
            super().__init__()
            self.w = nn.Parameter(torch.zeros(2, dtype=torch.float64))
            self.auxnet = MonoNonlinearAuxNet(3).double()

    def sample_losses(model, batch):  # (B, 3): main, and the two auxiliary losses
        return torch.stack([((model.w - batch[k]) ** 2).sum(1) for k in "tur"], dim=1)

    model = Toy()
    model.auxnet.clamp()  # the meta step clamps; start where clamping changes nothing

    def solve():  # w* = argmin_w L_T(w, phi), by Newton's method (L_T is strictly convex)
        for _ in range(30):
            w = model.w.detach().clone().requires_grad_(True)
            with torch.no_grad():
                model.w.copy_(w)

            def loss_of(x):
                return model.auxnet(torch.stack([((x - train_batch[k]) ** 2).sum(1) for k in "tur"], dim=1))

            grad = torch.autograd.functional.jacobian(loss_of, w)
            hess = torch.autograd.functional.hessian(loss_of, w)
            with torch.no_grad():
                model.w -= torch.linalg.solve(hess, grad)

    def aux_loss():
        solve()
        with torch.no_grad():
            return float(sample_losses(model, aux_batch)[:, 0].mean())

    phi = list(model.auxnet.parameters())
    fd = []
    eps = 1e-5
    for param in phi:
        flat = param.data.view(-1)
        for i in range(flat.numel()):
            keep = float(flat[i])
            flat[i] = keep + eps
            up = aux_loss()
            flat[i] = keep - eps
            down = aux_loss()
            flat[i] = keep
            fd.append((up - down) / (2 * eps))
    fd = torch.tensor(fd, dtype=torch.float64)
    solve()
    hpo_lr = 0.05
    fake = SimpleNamespace(sample_losses=sample_losses, opts={"hpo_lr": hpo_lr, "neumann": 400})
    meta = torch.optim.SGD(phi, lr=0.0)  # a zero step: the gradient stays for the test to read
    norm = AuxiLearn.hypergrad_step(fake, model, train_batch, aux_batch, meta)
    got = torch.cat([p.grad.reshape(-1) for p in phi])
    assert norm < 25.0  # not clipped, so its scale is the hypergradient's
    assert float(fd.norm()) > 1e-3  # phi matters for the auxiliary loss here
    cosine = float(got @ fd / (got.norm() * fd.norm()))
    assert cosine > 0.999, cosine
    assert torch.allclose(got * hpo_lr, fd, rtol=0.02, atol=1e-6 * float(fd.abs().max()) + 1e-9)


def test_fusion_bad_input(tiny):
    with pytest.raises(VibenchError, match="modules=F-X"):
        run(tiny, "mmtm", "apr", "modules=F-X")
    with pytest.raises(VibenchError, match="modules="):
        run(tiny, "mmtm", "rpr", "modules=---")
    res = runner.invoke(
        app, ["train", "-m", "mapnet", "-d", "tiny", "--task", "rpr", "-q", "--out", str(tiny / "r")]
    )
    assert res.exit_code == 1 and "rpr" in res.stderr and "apr" in res.stderr
    res = runner.invoke(
        app, ["train", "-m", "mmtm", "-d", "tiny", "-q", "--out", str(tiny / "r"), "--set", "modules=FF"]
    )
    assert res.exit_code == 1 and "modules=FF" in res.stderr and "Traceback" not in res.output
    res = runner.invoke(
        app, ["train", "-m", "apr-rpr-pgo", "-d", "tiny", "-q", "--out", str(tiny / "r"), "--set", "pgo=fast"]
    )
    assert res.exit_code == 1 and "pgo" in res.stderr


def test_fusion_branches_start_from_trained_baselines(tiny):
    from vibench.engine.runs import checkpoint as ckpt
    from vibench.methods.fusion import SSF

    posenet = run(tiny, "posenet", "apr", out="p")
    imunet = run(tiny, "imunet", "rpr", out="i")
    init = {"init_visual": str(posenet), "init_imu": str(imunet / "checkpoints" / "best.pt")}
    method = SSF("apr", {**init, "width": 0.25})  # the width the suite trains PoseNet at
    ctx = type("Ctx", (), {"stats": None})()
    model = method.build(ctx)
    p_state = ckpt.load(posenet / "checkpoints" / "best.pt")["model"]
    i_state = ckpt.load(imunet / "checkpoints" / "best.pt")["model"]
    assert torch.equal(model.net.visual.conv1.conv.weight, p_state["net.trunk.conv1.conv.weight"])
    assert torch.equal(model.net.visual_fc.weight, p_state["net.head.fc.weight"])
    assert torch.equal(model.net.inertial.lstm2.weight_hh_l0, i_state["net.encoder.lstm2.weight_hh_l0"])
    shapes = r"conv1.conv.weight' has shape \(16, 3, 7, 7\), expected \(64, 3, 7, 7\)"
    with pytest.raises(VibenchError, match=shapes + r" \(another architecture or `width`\?\)"):
        SSF("apr", init).build(ctx)  # the paper's width
    with pytest.raises(VibenchError, match="no GoogLeNet trunk weights"):
        SSF("apr", {"init_visual": str(imunet)}).build(ctx)
    with pytest.raises(VibenchError, match="no such weights file"):
        SSF("apr", {"init_imu": str(tiny / "missing.pt")}).build(ctx)


def test_freeze_visual_keeps_the_posenet_branch_and_trains_the_fusion(tiny):
    from vibench.engine.runs import checkpoint as ckpt

    posenet = run(tiny, "posenet", "apr", out="p")
    imunet = run(tiny, "imunet", "rpr", out="i")
    d = run(
        tiny,
        "concat",
        "apr",
        f"init_visual={posenet}",
        f"init_imu={imunet}",
        "freeze_visual=true",
        "residual=true",
        out="c",
    )
    p_state = ckpt.load(posenet / "checkpoints" / "best.pt")["model"]
    f_state = ckpt.load(d / "checkpoints" / "last.pt")["model"]
    # weights and batch-norm statistics of the trunk, PoseNet's FC 2048 and its pose head
    for mine, theirs in (
        ("net.visual.conv1.conv.weight", "net.trunk.conv1.conv.weight"),
        ("net.visual.inception5b.branch1.bn.running_mean", "net.trunk.inception5b.branch1.bn.running_mean"),
        ("net.visual_fc.weight", "net.head.fc.weight"),
        ("net.base_abs.fc_p.weight", "net.head.fc_p.weight"),
    ):
        assert torch.equal(f_state[mine], p_state[theirs]), mine
    # the fused correction, zero at the start, has trained
    assert f_state["net.abs_head.fc_p.weight"].abs().sum() > 0
    assert not torch.equal(
        f_state["net.inertial.lstm2.weight_hh_l0"],
        ckpt.load(imunet / "checkpoints" / "best.pt")["model"]["net.encoder.lstm2.weight_hh_l0"],
    )
