"""``vibench bench``: experiment files, expansion, resume by content, failure isolation, status.

End-to-end runs use a small synthetic dataset under the name ``synthetic`` (16x16 images, a few
seconds per sequence), so the shipped experiment files plan against it and each run takes
seconds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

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


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "methods: [posenet]\ndatasets: [synthetic]\nseed: [0]\n",
            "exp.yaml: seed: unknown field; did you mean 'seeds'?",
        ),
        (
            "methods: [posnet]\ndatasets: [synthetic]\n",
            "exp.yaml: methods.posnet: unknown method 'posnet'; did you mean 'posenet'?",
        ),
        (
            "methods: [posenet]\ndatasets: {synthetic: [defualt]}\n",
            "exp.yaml: datasets.synthetic: dataset 'synthetic' has no split 'defualt' (it has: default)",
        ),
        ("methods: [posenet]\ndatasets: [euroq]\n", "datasets.euroq: unknown dataset 'euroq'"),
        ("methods: [posenet]\ndatasets: [synthetic]\nseeds: [0, 0]\n", "seeds: lists a seed twice"),
        (
            "methods: {posenet: {tasks: [rpr]}}\ndatasets: [synthetic]\n",
            "methods.posenet.tasks: method 'posenet' does not support task 'rpr' (it supports: apr)",
        ),
        (
            "methods: {posenet: {set: {lr: {a: 1}}}}\ndatasets: [synthetic]\n",
            "methods.posenet.set.lr: expected a number, text, flag or list",
        ),
        (
            "methods: [posenet]\ndatasets: [synthetic]\npreset: fast\n",
            "preset: unknown preset 'fast' (known: paper, quick)",
        ),
        ("methods: [posenet]\ndatasets: [synthetic]\ncorruptions: [blurr:3]\n", "corruptions: "),
        ("methods: [posenet\n", "exp.yaml:2: not valid YAML"),
        ("- posenet\n", "expected a mapping of experiment fields"),
    ],
)
def test_experiment_errors_name_the_file_and_field(small, text, message):
    path = experiment(small, text)
    with pytest.raises(InputFileError) as err:
        load_experiment(path)
    assert message in str(err.value) and str(path) in str(err.value)
    res = bench(str(path), "--dry-run")
    assert res.exit_code == 1 and res.stderr.count("\n") == 1 and message in res.stderr


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (
            "methods: [concat, posenet]\ndatasets: [synthetic]\ntasks: [apr]\n",
            r"exp.yaml: methods.concat: 'concat' \(apr\) starts its imu branch from 'imunet' "
            r"\(init_imu\), which is not a method of this experiment",
        ),
        (
            "methods: {posenet: {set: {lrr: 0.1}}}\ndatasets: [synthetic]\n",
            r"exp.yaml: methods.posenet: apr on synthetic/default: unknown option 'lrr'; did you "
            r"mean 'lr'\?",
        ),
    ],
)
def test_planning_errors_name_the_method_field(small, text, pattern):
    with pytest.raises(InputFileError, match=pattern):
        expand(load_experiment(experiment(small, text)), small / "out")


def test_start_from_none_trains_a_fusion_method_alone(small):
    alone = experiment(
        small, "methods: {concat: {start_from: none}}\ndatasets: [synthetic]\ntasks: [apr]\n", "alone.yaml"
    )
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
    assert fusion.deps == ("synthetic/default/apr/posenet/seed-1", "synthetic/default/rpr/imunet/seed-1")
    for dep in fusion.deps:  # every run comes after the runs it starts from
        assert keys.index(dep) < keys.index(fusion.key)
    posenet = by_key[fusion.deps[0]]
    assert fusion.options["init_visual"] == str(posenet.path)
    assert posenet.engine["epochs"] == 1 and posenet.engine["image_size"] == 32
    # seeds of one configuration share a hash and a folder; the folder names the method and hash
    assert by_key["synthetic/default/apr/concat/seed-0"].config_hash == fusion.config_hash
    assert (
        posenet.path
        == (small / "out").resolve()
        / f"posenet-{posenet.config_hash}"
        / "synthetic"
        / "default"
        / "apr"
        / "posenet"
        / "seed-1"
    )
    # the same file plans the same hashes; a changed setting makes a new configuration, and
    # the fusion runs that start from it change too
    again = {r.key: r.config_hash for r in expand(exp, small / "out")}
    assert again == {r.key: r.config_hash for r in runs}
    changed = SMOKE.read_text().replace("posenet:\n    set: {epochs: 1,", "posenet:\n    set: {epochs: 2,")
    assert changed != SMOKE.read_text()
    other = {r.key: r.config_hash for r in expand(load_experiment(experiment(small, changed)), small / "out")}
    differ = {k for k in other if other[k] != again[k]}
    assert differ == {k for k in again if "/posenet/" in k or "/concat/" in k}


def test_only_keeps_the_runs_asked_for_and_their_baselines(small):
    only = parse_only(["method=concat,mean-pose", "seed=0"])
    assert only == {"method": {"concat", "mean-pose"}, "seed": {"0"}}
    runs = expand(load_experiment(SMOKE), small / "out", only=only)
    assert [r.key for r in runs] == [
        "synthetic/default/apr/mean-pose/seed-0",
        "synthetic/default/apr/posenet/seed-0",
        "synthetic/default/rpr/imunet/seed-0",
        "synthetic/default/apr/concat/seed-0",
    ]
    with pytest.raises(VibenchError, match="unknown `only` field 'methd'"):
        parse_only(["methd=concat"])
    with pytest.raises(VibenchError, match="`only` matches no run"):
        expand(load_experiment(SMOKE), small / "out", only={"method": {"flownet"}})


VARIANTS = """
datasets: [synthetic]
tasks: [rpr]
seeds: 2
set: {epochs: 1, samples_per_epoch: 16, batch_size: 8}
methods:
  imunet:
    variants:
      short: {}
      long: {set: {epochs: 2}}
  mmtm:
    start_from: {visual: flownet, imu: imunet@short}
    set: {width: 0.25}
    variants:
      F--: {set: {modules: F--}}
      FFF: {}
      long-imu: {start_from: {visual: flownet, imu: imunet@long}}
  flownet: {}
