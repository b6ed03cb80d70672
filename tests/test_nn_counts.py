"""The paper's appendix parameter counts pin the baseline encoders (reference/methods.md §0)."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from vibench.nn.backbones import FlowNetSEncoder, GoogLeNetTrunk, IMUEncoder, count_parameters  # noqa: E402


def test_googlenet_trunk_matches_torchvision_count():
    from vibench.methods.baselines import PoseNetNet

    assert count_parameters(GoogLeNetTrunk(3)) == 5_599_904
    # + FC 2048 + position (3) and quaternion (4) heads = the paper's PoseNet count
    assert count_parameters(PoseNetNet()) == 7_713_447


def test_flownet_encoder_plus_fc2048_matches_paper():
    from vibench.methods.baselines import FlowNetNet

    net = FlowNetNet()
    heads = count_parameters(net.head.fc_p) + count_parameters(net.head.fc_q)
    assert count_parameters(net) - heads == 16_715_520  # the paper leaves the 3/4-unit heads out
    assert heads == 14_343


def test_imunet_count_is_the_described_network_not_the_papers():
    from vibench.methods.baselines import IMUNetNet

    # The paper's 961,031 cannot be reproduced by the described network; PyTorch's LSTM has two
    # bias vectors, giving 1,161,735 with the Δp/Δq heads (Keras: 1,159,687).
    assert count_parameters(IMUNetNet()) == 1_161_735
    assert count_parameters(IMUEncoder()) == 1_159_936


def test_feature_taps_have_the_mmtm_channel_counts():
    g = GoogLeNetTrunk(3).eval().forward_features(torch.zeros(1, 3, 64, 64))
    assert [v.shape[1] for v in g.values()] == [832, 832, 1024]
    f = FlowNetSEncoder(6).eval().forward_features(torch.zeros(1, 6, 64, 64))
    assert [v.shape[1] for v in f.values()] == [512, 512, 1024]
    i = IMUEncoder().forward_features(torch.zeros(1, 200, 3), torch.zeros(1, 200, 3))
    assert [v.shape[1] for v in i.values()] == [256, 256, 256]
    assert i["conv"].shape[2] == 60  # 200 -> 190 -> 180 -> 60


@pytest.mark.parametrize("width", [0.25, 0.5, 2.0])
def test_width_scales_every_encoders_channels_and_the_taps_follow(width):
    """``width`` multiplies every convolution's channels (and the IMU LSTMs'): the parameters
    scale as width squared (the input layers only linearly), the maps keep their resolution."""
    encoders = {
        "googlenet": (GoogLeNetTrunk, (3,), 5_599_904, torch.zeros(1, 3, 64, 64)),
        "flownet": (FlowNetSEncoder, (6,), 14_616_320, torch.zeros(1, 6, 64, 64)),
    }
    for cls, args, full, x in encoders.values():
        narrow, wide = cls(*args, width=width).eval(), cls(*args).eval()
        ratio = count_parameters(narrow) / full
        assert 0.8 * width**2 < ratio < 1.25 * width**2, (cls.__name__, ratio)
        got, ref = narrow.forward_features(x), wide.forward_features(x)
        assert list(got) == list(ref)
        for name in got:
            assert got[name].shape[1] == narrow.taps[name] == round(ref[name].shape[1] * width)
            assert got[name].shape[2:] == ref[name].shape[2:]
        assert narrow(x).shape == (1, narrow.out_channels) == (1, round(1024 * width))
    imu = IMUEncoder(width=width)
    i = imu.forward_features(torch.zeros(1, 200, 3), torch.zeros(1, 200, 3))
    assert [v.shape[1] for v in i.values()] == [round(256 * width)] * 3 == list(imu.taps.values())
    assert imu(torch.zeros(1, 200, 3), torch.zeros(1, 200, 3)).shape == (1, imu.out_channels)
    assert 0.8 * width**2 < count_parameters(imu) / 1_159_936 < 1.25 * width**2


@pytest.mark.parametrize("width", [0, -1.0, 4.5, True, "wide"])
def test_a_width_outside_0_to_4_is_refused_naming_the_option(width):
    from vibench.engine.factory import create_method
    from vibench.errors import VibenchError

    with pytest.raises(VibenchError, match=r"option `width` must be a number in \(0, 4\]"):
        GoogLeNetTrunk(3, width=width)
    if not isinstance(width, (bool, str)):
        with pytest.raises(VibenchError, match=r"option `width` must be a number in \(0, 4\]"):
            create_method("posenet", "apr", preset="paper", sets=[f"width={width}"])


@pytest.mark.parametrize("kernel, stride, padding", [(3, 2, 0), (3, 1, 1), (2, 2, 0)])
def test_channels_last_pooling_gives_torchs_maxima_and_gradients(kernel, stride, padding):
    """GoogLeNet's pools run in channels_last on CPU (faster there); outputs, layout and the
    gradients through a ReLU (where windows of equal values are zeros) are torch's own."""
    from vibench.nn.backbones import MaxPool2d

    gen = torch.Generator().manual_seed(kernel + stride)
    x = torch.randn(4, 24, 9, 9, generator=gen)
    grads = {}
    for layout in ("channels_last", "contiguous"):
        pool = MaxPool2d(kernel, stride=stride, padding=padding, ceil_mode=True)
        pool.layout = layout
        xi = x.clone().requires_grad_()
        y = pool(torch.relu(xi))
        assert y.is_contiguous()
        (y * torch.arange(y.numel()).reshape(y.shape)).sum().backward()
        grads[layout] = (y.detach(), xi.grad)
    ref = torch.nn.functional.max_pool2d(torch.relu(x), kernel, stride, padding, ceil_mode=True)
    assert torch.equal(grads["channels_last"][0], ref)
    assert torch.equal(grads["channels_last"][0], grads["contiguous"][0])
    assert torch.equal(grads["channels_last"][1], grads["contiguous"][1])
    assert grads["channels_last"][1].abs().sum() > 0
    # a channels_last input (the whole network in that layout) is pooled as it is
    cl = torch.relu(x).contiguous(memory_format=torch.channels_last)
    assert MaxPool2d(kernel, stride=stride, padding=padding, ceil_mode=True)(cl).is_contiguous(
        memory_format=torch.channels_last
    )
