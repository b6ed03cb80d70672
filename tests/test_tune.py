"""``vibench tune``: search spaces, presets, studies that resume after SIGKILL, failed and pruned
trials, and tuning that never opens the test split."""

from __future__ import annotations

import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from conftest import TINY_SETS
from vibench import registry
from vibench.cli import app
from vibench.engine import config as cfgmod
from vibench.engine.factory import method_class
from vibench.engine.session import RunRequest
from vibench.errors import InputFileError, VibenchError
from vibench.tune.space import (
    SpaceError,
    format_value,
    method_space,
    parse_space,
    read_space_file,
)

runner = CliRunner()
#: a trial of imunet on the tiny dataset: two epochs of two batches
TRIAL_SETS = [*TINY_SETS, "epochs=2", "batch_size=8"]
#: four epochs: long enough for a test to catch a trial running (killed mid-trial, overlapping)
LONG_TRIAL_SETS = [*TINY_SETS, "epochs=4", "batch_size=8"]
ROOT = Path(__file__).resolve().parents[1]


def hide_test_split(tiny: Path) -> Path:
    """Move the tiny dataset's test sequence (s2) out of its root: any read of it would fail."""
    hidden = tiny / "hidden-s2"
    (tiny / "tiny" / "s2").rename(hidden)
    return hidden


# ----------------------------------------------------------------------------- search spaces


@pytest.mark.parametrize("name", [s.name for s in registry.methods().specs()])
def test_every_declared_space_gives_valid_set_values(name):
    spec, cls = method_class(name)
    task = spec.extra["tasks"][0]
    space = method_space(cls, name)
    for param in space.values():
        values = param.choices if param.kind == "categorical" else (param.low, param.high)
        for value in values:
            sets = [f"{param.name}={format_value(value)}"]
            engine, options = cfgmod.resolve(cls, preset="quick", sets=sets, task=task, cli={})
            assert {**engine, **options}[param.name] == value
            cls(task, options)  # the method accepts it (MMTM modules, PGO mode, ...)


def test_builtin_spaces_cover_the_papers_tuned_parameters():
    def space(name):
        return method_space(method_class(name)[1], name)

    pgo = space("apr-rpr-pgo")
    for weight in ("gamma", "alpha", "beta"):
        assert (pgo[weight].kind, pgo[weight].low, pgo[weight].high, pgo[weight].log) == (
            "float",
            0.1,
            10.0,
            True,
        )
    assert pgo["lr"].log and pgo["lr"].low == 1e-5
    assert {"pgo_sigma_abs_t", "pgo_sigma_rel_r", "dropout"} <= set(pgo)
    assert space("ssf")["hard"].choices == (False, True)
    assert len(space("mmtm")["modules"].choices) == 7
    assert "gamma" not in space("auxilearn") and "meta_lr" in space("auxilearn")
    assert space("mean-pose") == {}


@pytest.mark.parametrize(
    "declared,field,message",
    [
        ({"nope": ("float", 0.0, 1.0)}, "nope", "not an engine key or option"),
        ({"dropuot": ("float", 0.0, 1.0)}, "dropuot", "did you mean 'dropout'"),
        ({"lr": ("float", 1e-2, 1e-5, True)}, "lr", "must be below high"),
        ({"lr": ("float", 0.0, 1e-2, True)}, "lr", "log-scale range needs low > 0"),
        ({"lr": ("int", 1, 5)}, "lr", "is a float parameter"),
        ({"pgo_window": ("float", 3.0, 9.0)}, "pgo_window", "is an int parameter"),
        ({"hard": ("float", 0.0, 1.0)}, "hard", "cannot set a bool parameter"),
        ({"hard": [True]}, "hard", "at least two values"),
        ({"hard": [True, "yes"]}, "hard", "choice 'yes' is not a bool"),
        ({"modules": {"choices": ["FFF", "FFF"]}}, "modules", "repeat"),
        ({"lr": {"low": 1e-5}}, "lr", "needs low and high"),
        ({"lr": {"low": 1e-5, "high": 1e-2, "scale": "log"}}, "lr", "unknown key(s) scale"),
        ({"lr": 0.001}, "lr", "expected a range or choices"),
    ],
)
def test_bad_space_declarations_name_the_field(declared, field, message):
    known = {
        **cfgmod.ENGINE_DEFAULTS,
        **method_class("apr-rpr-pgo")[1].options,
        "hard": False,
        "modules": "FFF",
    }
    with pytest.raises(SpaceError) as err:
        parse_space(declared, known)
    assert err.value.field == field and message in str(err.value)


