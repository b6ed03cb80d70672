"""Starting a fusion network from trained single-modality runs (``init_visual``/``init_imu``),
as the paper starts from pretrained networks: which tensors of a PoseNet, FlowNet, IMUNet or
``imunet-residual`` file go to which branch of :class:`~vibench.methods.fusion_net.VIFusionNet`."""

from __future__ import annotations

from typing import Any

import torch

from vibench.methods._common import load_branch, load_state_dict_file
from vibench.methods.fusion_net import VIFusionNet


def init_branches(net: VIFusionNet, opts: dict[str, Any], task: str) -> None:
    """``--set init_visual=RUN`` / ``init_imu=RUN``: start the visual encoder from a trained
    PoseNet (apr) or FlowNet (rpr) run, the IMU encoder from an IMUNet run (a run directory,
    a checkpoint, or a bare state dict of the encoder), as the paper starts from pretrained
    single-modality networks."""
    if opts["init_visual"]:
        path = opts["init_visual"]
        state = load_state_dict_file(path)
        load_branch(
            net.visual,
            state,
            path,
            ("net.trunk.", "net.encoder.", "net.net.visual.", ""),
            "GoogLeNet trunk" if task == "apr" else "FlowNetS-BN encoder",
        )
        # the baseline's FC 2048 too, when the file has it (not in ImageNet/FlyingChairs files)
        load_branch(
            net.visual_fc, state, path, ("net.head.fc.", "net.net.visual_fc."), "FC 2048", optional=True
        )
        if net.base_abs is not None:  # PoseNet's position and orientation FCs
            load_branch(
                net.base_abs,
                state,
                path,
                ("net.head.", "net.net.base_abs."),
                "PoseNet head",
                optional=True,
            )
    if opts["init_imu"]:
        path = opts["init_imu"]
        state = load_state_dict_file(path)
        load_branch(net.inertial, state, path, ("net.encoder.", "net.net.inertial.", ""), "IMUNet encoder")
        if net.base_rel is not None and opts["gyro_residual"]:
            init_gyro_branch(net, state, path)
        elif net.base_rel is not None:  # IMUNet's Δp and Δq FCs
            load_branch(
                net.base_rel,
                state,
                path,
                ("net.head.", "net.net.base_rel."),
                "IMUNet head",
                optional=True,
            )


def init_gyro_branch(net: VIFusionNet, state: dict[str, torch.Tensor], path: str) -> None:
    """``gyro_residual`` with ``residual``: the inertial base head from an ``imunet-residual``
    run (Δp head, residual rotation head, learned bias) or an IMUNet run (its Δp head only:
    its Δq head regresses a quaternion, not a correction of the integration)."""
    assert net.base_rel is not None and net.gyro_bias is not None
    load_branch(
        net.base_rel.fc_p,
        state,
        path,
        ("net.fc_p.", "net.head.fc_p.", "net.net.base_rel.fc_p."),
        "IMU Δp head",
        optional=True,
    )
    load_branch(
        net.base_rel.fc_q,
        state,
        path,
        ("net.fc_r.", "net.net.base_rel.fc_q."),
        "residual rotation head",
        optional=True,
    )
    for key in ("net.gyro_bias", "net.net.gyro_bias"):
        if key in state and state[key].shape == net.gyro_bias.shape:
            with torch.no_grad():
                net.gyro_bias.copy_(state[key])
            break
