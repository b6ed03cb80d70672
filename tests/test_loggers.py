"""Epoch loggers: ``--log tensorboard`` writes event files that TensorBoard's own reader gives
back with the values of metrics.csv and the run's settings as hparams; a resumed run logs every
epoch once; a missing package and an unknown logger are one line each."""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")

from typer.testing import CliRunner  # noqa: E402

from conftest import TINY_SETS  # noqa: E402
from vibench.cli import app  # noqa: E402
from vibench.engine import loggers  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402
from vibench.errors import InputFileError, VibenchError  # noqa: E402

runner = CliRunner()
RUN = Path("tiny/default/rpr/imunet/seed-0")
SETS = sum((["--set", s] for s in TINY_SETS), [])
#: metrics.csv columns and the tags they are logged under
COLUMNS = {
    "train_loss": "train/loss",
    "val_dp_median": "val/dp_median",
    "val_loss": "val/loss",
    "lr": "train/lr",
    "samples_per_s": "speed/samples_per_s",
    "data_wait_share": "speed/data_wait_share",
    "train_seconds": "time/train_seconds",
    "val_seconds": "time/val_seconds",
}


def _train(tiny: Path, *extra: str):
    return runner.invoke(
        app,
        ["train", "-m", "imunet", "-d", "tiny", "--epochs", "2", "--batch-size", "8", "-q", "--no-eval"]
        + ["--out", str(tiny / "runs"), *SETS, *extra],
    )


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / "metrics.csv", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _accumulator(run: Path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run / "tensorboard"))
    acc.Reload()
    return acc


def _raw_pairs(run: Path) -> list[tuple[str, int]]:
    """Every (tag, step) of the event files, duplicates kept (the accumulator may hide them)."""
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    return [
        (value.tag, int(event.step))
        for path in sorted((run / "tensorboard").glob("events.out.tfevents.*"))
        for event in EventFileLoader(str(path)).Load()
        for value in event.summary.value
    ]


def _hparams(acc) -> tuple[dict[str, object], list[str]]:
    from tensorboard.plugins.hparams import plugin_data_pb2

    content = acc.PluginTagToContent("hparams")
    start = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/session_start_info"])
    experiment = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/experiment"])
    values = {}
    for key, value in start.session_start_info.hparams.items():
        kind = value.WhichOneof("kind")
        values[key] = getattr(value, kind)
    return values, [m.name.tag for m in experiment.experiment.metric_infos]


def _assert_events_hold_the_csv(run: Path) -> None:
    acc = _accumulator(run)
    rows = _rows(run)
    assert [int(r["epoch"]) for r in rows] == [1, 2]
    for column, tag in COLUMNS.items():
        logged = [(e.step, e.value) for e in acc.Scalars(tag)]
        want = [(int(r["epoch"]), float(r[column])) for r in rows]
        assert [s for s, _ in logged] == [s for s, _ in want], tag
        # event files hold float32
        assert [v for _, v in logged] == pytest.approx([v for _, v in want], rel=1e-6), tag
    best = [float(r["val_dp_median"]) for r in rows if r["best"] == "True"][-1]
    assert acc.Scalars("best/dp_median")[-1].value == pytest.approx(best, rel=1e-6)
    pairs = _raw_pairs(run)
    assert len(pairs) == len(set(pairs)), "an epoch logged twice"


def test_tensorboard_events_hold_the_values_of_metrics_csv_and_the_hparams(tiny):
    res = _train(tiny, "--log", "tensorboard", "--log", "csv", "--set", "dropout=0.25")
    assert res.exit_code == 0, res.output
    run = tiny / "runs" / RUN
    _assert_events_hold_the_csv(run)
    values, metrics = _hparams(_accumulator(run))
    assert values["method"] == "imunet" and values["dataset"] == "tiny" and values["task"] == "rpr"
    assert values["lr"] == pytest.approx(1e-4) and values["batch_size"] == 8 and values["epochs"] == 2
    assert values["dropout"] == pytest.approx(0.25)  # a method option
    assert values["max_batches"] == 2 and values["seed"] == 0
    assert metrics == ["best/dp_median", "val/dp_median"]  # the selection metric


def test_without_log_there_is_no_event_folder_and_resume_adds_the_whole_history_once(tiny):
    assert _train(tiny).exit_code == 0
    run = tiny / "runs" / RUN
    assert not (run / "tensorboard").exists()
    # a finished run resumed with the logger: no epoch trained, the history from last.pt logged
    res = _train(tiny, "--resume", "--log", "tensorboard")
    assert res.exit_code == 0, res.output
    _assert_events_hold_the_csv(run)
    # again: nothing is added twice (hparams neither)
    assert _train(tiny, "--resume", "--log=csv,tensorboard").exit_code == 0
    _assert_events_hold_the_csv(run)
    assert [t for t, _ in _raw_pairs(run)].count("_hparams_/session_start_info") == 1


class _StopAtEpoch:
    """A progress hook that stops the run (Ctrl-C) when epoch ``stop`` starts."""

    def __init__(self, stop: int) -> None:
        self.stop = stop

    def start_epoch(self, epoch: int, epochs: int, batches: int) -> None:
        if epoch == self.stop:
            raise KeyboardInterrupt

    def batch(self, done: int, loss: float, rate: float) -> None:
        pass

    def end_epoch(self, row: dict, key: str) -> None:
        pass


