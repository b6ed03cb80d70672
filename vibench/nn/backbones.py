"""The three baseline encoders of the paper, written from scratch (no torchvision).

- :class:`GoogLeNetTrunk` (APR_V, PoseNet): torchvision's GoogLeNet without auxiliary heads and
  classifier: BN conv blocks (eps 1e-3), its 3x3 kernel in the "5x5" branch, ceil-mode pooling.
  5,599,904 parameters for 3-channel input; parameter names match torchvision's state dict.
- :class:`FlowNetSEncoder` (RPR_V): FlowNetS with batch norm, conv1 .. conv6 (nine convolutions, no
  conv6_1), LeakyReLU(0.1); 14,616,320 parameters for a 6-channel image pair. Names match
  ClementPinard/FlowNetPytorch's ``flownets_bn``.
- :class:`IMUEncoder` (RPR_I, IMUNet): separate gyroscope and accelerometer branches, each
  Conv1d(3, 128, 11) -> Conv1d(128, 128, 11) -> MaxPool1d(3) (linear convolutions, as the Keras
  reference), concatenated to 256 channels, then two BiLSTM(128) layers with dropout 0.25.

Each exposes ``forward_features`` returning the named intermediate maps the fusion methods tap
(GoogLeNet ``inception4e``, ``inception5a``, ``inception5b``; FlowNet ``conv5``, ``conv5_1``,
``conv6``; IMU ``conv``, ``lstm1``, ``lstm2``) and ``stages`` to run stage by stage.

The three encoders take a ``width``: a channel multiplier (MobileNet's) applied to every
convolution (and the IMU encoder's LSTMs), 1 being the paper's network. A narrower encoder trains
faster and writes smaller checkpoints (0.25 has about 1/16 of the parameters); its
``out_channels`` and ``taps`` follow.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import ClassVar

import torch
from torch import nn

from vibench.nn.widths import check_width, scaled


class MaxPool2d(nn.MaxPool2d):
    """``nn.MaxPool2d`` that pools CPU feature maps in channels_last and hands them back
    contiguous: the same maxima, and the same gradients (the arg-max of a window of equal values
    apart, which after a ReLU are zeros whose gradient the ReLU drops). torch's contiguous CPU
    kernel with indices (the one training runs) is several times slower than the channels_last
    one on GoogLeNet's maps at 64x64 (``benchmarks/bench_throughput.py`` measures both, per pool
    and per training step); the rest of the network stays contiguous. ``layout = "contiguous"``
    (class attribute) restores torch's own path, for measurement."""

    layout: ClassVar[str] = "channels_last"

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if (
            self.layout == "channels_last"
            and x.device.type == "cpu"
            and x.dim() == 4
            and not x.is_contiguous(memory_format=torch.channels_last)
        ):
            return super().forward(x.contiguous(memory_format=torch.channels_last)).contiguous()
        return super().forward(x)


class BasicConv2d(nn.Module):
    def __init__(self, cin: int, cout: int, kernel_size: int, stride: int = 1, padding: int = 0) -> None:
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, kernel_size, stride=stride, padding=padding, bias=False)
        self.bn = nn.BatchNorm2d(cout, eps=0.001)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.bn(self.conv(x)))


class Inception(nn.Module):
    def __init__(self, cin: int, ch1: int, ch3r: int, ch3: int, ch5r: int, ch5: int, pool: int) -> None:
        super().__init__()
        self.branch1 = BasicConv2d(cin, ch1, kernel_size=1)
        self.branch2 = nn.Sequential(
            BasicConv2d(cin, ch3r, kernel_size=1), BasicConv2d(ch3r, ch3, kernel_size=3, padding=1)
        )
        # torchvision's GoogLeNet uses a 3x3 kernel here (the paper's parameter count confirms it)
        self.branch3 = nn.Sequential(
            BasicConv2d(cin, ch5r, kernel_size=1), BasicConv2d(ch5r, ch5, kernel_size=3, padding=1)
        )
        self.branch4 = nn.Sequential(
            MaxPool2d(3, stride=1, padding=1, ceil_mode=True), BasicConv2d(cin, pool, kernel_size=1)
        )
        self.out_channels = ch1 + ch3 + ch5 + pool

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.branch1(x), self.branch2(x), self.branch3(x), self.branch4(x)], 1)