"""


def test_variants_run_one_method_in_several_configurations(small):
    runs = expand(load_experiment(experiment(small, VARIANTS)), small / "out")
    by_key = {r.key: r for r in runs}
    assert len(runs) == 2 * (2 + 3 + 1)
    f1 = by_key["synthetic/default/rpr/mmtm@F--/seed-1"]
    assert (f1.method, f1.variant, f1.entry) == ("mmtm", "F--", "mmtm@F--")
    assert f1.options["modules"] == "F--" and f1.options["width"] == 0.25  # the method's set + its own
    assert by_key["synthetic/default/rpr/mmtm@FFF/seed-1"].options["modules"] == "FFF"
    # each variant starts from the baseline variant it names, of the same seed
    assert f1.deps == ("synthetic/default/rpr/flownet/seed-1", "synthetic/default/rpr/imunet@short/seed-1")
    long = by_key["synthetic/default/rpr/mmtm@long-imu/seed-1"]
    assert long.deps[1] == "synthetic/default/rpr/imunet@long/seed-1"
    assert long.options["init_imu"] == str(by_key[long.deps[1]].path)
    assert by_key[long.deps[1]].engine["epochs"] == 2
    # every configuration has its own folder, named by the method; seeds of one share it
    assert len({r.out for r in runs}) == 6 and f1.out.name == f"mmtm-{f1.config_hash}"
    assert by_key["synthetic/default/rpr/mmtm@F--/seed-0"].out == f1.out
    # --only: a method's every variant, or one of them (with its baselines)
    only = expand(
        load_experiment(experiment(small, VARIANTS)), small / "out", only={"method": {"mmtm"}, "seed": {"0"}}
    )
    assert sum(r.method == "mmtm" for r in only) == 3
    one = expand(
        load_experiment(experiment(small, VARIANTS)),
        small / "out",
        only={"method": {"imunet@long"}, "seed": {"0"}},
    )
    assert [r.key for r in one] == ["synthetic/default/rpr/imunet@long/seed-0"]


def test_include_joins_experiment_files_and_plans_a_shared_run_once(small):
    experiment(small, VARIANTS, "variants.yaml")
    experiment(
        small,
        "datasets: [synthetic]\ntasks: [rpr]\nseeds: 2\n"
        "set: {epochs: 1, samples_per_epoch: 16, batch_size: 8}\n"
        "methods:\n  imunet: {}\n  gyro-calibrated: {}\n",
        "other.yaml",
    )
    top = experiment(small, "include: [variants.yaml, other.yaml]\n", "top.yaml")
    exp = load_experiment(top)
    assert [p.path.name for p in exp.parts()] == ["variants.yaml", "other.yaml"] and exp.methods == ()
    runs = expand(exp, small / "out")
    alone = expand(load_experiment(small / "variants.yaml"), small / "out")
    # other.yaml's imunet is variants.yaml's imunet@short (the same configuration): one run
    assert len(runs) == len(alone) + 2 and len({r.path for r in runs}) == len(runs)
    by_key = {r.key: r for r in runs}
    assert "synthetic/default/rpr/gyro-calibrated/seed-1" in by_key
    assert "synthetic/default/rpr/imunet/seed-1" not in by_key  # planned as imunet@short first
    # errors name the including file: a missing file, a cycle
    bad = experiment(small, "include: [nope.yaml]\n", "bad.yaml")
    with pytest.raises(InputFileError, match="bad.yaml: include: no such experiment file 'nope.yaml'"):
        load_experiment(bad)
    experiment(small, "include: [loop-b.yaml]\n", "loop-a.yaml")
    experiment(small, "include: [loop-a.yaml]\n", "loop-b.yaml")
    with pytest.raises(InputFileError, match="includes itself"):
        load_experiment(small / "loop-a.yaml")


def test_split_patterns_and_generated_cross_validation_splits(small):
    from vibench.data.registry import load_registry

    euroc = load_registry()["euroc"]
    swapped = euroc.splits["rpr"]["default-swapped"]
    default = euroc.splits["rpr"]["default"]
    assert (swapped.train, swapped.test) == (default.test, default.train)
    loo = [s for s in euroc.splits["rpr"] if s.startswith("loo-")]
    assert len(loo) == 11 and euroc.splits["rpr"]["loo-V1_01"].test == ("V1_01",)
    assert len(euroc.splits["rpr"]["loo-V1_01"].train) == 10
    tested = {seq for name in ("default", "default-swapped") for seq in euroc.splits["rpr"][name].test}
    assert tested == set(euroc.sequences)  # two folds test every sequence once
    exp = load_experiment(
        experiment(small, "datasets: {euroc: [default, 'loo-V1*']}\nmethods: [imunet]\n", "cv.yaml")
    )
    assert exp.datasets["euroc"] == ("default", "loo-V1_01", "loo-V1_02", "loo-V1_03")
    with pytest.raises(InputFileError, match="has no split 'loo-X\\*'"):
        load_experiment(experiment(small, "datasets: {euroc: ['loo-X*']}\nmethods: [imunet]\n", "cv2.yaml"))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ("long: {set: {epochs: 2}}", "long: {sets: {epochs: 2}}"),
            "methods.imunet.variants.long.sets: unknown field",
        ),
        (("long: {set: {epochs: 2}}", "lo/ng: {}"), "methods.imunet.variants.lo/ng: a variant's name takes"),
        (
            ("long: {set: {epochs: 2}}", "long: {preset: fast}"),
            "methods.imunet.variants.long.preset: unknown preset",
        ),
        (
            ("imu: imunet@short", "imu: imunet"),
            "starts its imu branch from 'imunet' (init_imu), which is not a method "
            "of this experiment (it has variants: name one, e.g. 'imunet@short')",
        ),
        (("F--: {set: {modules: F--}}", "F--: {set: {modules: F-}}"), "methods.mmtm.variants.F--: rpr on"),
    ],
)
def test_variant_errors_name_the_variant_field(small, edit, message):
    text = VARIANTS.replace(*edit)
    assert text != VARIANTS
    with pytest.raises(InputFileError) as err:
        expand(load_experiment(experiment(small, text)), small / "out")
    assert message in str(err.value)


def test_dry_run_prints_runs_dependencies_and_an_estimate(small):
    res = bench(str(SMOKE), "--dry-run", "--out", str(small / "out"), "--jobs", "2")
    assert res.exit_code == 0, res.output
    assert "synthetic/default/apr/concat/seed-0" in res.stdout
    assert "synthetic/default/apr/posenet/seed-0, synthetic/default/rpr/imunet/seed-0" in res.stdout
    assert "14 runs (14 queued); estimated" in res.stdout and "with --jobs 2" in res.stdout
    assert not (small / "out").exists()  # a dry run writes nothing


# -- running


@pytest.mark.slow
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
    assert (
        "skipped: concat apr synthetic/default seed 0: its baseline "
        "synthetic/default/rpr/imunet/seed-0 failed" in res.stderr
    )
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
    status = bench("status", str(out)).stdout
    assert "grid: 4 done" in status
    # a finished grid: each method against the runs it started from, with the seeds it needs
    # (one seed: no spread, so no answer yet)
    assert "against the runs each method started from" in status
    rows = [line.split() for line in status.splitlines() if line.startswith("apr ")]
    assert {(r[0], r[1], r[2], r[3]) for r in rows} == {("apr", "med", "concat", "posenet")}
    assert all(r[-3:] == ["1", "paired", "-"] for r in rows) and len(rows) == 2  # p and q

    # a changed setting is a new run in a new folder; the old results stay, and the table
    # shows the two configurations as two rows
    changed = experiment(small, GRID.format(extra=", lr: 0.002"), "changed.yaml")
    plan = bench(str(changed), "--out", str(out), "--dry-run")
    assert "4 runs (2 done, 2 queued)" in plan.stdout
    table = CliRunner().invoke(
        app, ["table", str(out), "--metric", "med", "--stat", "median", "--baseline", "mean-pose"]
    )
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
        res = bench(str(SMOKE), "--out", str(out), "--executor", executor, "--jobs", "2", "--plain", *only)
        assert res.exit_code == 0, res.output
        assert "6 runs: 6 run now" in res.stderr and f"({executor}, 2 at once" in res.stderr
        results[executor] = {
            str(p.relative_to(out)): [
                {k: r[k] for k in ("sequence", "metric", "quantity", "rmse", "median", "mean")}
                for r in json.loads(p.read_text())["records"]
            ]
            for p in sorted(out.rglob("results.json"))
        }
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
    assert (
        order.index("synthetic/default/apr/concat/seed-0")
        == order.index("synthetic/default/apr/posenet/seed-0") + 1
    )


def test_progress_counts_eta_and_the_running_runs_epoch(tmp_path):
    import io

    from rich.console import Console

    from vibench.bench.progress import BenchProgress

    runs = [
        {
            "key": f"k{i}",
            "method": "posenet",
            "task": "apr",
            "dataset": "d",
            "split": "s",
            "seed": i,
            "path": str(tmp_path / f"r{i}"),
            "epochs": 4,
            "estimate_s": 100.0,
        }
        for i in range(4)
    ]
    stream = io.StringIO()
    prog = BenchProgress(
        runs,
        {"k0": "done", "k1": "queued", "k2": "queued", "k3": "queued"},
        slots=2,
        stream=stream,
        live=False,
    )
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


# -- time estimates


def _planned(small: Path) -> dict[str, Any]:
    """The smoke grid's seed-0 runs (data on disk, so the cold model can count frames)."""
    from vibench.data.loaders import open_dataset

    open_dataset("synthetic").prepare()
    return {
        f"{r.task}/{r.method}": r for r in expand(load_experiment(SMOKE), small / "out", only={"seed": {"0"}})
    }