def test_an_interrupted_run_resumed_logs_each_epoch_once(tiny):
    def request(**kw) -> RunRequest:
        return RunRequest.of(
            "imunet",
            "tiny",
            epochs=2,
            batch_size=8,
            sets=TINY_SETS,
            out=tiny / "runs",
            quiet=True,
            evaluate=False,
            log=["tensorboard"],
            **kw,
        )

    first = train(request(), progress=_StopAtEpoch(2))
    assert first.interrupted
    run = tiny / "runs" / RUN
    assert sorted({s for t, s in _raw_pairs(run) if t == "train/loss"}) == [1]
    assert not train(request(resume=True)).interrupted
    _assert_events_hold_the_csv(run)


def test_a_fresh_run_replaces_the_events_of_an_unfinished_one(tiny):
    run = tiny / "runs" / RUN
    (run / "tensorboard").mkdir(parents=True)
    (run / "tensorboard" / "events.out.tfevents.0.stale").write_bytes(b"old")
    assert _train(tiny, "--log", "tensorboard").exit_code == 0
    assert not (run / "tensorboard" / "events.out.tfevents.0.stale").exists()
    _assert_events_hold_the_csv(run)


def test_a_missing_tensorboard_is_one_line_with_the_install_hint(tiny, monkeypatch):
    monkeypatch.setitem(sys.modules, "tensorboard", None)  # import tensorboard raises ImportError
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)
    res = _train(tiny, "--log", "tensorboard")
    assert res.exit_code == 1
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines == [
        "error: --log tensorboard needs the tensorboard package: pip install 'vibench[tensorboard]'"
    ], res.stderr
    assert not (tiny / "runs").exists()
    # without --log tensorboard nothing needs it
    assert _train(tiny, "--log", "csv").exit_code == 0
    assert not (tiny / "runs" / RUN / "tensorboard").exists()


@pytest.mark.parametrize(
    ("values", "names"),
    [
        (None, ()),
        ("tensorboard", ("tensorboard",)),
        (["tensorboard,csv"], ("tensorboard", "csv")),
        (["csv", "tensorboard", " csv "], ("csv", "tensorboard")),
        ([""], ()),
    ],
)
def test_logger_names_take_the_repeated_and_comma_forms(values, names):
    assert loggers.logger_names(values) == names


def test_an_unknown_logger_suggests_the_closest():
    with pytest.raises(VibenchError, match=r"unknown logger 'tensorbord'; did you mean 'tensorboard'"):
        loggers.logger_names(["csv,tensorbord"])


@pytest.mark.parametrize(
    ("column", "tag"),
    [
        ("train_loss", "train/loss"),
        ("lr", "train/lr"),
        ("val_p_median", "val/p_median"),
        ("val_seconds", "time/val_seconds"),
        ("seconds", "time/seconds"),
        ("data_wait_share", "speed/data_wait_share"),
        ("gyro_bias_x", "method/gyro_bias_x"),
        ("epoch", None),
        ("best", None),
    ],
)
def test_columns_become_grouped_tags(column, tag):
    assert loggers.tag(column) == tag


def test_experiment_files_name_loggers_for_every_run(tiny, monkeypatch):
    from vibench.bench import child
    from vibench.bench.experiment import load_experiment
    from vibench.bench.plan import expand

    exp = tiny / "exp.yaml"
    body = (
        "datasets: [tiny]\ntasks: [rpr]\nseeds: [0]\nmethods: [imunet]\n"
        "set: {epochs: 1, batch_size: 8, image_size: 32, max_batches: 2, eval_batch_size: 16}\n"
    )
    exp.write_text(body + "log: [tensorboard]\n")
    (run,) = expand(load_experiment(exp), tiny / "bench")
    assert run.as_dict()["log"] == ["tensorboard"]
    assert child.run_job({**run.as_dict(), "threads": 1}) == 0
    assert any((run.path / "tensorboard").glob("events.out.tfevents.*"))
    # the logger is not part of the configuration: the same run folder without it
    exp.write_text(body)
    (plain,) = expand(load_experiment(exp), tiny / "bench")
    assert plain.path == run.path and plain.as_dict()["log"] == []
    exp.write_text(body + "log: tensorbord\n")
    with pytest.raises(InputFileError, match=r"exp.yaml: log: unknown logger 'tensorbord'"):
        load_experiment(exp)
    exp.write_text(body + "log: {tensorboard: true}\n")
    with pytest.raises(InputFileError, match=r"exp.yaml: log: expected a logger name"):
        load_experiment(exp)
    monkeypatch.setitem(sys.modules, "tensorboard", None)
    exp.write_text(body + "log: [tensorboard]\n")
    with pytest.raises(InputFileError, match=r"log: tensorboard needs the tensorboard package: pip install"):
        load_experiment(exp)


def test_tune_trials_keep_the_loggers():
    pytest.importorskip("optuna")
    from vibench.tune.study import TuneRequest, plan, trial_request

    req = TuneRequest(run=RunRequest.of("imunet", "synthetic", log="tensorboard"), trials=1)
    trial = trial_request(plan(req), 3, {"lr": 1e-3})
    assert trial.log == ["tensorboard"] and trial.out.name == "trial-0003"
    with pytest.raises(VibenchError, match="unknown logger"):
        plan(TuneRequest(run=RunRequest.of("imunet", "synthetic", log=["tb"]), trials=1))


def test_hparam_values_are_what_tensorboard_takes():
    assert loggers.hparam_value(3) == 3 and loggers.hparam_value("x") == "x"
    assert loggers.hparam_value([1, 2]) == "1,2" and loggers.hparam_value(None) == "null"
    assert math.isnan(loggers.hparam_value(math.nan))