def test_space_file_mappings_and_errors(tmp_path):
    cls = method_class("apr-rpr-pgo")[1]
    good = tmp_path / "space.yaml"
    good.write_text(
        "gamma: {low: 0.5, high: 2.0, log: true}\npgo_window: {low: 3, high: 11}\n"
        "pgo: {choices: [window, full]}\n"
    )
    space = read_space_file(good, cls)
    assert [(p.kind, p.low, p.high, p.log) for p in space.values()][:2] == [
        ("float", 0.5, 2.0, True),
        ("int", 3, 11, False),
    ]
    assert space["pgo"].choices == ("window", "full")
    for text, message in (
        ("gamma: [\n", "not valid YAML"),
        ("- gamma\n", "expected a mapping"),
        ("gamma: {low: 2, high: 1}\n", "field 'gamma': low (2) must be below"),
    ):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(InputFileError) as err:
            read_space_file(bad, cls)
        assert str(err.value).startswith(str(bad)) and message in str(err.value)


# ----------------------------------------------------------------------------- presets


def test_set_file_gives_typed_values_and_names_the_file(tmp_path):
    cls = method_class("ssf")[1]
    preset = tmp_path / "best.yaml"
    preset.write_text("# comment\nlr: 0.00123456789012345\nhard: true\ngamma: 2\n")
    engine, options = cfgmod.resolve(cls, preset="quick", sets=[f"@{preset}", "beta=0.5"], task="apr", cli={})
    assert engine["lr"] == 0.00123456789012345 and options["hard"] is True
    assert options["gamma"] == 2.0 and isinstance(options["gamma"], float) and options["beta"] == 0.5
    for text, message in (
        ("lrr: 0.1\n", "unknown option 'lrr'"),
        ("- 1\n", "expected a mapping"),
        ("lr: [1, 2]\n", "field 'lr': expected a single value"),
        ("hard: maybe\n", "expected bool"),
    ):
        preset.write_text(text)
        with pytest.raises(InputFileError) as err:
            cfgmod.resolve(cls, preset="quick", sets=[f"@{preset}"], task="apr", cli={})
        assert str(err.value).startswith(str(preset)) and message in str(err.value)
    with pytest.raises(InputFileError, match="cannot read the options file"):
        cfgmod.resolve(cls, preset="quick", sets=[f"@{tmp_path / 'none.yaml'}"], task="apr", cli={})


# ----------------------------------------------------------------------------- the command line


def test_methods_name_lists_options_and_space():
    res = runner.invoke(app, ["methods", "apr-rpr-pgo"])
    assert res.exit_code == 0, res.output
    line = next(ln for ln in res.output.splitlines() if " alpha " in ln)
    assert "1.0" in line and "float in [0.1, 10.0], log scale" in line
    assert "lr (engine)" in res.output
    data = json.loads(runner.invoke(app, ["methods", "ssf", "-f", "json"]).output)
    rows = {r["name"]: r for r in data["options"]}
    assert rows["hard"]["search"] == "one of false, true" and rows["steps"]["search"] is None
    res = runner.invoke(app, ["methods", "nope"])
    assert res.exit_code == 1 and "unknown method 'nope'" in res.output


def test_without_optuna_the_command_says_how_to_install_it(tiny, monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)  # import optuna -> ImportError
    res = runner.invoke(app, ["tune", "-m", "imunet", "-d", "tiny"])
    assert res.exit_code == 1
    assert res.output.strip() == (
        'error: vibench tune needs Optuna: pip install "vibench[tune]" (or: pip install optuna)'
    )