class TappedEncoder(nn.Module):
    """An encoder run stage by stage (its children in order); ``taps`` names the stages whose
    outputs ``forward_features`` returns; ``forward`` pools the last map to a vector."""

    taps: dict[str, int]  # stage name -> channels
    out_channels: int

    def stages(self) -> list[tuple[str, nn.Module]]:
        return list(self.named_children())

    def forward_features(self, x: torch.Tensor) -> OrderedDict[str, torch.Tensor]:
        out: OrderedDict[str, torch.Tensor] = OrderedDict()
        for name, module in self.stages():
            x = module(x)
            if name in self.taps:
                out[name] = x
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for _, module in self.stages():
            x = module(x)
        return torch.flatten(nn.functional.adaptive_avg_pool2d(x, 1), 1)


class GoogLeNetTrunk(TappedEncoder):
    """GoogLeNet up to inception5b; ``forward`` returns the globally pooled 1024-d feature (at
    width 1; ``out_channels`` in general)."""

    #: the paper's inception blocks: (name, ch1, ch3 reduce, ch3, "ch5" reduce, "ch5", pool proj)
    INCEPTIONS = (
        ("inception3a", 64, 96, 128, 16, 32, 32),
        ("inception3b", 128, 128, 192, 32, 96, 64),
        ("maxpool3", 0, 0, 0, 0, 0, 0),
        ("inception4a", 192, 96, 208, 16, 48, 64),
        ("inception4b", 160, 112, 224, 24, 64, 64),
        ("inception4c", 128, 128, 256, 24, 64, 64),
        ("inception4d", 112, 144, 288, 32, 64, 64),
        ("inception4e", 256, 160, 320, 32, 128, 128),
        ("maxpool4", 0, 0, 0, 0, 0, 0),
        ("inception5a", 256, 160, 320, 32, 128, 128),
        ("inception5b", 384, 192, 384, 48, 128, 128),
    )
    TAPS = ("inception4e", "inception5a", "inception5b")

    def __init__(self, in_channels: int = 3, width: float = 1.0) -> None:
        super().__init__()
        w = check_width(width)
        c1, c3 = scaled(64, w), scaled(192, w)
        self.conv1 = BasicConv2d(in_channels, c1, kernel_size=7, stride=2, padding=3)
        self.maxpool1 = MaxPool2d(3, stride=2, ceil_mode=True)
        self.conv2 = BasicConv2d(c1, c1, kernel_size=1)
        self.conv3 = BasicConv2d(c1, c3, kernel_size=3, padding=1)
        self.maxpool2 = MaxPool2d(3, stride=2, ceil_mode=True)
        cin, self.taps = c3, {}
        for name, *channels in self.INCEPTIONS:
            if name == "maxpool3":
                self.maxpool3 = MaxPool2d(3, stride=2, ceil_mode=True)
            elif name == "maxpool4":
                self.maxpool4 = MaxPool2d(2, stride=2, ceil_mode=True)
            else:
                block = Inception(cin, *(scaled(c, w) for c in channels))
                self.add_module(name, block)
                cin = block.out_channels
                if name in self.TAPS:
                    self.taps[name] = cin
        self.out_channels = cin


def _flownet_conv(cin: int, cout: int, k: int, s: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, kernel_size=k, stride=s, padding=(k - 1) // 2, bias=False),
        nn.BatchNorm2d(cout),
        nn.LeakyReLU(0.1, inplace=True),
    )


class FlowNetSEncoder(TappedEncoder):
    """FlowNetS-BN conv1..conv6 on a channel-stacked image pair; ``forward`` pools conv6 to 1024
    (at width 1; ``out_channels`` in general)."""

    TAPS = ("conv5", "conv5_1", "conv6")
    LAYERS = (
        ("conv1", 64, 7, 2),
        ("conv2", 128, 5, 2),
        ("conv3", 256, 5, 2),
        ("conv3_1", 256, 3, 1),
        ("conv4", 512, 3, 2),
        ("conv4_1", 512, 3, 1),
        ("conv5", 512, 3, 2),
        ("conv5_1", 512, 3, 1),
        ("conv6", 1024, 3, 2),
    )

    def __init__(self, in_channels: int = 6, width: float = 1.0) -> None:
        super().__init__()
        w = check_width(width)
        cin, self.taps = in_channels, {}
        for name, channels, k, s in self.LAYERS:
            cout = scaled(channels, w)
            self.add_module(name, _flownet_conv(cin, cout, k, s))
            cin = cout
            if name in self.TAPS:
                self.taps[name] = cout
        self.out_channels = cin


