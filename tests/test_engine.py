"""The training engine: conformance of every registered method, resume, run files, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

torch = pytest.importorskip("torch")

from typer.testing import CliRunner  # noqa: E402

from conftest import TINY_SETS, tiny_sets, write_tiny_dataset  # noqa: E402
from vibench import registry  # noqa: E402
from vibench.cli import app  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402
from vibench.errors import InputFileError, UnknownNameError, VibenchError  # noqa: E402
from vibench.trajectory import read_trajectory  # noqa: E402

runner = CliRunner()
TINY = TINY_SETS


def _method_tasks():
    out = []
    for spec in registry.methods().specs():
        for task in spec.extra["tasks"]:
            out.append((spec.name, task))
    return out


@pytest.mark.parametrize("method,task", _method_tasks())
def test_every_method_trains_predicts_and_scores(tiny, method, task):
    req = RunRequest(
        method=method,
        dataset="tiny",
        task=task,
        epochs=1,
        batch_size=4,
        sets=tiny_sets(method),
        out=tiny / "runs",
        quiet=True,
    )
    result = train(req)
    run = result.run_dir
    assert (run / "checkpoints" / "best.pt").exists() and (run / "checkpoints" / "last.pt").exists()
    pred = run / "predictions" / "s2.tum"
    traj = read_trajectory(pred)
    assert traj.meta["method"] == method and traj.meta["task"] == task
    assert traj.meta["dataset"] == "tiny" and traj.meta["sequence"] == "s2"
    assert len(traj) == 80
    records = json.loads((run / "results.json").read_text())["records"]
    assert {r["metric"] for r in records} >= {"rel", "ate"}
    assert all(r["pairs"] == 80 for r in records)
    # every record says which trajectory it scored; an apr method that fuses both sensors is
    # multi-task: it writes its relative head's poses, and its relative error scores them
    relative = run / "predictions" / "s2.relative.txt"
    multitask = task == "apr" and relative.exists()
    if task == "apr" and set(registry.methods().get(method).extra["inputs"]) >= {"camera", "imu"}:
        assert multitask, f"{method} apr wrote no {relative.name}"
        rows = [ln for ln in relative.read_text().splitlines() if not ln.startswith("#")]
        assert len(rows) == 79  # every interval of the 80 test frames
    for r in records:
        if multitask and r["metric"] == "rel":
            assert r["scored"] == "relative head"
        elif multitask:  # the chained relative head has its own ATE and ATLE beside the trajectory's
            assert r["scored"] in ("relative head", "trajectory"), r["scored"]
        else:
            assert r["scored"] == "trajectory", (r["metric"], r["scored"])
    if multitask:
        head = {(r["metric"], r["quantity"]) for r in records if r["scored"] == "relative head"}
        assert {"ate", "atle"} <= {m for m, _ in head}
    if task == "apr":  # the paper's MMTM table: e_ATE and e_ATLE of the absolute trajectory
        assert {"ate", "atle"} <= {r["metric"] for r in records if r["scored"] == "trajectory"}
        assert r["best_epoch"] == 1 and r["selected"] == "epoch 1" and r["preset"] == "paper"
    # alignment-free metrics: trivial references predict static trajectories
    res = runner.invoke(app, ["eval", str(pred), "--format", "json", "-m", "rel", "-m", "atle"])
    assert res.exit_code == 0, res.output


def test_run_files(tiny):
    req = RunRequest(
        method="imunet",
        dataset="tiny",
        epochs=2,
        batch_size=8,
        sets=list(TINY),
        out=tiny / "runs",
        quiet=True,
        seed=3,
    )
    run = train(req).run_dir
    assert run == tiny / "runs" / "tiny" / "default" / "rpr" / "imunet" / "seed-3"
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["engine"]["epochs"] == 2 and cfg["engine"]["image_size"] == 32
    assert cfg["preset"] == "paper" and cfg["seed"] == 3
    assert cfg["versions"]["vibench"] and cfg["versions"]["torch"]
    assert "git_commit" in cfg and len(cfg["dataset_fingerprint"]) == 16
    assert cfg["stats"]["gyro_mean"] and cfg["train_sequences"] == ["s1"]
    rows = (run / "metrics.csv").read_text().splitlines()
    assert len(rows) == 3
    for col in ("epoch", "train_loss", "val_dp_median", "samples_per_s", "seconds", "data_wait_share"):
        assert col in rows[0]
    # `vibench eval runs/.../predictions/` scores the trajectories, not the side files
    res = runner.invoke(app, ["eval", str(run / "predictions"), "--format", "json", "-m", "rel"])
    assert res.exit_code == 0, res.output
    assert {r["estimate"] for r in json.loads(res.stdout)} == {str(run / "predictions" / "s2.tum")}
    rel = (run / "predictions" / "s2.relative.txt").read_text().splitlines()
    assert rel[1].startswith("# t_a_ns t_b_ns") and len(rel) == 2 + 79
    head = (run / "predictions" / "s2.tum").read_text()
    assert "# kind: integrated-relative" in head


def test_integration_starts_at_the_first_ground_truth_pose(tiny):
    run = train(
        RunRequest(method="imunet", dataset="tiny", epochs=0, sets=list(TINY), out=tiny / "runs", quiet=True)
    ).run_dir
    from vibench.data.loaders import open_dataset

    seq = open_dataset("tiny").sequence("s2")
    traj = read_trajectory(run / "predictions" / "s2.tum")
    start = seq.poses_at(traj.t_ns[:1])
    assert traj.xyz[0] == pytest.approx(start.xyz[0], abs=1e-12)


def _weights(path):
    return torch.load(path, weights_only=True)["model"]


@pytest.mark.slow
def test_resume_after_kill_gives_the_same_weights(tiny):
    env = {**os.environ, "VIBENCH_LOAD_PLUGINS": ""}
    base = [
        sys.executable,
        "-m",
        "vibench",
        "train",
        "-m",
        "imunet",
        "-d",
        "tiny",
        "--epochs",
        "4",
        "--batch-size",
        "8",
        "--no-eval",
        "-q",
        "--set",
        "image_size=32",
        # the schedule depends on the step only, so it resumes exactly too
        "--set",
        "lr_schedule=cosine",
        "--set",
        "warmup=0.2",
    ]
    subprocess.run(base + ["--out", str(tiny / "a")], check=True, env=env, timeout=600)
    proc = subprocess.Popen(base + ["--out", str(tiny / "b")], env=env)
    metrics = tiny / "b" / "tiny" / "default" / "rpr" / "imunet" / "seed-0" / "metrics.csv"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if metrics.exists() and len(metrics.read_text().splitlines()) >= 3:  # 2 epochs done
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(metrics.read_text().splitlines()) - 1
    assert 1 <= done < 4, "the run finished before it could be killed"
    subprocess.run(base + ["--out", str(tiny / "b"), "--resume"], check=True, env=env, timeout=600)
    wa = _weights(tiny / "a" / "tiny/default/rpr/imunet/seed-0/checkpoints/last.pt")
    wb = _weights(tiny / "b" / "tiny/default/rpr/imunet/seed-0/checkpoints/last.pt")
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k
    assert len(metrics.read_text().splitlines()) == 5


# ----------------------------------------------------------------------------- bad input


def test_bad_requests(tiny):
    out = tiny / "runs"
    with pytest.raises(UnknownNameError, match="did you mean 'posenet'"):
        train(RunRequest(method="posnet", dataset="tiny", out=out))
    with pytest.raises(VibenchError, match="does not support task 'rpr'"):
        train(RunRequest(method="posenet", dataset="tiny", task="rpr", out=out))
    with pytest.raises(UnknownNameError, match="unknown option 'lrr'.*did you mean 'lr'"):
        train(RunRequest(method="posenet", dataset="tiny", sets=["lrr=1"], out=out))
    with pytest.raises(VibenchError, match="option `epochs=many`: expected int"):
        train(RunRequest(method="posenet", dataset="tiny", sets=["epochs=many"], out=out))
    with pytest.raises(UnknownNameError, match="did you mean 'tiny'"):
        train(RunRequest(method="posenet", dataset="tinny", out=out))


def test_method_needing_a_camera_on_inertial_data(tmp_path, monkeypatch):
    import shutil

    path = write_tiny_dataset(tmp_path, name="imuonly")
    for seq in ("s1", "s2"):
        shutil.rmtree(tmp_path / "imuonly" / seq / "mav0" / "cam0")
    monkeypatch.setenv("VIBENCH_DATASETS", str(path))
    with pytest.raises(VibenchError, match="needs camera images .* has none"):
        train(RunRequest(method="posenet", dataset="imuonly", out=tmp_path / "r", sets=list(TINY)))


def test_existing_run_is_not_overwritten_and_corrupt_checkpoints_are_reported(tiny):
    req = dict(
        method="imunet",
        dataset="tiny",
        epochs=1,
        sets=list(TINY),
        out=tiny / "runs",
        quiet=True,
        evaluate=False,
    )
    run = train(RunRequest(**req)).run_dir
    with pytest.raises(VibenchError, match="already holds a run; continue it with `resume`"):
        train(RunRequest(**req))
    (run / "checkpoints" / "last.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputFileError, match="last.pt: corrupt or incompatible checkpoint"):
        train(RunRequest(**req, resume=True))
    (run / "checkpoints" / "best.pt").write_bytes(b"garbage")
    res = runner.invoke(app, ["predict", str(run)])
    assert res.exit_code == 1 and "best.pt: corrupt or incompatible checkpoint" in res.stderr
    assert "Traceback" not in res.output


def test_resume_refuses_a_different_configuration(tiny):
    req = dict(
        method="imunet",
        dataset="tiny",
        epochs=1,
        sets=list(TINY),
        out=tiny / "runs",
        quiet=True,
        evaluate=False,
    )
    train(RunRequest(**req))
    with pytest.raises(
        InputFileError,
        match=r"`resume` continues a run with the settings it was "
        r"started with; this command changes "
        r"options.dropout 0.25 -> 0.1 \(",
    ):
        train(RunRequest(**{**req, "sets": [*TINY, "dropout=0.1"]}, resume=True))
    # engine settings too, every difference listed; num_workers may change (same numbers)
    with pytest.raises(
        InputFileError,
        match=r"changes engine.epochs 1 -> 3; engine.lr 0.0001 -> "
        r"0.001 \(",
    ):
        train(RunRequest(**{**req, "epochs": 3, "lr": 1e-3}, resume=True))
    result = train(RunRequest(**{**req, "sets": [*TINY, "num_workers=0"]}, resume=True))
    assert result.best_epoch is not None


def test_cli_train_and_predict_with_corruption(tiny):
    res = runner.invoke(
        app,
        [
            "train",
            "-m",
            "posenet",
            "-d",
            "tiny",
            "--epochs",
            "1",
            "-q",
            "--out",
            str(tiny / "runs"),
            "--batch-size",
            "4",
            *sum((["--set", s] for s in tiny_sets("posenet")), []),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "med" in res.stdout and "position" in res.stdout
    run = tiny / "runs" / "tiny" / "default" / "apr" / "posenet" / "seed-0"
    res = runner.invoke(app, ["predict", str(run), "--corrupt", "blur:3"])
    assert res.exit_code == 0, res.output
    corrupted = run / "predictions" / "corrupt-blur-3" / "s2.tum"
    assert read_trajectory(corrupted).meta["corruption"] == "blur:3"
    res = runner.invoke(app, ["eval", str(run / "predictions"), "--format", "json", "-m", "med"])
    methods = {r["method"] for r in json.loads(res.stdout)}
    assert methods == {"posenet", "posenet (blur:3)"}
    res = runner.invoke(app, ["predict", str(run), "--corrupt", "blurr:3"])
    assert res.exit_code == 1 and "did you mean 'blur'" in res.stderr
