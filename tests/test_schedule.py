"""Learning-rate schedules: the factor per step, the engine applying it, bad values."""

from __future__ import annotations

import csv
import math

import pytest

from vibench.engine.config import resolve
from vibench.engine.schedule import apply_lr, lr_factor
from vibench.errors import UnknownNameError, VibenchError


def test_constant_and_cosine_factors():
    assert [lr_factor(s, 10, "constant") for s in range(10)] == [1.0] * 10
    cos = [lr_factor(s, 11, "cosine", final=0.1) for s in range(11)]
    assert cos[0] == pytest.approx(1.0) and cos[-1] == pytest.approx(0.1)
    assert cos[5] == pytest.approx(0.55)  # half-way: the mean of the two ends
    assert all(a > b for a, b in zip(cos, cos[1:], strict=False))


def test_warmup_rises_linearly_then_follows_the_schedule():
    f = [lr_factor(s, 20, "cosine", warmup=0.2, final=0.0) for s in range(20)]
    assert f[:4] == pytest.approx([0.2, 0.4, 0.6, 0.8])  # 4 warm-up steps of 20
    assert f[4] == pytest.approx(1.0) and f[-1] == pytest.approx(0.0)
    g = [lr_factor(s, 20, "constant", warmup=0.2) for s in range(20)]
    assert g[:4] == pytest.approx([0.2, 0.4, 0.6, 0.8]) and g[4:] == [1.0] * 16


def test_apply_lr_scales_every_group_from_its_own_base():
    class Opt:
        param_groups = [{"lr": 1e-3}, {"lr": 1e-2}]

    opt = Opt()
    apply_lr(opt, 0.5)
    apply_lr(opt, 0.5)  # from the base rate, not compounding
    assert [g["lr"] for g in opt.param_groups] == pytest.approx([5e-4, 5e-3])


def test_quick_preset_decays_and_bad_values_are_errors():
    from vibench.methods.baselines import PoseNet

    engine, _ = resolve(PoseNet, preset="quick", cli={}, sets=None)
    assert engine["lr_schedule"] == "cosine"
    engine, _ = resolve(PoseNet, preset="paper", cli={}, sets=None)
    assert engine["lr_schedule"] == "constant"  # the paper: Adam at a fixed 1e-4
    with pytest.raises(UnknownNameError, match="unknown lr_schedule 'cosin'; did you mean 'cosine'"):
        resolve(PoseNet, preset="quick", cli={}, sets=["lr_schedule=cosin"])
    with pytest.raises(VibenchError, match="`warmup` must be in"):
        resolve(PoseNet, preset="quick", cli={}, sets=["warmup=1.5"])


def test_engine_applies_the_schedule_per_step(tiny):
    pytest.importorskip("torch")
    from conftest import TINY_SETS
    from vibench.engine.session import RunRequest
    from vibench.engine.train import train

    req = RunRequest(
        method="imunet",
        dataset="tiny",
        epochs=3,
        batch_size=8,
        lr=1e-3,
        sets=[*TINY_SETS, "lr_schedule=cosine", "lr_final=0.1"],
        out=tiny / "runs",
        quiet=True,
        evaluate=False,
    )
    run = train(req).run_dir
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    lrs = [float(r["lr"]) for r in rows]
    assert lrs[-1] == pytest.approx(1e-4)  # the last step runs at lr * lr_final
    assert lrs[0] < 1e-3 and lrs[0] > lrs[1] > lrs[2]
    assert all(math.isfinite(x) for x in lrs)
