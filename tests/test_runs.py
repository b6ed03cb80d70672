"""Run folders that stay consistent: locks, kill points, permissions, option checks before any work,
--resume settings, the recorded datasets file, names that cannot escape, malformed run folders."""

from __future__ import annotations

import csv
import errno
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from typer.testing import CliRunner  # noqa: E402

from conftest import TINY_SETS  # noqa: E402
from vibench.cli import app  # noqa: E402
from vibench.engine.runs.folder import RunDir  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402
from vibench.errors import InputFileError, VibenchError  # noqa: E402

runner = CliRunner()
SETS = sum((["--set", s] for s in TINY_SETS), [])
RUN = Path("tiny/default/rpr/imunet/seed-0")
ROOT = Path(__file__).resolve().parents[1]


def _env(tiny: Path) -> dict[str, str]:
    return {
        **os.environ,
        "VIBENCH_LOAD_PLUGINS": "",
        "PYTHONPATH": str(ROOT),
        "OMP_NUM_THREADS": "1",
        "VIBENCH_DATASETS": str(tiny / "tiny.yaml"),
        "VIBENCH_CACHE": str(tiny / "cache"),
    }


def _one_line_error(res) -> str:
    assert res.exit_code != 0, res.output
    assert "Traceback" not in res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    return lines[0]


def _train_cli(tiny: Path, *extra: str, out: str = "runs"):
    return runner.invoke(
        app,
        [
            "train",
            "-m",
            "imunet",
            "-d",
            "tiny",
            "--epochs",
            "1",
            "--batch-size",
            "8",
            "-q",
            "--no-eval",
            "--out",
            str(tiny / out),
            *SETS,
            *extra,
        ],
    )


# ----------------------------------------------------------------------------- locks


HOLD = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from vibench.files.locks import run_lock
    with run_lock(Path(sys.argv[1])):
        print("held", flush=True)
        time.sleep(120)
""")


@pytest.mark.slow
def test_a_second_process_gets_one_line_naming_the_holder(tiny):
    res = _train_cli(tiny)
    assert res.exit_code == 0, res.output
    run = tiny / "runs" / RUN
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(run)], stdout=subprocess.PIPE, text=True, env=_env(tiny)
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        for args in (["predict", str(run)],):
            line = _one_line_error(runner.invoke(app, args))
            assert f"in use by process {holder.pid}" in line and str(run) in line
        line = _one_line_error(_train_cli(tiny, "--resume"))
        assert f"in use by process {holder.pid}" in line
        line = _one_line_error(_train_cli(tiny))
        assert f"in use by process {holder.pid}" in line
        # nothing of the run was touched by the refused commands
        assert not (run / "predictions").exists()
    finally:
        holder.kill()
        holder.wait()
    # the kernel drops the lock with its holder (kill -9 included): the run is usable again
    res = runner.invoke(app, ["predict", str(run)])
    assert res.exit_code == 0, res.output


@pytest.mark.slow
def test_two_trainings_into_one_folder(tiny):
    """Two real `vibench train` processes: the second is refused while the first holds the run."""
    cmd = [
        sys.executable,
        "-m",
        "vibench",
        "train",
        "-m",
        "imunet",
        "-d",
        "tiny",
        "--epochs",
        "40",
        "--batch-size",
        "8",
        "-q",
        "--no-eval",
        "--out",
        str(tiny / "runs"),
        *SETS,
    ]
    first = subprocess.Popen(cmd, env=_env(tiny), stderr=subprocess.PIPE, text=True)
    lock = tiny / "runs" / RUN / ".lock"
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (lock.exists() and lock.read_text().strip()):
            assert first.poll() is None, first.stderr.read()
            time.sleep(0.05)
        second = subprocess.run(cmd, env=_env(tiny), capture_output=True, text=True, timeout=120)
    finally:
        first.kill()
        first.wait()
    assert second.returncode == 1
    assert second.stderr.strip().splitlines() == [
        f"error: {tiny / 'runs' / RUN}: this run folder is in use by process {first.pid} (a "
        "vibench train, a resumed training or predict); wait for it to finish or use another --out"
    ]


def test_lock_is_reentrant_in_one_process(tmp_path):
    from vibench.files.locks import RunLockedError, holder_pid, run_lock

    with run_lock(tmp_path):
        with run_lock(tmp_path):  # train predicting its own test split
            assert holder_pid(tmp_path) == os.getpid()
        code = f"from vibench.files.locks import run_lock\nwith run_lock({str(tmp_path)!r}): pass"
        out = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        assert out.returncode == 1 and RunLockedError.__name__ in out.stderr
        assert f"in use by process {os.getpid()}" in out.stderr
    assert holder_pid(tmp_path) is None  # released: the pid is cleared
    assert not (tmp_path / ".lock").exists()  # and the lock file is gone


def test_a_failure_inside_the_lock_leaves_no_lock_file(tmp_path):
    from vibench.files.locks import run_lock

    with pytest.raises(RuntimeError), run_lock(tmp_path):
        assert (tmp_path / ".lock").read_text().strip() == str(os.getpid())
        raise RuntimeError("predict failed")
    assert not (tmp_path / ".lock").exists()
    with run_lock(tmp_path):  # and the folder can be locked again
        pass


# ----------------------------------------------------------------------------- kill points

#: Runs ``vibench`` with a SIGKILL at one point of an epoch's writes: ``after-last``/``after-best``
#: (the checkpoint renamed), ``after-metrics``, or ``in-last`` (temporary file written, not renamed).
KILLER = textwrap.dedent("""
    import os, signal, sys
    import vibench.engine.runs.checkpoint as ck
    import vibench.files.atomic as io
    from vibench.engine.runs.folder import RunDir

    point, epoch = os.environ["KILL_AT"].split("@")
    epoch = int(epoch)

    def die():
        os.kill(os.getpid(), signal.SIGKILL)

    save = ck.save

    def killing_save(path, state):
        if point == "in-" + path.stem and state["epoch"] == epoch:
            io.os.replace = lambda *a: die()
        save(path, state)
        if point == "after-" + path.stem and state["epoch"] == epoch:
            die()

    ck.save = killing_save
    save_as = ck.save_as  # best.pt: a hard link of last.pt

    def killing_save_as(path, source, state):
        save_as(path, source, state)
        if point == "after-" + path.stem and state["epoch"] == epoch:
            die()

    ck.save_as = killing_save_as
    write_metrics = RunDir.write_metrics

    def killing_write_metrics(self, rows):
        write_metrics(self, rows)
        if point == "after-metrics" and rows and int(rows[-1]["epoch"]) == epoch:
            die()

    RunDir.write_metrics = killing_write_metrics
    from vibench.cli import app
    sys.argv = ["vibench", *sys.argv[1:]]
    app()
