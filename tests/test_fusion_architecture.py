"""The fusion methods' architecture facts from the paper's appendix (reference/methods.md §0)."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from vibench.errors import VibenchError  # noqa: E402
from vibench.methods.fusion_net import FusionConfig, VIFusionNet  # noqa: E402
from vibench.methods.mapnet import MapNetNet  # noqa: E402
from vibench.nn.backbones import count_parameters  # noqa: E402
from vibench.nn.fusion import (  # noqa: E402
    MMTM,
    ConvAuxNet,
    HardMask,
    MonoNonlinearAuxNet,
    mmtm_parameters,
    parse_modules,
)


def n(task: str, **kw) -> int:
    return count_parameters(VIFusionNet(FusionConfig(task, **kw)))


@pytest.mark.parametrize("task,extra", [("apr", 65_792), ("rpr", 16_512)])
def test_ssf_mask_adds_the_papers_count(task, extra):
    assert n(task, fusion="ssf") - n(task, fusion="concat") == extra
    assert n(task, fusion="ssf", bilstm=True) - n(task, fusion="concat", bilstm=True) == extra


@pytest.mark.parametrize(
    "task,counts", [("apr", (1_185_376, 1_185_376, 1_640_320)), ("rpr", (590_976, 590_976, 1_640_320))]
)
def test_each_mmtm_module_adds_the_papers_count(task, counts):
    base = n(task, bilstm=True)
    for k, expected in enumerate(counts):
        modules = tuple(i == k for i in range(3))
        assert n(task, bilstm=True, mmtm=modules) - base == expected
    # the paper's differences between combinations: FF- minus F--, FFF minus FF-
    ff_, f__ = n(task, bilstm=True, mmtm=(True, True, False)), n(task, bilstm=True, mmtm=(True, False, False))
    assert ff_ - f__ == counts[1]
    assert n(task, bilstm=True, mmtm=(True, True, True)) - ff_ == counts[2]
    assert mmtm_parameters(832, 256) == 1_185_376 and mmtm_parameters(512, 256) == 590_976


def test_rpr_post_fusion_bilstm_is_lstm_128_128_2_bidirectional():
    net = VIFusionNet(FusionConfig("rpr", bilstm=True))
    lstm = net.lstm
    assert (lstm.input_size, lstm.hidden_size, lstm.num_layers, lstm.bidirectional) == (128, 128, 2, True)
    assert count_parameters(lstm) == 659_456
    # the paper's concat+BiLSTM minus concat (RPR-RPR): the LSTM plus the wider Δp/Δq heads
    assert n("rpr", bilstm=True) - n("rpr") == 660_352
    # apr fuses 128 + 128 features
    assert VIFusionNet(FusionConfig("apr", bilstm=True)).lstm.input_size == 256


def test_auxiliary_networks():
    assert count_parameters(MonoNonlinearAuxNet(3, 3)) == 19
    assert count_parameters(ConvAuxNet(3)) == 198  # the paper's count; one stack that has it
    net = MonoNonlinearAuxNet(3, 3)
    with torch.no_grad():
        net.l1.v.fill_(-1.0)
    net.clamp()
    assert (net.l1.v >= 0).all() and (net.l1.g >= 0).all()
    # monotone: a larger loss never lowers the output; the main loss is added unweighted
    losses = torch.rand(64, 3)
    net = MonoNonlinearAuxNet(3, 3)
    bumped = losses.clone()
    bumped[:, 1] += 0.5
    assert net(bumped) >= net(losses)
    zero = MonoNonlinearAuxNet(3, 3)
    with torch.no_grad():
        zero.l2.g.zero_()
    assert torch.isclose(zero(losses), losses[:, 0].mean())


def test_mapnet_is_posenet_sized():
    assert count_parameters(MapNetNet()) == 7_713_447


def test_hard_mask_is_binary_and_passes_gradients():
    mask = HardMask(6)
    x = torch.randn(10, 6, requires_grad=True)
    y, m = mask(x)
    assert set(m.detach().unique().tolist()) <= {0.0, 1.0}
    y.sum().backward()
    assert mask.fc.weight.grad is not None and mask.fc.weight.grad.abs().sum() > 0
    assert int(mask.step) == 1 and mask.temperature() < 1.0
    mask.eval()
    assert set(mask(x)[1].unique().tolist()) <= {0.0, 1.0}


@pytest.mark.parametrize(
    "text,expected",
    [
        ("FFF", (True, True, True)),
        ("F-F", (True, False, True)),
        ("--f", (False, False, True)),
        ("F,-,-", (True, False, False)),
    ],
)
def test_mmtm_combinations(text, expected):
    assert parse_modules(text) == expected


@pytest.mark.parametrize("text", ["---", "FF", "FFFF", "FXF", ""])
def test_invalid_mmtm_combinations(text):
    with pytest.raises(VibenchError, match="modules="):
        parse_modules(text)


@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_fusion_net_outputs_and_gates(task):
    cfg = FusionConfig(
        task, fusion="ssf", bilstm=True, mmtm=(True, False, True), variance=True, relative_head=True
    )
    net = VIFusionNet(cfg).eval()
    s = 3
    t = s if task == "apr" else s - 1
    out = net(torch.randn(2, s, 1, 32, 32), torch.randn(2, t, 200, 3), torch.randn(2, t, 200, 3))
    assert out["dp"].shape == (2, t, 3) and out["dq"].shape == (2, t, 4)
    assert out["log_var"].shape == (2, t, 3)
    assert ("p" in out) == (task == "apr")
    gates = out["gates"]
    assert set(gates) == {"ssf", "mmtm1_visual", "mmtm1_imu", "mmtm3_visual", "mmtm3_imu"}
    assert gates["mmtm3_visual"].shape == (2, t, 1024) and gates["mmtm1_imu"].shape == (2, t, 256)


def test_mmtm_starts_as_its_authors_do_and_identity_on_request():
    """The default is haamoon/mmtm's: every Linear keeps PyTorch's default init (uniform in
    +-1/sqrt(fan_in), weights and biases), so the gates start spread around 1 (sigmoid 0.5),
    per channel and per sample; ``init="identity"`` zeroes the two excitation layers."""
    import math

    torch.manual_seed(0)
    m = MMTM(8, 4)
    a, b = torch.randn(3, 8, 5, 5), torch.randn(3, 4, 7)
    a2, b2, ga, gb = m(a, b)
    assert ga.shape == (3, 8) and gb.shape == (3, 4)  # one gate per channel and sample
    for fc in (m.fc_squeeze, m.fc_a, m.fc_b):
        bound = 1 / math.sqrt(fc.in_features)
        assert fc.weight.abs().max() <= bound and fc.weight.abs().max() > 0.5 * bound
        assert fc.bias.abs().max() <= bound and fc.bias.abs().max() > 0
    assert (ga - 1).abs().min() > 0 and (gb - 1).abs().min() > 0  # no gate exactly at the start
    assert ga.std(0).mean() > 0  # the gates depend on the input
    assert not torch.equal(a2, a)
    # the identity start: every gate exactly 1, the maps unchanged; the gates still learn
    torch.manual_seed(0)
    ident = MMTM(8, 4, init="identity")
    a2, b2, ga, gb = ident(a, b)
    assert torch.equal(ga, torch.ones_like(ga)) and torch.equal(gb, torch.ones_like(gb))
    assert torch.equal(a2, a) and torch.equal(b2, b)
    (a2.sum() + b2.pow(2).sum()).backward()
    assert ident.fc_a.weight.grad.abs().sum() > 0 and ident.fc_b.weight.grad.abs().sum() > 0
    # both starts have the paper's parameter count
    n = sum(p.numel() for p in m.parameters())
    assert n == sum(p.numel() for p in ident.parameters()) == mmtm_parameters(8, 4)
    with pytest.raises(VibenchError, match="mmtm_init=zero"):
        MMTM(8, 4, init="zero")


def test_the_mmtm_method_passes_its_init_option_to_every_module():
    from vibench.methods.fusion import MMTMFusion

    assert MMTMFusion.options["mmtm_init"] == "authors"
    for init, identity in (("authors", False), ("identity", True)):
        net = VIFusionNet(
            FusionConfig(task="rpr", bilstm=True, mmtm=(True, False, True), mmtm_init=init, width=0.25)
        )
        zero = [bool(torch.all(mod.fc_a.weight == 0)) for mod in net.mmtm.values()]
        assert zero == [identity, identity]
    with pytest.raises(VibenchError, match="option `mmtm_init=zero`"):
        MMTMFusion("apr", {"mmtm_init": "zero"})