def test_tune_help_imports_neither_optuna_nor_torch():
    code = (
        "import sys\nfrom vibench.cli import app\n"
        "try:\n    app(['tune', '--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('optuna', 'torch') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "vibench tune show STUDY" in out.stdout and out.stdout.strip().endswith("[]")


@pytest.mark.parametrize(
    "args,message",
    [
        (["--address", "127.0.0.1:6379"], "--address needs --executor ray"),
        (["--executor", "dask"], "unknown executor 'dask'"),
        (["--set", "lr=0.01"], "--set lr: fixes a searched parameter"),
        (["--set", "lrr=0.01"], "unknown option 'lrr'"),
        (["--trials", "0"], "--trials 0: expected at least 1"),
        (["--pruner", "hyperband"], "unknown pruner 'hyperband'"),
        (["--timeout", "soon"], "--timeout soon: expected a duration"),
        (["--task", "apr"], "does not support task 'apr'"),
        (["--storage", "nosuchdb://x"], "--storage nosuchdb://x: cannot open (NoSuchModuleError"),
    ],
)
def test_bad_tune_options_are_one_line_errors(tiny, args, message):
    pytest.importorskip("optuna")
    res = runner.invoke(app, ["tune", "-m", "imunet", "-d", "tiny", "--out", str(tiny / "tune"), *args])
    assert res.exit_code == 1 and message in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not (tiny / "tune").exists()


def test_ray_executor_without_ray_says_how_to_install_it(tiny, monkeypatch):
    pytest.importorskip("optuna")
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    res = runner.invoke(
        app, ["tune", "-m", "imunet", "-d", "tiny", "--executor", "ray", "--out", str(tiny / "tune")]
    )
    assert res.exit_code == 1
    assert res.output.strip() == "error: --executor ray needs Ray: pip install 'vibench[ray]'"
    assert not (tiny / "tune").exists()


def test_bad_space_file_and_spaceless_method(tiny):
    pytest.importorskip("optuna")
    space = tiny / "space.yaml"
    space.write_text("dropout: {low: 0.5, high: 0.1}\n")
    res = runner.invoke(
        app, ["tune", "-m", "imunet", "-d", "tiny", "--space", str(space), "--out", str(tiny / "tune")]
    )
    assert res.exit_code == 1
    assert res.output.strip() == (f"error: {space}: field 'dropout': low (0.5) must be below high (0.1)")
    res = runner.invoke(app, ["tune", "-m", "mean-pose", "-d", "tiny", "--out", str(tiny / "tune")])
    assert res.exit_code == 1 and "method 'mean-pose' declares no search space" in res.output
    res = runner.invoke(app, ["tune", "show", str(tiny / "nowhere")])
    assert res.exit_code == 1 and "no study at" in res.output
    assert not (tiny / "tune").exists()


# ----------------------------------------------------------------------------- studies


def _best_val(run_dir: Path, key: str = "val_dp_median") -> float:
    with open(run_dir / "metrics.csv", encoding="utf-8") as fh:
        return min(float(r[key]) for r in csv.DictReader(fh))


@pytest.mark.slow
def test_killed_study_resumes_to_its_trial_count_without_the_test_split(tiny):
    optuna = pytest.importorskip("optuna")
    hide_test_split(tiny)
    out = tiny / "tune"
    cmd = [
        sys.executable,
        "-m",
        "vibench",
        "tune",
        "-m",
        "imunet",
        "-d",
        "tiny",
        "--trials",
        "4",
        "--out",
        str(out),
        "--heartbeat",
        "1",
        "--pruner",
        "none",
        "--seed",
        "3",
        *(a for s in LONG_TRIAL_SETS for a in ("--set", s)),
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        cmd, cwd=tiny, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    db = out / "imunet-tiny-rpr" / "study.db"
    url = f"sqlite:///{db.resolve()}"
    states: list[str] = []
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            try:  # plain sqlite: quicker than Optuna, so the third trial is caught running
                with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1) as con:
                    states = [r[0] for r in con.execute("SELECT state FROM trials ORDER BY number")]
                    beating = con.execute(
                        "SELECT COUNT(*) FROM trials JOIN trial_heartbeats USING (trial_id) "
                        "WHERE state = 'RUNNING'"
                    ).fetchone()[0]
                    sampled = con.execute(
                        "SELECT COUNT(*) FROM trials JOIN trial_params USING (trial_id) "
                        "WHERE state = 'RUNNING'"
                    ).fetchone()[0]
            except sqlite3.Error:  # not created yet, or the writer holds the lock
                continue
            # mid-trial, training: Optuna finds a trial stale by its heartbeat, written just
            # after the trial starts (a process killed before its first beat leaves it RUNNING),
            # and retries it with the parameters it had sampled
            if states.count("COMPLETE") == 2 and "RUNNING" in states and beating and sampled == 2:
                os.kill(proc.pid, signal.SIGKILL)  # mid-trial: its heartbeat stops
                break
    finally:
        if proc.poll() is None and states.count("COMPLETE") != 2:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    assert states == ["COMPLETE", "COMPLETE", "RUNNING"], (states, proc.stderr.read().decode())
    assert proc.returncode == -signal.SIGKILL
    time.sleep(2.5)  # two heartbeats: the killed trial is stale
    rerun = subprocess.run(
        [*cmd, "--jobs", "2"], cwd=tiny, env=env, capture_output=True, text=True, timeout=300
    )
    assert rerun.returncode == 0, rerun.stderr
    assert "study 'imunet-tiny-rpr': 3 of 4 trials finished" in rerun.stderr

    study = optuna.load_study(study_name="imunet-tiny-rpr", storage=url)
    trials = study.trials
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE", "FAIL", "COMPLETE"]
    assert trials[3].params == trials[2].params  # the killed trial retried with its parameters
    assert "killed or stale" in rerun.stderr
    from vibench.engine.threads import threads_per_job

    assert trials[3].user_attrs["threads"] == threads_per_job(2)
    for t in (trials[0], trials[1], trials[3]):
        run_dir = tiny / t.user_attrs["run_dir"]
        config = json.loads((run_dir / "config.json").read_text())
        assert config["engine"]["lr"] == t.params["lr"]
        assert config["options"]["dropout"] == t.params["dropout"]
        assert config["engine"]["epochs"] == 4 and config["test_sequences"] == ["s2"]
        assert t.value == pytest.approx(_best_val(run_dir), rel=1e-12)
        assert not (run_dir / "predictions").exists() and not (run_dir / "results.json").exists()
    assert len({json.dumps(t.params) for t in trials[:3]}) == 3
    assert not (tiny / "tiny" / "s2").exists()  # the test split was never needed, nor recreated

    best = min((t for t in trials if t.state.name == "COMPLETE"), key=lambda t: t.value)
    preset = out / "imunet-tiny-rpr" / "best.yaml"
    assert yaml.safe_load(preset.read_text()) == best.params
    assert f"trial {best.number}, validation error" in preset.read_text()
    engine, options = cfgmod.resolve(
        method_class("imunet")[1], preset="paper", sets=[f"@{preset}"], task="rpr", cli={}
    )
    assert engine["lr"] == best.params["lr"] and options["dropout"] == best.params["dropout"]

    res = runner.invoke(app, ["tune", "show", str(out / "imunet-tiny-rpr"), "-f", "json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["counts"] == {"complete": 3, "fail": 1} and data["best"] == best.number
    assert [h["trial"] for h in data["best_trials"]] == [
        t.number for t in sorted(trials, key=lambda t: t.value or 1e9) if t.value is not None
    ]
    assert set(data["importances"]) == {"lr", "dropout"}
    assert sum(data["importances"].values()) == pytest.approx(1.0)
    assert [h["best_so_far"] for h in data["history"]][-1] == best.value
    res = runner.invoke(app, ["tune", "show", "imunet-tiny-rpr", "--out", str(out)])
    assert res.exit_code == 0 and "parameter importances" in res.output and "history" in res.output
    # a third run finds the study complete and trains nothing more
    again = subprocess.run(cmd, cwd=tiny, env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "4 of 4 trials finished" in again.stderr
    assert len(optuna.load_study(study_name="imunet-tiny-rpr", storage=url).trials) == 4
    # the same study with another space is refused
    space = tiny / "space.yaml"
    space.write_text("lr: {low: 1.0e-4, high: 1.0e-2, log: true}\n")
    other = subprocess.run(
        [*cmd, "--space", str(space)], cwd=tiny, env=env, capture_output=True, text=True, timeout=300
    )
    assert other.returncode == 1 and "was started with space" in other.stderr


def test_failed_trial_is_recorded_pruned_trial_keeps_its_run_folder(tiny):
    optuna = pytest.importorskip("optuna")
    from optuna.distributions import CategoricalDistribution

    from vibench.tune.study import TuneRequest, open_study, plan, tune

    hide_test_split(tiny)
    space = tiny / "space.yaml"
    space.write_text("lr_schedule: {choices: [constant, bogus]}\n")  # 'bogus' fails in the run
    run = RunRequest(method="imunet", dataset="tiny", sets=list(TRIAL_SETS))
    req = TuneRequest(run=run, trials=7, space_file=str(space), out=str(tiny / "tune"), quiet=True)
    study = open_study(plan(req), create=True)
    dist = {"lr_schedule": CategoricalDistribution(["constant", "bogus"])}
    for _ in range(5):  # the median pruner's start-up trials: error 0 at every epoch
        study.add_trial(
            optuna.trial.create_trial(
                params={"lr_schedule": "constant"},
                distributions=dist,
                value=0.0,
                intermediate_values={1: 0.0, 2: 0.0},
            )
        )
    study.enqueue_trial({"lr_schedule": "bogus"})
    study.enqueue_trial({"lr_schedule": "constant"})
    result = tune(req)
    assert result.finished == 7 and result.best.number == 0
    trials = optuna.load_study(study_name=result.plan.name, storage=result.plan.storage_url).trials
    failed, pruned = trials[5], trials[6]
    assert failed.state.name == "FAIL"
    assert "unknown lr_schedule 'bogus'" in failed.user_attrs["error"]
    assert pruned.state.name == "PRUNED" and list(pruned.intermediate_values) == [1]
    run_dir = Path(pruned.user_attrs["trial_dir"]) / "tiny" / "default" / "rpr" / "imunet" / "seed-0"
    with open(run_dir / "metrics.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["epoch"] for r in rows] == ["1"]
    assert float(rows[0]["val_dp_median"]) == pytest.approx(pruned.intermediate_values[1])
    assert (run_dir / "config.json").exists() and (run_dir / "checkpoints" / "last.pt").exists()
    assert not (run_dir / "results.json").exists()
    assert yaml.safe_load(result.preset_file.read_text()) == {"lr_schedule": "constant"}


def test_parse_duration():
    from vibench.tune.study import parse_duration

    assert [parse_duration(t) for t in ("90", "90s", "30m", "2h", "1h30m", None)] == [
        90,
        90,
        1800,
        7200,
        5400,
        None,
    ]
    with pytest.raises(VibenchError):
        parse_duration("2 days")


@pytest.mark.slow
def test_parallel_jobs_share_the_study_and_best_yaml_trains(tiny):
    optuna = pytest.importorskip("optuna")
    from vibench.engine.threads import threads_per_job

    out = tiny / "tune"
    cmd = [
        sys.executable,
        "-m",
        "vibench",
        "tune",
        "-m",
        "imunet",
        "-d",
        "tiny",
        "--trials",
        "2",
        "--jobs",
        "2",
        "--out",
        str(out),
        "--study",
        "par",
        "--pruner",
        "none",
        *(a for s in LONG_TRIAL_SETS for a in ("--set", s)),
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, cwd=tiny, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "best parameters: " in proc.stdout
    study = optuna.load_study(study_name="par", storage=f"sqlite:///{out / 'par' / 'study.db'}")
    trials = study.trials
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE"]  # no more than asked
    assert [t.user_attrs["threads"] for t in trials] == [threads_per_job(2)] * 2
    a, b = trials
    assert a.datetime_start < b.datetime_complete and b.datetime_start < a.datetime_complete, (
        "the two trials ran one after the other, not in parallel processes"
    )
    assert a.params != b.params  # each worker samples its own stream

    preset = out / "par" / "best.yaml"
    res = runner.invoke(
        app,
        [
            "train",
            "-m",
            "imunet",
            "-d",
            "tiny",
            "--set",
            f"@{preset}",
            *(a for s in TRIAL_SETS for a in ("--set", s)),
            "--no-eval",
            "-q",
            "--out",
            str(tiny / "runs"),
        ],
    )
    assert res.exit_code == 0, res.output
    config = json.loads(
        (tiny / "runs" / "tiny" / "default" / "rpr" / "imunet" / "seed-0" / "config.json").read_text()
    )
    best = min(trials, key=lambda t: t.value)
    assert config["engine"]["lr"] == best.params["lr"]
    assert config["options"]["dropout"] == best.params["dropout"]


#: the trials both executors run (enqueued), so their studies can be compared value for value
RAY_PARAMS = [{"lr": 0.001, "dropout": 0.1}, {"lr": 0.003, "dropout": 0.3}, {"lr": 0.0003, "dropout": 0.0}]


@pytest.mark.slow
def test_trials_on_a_local_ray_end_like_the_local_executors(tiny):
    """Three cheap imunet trials, two at once, with ``--executor local`` and on a local Ray (as
    the bench's Ray test: cheapest method, tiny budget, one Ray start): the same trials, values
    and best.yaml, and the Ray trials ran in parallel with the bench's thread limit."""
    optuna = pytest.importorskip("optuna")
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'vibench[ray]')")
    from vibench.engine.threads import threads_per_job
    from vibench.tune.study import TuneRequest, open_study, plan

    hide_test_split(tiny)
    studies, presets = {}, {}
    for executor in ("local", "ray"):
        out = tiny / executor
        args = [
            "tune",
            "-m",
            "imunet",
            "-d",
            "tiny",
            "--trials",
            "3",
            "--jobs",
            "2",
            "--executor",
            executor,
            "--out",
            str(out),
            "--study",
            "s",
            "--pruner",
            "none",
            *(a for s in TRIAL_SETS for a in ("--set", s)),
        ]
        req = TuneRequest(
            run=RunRequest(method="imunet", dataset="tiny", sets=list(TRIAL_SETS)),
            trials=3,
            study="s",
            out=str(out),
            pruner="none",
        )
        study = open_study(plan(req), create=True)
        for params in RAY_PARAMS:
            study.enqueue_trial(params)
        if executor == "ray":
            ray.init(num_cpus=2 * threads_per_job(2), include_dashboard=False, log_to_driver=False)
        try:
            res = runner.invoke(app, args)
        finally:
            if executor == "ray":
                ray.shutdown()
        assert res.exit_code == 0, res.output
        assert "study 's': 3 trials, best trial" in res.output
        studies[executor] = optuna.load_study(
            study_name="s", storage=f"sqlite:///{out / 's' / 'study.db'}"
        ).trials
        presets[executor] = (out / "s" / "best.yaml").read_text()
        if executor == "ray":
            assert f"ray: 3 trial task(s), {threads_per_job(2)} CPU(s) each, up to 2 at once" in res.output
            assert sum(ln.startswith("trial ") for ln in res.output.splitlines()) == 3
    local, on_ray = studies["local"], studies["ray"]
    assert [t.state.name for t in on_ray] == ["COMPLETE"] * 3
    assert sorted((t.params["lr"], t.value) for t in on_ray) == sorted(
        (t.params["lr"], t.value) for t in local
    )
    assert [t.user_attrs["threads"] for t in on_ray] == [threads_per_job(2)] * 3
    a, b = sorted(on_ray, key=lambda t: t.datetime_start)[:2]
    assert b.datetime_start < a.datetime_complete, "the Ray trials ran one after the other"
    for t in on_ray:  # each trial a run folder in the study folder, written by its Ray worker
        run_dir = Path(t.user_attrs["run_dir"])
        assert run_dir.is_relative_to((tiny / "ray" / "s" / "trials").resolve())
        assert t.value == pytest.approx(_best_val(run_dir), rel=1e-12)
        assert not (run_dir / "results.json").exists()
    # best.yaml: the same parameters and comments, but for the study folder each names
    assert presets["ray"] == presets["local"].replace(str(tiny / "local"), str(tiny / "ray"))
    best = min(on_ray, key=lambda t: t.value)
    assert yaml.safe_load(presets["ray"]) == best.params


def test_trial_lines_show_values_as_people_read_them():
    """Printed trials show 4 significant digits; the preset keeps the exact value (format_value)."""
    from types import SimpleNamespace

    from vibench.tune.space import format_value, shown_value
    from vibench.tune.study import trial_line

    lr = 0.00031622776601683794
    trial = SimpleNamespace(
        number=3,
        params={"lr": lr, "dropout": 0.5, "fusion": "ssf", "amp": True},
        state=SimpleNamespace(name="COMPLETE"),
        value=0.012345678901234,
        user_attrs={"best_epoch": 7},
    )
    line = trial_line(trial)
    assert line == "trial 3: 0.0123457 (epoch 7); lr=0.0003162, dropout=0.5, fusion=ssf, amp=true"
    assert shown_value(lr) == "0.0003162" and float(format_value(lr)) == lr
