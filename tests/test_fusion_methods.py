"""Fusion methods end to end on tiny data: gates, variances, PGO at inference, AuxiLearn's
bi-level step, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import TINY_SETS  # noqa: E402
from typer.testing import CliRunner  # noqa: E402
from vibench.cli import app  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402
from vibench.errors import VibenchError  # noqa: E402
from vibench.trajectory import read_trajectory  # noqa: E402

runner = CliRunner()


def run(tiny, method, task, *sets, out="runs"):
    req = RunRequest(method=method, dataset="tiny", task=task, epochs=1, batch_size=4,
                     sets=[*TINY_SETS, *sets], out=tiny / out, quiet=True)
    return train(req).run_dir


@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_record_gates_writes_ssf_masks_and_mmtm_excitations(tiny, task):
    d = run(tiny, "mmtm", task, "modules=F-F")
    res = runner.invoke(app, ["predict", str(d), "--record-gates"])
    assert res.exit_code == 0, res.output
    gates = np.load(d / "predictions" / "s2.gates.npz")
    assert set(gates.files) == {"t_ns", "gate_mmtm1_visual", "gate_mmtm1_imu",
                                "gate_mmtm3_visual", "gate_mmtm3_imu"}
    rows = 80 if task == "apr" else 79
    assert gates["gate_mmtm3_visual"].shape == (rows, 1024)
    assert gates["gate_mmtm1_imu"].shape == (rows, 256)
    # written per test frame as predicted: not constant over the sequence
    assert gates["gate_mmtm1_visual"].std(0).mean() > 0  # the identity start would be exactly 1
    d = run(tiny, "ssf", task, "hard=true", out="hard")
    runner.invoke(app, ["predict", str(d), "--record-gates"])
    mask = np.load(d / "predictions" / "s2.gates.npz")["gate_ssf"]
    assert mask.shape == (rows, 256 if task == "apr" else 128)
    assert set(np.unique(mask)) <= {0.0, 1.0}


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
    assert (d / "predictions" / "set-pgo-full_pgo_sigma_rel_t-0.01" / "s2.tum").exists()
    res = runner.invoke(app, ["predict", str(d), "--set", "pgo=fast"])
    assert res.exit_code == 1 and "pgo" in res.stderr and "Traceback" not in res.output
    res = runner.invoke(app, ["predict", str(d), "--set", "nosuch=1"])
    assert res.exit_code == 1 and "nosuch" in res.stderr


def test_auxilearn_hypergradient_updates_the_auxiliary_network(tiny):
    from vibench.engine.session import open_session
    from vibench.engine.train import build_training_data, image_channels

    req = RunRequest(method="auxilearn", dataset="tiny", task="apr", epochs=1, batch_size=8,
                     sets=[*TINY_SETS, "hypergrad_every=1", "aux_every=2"], out=tiny / "runs", quiet=True)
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
    assert any(not torch.equal(a, b) for a, b in zip(before, after))
    assert all((p >= 0).all() for n, p in model.auxnet.named_parameters() if n.endswith(("v", "g")))
    state = opt.state_dict()
    assert set(state) == {"primary", "meta"}
    opt.load_state_dict(state)


def test_fusion_bad_input(tiny):
    with pytest.raises(VibenchError, match="modules=F-X"):
        run(tiny, "mmtm", "apr", "modules=F-X")
    with pytest.raises(VibenchError, match="modules="):
        run(tiny, "mmtm", "rpr", "modules=---")
    res = runner.invoke(app, ["train", "-m", "mapnet", "-d", "tiny", "--task", "rpr", "-q",
                              "--out", str(tiny / "r")])
    assert res.exit_code == 1 and "rpr" in res.stderr and "apr" in res.stderr
    res = runner.invoke(app, ["train", "-m", "mmtm", "-d", "tiny", "-q", "--out", str(tiny / "r"),
                              "--set", "modules=FF"])
    assert res.exit_code == 1 and "modules=FF" in res.stderr and "Traceback" not in res.output
    res = runner.invoke(app, ["train", "-m", "apr-rpr-pgo", "-d", "tiny", "-q",
                              "--out", str(tiny / "r"), "--set", "pgo=fast"])
    assert res.exit_code == 1 and "pgo" in res.stderr


def test_fusion_branches_start_from_trained_baselines(tiny):
    from vibench.engine import checkpoint as ckpt
    from vibench.methods.fusion import SSF

    posenet = run(tiny, "posenet", "apr", out="p")
    imunet = run(tiny, "imunet", "rpr", out="i")
    method = SSF("apr", {"init_visual": str(posenet), "init_imu": str(imunet / "checkpoints" / "best.pt")})
    ctx = type("Ctx", (), {"stats": None})()
    model = method.build(ctx)
    p_state = ckpt.load(posenet / "checkpoints" / "best.pt")["model"]
    i_state = ckpt.load(imunet / "checkpoints" / "best.pt")["model"]
    assert torch.equal(model.net.visual.conv1.conv.weight, p_state["net.trunk.conv1.conv.weight"])
    assert torch.equal(model.net.visual_fc.weight, p_state["net.head.fc.weight"])
    assert torch.equal(model.net.inertial.lstm2.weight_hh_l0, i_state["net.encoder.lstm2.weight_hh_l0"])
    with pytest.raises(VibenchError, match="no GoogLeNet trunk weights"):
        SSF("apr", {"init_visual": str(imunet)}).build(ctx)
    with pytest.raises(VibenchError, match="no such weights file"):
        SSF("apr", {"init_imu": str(tiny / "missing.pt")}).build(ctx)


def test_freeze_visual_keeps_the_posenet_branch_and_trains_the_fusion(tiny):
    from vibench.engine import checkpoint as ckpt

    posenet = run(tiny, "posenet", "apr", out="p")
    imunet = run(tiny, "imunet", "rpr", out="i")
    d = run(tiny, "concat", "apr", f"init_visual={posenet}", f"init_imu={imunet}",
            "freeze_visual=true", "residual=true", out="c")
    p_state = ckpt.load(posenet / "checkpoints" / "best.pt")["model"]
    f_state = ckpt.load(d / "checkpoints" / "last.pt")["model"]
    # weights and batch-norm statistics of the trunk, PoseNet's FC 2048 and its pose head
    for mine, theirs in (("net.visual.conv1.conv.weight", "net.trunk.conv1.conv.weight"),
                         ("net.visual.inception5b.branch1.bn.running_mean",
                          "net.trunk.inception5b.branch1.bn.running_mean"),
                         ("net.visual_fc.weight", "net.head.fc.weight"),
                         ("net.base_abs.fc_p.weight", "net.head.fc_p.weight")):
        assert torch.equal(f_state[mine], p_state[theirs]), mine
    # the fused correction, zero at the start, has trained
    assert f_state["net.abs_head.fc_p.weight"].abs().sum() > 0
    assert not torch.equal(f_state["net.inertial.lstm2.weight_hh_l0"],
                           ckpt.load(imunet / "checkpoints" / "best.pt")["model"]["net.encoder.lstm2.weight_hh_l0"])