def test_cold_estimate_of_a_tiny_known_config():
    from dataclasses import replace

    from vibench.bench import estimate as est
    from vibench.bench.plan import Run

    run = Run(
        method="concat",
        task="apr",
        dataset="d",
        split="s",
        seed=0,
        preset="quick",
        sets=(),
        corruptions=("blur:1",),
        device="cpu",
        config_hash="h",
        out=Path("o"),
        path=Path("p"),
        engine={
            "epochs": 2,
            "image_size": 32,
            "samples_per_epoch": 32,
            "batch_size": 16,
            "max_batches": 0,
            "val_fraction": 0.1,
        },
        options={"freeze_visual": True, "init_visual": "posenet-run"},
        samples={"kind": "fusion", "options": {"steps": 2, "imu_per_frame": True}},
    )
    frames = est.Frames(train=100, val=10, test=50)
    # per tuple of 2 frames at 32x32 (a quarter of 64x64's pixels), one thread: the frozen
    # GoogLeNet forward 2 x 5.6 ms / 4 = 2.8 ms, the IMU encoder 2 x 2.7 ms forward, 2 / 92.9 s
    # training; validation = predict and loss on one shared forward pass
    forward = 2.8e-3 + 5.4e-3
    train = 2.8e-3 + 2 / 92.9
    epoch = 32 * train + 10 * forward + est.CHECKPOINT_S
    # the start from trained baselines is validated once; the test split is predicted clean and
    # blurred
    fixed = est.START_S + 10 * forward + 50 * forward * 2
    parts = est.cold_parts(run, frames, threads=1)
    assert parts.epoch == pytest.approx(epoch) and parts.fixed == pytest.approx(fixed)
    assert parts.total(2) == pytest.approx(9.623, abs=1e-3)
    # samples_per_epoch above the training frames: an epoch is every frame once
    big = replace(run, engine={**run.engine, "samples_per_epoch": 1000})
    assert est.cold_parts(big, frames, 1).epoch == pytest.approx(epoch + 68 * train)
    # BNN's Monte-Carlo passes: one more encoder pass, then 16 passes of the layers after them
    bnn = replace(run, options={**run.options, "mc_samples": 16})
    cost = est.sample_cost(bnn, ("camera", "imu"))
    assert cost.predict == pytest.approx(forward * (2 + 16 * est.MC_PASS_SHARE))
    assert cost.validate == pytest.approx(cost.predict)  # the loss reuses the forward pass
    # the references fit nothing; a kind of sample the model does not know has no estimate
    assert est.cold_parts(replace(run, method="mean-pose"), None, 1) == est.Parts(est.START_S, 0.0)
    assert est.cold_parts(replace(run, samples={"kind": "lidar"}), frames, 1) is None
    assert est.cold_parts(run, None, 1) is None  # no data on disk


