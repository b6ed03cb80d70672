"""FlowNet's warp pre-training: the pairs it generates and that the engine runs it first."""

from __future__ import annotations

import csv

import pytest

torch = pytest.importorskip("torch")

from conftest import tiny_sets  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402
from vibench.methods.baselines import WARP_RANGE, FlowNet, warped_pairs  # noqa: E402


def _image(h=24, w=32):
    g = torch.Generator().manual_seed(0)
    return torch.randn(1, 1, h, w, generator=g)


def test_zero_warp_is_the_identity():
    img = _image()
    pairs, u = warped_pairs(img, torch.zeros(1, 4))
    assert pairs.shape == (1, 2, 1, 24, 32) and torch.equal(u, torch.zeros(1, 4))
    assert torch.allclose(pairs[0, 1], img[0], atol=1e-5)
    assert torch.equal(pairs[0, 0], img[0])


def test_a_whole_pixel_shift_moves_the_content_by_one_pixel():
    img = _image()
    one_px_x = torch.tensor([[1.0 / WARP_RANGE[0], 0.0, 0.0, 0.0]])
    warped = warped_pairs(img, one_px_x)[0][0, 1]
    # content moves left: warped[x] = img[x + 1] (away from the replicated border)
    assert torch.allclose(warped[..., :-1], img[0][..., 1:], atol=1e-5)
    one_px_y = torch.tensor([[0.0, 1.0 / WARP_RANGE[0], 0.0, 0.0]])
    warped = warped_pairs(img, one_px_y)[0][0, 1]
    assert torch.allclose(warped[:, :-1], img[0][:, 1:], atol=1e-5)


def test_random_warps_span_the_range():
    pairs, u = warped_pairs(_image().expand(256, 1, 24, 32).contiguous())
    assert u.shape == (256, 4) and u.abs().max() <= 1 and u.abs().max() > 0.9
    assert not torch.allclose(pairs[:, 0], pairs[:, 1])


def test_engine_runs_the_warp_epochs_first(tiny, monkeypatch):
    calls = []
    real = FlowNet.warp_step

    def spy(self, model, batch, optimizer):
        calls.append(self.epoch)
        return real(self, model, batch, optimizer)

    monkeypatch.setattr(FlowNet, "warp_step", spy)
    req = RunRequest(
        method="flownet",
        dataset="tiny",
        epochs=2,
        batch_size=8,
        sets=tiny_sets("flownet", "pretrain_epochs=1"),
        out=tiny / "runs",
        quiet=True,
        evaluate=False,
    )
    run = train(req).run_dir
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    assert len(rows) == 2
    assert calls and set(calls) == {0}  # every step of epoch 1, none of epoch 2
    state = torch.load(run / "checkpoints" / "last.pt", weights_only=True)["model"]
    assert "net.warp_head.weight" in state
    method = FlowNet("rpr", {**FlowNet.options, "pretrain_epochs": 3, "weights": "x.pt"})
    assert not method.pretrains  # a weights file brings its own pre-training
