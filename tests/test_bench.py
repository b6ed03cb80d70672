"""``vibench bench``: experiment files, expansion, resume by content, failure isolation, status.

End-to-end runs use a small synthetic dataset under the name ``synthetic`` (16x16 images, a few
seconds per sequence), so the shipped experiment files plan against it and each run takes
seconds.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("torch")

from typer.testing import CliRunner  # noqa: E402

from vibench.bench import state  # noqa: E402
from vibench.bench.experiment import load_experiment  # noqa: E402
from vibench.bench.plan import expand, parse_only  # noqa: E402
from vibench.bench.runner import cores  # noqa: E402
from vibench.cli import app  # noqa: E402
from vibench.errors import InputFileError, VibenchError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "experiments" / "smoke.yaml"

SMALL = """
datasets:
  synthetic:
    loader: synthetic
    root: {root}
    rates: {{camera: 20, imu: 200, groundtruth: 200}}
    sequences: {{train_0: train_0, test_0: test_0, test_1: test_1}}
    splits:
      apr:
        default: {{train: [train_0], test: [test_0, test_1]}}
      rpr:
        default: {{train: [train_0], test: [test_0, test_1]}}
    validation: {{fraction: 0.2}}
    recipe:
      width: 16
      height: 16
      sequences:
        train_0: {{seed: 1, duration_s: 4.0}}
        test_0: {{seed: 2, duration_s: 2.0}}
        test_1: {{seed: 3, duration_s: 2.0}}
"""

#: references, a tiny PoseNet and IMUNet, and a fusion run that starts from both
GRID = """
name: grid
seeds: [0]
datasets: {{synthetic: [default]}}
set: {{image_size: 32, eval_batch_size: 64}}
corruptions: [blur:1]
methods:
  mean-pose: {{}}
  posenet: {{set: {{epochs: 1, samples_per_epoch: 16, batch_size: 8{extra}}}}}
  imunet: {{set: {{epochs: 1, samples_per_epoch: 16, batch_size: 8}}}}
  concat: {{tasks: [apr], set: {{epochs: 1, samples_per_epoch: 16, batch_size: 8}}}}