class IMUBranch(nn.Module):
    def __init__(self, channels: int = 128, kernel: int = 11) -> None:
        super().__init__()
        self.conv1 = nn.Conv1d(3, channels, kernel)
        self.conv2 = nn.Conv1d(channels, channels, kernel)
        self.pool = nn.MaxPool1d(3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, 3, T) -> (B, C, T')
        return self.pool(self.conv2(self.conv1(x)))


class IMUEncoder(nn.Module):
    """IMUNet: gyro and accel branches -> concat (256 ch) -> BiLSTM(128) -> BiLSTM(128) (at
    ``width`` 1: the channels and the LSTMs' hidden size scale with it).

    Input ``gyro`` and ``accel`` of shape (B, T, 3) (T = 200 by default). ``forward`` returns the
    256-d last output of the second BiLSTM (Keras' last step: forward final state, backward state
    after the whole reversed sequence).
    """

    def __init__(self, hidden: int = 128, dropout: float = 0.25, width: float = 1.0) -> None:
        super().__init__()
        w = check_width(width)
        channels, hidden = scaled(128, w), scaled(hidden, w)
        self.gyro = IMUBranch(channels)
        self.accel = IMUBranch(channels)
        self.lstm1 = nn.LSTM(2 * channels, hidden, batch_first=True, bidirectional=True)
        self.lstm2 = nn.LSTM(2 * hidden, hidden, batch_first=True, bidirectional=True)
        self.dropout = nn.Dropout(dropout)
        self.hidden = hidden
        self.out_channels = 2 * hidden
        self.taps = {"conv": 2 * channels, "lstm1": 2 * hidden, "lstm2": 2 * hidden}

    def conv_features(self, gyro: torch.Tensor, accel: torch.Tensor) -> torch.Tensor:
        """(B, 256, T') channel-first convolutional features."""
        g = self.gyro(gyro.transpose(1, 2))
        a = self.accel(accel.transpose(1, 2))
        return torch.cat([g, a], dim=1)

    def lstm_stage(self, name: str, x: torch.Tensor) -> torch.Tensor:
        """Stage ``lstm1`` or ``lstm2`` on a channel-first map (B, 256, T') -> (B, 256, T')."""
        if name == "lstm1":
            h, _ = self.lstm1(x.transpose(1, 2))
            return self.dropout(h).transpose(1, 2)
        h, _ = self.lstm2(x.transpose(1, 2))
        return h.transpose(1, 2)

    def forward_features(self, gyro: torch.Tensor, accel: torch.Tensor) -> OrderedDict[str, torch.Tensor]:
        """The three 256-channel maps (channel-first): ``conv``, ``lstm1``, ``lstm2``."""
        out: OrderedDict[str, torch.Tensor] = OrderedDict()
        x = out["conv"] = self.conv_features(gyro, accel)
        x = out["lstm1"] = self.lstm_stage("lstm1", x)
        out["lstm2"] = self.lstm_stage("lstm2", x)
        return out

    def pool(self, lstm2: torch.Tensor) -> torch.Tensor:
        """The 256-d feature of a channel-first ``lstm2`` map (last step, dropout)."""
        return self.dropout(self.last_step(lstm2.transpose(1, 2), self.hidden))

    @staticmethod
    def last_step(seq: torch.Tensor, hidden: int) -> torch.Tensor:
        """Keras' last output of a BiLSTM over (B, T, 2H): forward at T-1, backward at 0."""
        return torch.cat([seq[:, -1, :hidden], seq[:, 0, hidden:]], dim=1)

    def forward(self, gyro: torch.Tensor, accel: torch.Tensor) -> torch.Tensor:
        return self.pool(self.forward_features(gyro, accel)["lstm2"])


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