""")

TIMING = {"seconds", "train_seconds", "val_seconds", "samples_per_s", "data_wait_share"}


def _train_args(out: Path) -> list[str]:
    return [
        "train",
        "-m",
        "imunet",
        "-d",
        "tiny",
        "--epochs",
        "3",
        "--batch-size",
        "8",
        "--no-eval",
        "-q",
        "--out",
        str(out),
        "--set",
        "lr_schedule=cosine",
        *SETS,
    ]


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / "metrics.csv", encoding="utf-8") as fh:
        return [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def kill_lab(tmp_path_factory):
    """One tiny dataset and one uninterrupted reference run for every kill point."""
    from conftest import write_tiny_dataset

    lab = tmp_path_factory.mktemp("kill")
    write_tiny_dataset(lab)
    env = _env(lab)
    subprocess.run(
        [sys.executable, "-m", "vibench", *_train_args(lab / "ref")], check=True, env=env, timeout=600
    )
    return lab, env, lab / "ref" / RUN


@pytest.mark.slow
@pytest.mark.parametrize(
    "point",
    [
        "after-last@1",  # epoch 1 improves: last.pt says best is 1, best.pt still holds epoch 0
        "after-best@1",  # both checkpoints written, metrics.csv lacks the row
        "in-last@2",  # killed inside the write of last.pt: a stale temporary file, epoch 1 state
        "after-last@3",  # the last epoch's last.pt written, not best.pt nor its row: with nothing
        # left to train, only the reconciliation on resume can restore them
        # (a kill between two epochs: test_engine.py::test_resume_after_kill_gives_the_same_weights)
    ],
)
def test_kill_between_writes_then_resume_matches_an_uninterrupted_run(kill_lab, point):
    lab, env, reference_run = kill_lab
    assert [r["best"] for r in _rows(reference_run)] == ["True"] * 3  # every epoch improves
    env = {**env, "KILL_AT": point}
    out = lab / point.replace("@", "-")
    killed = subprocess.run([sys.executable, "-c", KILLER, *_train_args(out)], env=env, timeout=600)
    assert killed.returncode == -9, "the kill point was never reached"
    run = out / RUN
    if point.startswith("in-"):
        assert list(run.rglob(".*.tmp")), "the kill left no temporary file to clean up"
    env.pop("KILL_AT")
    subprocess.run(
        [sys.executable, "-m", "vibench", *_train_args(out), "--resume"], check=True, env=env, timeout=600
    )
    assert not list(run.rglob(".*.tmp"))
    for which in ("last", "best"):
        a = torch.load(reference_run / "checkpoints" / f"{which}.pt", weights_only=True)
        b = torch.load(run / "checkpoints" / f"{which}.pt", weights_only=True)
        assert a["epoch"] == b["epoch"] and a["best_epoch"] == b["best_epoch"], which
        for k in a["model"]:
            assert torch.equal(a["model"][k], b["model"][k]), (which, k)
    last = torch.load(run / "checkpoints" / "last.pt", weights_only=True)
    best = torch.load(run / "checkpoints" / "best.pt", weights_only=True)
    assert best["epoch"] == last["best_epoch"]
    assert _rows(run) == _rows(reference_run) and len(_rows(run)) == 3


@pytest.mark.slow
def test_resume_reconciles_a_kill_after_last_pt(tiny, monkeypatch):
    """In-process version of the kill point after last.pt (fast): best.pt and metrics.csv follow."""
    from vibench.engine.runs import checkpoint as ckpt

    req = dict(
        method="imunet",
        dataset="tiny",
        epochs=1,
        sets=list(TINY_SETS),
        out=tiny / "runs",
        quiet=True,
        evaluate=False,
    )
    run = RunDir(train(RunRequest(**req)).run_dir)
    last = ckpt.load(run.checkpoint("last"))
    assert last["epoch"] == 1 and last["best_epoch"] == 1 and len(last["metrics"]) == 1
    # what a kill right after last.pt leaves: best.pt of epoch 0, metrics.csv without the row
    ckpt.save(run.checkpoint("best"), {**last, "epoch": 0})
    run.metrics_file.unlink()
    (run.checkpoints / ".last.pt.dead.tmp").write_bytes(b"half")
    state = ckpt.reconcile(run)
    assert ckpt.load(run.checkpoint("best"))["epoch"] == 1 == state["epoch"]
    assert [r["epoch"] for r in run.read_metrics()] == ["1"]
    assert run.remove_stale_temporaries() == [run.checkpoints / ".last.pt.dead.tmp"]


def test_best_pt_shares_last_pt_until_a_worse_epoch_replaces_last_pt(tmp_path, monkeypatch):
    from vibench.engine.runs import checkpoint as ckpt

    run = RunDir(tmp_path / "run")
    state = {"model": {"w": torch.arange(4.0)}, "epoch": 1, "best_epoch": 1}
    ckpt.commit_epoch(run, state, best=True)
    last, best = run.checkpoint("last"), run.checkpoint("best")
    assert best.samefile(last) and last.stat().st_nlink == 2  # one file's space, not two
    ckpt.commit_epoch(run, {**state, "model": {"w": torch.zeros(4)}, "epoch": 2}, best=False)
    assert not best.samefile(last) and best.stat().st_nlink == 1
    assert torch.equal(ckpt.load(best)["model"]["w"], torch.arange(4.0))
    assert ckpt.load(last)["epoch"] == 2 and not list(run.checkpoints.glob(".*.tmp"))

    def no_links(src, dst):
        raise OSError(errno.EPERM, "Operation not permitted", src)

    monkeypatch.setattr(os, "link", no_links)  # a filesystem without hard links: a second file
    ckpt.commit_epoch(run, {**state, "epoch": 3}, best=True)
    assert not best.samefile(last) and ckpt.load(best)["epoch"] == 3 == ckpt.load(last)["epoch"]
    assert not list(run.checkpoints.glob(".*.tmp"))


# ----------------------------------------------------------------------------- permissions


@pytest.mark.slow
def test_outputs_honour_the_umask(tiny):
    old = os.umask(0o022)
    try:
        run = train(
            RunRequest(
                method="imunet", dataset="tiny", epochs=1, sets=list(TINY_SETS), out=tiny / "runs", quiet=True
            )
        ).run_dir
    finally:
        os.umask(old)
    assert not (run / ".lock").exists()  # released with the run
    files = [p for p in run.rglob("*") if p.is_file()]
    assert {p.name for p in files} >= {
        "config.json",
        "metrics.csv",
        "best.pt",
        "last.pt",
        "results.json",
        "s2.tum",
        "s2.relative.txt",
    }
    assert {oct(p.stat().st_mode & 0o777) for p in files} == {oct(0o644)}
    os.umask(0o077)
    try:
        from vibench.files.atomic import write_text_atomic

        write_text_atomic(tiny / "private.txt", "x")
    finally:
        os.umask(old)
    assert (tiny / "private.txt").stat().st_mode & 0o777 == 0o600


# ----------------------------------------------------------------------------- before any work


@pytest.mark.parametrize(
    "args,message",
    [
        (["--lr", "nan"], "--lr must be a finite number > 0, got nan"),
        (["--lr", "inf"], "--lr must be a finite number > 0, got inf"),
        (["--lr", "0"], "--lr must be a finite number > 0, got 0.0"),
        (["--lr", "-1e-3"], "--lr must be a finite number > 0, got -0.001"),
        (["--set", "max_batches=-1"], "--set max_batches must be a whole number >= 0, got -1"),
        (["--set", "samples_per_epoch=-5"], "--set samples_per_epoch must be a whole number >= 0"),
        (["--set", "grad_clip=-1"], "--set grad_clip must be a finite number >= 0"),
        (["--set", "grad_clip=nan"], "--set grad_clip must be a finite number >= 0"),
        (["--set", "eval_batch_size=0"], "--set eval_batch_size must be a whole number >= 1, got 0"),
        (["--set", "num_workers=-1"], "--set num_workers must be a whole number >= 0, got -1"),
        (["--set", "image_size=0"], "--set image_size must be a whole number >= 1, got 0"),
        (["--set", "dropout=1.0"], "--set dropout must be in [0, 1), got 1.0"),
        (["--set", "dropout=-0.1"], "--set dropout must be in [0, 1), got -0.1"),
        (["--set", "val_fraction=0"], "--set val_fraction must be in (0, 1), got 0.0"),
        (["--epochs", "-1"], "--epochs must be a whole number >= 0, got -1"),
        (["--batch-size", "0"], "--batch-size must be a whole number >= 1, got 0"),
    ],
)
def test_options_are_checked_before_any_work(tiny, args, message):
    line = _one_line_error(_train_cli(tiny, *args))
    assert message in line
    assert not (tiny / "runs").exists()
    assert not (tiny / "cache").exists()  # no image was decoded either


@pytest.mark.slow
def test_image_size_too_small_for_the_network_leaves_nothing(tiny):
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
            "--set",
            "image_size=8",
            "--set",
            "max_batches=1",
        ],
    )
    line = _one_line_error(res)
    assert "--set image_size=8 is too small for method 'posenet'" in line
    assert not (tiny / "runs").exists()
    # the corrected command is accepted as a new run (no --resume needed)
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
            "--no-eval",
            "--batch-size",
            "4",
            *SETS,
        ],
    )
    assert res.exit_code == 0, res.output


def test_out_naming_a_file(tiny):
    (tiny / "runs").write_text("not a folder")
    line = _one_line_error(_train_cli(tiny))
    assert f"{tiny / 'runs'}: --out names an existing file, not a folder" in line
    assert (tiny / "runs").read_text() == "not a folder"


def test_a_first_epoch_that_fails_leaves_no_run_folder(tiny, monkeypatch):
    from vibench.methods.baselines import IMUNet

    def diverge(self, model, batch, optimizer):
        return {"loss": float("nan")}

    monkeypatch.setattr(IMUNet, "training_step", diverge)
    with pytest.raises(VibenchError, match="training diverged at epoch 1, batch 1"):
        train(
            RunRequest(
                method="imunet", dataset="tiny", epochs=2, sets=list(TINY_SETS), out=tiny / "runs", quiet=True
            )
        )
    assert not (tiny / "runs").exists()
    # a sibling run another process started meanwhile in the folders this call created survives
    sibling = tiny / "runs" / "tiny" / "default" / "rpr" / "posenet" / "seed-0" / "config.json"

    def sibling_then_diverge(self, model, batch, optimizer):
        sibling.parent.mkdir(parents=True, exist_ok=True)
        sibling.write_text("{}")
        return {"loss": float("nan")}

    monkeypatch.setattr(IMUNet, "training_step", sibling_then_diverge)
    with pytest.raises(VibenchError, match="training diverged"):
        train(
            RunRequest(
                method="imunet", dataset="tiny", epochs=2, sets=list(TINY_SETS), out=tiny / "runs", quiet=True
            )
        )
    assert sibling.exists() and not (tiny / "runs" / RUN).exists()
    assert sorted(p.name for p in (tiny / "runs" / "tiny" / "default" / "rpr").iterdir()) == ["posenet"]


@pytest.mark.slow
def test_an_unfinished_folder_is_taken_over_without_resume(tiny):
    """A run killed in its first epoch leaves last.pt of epoch 0: the same command starts afresh."""
    req = dict(
        method="imunet", dataset="tiny", sets=list(TINY_SETS), out=tiny / "runs", quiet=True, evaluate=False
    )
    run = train(RunRequest(**req, epochs=0)).run_dir  # what a kill during epoch 1 leaves
    assert torch.load(run / "checkpoints" / "last.pt", weights_only=True)["epoch"] == 0
    result = train(RunRequest(**req, epochs=1))
    assert result.best_epoch == 1 and len(RunDir(run).read_metrics()) == 1
    with pytest.raises(VibenchError, match="already holds a run; continue it with `resume`"):
        train(RunRequest(**req, epochs=1))


def test_an_unreadable_test_split_is_found_before_training(tiny):
    gt = tiny / "tiny" / "s2" / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    gt.write_text(gt.read_text().replace(",", ";", 40))
    with pytest.raises(InputFileError, match=str(gt)):
        train(
            RunRequest(
                method="imunet", dataset="tiny", epochs=1, sets=list(TINY_SETS), out=tiny / "runs", quiet=True
            )
        )
    assert not (tiny / "runs").exists() and not (tiny / "cache").exists()


@pytest.mark.slow
def test_datasets_file_is_recorded_for_predict_and_scoring(tiny, monkeypatch):
    moved = tiny / "elsewhere.yaml"
    shutil.move(tiny / "tiny.yaml", moved)
    monkeypatch.delenv("VIBENCH_DATASETS")
    res = runner.invoke(
        app,
        [
            "train",
            "-m",
            "imunet",
            "-d",
            "tiny",
            "--epochs",
            "1",
            "-q",
            "--batch-size",
            "8",
            "--out",
            str(tiny / "runs"),
            *SETS,
            "--datasets",
            str(moved),
        ],
        env={"VIBENCH_DATASETS": None},
    )
    assert res.exit_code == 0, res.output
    run = tiny / "runs" / RUN
    assert json.loads((run / "config.json").read_text())["datasets_file"] == str(moved)
    assert json.loads((run / "results.json").read_text())["records"]  # scored after training
    (run / "results.json").unlink()
    res = runner.invoke(app, ["predict", str(run)], env={"VIBENCH_DATASETS": None})
    assert res.exit_code == 0, res.output
    assert {r["metric"] for r in json.loads((run / "results.json").read_text())["records"]} >= {"ate"}


# ----------------------------------------------------------------------------- names


@pytest.mark.parametrize(
    "entry,what",
    [
        ("{loader: euroc, sequences: {'../s1': s1}}", "sequences.../s1: sequence name '../s1'"),
        ("{loader: euroc, sequences: {s1: ../../etc}}", "sequences.s1: folder '../../etc'"),
        ("{loader: euroc, sequences: {s1: /abs/s1}}", "sequences.s1: folder '/abs/s1'"),
        ("{loader: euroc, sequences: {s1: 'a\\b'}}", "sequences.s1: folder 'a\\\\b'"),
        ("{loader: euroc, sequences: [s1, '..']}", "sequences...: sequence name '..'"),
        (
            "{loader: euroc, sequences: [s1, s2], splits: {apr: {'x/y': {train: [s1], test: [s2]}}}}",
            "splits.apr: split name 'x/y'",
        ),
    ],
)
def test_names_from_datasets_yaml_cannot_escape(tmp_path, entry, what):
    from vibench.data.registry import load_registry

    path = tmp_path / "d.yaml"
    path.write_text(f"datasets:\n  x: {entry}\n")
    with pytest.raises(InputFileError, match="cannot name a file or folder") as err:
        load_registry(path)
    assert str(err.value).startswith(f"{path}: datasets.x.{what} cannot name")
    path.write_text("datasets:\n  ../x: {loader: euroc, sequences: [s1]}\n")
    with pytest.raises(InputFileError, match=r"dataset name '\.\./x' cannot name"):
        load_registry(path)


def test_method_names_and_headers_cannot_escape(tmp_path):
    from vibench.evaluation.references import find_reference

    for bad in ("../evil", "a/b", "/abs", ".."):
        with pytest.raises(VibenchError, match="method name .* cannot name a file or folder"):
            RunDir.for_run(tmp_path, "tiny", "default", "apr", bad, 0)
    with pytest.raises(VibenchError, match="split name"):
        RunDir.for_run(tmp_path, "tiny", "../up", "apr", "posenet", 0)
    assert (
        RunDir.for_run(tmp_path, "tiny", "default", "apr", "plugin:m", 0).path
        == tmp_path / "tiny/default/apr/plugin_m/seed-0"
    )
    # a `# sequence:` header used with --gt DIR
    (tmp_path / "gt").mkdir()
    (tmp_path / "secret.txt").write_text("0 0 0 0 0 0 0 1\n")
    with pytest.raises(VibenchError, match="sequence name .* cannot name a file or folder"):
        find_reference(tmp_path / "gt", "../secret")
    est = tmp_path / "est.tum"
    est.write_text("# sequence: ../secret\n0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n")
    res = runner.invoke(app, ["eval", str(est), "--gt", str(tmp_path / "gt")])
    assert res.exit_code != 0 and "Traceback" not in res.output
    assert f"{est}: header 'sequence: ../secret' is not a plain name" in res.output


# ----------------------------------------------------------------------------- malformed run folders


@pytest.fixture
def trained_run(tiny):
    run = train(
        RunRequest(
            method="imunet",
            dataset="tiny",
            epochs=1,
            sets=list(TINY_SETS),
            out=tiny / "runs",
            quiet=True,
            evaluate=False,
        )
    ).run_dir
    return run


def _edit(run: Path, **changes):
    cfg = json.loads((run / "config.json").read_text())
    for key, value in changes.items():
        if value is ...:
            cfg.pop(key)
        else:
            cfg[key] = value
    (run / "config.json").write_text(json.dumps(cfg))


@pytest.mark.parametrize(
    "damage,message",
    [
        (lambda r: (r / "config.json").write_bytes(b"\x80\x81\x00\xff" * 50), "not a text file"),
        (lambda r: (r / "config.json").write_text('{"method": "imunet", "data'), "not valid JSON"),
        (lambda r: (r / "config.json").write_text("[1, 2]"), "expected a JSON object"),
        (lambda r: (r / "config.json").write_text("{}"), "lacks the field 'method'"),
        (lambda r: _edit(r, engine=...), "lacks the field 'engine'"),
        (lambda r: _edit(r, seed="zero"), "field 'seed' must be a whole number, got text 'zero'"),
        (lambda r: _edit(r, engine="fast"), "field 'engine' must be an object"),
        (lambda r: _edit(r, options=[1]), "field 'options' must be an object, got a list"),
        (lambda r: _edit(r, stats=None), "field 'stats' must be an object, got null"),
        (lambda r: _edit(r, stats={"gyro_mean": "x"}), "field 'stats': normalisation statistics"),
        (lambda r: _edit(r, task="xyz"), "field 'task' must be one of apr, rpr"),
        (lambda r: _edit(r, dataset=7), "field 'dataset' must be text, got a number 7"),
        (lambda r: _edit(r, data_root=[]), "field 'data_root' must be text or null"),
        (
            lambda r: _edit(r, engine={"image_size": "big"}),
            "field 'engine': image_size must be a whole number >= 1, got 'big'",
        ),
        (lambda r: _edit(r, engine={"eval_batch_size": 0}), "eval_batch_size must be a whole number"),
        (lambda r: _edit(r, options={"dropout": "lots"}), "field 'options': dropout must be float"),
        (lambda r: (r / "config.json").unlink() or (r / "config.json").mkdir(), "is not a file"),
        (lambda r: shutil.rmtree(r) or r.write_text("x"), "is a file, not a run folder"),
    ],
)
def test_predict_on_malformed_run_folders(trained_run, damage, message):
    damage(trained_run)
    line = _one_line_error(runner.invoke(app, ["predict", str(trained_run)]))
    assert message in line, line
    assert str(trained_run) in line
    assert not (trained_run / "predictions").exists() if trained_run.is_dir() else True
