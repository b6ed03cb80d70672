"""The grid's time estimates (issue #37): FLOPs per sample, this machine's timed steps, one GPU
and N GPUs scheduled with the plan's dependencies, and the three lines of ``bench --dry-run``."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import pytest

pytest.importorskip("torch")

from typer.testing import CliRunner  # noqa: E402

from conftest import SMALL_SYNTHETIC as SMALL  # noqa: E402
from vibench.bench import costs  # noqa: E402
from vibench.bench import estimate as est  # noqa: E402
from vibench.bench.plan import Run  # noqa: E402
from vibench.cli import app  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _run(**engine: object) -> Run:
    """A PoseNet run of 3 epochs at 32 px, batch 10, every training sample each epoch."""
    fields = dict(method="posenet", task="apr", dataset="d", split="s", seed=0, preset="quick")
    return Run(
        **fields,  # type: ignore[arg-type]
        sets=(), corruptions=(), device="cpu", config_hash="h", out=Path("o"), path=Path("p"),
        engine={"epochs": 3, "image_size": 32, "samples_per_epoch": 0, "batch_size": 10, **engine},
        options={}, samples={"kind": "apr", "options": {}},
    )  # fmt: skip


@pytest.fixture
def flops_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache" / "images"))
    monkeypatch.setattr(costs, "_FLOPS", {})
    return tmp_path / "cache"


def test_image_flops_grow_with_the_pixels_and_are_cached(flops_cache):
    small, big = costs.encoder_flops("googlenet", 32), costs.encoder_flops("googlenet", 64)
    # convolutions: FLOPs in proportion to the pixels (4x), the head's few aside
    assert big.forward / small.forward == pytest.approx(4.0, rel=0.05)
    # a training sample: forward and backward, about three forward passes
    assert 2.5 < big.train / big.forward < 3.5
    assert costs.cache_file().parent == flops_cache and costs.cache_file().exists()
    costs._FLOPS.clear()
    assert costs.encoder_flops("googlenet", 64) == big  # read back from the cache


def test_lstm_flops_are_counted(flops_cache):
    import torch

    lstm = torch.nn.LSTM(256, 128, batch_first=True, bidirectional=True, num_layers=2)
    x = torch.zeros(3, 200, 256)
    # per step, direction and layer: 4 gates x (input + hidden) x hidden multiply-adds
    hand = 2 * 4 * ((256 + 128) * 128 + (256 + 128) * 128) * 200 * 3 * 2
    assert costs.lstm_flops(lstm, (x,)) == hand
    from torch.utils.flop_counter import FlopCounterMode

    from vibench.nn.backbones import IMUEncoder

    imu = costs.encoder_flops("imu", 0)
    net, window = IMUEncoder(), torch.zeros(2, costs.IMU_WINDOW, 3)
    with torch.inference_mode():
        steps = net.conv_features(window, window).shape[-1]
    with FlopCounterMode(display=False) as counter, torch.inference_mode():
        net(window, window)
    # FlopCounterMode sees the convolutions (and the head); the two BiLSTMs (256 -> 128 over
    # the convolutions' steps, two directions) come on top
    one = 2 * 4 * (256 + 128) * 128 * steps * 2
    assert imu.forward - counter.get_total_flops() / 2 == pytest.approx(2 * one, rel=0.02)


def test_time_follows_the_flops_and_the_timed_seconds(flops_cache):
    run = _run(image_size=32)
    frames = est.Frames(train=100, val=20, test=40)
    gpu = costs.GpuSpec(peak_tflops=1.0, util=0.5)
    f_fixed, f_epoch = est.run_flops(run, frames)
    g = costs.encoder_flops("googlenet", 32)
    assert f_epoch == pytest.approx(100 * g.train + 20 * g.forward)
    assert f_fixed == pytest.approx(40 * g.forward)
    parts = est.gpu_parts(run, frames, gpu)
    assert parts.epoch == pytest.approx(f_epoch / 0.5e12 + est.CHECKPOINT_S)
    # twice the pixels' side: four times the FLOPs, four times the GPU compute
    big = est.gpu_parts(replace(run, engine={**run.engine, "image_size": 64}), frames, gpu)
    ratio = (big.epoch - est.CHECKPOINT_S) / (parts.epoch - est.CHECKPOINT_S)
    assert ratio == pytest.approx(4.0, rel=0.05)
    # a GPU twice as fast: half the compute, the same start-up and checkpoints
    fast = est.gpu_parts(run, frames, costs.GpuSpec(peak_tflops=2.0, util=0.5))
    assert fast.epoch - est.CHECKPOINT_S == pytest.approx((parts.epoch - est.CHECKPOINT_S) / 2)
    # this machine: the timed seconds per sample, the optimiser step once per batch
    cal = costs.Calibration(threads=2, fixed={("googlenet", 32): costs.SampleSeconds(0.01, 0.004, 0.05)})
    cpu = est.cold_parts(run, frames, threads=2, calibration=cal)
    assert cpu.epoch == pytest.approx(100 * 0.01 + 10 * 0.05 + 20 * 0.004 + est.CHECKPOINT_S)
    assert cpu.fixed == pytest.approx(est.START_S + 40 * 0.004)
    slower = costs.Calibration(threads=2, fixed={("googlenet", 32): costs.SampleSeconds(0.02, 0.008, 0.1)})
    cpu2 = est.cold_parts(run, frames, threads=2, calibration=slower)
    assert cpu2.epoch - est.CHECKPOINT_S == pytest.approx(2 * (cpu.epoch - est.CHECKPOINT_S))
    # the references fit nothing, on a GPU as here
    ref = replace(run, method="mean-pose")
    assert est.gpu_parts(ref, None, gpu) == est.Parts(est.START_S, 0.0)


def test_calibration_times_the_encoders_on_this_machine(flops_cache):
    cal = costs.Calibration(threads=1)
    s = cal.seconds("googlenet", 32)
    assert s.train > s.forward > 0 and s.optimizer_step > 0
    assert cal.matmul and cal.matmul > 0 and cal.timed_s > 0
    assert cal.seconds("googlenet", 32) is s  # timed once
    [(name, size, gflops, share)] = cal.rates()
    assert (name, size) == ("googlenet", 32) and gflops > 0 and share == pytest.approx(gflops / cal.matmul)


def test_makespan_schedules_runs_after_the_runs_they_start_from():
    grid = [("a", 10.0, ()), ("b", 10.0, ()), ("c", 1.0, ()), ("f", 5.0, ("a", "b"))]
    assert costs.makespan(grid, 1) == pytest.approx(26.0)
    # two devices: a and b at once, then c and the fusion run f, which waits for both
    assert costs.makespan(grid, 2) == pytest.approx(15.0)
    # more devices than runs: the longest chain (a or b, then f), not the total over N
    assert costs.makespan(grid, 100) == pytest.approx(15.0)
    # a fusion run cannot run beside its baseline, whatever the devices
    chain = [("base", 10.0, ()), ("fusion", 10.0, ("base",))]
    assert costs.makespan(chain, 2) == pytest.approx(20.0)
    # a dependency already done (not in the list) holds nothing up
    assert costs.makespan([("fusion", 10.0, ("done-elsewhere",))], 2) == pytest.approx(10.0)


def test_frames_of_a_dataset_not_on_disk_come_from_the_published_counts(tmp_path, monkeypatch):
    monkeypatch.setenv("VIBENCH_DATA", str(tmp_path / "nothing"))
    run = replace(_run(val_fraction=0.1), dataset="euroc", split="default", task="apr")
    frames = est.split_frames(run, {})
    n = est.NOMINAL_FRAMES["euroc"]
    train = n["MH_01"] + n["MH_03"] + n["MH_05"]
    assert frames == est.Frames(train - round(0.1 * train), round(0.1 * train), n["MH_02"] + n["MH_04"], True)
    # the paper's counts of the rpr split's images (Sec. 4: 14,566 training, 12,481 test)
    rpr = est.split_frames(replace(run, task="rpr"), {})
    assert rpr.train + rpr.val == pytest.approx(14566, abs=1) and rpr.test == pytest.approx(12481, abs=1)


GRID = """
name: grid
seeds: [0, 1]
datasets: {synthetic: [default]}
set: {image_size: 32, eval_batch_size: 64, epochs: 2, batch_size: 8}
methods:
  mean-pose: {}
  posenet: {}
  imunet: {}
  concat: {tasks: [apr]}