"""


@pytest.fixture
def small(tmp_path, monkeypatch):
    user = tmp_path / "datasets.yaml"
    user.write_text(SMALL.format(root=tmp_path / "synthetic"))
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    return tmp_path


def bench(*args: str):
    return CliRunner().invoke(app, ["bench", *args])


def experiment(tmp_path: Path, text: str, name: str = "exp.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# -- experiment files


@pytest.mark.parametrize(("text", "message"), [
    ("methods: [posenet]\ndatasets: [synthetic]\nseed: [0]\n",
     "exp.yaml: seed: unknown field; did you mean 'seeds'?"),
    ("methods: [posnet]\ndatasets: [synthetic]\n",
     "exp.yaml: methods.posnet: unknown method 'posnet'; did you mean 'posenet'?"),
    ("methods: [posenet]\ndatasets: {synthetic: [defualt]}\n",
     "exp.yaml: datasets.synthetic: dataset 'synthetic' has no split 'defualt' (it has: default)"),
    ("methods: [posenet]\ndatasets: [euroq]\n", "datasets.euroq: unknown dataset 'euroq'"),
    ("methods: [posenet]\ndatasets: [synthetic]\nseeds: [0, 0]\n", "seeds: lists a seed twice"),
    ("methods: {posenet: {tasks: [rpr]}}\ndatasets: [synthetic]\n",
     "methods.posenet.tasks: method 'posenet' does not support task 'rpr' (it supports: apr)"),
    ("methods: {posenet: {set: {lr: {a: 1}}}}\ndatasets: [synthetic]\n",
     "methods.posenet.set.lr: expected a number, text, flag or list"),
    ("methods: [posenet]\ndatasets: [synthetic]\npreset: fast\n",
     "preset: unknown preset 'fast' (known: paper, quick)"),
    ("methods: [posenet]\ndatasets: [synthetic]\ncorruptions: [blurr:3]\n", "corruptions: "),
    ("methods: [posenet\n", "exp.yaml:2: not valid YAML"),
    ("- posenet\n", "expected a mapping of experiment fields"),
])
def test_experiment_errors_name_the_file_and_field(small, text, message):
    path = experiment(small, text)
    with pytest.raises(InputFileError) as err:
        load_experiment(path)
    assert message in str(err.value) and str(path) in str(err.value)
    res = bench(str(path), "--dry-run")
    assert res.exit_code == 1 and res.stderr.count("\n") == 1 and message in res.stderr


@pytest.mark.parametrize(("text", "pattern"), [
    ("methods: [concat, posenet]\ndatasets: [synthetic]\ntasks: [apr]\n",
     r"exp.yaml: methods.concat: 'concat' \(apr\) starts its imu branch from 'imunet' "
     r"\(init_imu\), which is not a method of this experiment"),
    ("methods: {posenet: {set: {lrr: 0.1}}}\ndatasets: [synthetic]\n",
     r"exp.yaml: methods.posenet: apr on synthetic/default: unknown --set key 'lrr'; did you "
     r"mean 'lr'\?"),
])
def test_planning_errors_name_the_method_field(small, text, pattern):
    with pytest.raises(InputFileError, match=pattern):
        expand(load_experiment(experiment(small, text)), small / "out")


def test_start_from_none_trains_a_fusion_method_alone(small):
    alone = experiment(small, "methods: {concat: {start_from: none}}\ndatasets: [synthetic]\n"
                              "tasks: [apr]\n", "alone.yaml")
    (run,) = expand(load_experiment(alone), small / "out")
    assert run.deps == () and run.options["init_visual"] == ""


# -- expansion


def test_smoke_expands_into_runs_with_dependencies_and_configuration_folders(small):
    exp = load_experiment(SMOKE)
    runs = expand(exp, small / "out")
    keys = [r.key for r in runs]
    assert len(runs) == 14 and len(set(keys)) == 14
    by_key = {r.key: r for r in runs}
    fusion = by_key["synthetic/default/apr/concat/seed-1"]
    assert fusion.deps == ("synthetic/default/apr/posenet/seed-1",
                           "synthetic/default/rpr/imunet/seed-1")
    for dep in fusion.deps:  # every run comes after the runs it starts from
        assert keys.index(dep) < keys.index(fusion.key)
    posenet = by_key[fusion.deps[0]]
    assert fusion.options["init_visual"] == str(posenet.path)
    assert posenet.engine["epochs"] == 1 and posenet.engine["image_size"] == 32
    # seeds of one configuration share a hash and a folder; the folder names the method and hash
    assert by_key["synthetic/default/apr/concat/seed-0"].config_hash == fusion.config_hash
    assert posenet.path == (small / "out").resolve() / f"posenet-{posenet.config_hash}" / \
        "synthetic" / "default" / "apr" / "posenet" / "seed-1"
    # the same file plans the same hashes; a changed setting makes a new configuration, and
    # the fusion runs that start from it change too
    again = {r.key: r.config_hash for r in expand(exp, small / "out")}
    assert again == {r.key: r.config_hash for r in runs}
    changed = SMOKE.read_text().replace("posenet:\n    set: {epochs: 1,",
                                        "posenet:\n    set: {epochs: 2,")
    assert changed != SMOKE.read_text()
    other = {r.key: r.config_hash for r in expand(load_experiment(experiment(small, changed)),
                                                  small / "out")}
    differ = {k for k in other if other[k] != again[k]}
    assert differ == {k for k in again if "/posenet/" in k or "/concat/" in k}


def test_only_keeps_the_runs_asked_for_and_their_baselines(small):
    only = parse_only(["method=concat,mean-pose", "seed=0"])
    assert only == {"method": {"concat", "mean-pose"}, "seed": {"0"}}
    runs = expand(load_experiment(SMOKE), small / "out", only=only)
    assert [r.key for r in runs] == ["synthetic/default/apr/mean-pose/seed-0",
                                     "synthetic/default/apr/posenet/seed-0",
                                     "synthetic/default/rpr/imunet/seed-0",
                                     "synthetic/default/apr/concat/seed-0"]
    with pytest.raises(VibenchError, match="unknown --only field 'methd'"):
        parse_only(["methd=concat"])
    with pytest.raises(VibenchError, match="--only matches no run"):
        expand(load_experiment(SMOKE), small / "out", only={"method": {"flownet"}})


def test_dry_run_prints_runs_dependencies_and_an_estimate(small):
    res = bench(str(SMOKE), "--dry-run", "--out", str(small / "out"), "--jobs", "2")
    assert res.exit_code == 0, res.output
    assert "synthetic/default/apr/concat/seed-0" in res.stdout
    assert "synthetic/default/apr/posenet/seed-0, synthetic/default/rpr/imunet/seed-0" in res.stdout
    assert "14 runs (14 queued); estimated" in res.stdout and "with --jobs 2" in res.stdout
    assert not (small / "out").exists()  # a dry run writes nothing


# -- running


def test_bench_runs_isolates_a_failure_retries_it_and_reuses_finished_runs(small):
    from vibench.data.loaders import open_dataset

    out = small / "out"
    path = experiment(small, GRID.format(extra=""))
    open_dataset("synthetic").prepare()  # the data fingerprint is part of the plan's hashes
    runs = {r.key: r for r in expand(load_experiment(path), out)}
    imunet = runs["synthetic/default/rpr/imunet/seed-0"]
    # a broken checkpoint left by an earlier attempt: the run resumes from it and fails
    (imunet.path / "checkpoints").mkdir(parents=True)
    (imunet.path / "checkpoints" / "last.pt").write_bytes(b"not a checkpoint")

    res = bench(str(path), "--out", str(out), "--jobs", "2", "--plain")
    assert res.exit_code == 1, res.output
    assert "1 run(s) failed, 1 skipped" in res.stderr
    assert "failed: imunet rpr synthetic/default seed 0:" in res.stderr
    assert str(imunet.path / "bench.log") in res.stderr
    assert "skipped: concat apr synthetic/default seed 0: its baseline " \
           "synthetic/default/rpr/imunet/seed-0 failed" in res.stderr
    info = json.loads((imunet.path / state.FAILED).read_text())
    assert info["exit"] == 1 and "last.pt" in info["reason"] and info["tail"]
    for key in ("synthetic/default/apr/mean-pose/seed-0", "synthetic/default/apr/posenet/seed-0"):
        run = runs[key]
        assert state.is_done(run.path, run.config_hash, 0)
        log = (run.path / state.LOG).read_text()
        threads = max(1, cores() // 2)  # --jobs 2: half the cores each
        assert f"with {threads} thread(s), {threads} interop" in log
    assert not (runs["synthetic/default/apr/concat/seed-0"].path / "results.json").exists()

    status = bench("status", str(out))
    assert status.exit_code == 0, status.output
    assert "grid: 2 done, 1 failed, 1 blocked" in status.stdout

    # without --retry-failed the failure stays; with it, the run and the one it blocked run
    assert "already done, 1 failed" in bench(str(path), "--out", str(out), "--plain").stderr
    (imunet.path / "checkpoints" / "last.pt").unlink()
    res = bench(str(path), "--out", str(out), "--retry-failed", "--plain")
    assert res.exit_code == 0, res.output
    assert "4 runs: 2 run now, 2 already done, 0 failed, 0 skipped" in res.stderr
    assert not (imunet.path / state.FAILED).exists()
    fusion = runs["synthetic/default/apr/concat/seed-0"]
    cfg = json.loads((fusion.path / "config.json").read_text())
    assert cfg["options"]["init_visual"] == str(runs["synthetic/default/apr/posenet/seed-0"].path)

    # a finished bench does no training
    logs = {k: (r.path / state.LOG).read_text() for k, r in runs.items()}
    res = bench(str(path), "--out", str(out), "--plain")
    assert res.exit_code == 0 and "0 run now, 4 already done" in res.stderr
    assert logs == {k: (r.path / state.LOG).read_text() for k, r in runs.items()}
    assert "grid: 4 done" in bench("status", str(out)).stdout

    # a changed setting is a new run in a new folder; the old results stay, and the table
    # shows the two configurations as two rows
    changed = experiment(small, GRID.format(extra=", lr: 0.002"), "changed.yaml")
    plan = bench(str(changed), "--out", str(out), "--dry-run")
    assert "4 runs (2 done, 2 queued)" in plan.stdout
    table = CliRunner().invoke(app, ["table", str(out), "--metric", "med", "--stat", "median",
                                     "--baseline", "mean-pose"])
    assert table.exit_code == 0, table.output
    for method in ("mean-pose", "posenet", "concat", "posenet (blur:1)"):
        assert f"| {method} |" in table.stdout
    assert "gain vs mean-pose" in table.stdout
    # the corrupted test split is scored for the methods that read images
    posenet = runs["synthetic/default/apr/posenet/seed-0"]
    corrupt = json.loads(state.corruption_file(posenet.path, "blur:1").read_text())
    assert corrupt["corruption"] == "blur:1" and corrupt["records"][0]["corruption"] == "blur:1"
    assert not list(imunet.path.glob("results.corrupt-*"))


def test_bench_command_errors(small):
    res = bench("status", str(small / "nothing"))
    assert res.exit_code == 1 and "bench.json: no such file: not a bench folder" in res.stderr
    res = bench(str(SMOKE), "--executor", "slurm")
    assert res.exit_code == 1 and "unknown executor 'slurm'" in res.stderr
    res = bench(str(SMOKE), "--address", "x:1")
    assert res.exit_code == 1 and "--address needs --executor ray" in res.stderr
    assert bench(str(small / "none.yaml")).stderr.startswith(f"error: {small / 'none.yaml'}: no such file")


@pytest.mark.slow
def test_smoke_on_a_local_ray_gives_the_local_executors_results(small):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'vibench[ray]')")
    only = ["--only", "method=mean-pose,zero-motion,posenet"]
    results = {}
    for executor in ("local", "ray"):
        out = small / executor
        res = bench(str(SMOKE), "--out", str(out), "--executor", executor, "--jobs", "2",
                    "--plain", *only)
        assert res.exit_code == 0, res.output
        assert "6 runs: 6 run now" in res.stderr and f"({executor}, 2 at once" in res.stderr
        results[executor] = {
            str(p.relative_to(out)): [
                {k: r[k] for k in ("sequence", "metric", "quantity", "rmse", "median", "mean")}
                for r in json.loads(p.read_text())["records"]]
            for p in sorted(out.rglob("results.json"))}
    assert len(results["local"]) == 6
    assert results["ray"] == results["local"]


def test_cheap_runs_first_after_their_dependencies(small):
    from vibench.bench.plan import cheap_first

    runs = expand(load_experiment(SMOKE), small / "out")
    for i, run in enumerate(runs):
        run.estimate_s = {"concat": 1.0, "posenet": 50.0}.get(run.method, 10.0 + i)
    order = [r.key for r in cheap_first(runs)]
    assert order[0] == "synthetic/default/apr/mean-pose/seed-0"
    for run in runs:  # the cheapest fusion run still waits for its baselines
        for dep in run.deps:
            assert order.index(dep) < order.index(run.key)
    assert order.index("synthetic/default/apr/concat/seed-0") == \
        order.index("synthetic/default/apr/posenet/seed-0") + 1


def test_progress_counts_eta_and_the_running_runs_epoch(tmp_path):
    import io

    from rich.console import Console

    from vibench.bench.progress import BenchProgress

    runs = [{"key": f"k{i}", "method": "posenet", "task": "apr", "dataset": "d", "split": "s",
             "seed": i, "path": str(tmp_path / f"r{i}"), "epochs": 4, "estimate_s": 100.0}
            for i in range(4)]
    stream = io.StringIO()
    prog = BenchProgress(runs, {"k0": "done", "k1": "queued", "k2": "queued", "k3": "queued"},
                         slots=2, stream=stream, live=False)
    assert prog.eta() == pytest.approx(150.0)  # 3 runs of 100 s over 2 slots
    prog.start()
    prog.began("k1")
    (tmp_path / "r1").mkdir()
    (tmp_path / "r1" / "metrics.csv").write_text("epoch,seconds\n0,1\n1,2\n2,2\n")
    prog.finished({"key": "k2", "status": "failed", "exit": 1, "reason": "boom", "seconds": 3.0})
    prog.finished({"key": "k3", "status": "done", "seconds": 50.0})
    assert prog.counts() == {"done": 2, "running": 1, "failed": 1, "blocked": 0, "queued": 0}
    # the finished run took half its estimate: the running one is expected to as well
    assert prog.eta() == pytest.approx(50.0 / 2, abs=1.0)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("bench: 1 done, 0 running, 0 failed, 3 queued")
    assert lines[1] == "started posenet apr d/s seed 1"
    assert lines[2].startswith("FAILED posenet apr d/s seed 2 (exit 1): boom; log: ")
    out = io.StringIO()
    Console(file=out, width=120).print(prog._render())
    assert "2 done, 1 running, 1 failed, 0 queued" in out.getvalue()
    assert "posenet apr d/s seed 1  2/4" in out.getvalue()  # epoch 2 of 4 from metrics.csv