def test_fusion_estimate_exceeds_its_branches_training(small):
    from vibench.bench import estimate as est

    runs = _planned(small)
    fusion, posenet, imunet = runs["apr/concat"], runs["apr/posenet"], runs["rpr/imunet"]
    samples = int(fusion.engine["samples_per_epoch"])
    scale = (int(fusion.engine["image_size"]) / 64) ** 2
    # both encoders run on every frame of the tuple: more than one PoseNet and one IMUNet
    # training sample each (the old model took the slower baseline's rate alone)
    both = samples * (est.ENCODERS["googlenet"].train * scale + est.ENCODERS["imu"].train)
    parts = est.Estimator(threads=1).parts(fusion)
    assert parts.epoch > both + est.CHECKPOINT_S
    # the start's validation and the test split's prediction are counted once
    frames = est.split_frames(fusion, {})
    assert frames.test > 0 and frames.val > 0
    assert parts.fixed > est.START_S + frames.test * est.ENCODERS["imu"].forward
    assert fusion.estimate_s is None
    est.estimate(list(runs.values()), small / "out")
    assert fusion.estimate_s > posenet.estimate_s and fusion.estimate_s > imunet.estimate_s


def test_fewer_threads_per_run_raise_the_estimates(small):
    from vibench.bench import estimate as est
    from vibench.engine.threads import threads_per_job

    assert est.thread_speedup(1) == 1.0
    assert est.thread_speedup(2) == pytest.approx(2 / 1.82)  # benchmarks/README.md bench_jobs
    assert est.thread_speedup(16) < 1.0 / (1.0 - est.PARALLEL_SHARE)
    runs = list(_planned(small).values())
    by_threads = {}
    for jobs in (1, 2):
        est.estimate(runs, small / "out", threads=threads_per_job(jobs, 2 // jobs))
        by_threads[jobs] = {r.key: r.estimate_s for r in runs}
    for run in runs:
        one, two = by_threads[1][run.key], by_threads[2][run.key]
        if run.method in est.REFERENCES:
            assert one == two == est.START_S
        else:  # the compute (not the start-up and checkpoint writes) is 1.099x slower
            assert two > one
            fixed = est.START_S + run.epochs * est.CHECKPOINT_S
            assert (two - fixed) / (one - fixed) == pytest.approx(est.thread_speedup(2))


def _finished(run: Any, epochs: list[float], wall: float, threads: int) -> None:
    """A finished run folder as the bench leaves it (config, metrics, job, log, results)."""
    import os

    run.path.mkdir(parents=True)
    (run.path / "config.json").write_text(
        json.dumps(
            {
                "method": run.method,
                "task": run.task,
                "dataset": run.dataset,
                "split": run.split,
                "seed": run.seed,
                "engine": run.engine,
                "options": run.options,
                "samples": run.samples,
            }
        )
    )
    (run.path / "metrics.csv").write_text(
        "epoch,seconds\n0,3.0\n" + "".join(f"{i + 1},{s}\n" for i, s in enumerate(epochs))
    )
    (run.path / state.JOB).write_text(json.dumps({"threads": threads}))
    (run.path / "results.json").write_text("{}")
    log = run.path / state.LOG
    log.write_text(
        f"--- 2026-12-15 10:00:00 python -m vibench.bench.child job\n"
        f"{run.method}: training in {run.path} with {threads} thread(s)\n"
        f"{run.method}: done in {wall - 1.5:.1f} s\n"
    )
    began = __import__("time").mktime(__import__("time").strptime("2026-12-15 10:00:00", "%Y-%m-%d %H:%M:%S"))
    os.utime(log, (began + wall, began + wall))


def test_finished_runs_of_the_same_shape_replace_the_cold_model(small):
    from dataclasses import replace

    from vibench.bench import estimate as est

    runs = _planned(small)
    fusion, posenet = runs["apr/concat"], runs["apr/posenet"]
    cold = est.Estimator(threads=1).seconds(fusion)
    # another seed of the fusion run finished: 1 epoch of 40 s in a 100 s run, at 1 thread
    other = replace(fusion, seed=1, path=fusion.path.parent / "seed-1")
    _finished(other, [40.0], wall=100.0, threads=1)
    assert est.wall_seconds(other.path) == pytest.approx(100.0)
    est.estimate([fusion, posenet], small / "out", threads=1)
    assert fusion.estimate_s == pytest.approx(100.0) and fusion.estimate_s != pytest.approx(cold)
    assert posenet.estimate_s == pytest.approx(est.Estimator(threads=1).seconds(posenet))
    # more epochs: the fixed part (60 s) once, the measured epoch per epoch
    longer = replace(fusion, engine={**fusion.engine, "epochs": 3})
    est.estimate([longer], small / "out", threads=1)
    assert longer.estimate_s == pytest.approx(60.0 + 3 * 40.0)
    # at 2 threads the measured 1-thread run is scaled by the thread speed-up
    est.estimate([fusion], small / "out", threads=2)
    assert fusion.estimate_s == pytest.approx(100.0 / est.thread_speedup(2))
    # a changed tuple length is another shape: the cold model again
    steps = replace(fusion, samples={**fusion.samples, "options": {**fusion.samples["options"], "steps": 5}})
    est.estimate([steps], small / "out", threads=1)
    assert steps.estimate_s == pytest.approx(est.Estimator(threads=1).seconds(steps))
    assert steps.estimate_s > cold
    # a resumed run's log says nothing about its whole wall time
    log = other.path / state.LOG
    log.write_text(
        log.read_text() + "--- 2026-12-15 11:00:00 python -m vibench.bench.child job\n"
        "concat: resuming in x\nconcat: done in 5.0 s\n"
    )
    assert est.wall_seconds(other.path) is None


@pytest.mark.parametrize("path", sorted((ROOT / "experiments").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_experiment_file_expands(path, tmp_path):
    """Each file of experiments/ loads and expands to runs of registered methods (a renamed
    method or option would make it fail here, not an hour into a bench)."""
    from vibench.bench.experiment import load_experiment
    from vibench.bench.plan import expand

    runs = expand(load_experiment(path), tmp_path / "out")
    assert runs
    if path.name == "inertial.yaml":  # the inertial branch against the physics, 5 seeds
        assert {r.method for r in runs} == {
            "imunet",
            "imunet-residual",
            "gyro-integration",
            "gyro-calibrated",
            "constant-velocity",
        }
        assert {r.seed for r in runs} == set(range(5))


def test_record_gates_plans_for_image_methods_and_is_done_only_with_gates(small, tmp_path):
    import numpy as np

    exp = experiment(
        small,
        "datasets: [synthetic]\ntasks: [rpr]\nrecord_gates: true\ncorruptions: [blur:3]\n"
        "methods:\n  imunet: {}\n  flownet: {}\n",
        "gates.yaml",
    )
    runs = {r.method: r for r in expand(load_experiment(exp), small / "out")}
    assert runs["flownet"].record_gates and not runs["imunet"].record_gates
    assert runs["flownet"].as_dict()["record_gates"] is True
    with pytest.raises(InputFileError, match="record_gates: expected true or false"):
        load_experiment(
            experiment(small, "datasets: [synthetic]\nrecord_gates: yes please\nmethods: [imunet]\n")
        )
    # a finished run is done only once its gates are recorded, clean and under each corruption
    run = tmp_path / "run"
    (run / "predictions" / "corrupt-blur-3").mkdir(parents=True)
    (run / "results.json").write_text("{}")
    state.corruption_file(run, "blur:3").write_text("{}")
    (run / "config.json").write_text(json.dumps({"seed": 0}))
    from vibench.identity import config_hash

    digest = config_hash({"seed": 0})
    assert state.is_done(run, digest, 0, ("blur:3",))
    assert not state.is_done(run, digest, 0, ("blur:3",), record_gates=True)
    np.savez(run / "predictions" / "s.gates.npz", gate_mmtm3_visual=np.zeros((2, 3)))
    assert not state.is_done(run, digest, 0, ("blur:3",), record_gates=True)
    state.mark_gates_recorded(run, "blur:3")  # the method wrote no gates there: marked
    assert state.is_done(run, digest, 0, ("blur:3",), record_gates=True)


PAPER_PARTS_DATA = SMALL.replace(
    "    validation: {{fraction: 0.2}}\n",
    "    cross_validation: {{rpr: [swap default]}}\n    validation: {{fraction: 0.2}}\n",
)

TINY_RUN = (
    "{epochs: 1, samples_per_epoch: 16, batch_size: 8, image_size: 32, eval_batch_size: 64, width: 0.25}"
)


@pytest.mark.slow
def test_the_papers_missing_experiments_run_smoke_sized_and_report(small, tmp_path, monkeypatch):
    """MMTM placements as variants with gates recorded under a corruption, and a two-fold
    cross-validation, as parts of one experiment; then the report's paper section."""
    from vibench.data.loaders import open_dataset

    user = small / "datasets-cv.yaml"
    user.write_text(PAPER_PARTS_DATA.format(root=small / "synthetic"))
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    experiment(
        small,
        "tasks: [apr]\ndatasets: {synthetic: [default]}\ncorruptions: [blur:1]\nrecord_gates: true\n"
        f"methods:\n  posenet: {{set: {TINY_RUN}}}\n  imunet: {{tasks: [rpr], set: {TINY_RUN}}}\n"
        f"  mmtm:\n    set: {TINY_RUN}\n    variants:\n"
        "      F--: {set: {modules: F--}}\n      FFF: {}\n",
        "modules.yaml",
    )
    experiment(
        small,
        "tasks: [rpr]\ndatasets: {synthetic: [default, default-swapped]}\n"
        f"methods:\n  imunet: {{set: {TINY_RUN}}}\n  constant-velocity: {{}}\n",
        "cv.yaml",
    )
    top = experiment(small, "include: [modules.yaml, cv.yaml]\n", "paper-parts.yaml")
    open_dataset("synthetic").prepare()
    out = small / "out"
    res = bench(str(top), "--out", str(out), "--plain")
    assert res.exit_code == 0, res.output
    runs = {r.key: r for r in expand(load_experiment(top), out)}
    # the two MMTM placements are two runs; the imunet rpr default run is shared by both parts
    f1, fff = runs["synthetic/default/apr/mmtm@F--/seed-0"], runs["synthetic/default/apr/mmtm@FFF/seed-0"]
    assert f1.path != fff.path and len([k for k in runs if "/rpr/imunet" in k]) == 2
    for run in (f1, fff):
        assert state.gates_recorded(run.path) and state.gates_recorded(run.path, "blur:1")
        assert json.loads((run.path / "config.json").read_text())["variant"] in ("F--", "FFF")
        recs = json.loads((run.path / "results.json").read_text())["records"]
        assert {(r["metric"], r["scored"]) for r in recs} >= {
            ("atle", "trajectory"),
            ("ate", "relative head"),
            ("rel", "relative head"),
        }
    # a placement without modules at the third point records no mmtm3 gates; FFF does
    import numpy as np

    with np.load(next((fff.path / "predictions").glob("*.gates.npz"))) as data:
        assert "gate_mmtm3_visual" in data.files and "gate_mmtm3_imu" in data.files
    with np.load(next((f1.path / "predictions").glob("*.gates.npz"))) as data:
        assert "gate_mmtm1_visual" in data.files and "gate_mmtm3_visual" not in data.files
    # every sequence tested once over the two folds
    swapped = runs["synthetic/default-swapped/rpr/imunet/seed-0"]
    tested = {r["sequence"] for r in json.loads((swapped.path / "results.json").read_text())["records"]}
    assert tested == {"train_0"}
    table = CliRunner().invoke(app, ["table", str(out), "--only", "task=apr", "--metric", "med"])
    assert table.exit_code == 0 and "| mmtm@F-- |" in table.stdout and "| mmtm@FFF |" in table.stdout
    report = small / "report.html"
    res = CliRunner().invoke(app, ["report", str(out), "--paper", "--out", str(report)])
    assert res.exit_code == 0, res.output
    md = (small / "report.paper.md").read_text()
    assert "not run" in md and "| apr | clean |" in md and "| apr | blur:1 |" in md


def test_only_has_one_grammar_in_bench_and_table():
    """`--only method=a,b,task=rpr` and `--only method=a,b --only task=rpr` select the same, in
    the bench's planner and in the table's records alike."""
    from vibench.results.records import filter_records

    one, two = (
        parse_only(["method=concat,mean-pose,task=rpr"]),
        parse_only(["method=concat,mean-pose", "task=rpr"]),
    )
    assert one == two == {"method": {"concat", "mean-pose"}, "task": {"rpr"}}
    records = [
        {"method": m, "task": t, "metric": "ate"}
        for m in ("concat", "mean-pose", "posenet")
        for t in ("apr", "rpr")
    ]
    for form in (["method=concat,mean-pose,task=rpr"], ["method=concat,mean-pose", "task=rpr"]):
        kept = filter_records(records, form)
        assert sorted((r["method"], r["task"]) for r in kept) == [("concat", "rpr"), ("mean-pose", "rpr")]