"""


def _numbers(line: str, pattern: str) -> float:
    return float(re.search(pattern, line).group(1).replace(",", ""))


def test_dry_run_prints_this_machine_one_gpu_and_n_gpus(tmp_path, monkeypatch):
    from vibench.data.loaders import open_dataset

    user = tmp_path / "datasets.yaml"
    user.write_text(SMALL.format(root=tmp_path / "synthetic"))
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache" / "images"))
    open_dataset("synthetic").prepare()  # frames on disk: every run has an estimate
    path = tmp_path / "grid.yaml"
    path.write_text(GRID)
    out = tmp_path / "out"

    def dry(*extra: str) -> dict[str, str]:
        res = CliRunner().invoke(app, ["bench", str(path), "--dry-run", "--out", str(out), "--plain", *extra])
        assert res.exit_code == 0, res.output
        lines = {
            k: line for line in res.stdout.splitlines() for k in ("CPU", "one GPU", "GPUs (") if k in line
        }
        assert len(lines) == 3, res.stdout
        return lines

    # a slow "GPU" (1 GFLOP/s peak), so that compute, not start-up, fills its hours
    lines = dry("--gpus", "8", "--gpu-peak", "0.001", "--gpu-util", "0.5")
    assert "estimate, this machine (CPU)" in lines["CPU"] and "timed steps here" in lines["CPU"]
    assert "googlenet 32 px" in lines["CPU"] and "of fp32 matmul" in lines["CPU"]
    assert "0.001 TFLOP/s peak x 50% achieved = 0.0005 TFLOP/s" in lines["one GPU"]
    assert "estimate, 8 GPUs (--gpus 8" in lines["GPUs ("]
    one = _numbers(lines["one GPU"], r"one GPU: ([0-9.,e-]+) GPU-hours")
    two = _numbers(lines["GPUs ("], r"wall \(([0-9.,e-]+) h")
    # 8 runs on 8 GPUs: each fusion run after its baselines, well above an eighth of the sum
    assert 1.5 * one / 8 < two < one
    assert not out.exists()  # a dry run writes nothing
    # a GPU at twice the share: the compute halves, start-up and checkpoints stay
    faster = _numbers(
        dry("--gpus", "8", "--gpu-peak", "0.001", "--gpu-util", "1")["one GPU"], r"GPU: ([0-9.,e-]+)"
    )
    fixed = (8 * est.START_S + 6 * 2 * est.CHECKPOINT_S) / 3600  # 8 runs, 6 learned of 2 epochs
    assert faster - fixed == pytest.approx((one - fixed) / 2, rel=0.02)
    res = CliRunner().invoke(app, ["bench", str(path), "--dry-run", "--gpu-util", "2"])
    assert res.exit_code != 0 and "--gpu-util" in res.output
