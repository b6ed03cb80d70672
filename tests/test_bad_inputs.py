"""Bad input to every command: a one-line error naming the file or option, never a traceback.

A table of named cases, each a command line built on a tiny world (a tiny EuRoC-layout dataset,
two trajectories, one result file, one trained run) that is made once per module. Every case must
exit non-zero, print no traceback, print at most three error lines on stderr that name the
file/option at fault, and leave no output file and no ``*.tmp`` behind. Most cases run in-process
through typer's CliRunner (an exception escaping the command counts as a traceback); the ones whose
exit path matters (``python -m vibench``'s own start, plugin entry points) run as real processes.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from typer.testing import CliRunner

from vibench.cli import app
from vibench.testing import smooth_trajectory, write_tiny_dataset
from vibench.trajectory import write_tum

ROOT = Path(__file__).resolve().parents[1]
MAX_ERROR_LINES = 3


@dataclass
class World:
    """What the cases corrupt: built once per module."""

    root: Path
    datasets: Path  # datasets.yaml of the tiny dataset
    gt: Path  # a TUM ground truth
    est: Path  # a TUM estimate of it (no header)
    results: Path  # a vibench eval --format json record file
    run: Path  # a trained run folder (imunet, 1 epoch, no predictions)


@dataclass
class Bad:
    """A bad command line: ``args``, a text the error must show, what must not be written."""

    args: list[str]
    names: str
    outputs: list[Path] = field(default_factory=list)
    process: bool = False  # run as `python -m vibench` in a child process


CASES: dict[str, Callable[[World, Path], Bad]] = {}


def case(name: str) -> Callable[[Callable[[World, Path], Bad]], Callable[[World, Path], Bad]]:
    def register(build: Callable[[World, Path], Bad]) -> Callable[[World, Path], Bad]:
        assert name not in CASES, name
        CASES[name] = build
        return build

    return register


def _bytes(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)  # a new file: never write through a link into the world's
    path.write_bytes(data)
    return path


def _text(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    path.write_text(text)
    return path


BINARY = bytes(range(256)) * 4 + b"\x00\xff\xfe"
GOOD_TUM_LINE = "1.0 0 0 0 0 0 0 1\n"


# ------------------------------------------------------------------------------ datasets.yaml


def _yaml_with(w: World, d: Path, old: str, new: str) -> Path:
    text = w.datasets.read_text()
    assert old in text, (old, text)
    return _text(d / "bad.yaml", text.replace(old, new))


def _yaml_extra(w: World, d: Path, lines: str) -> Path:
    """The tiny entry with extra fields appended (indented under it)."""
    return _text(d / "bad.yaml", w.datasets.read_text() + lines)


def _datasets(path: Path, names: str | None = None) -> Bad:
    return Bad(["datasets", "--datasets", str(path)], names or path.name)


YAML_CASES: dict[str, Callable[[World, Path], Path]] = {
    "rates-not-mapping": lambda w, d: _yaml_with(
        w, d, "rates: {camera: 20, imu: 200, groundtruth: 200}", "rates: fast"
    ),
    "rates-value-text": lambda w, d: _yaml_with(
        w, d, "rates: {camera: 20, imu: 200, groundtruth: 200}", "rates: {camera: fast, imu: 200}"
    ),
    "rates-value-list": lambda w, d: _yaml_with(
        w, d, "rates: {camera: 20, imu: 200, groundtruth: 200}", "rates: {camera: [20]}"
    ),
    "validation-list": lambda w, d: _yaml_extra(w, d, "    validation: [0.1]\n"),
    "validation-fraction-text": lambda w, d: _yaml_extra(w, d, "    validation: {fraction: most}\n"),
    "validation-fraction-1": lambda w, d: _yaml_extra(w, d, "    validation: {fraction: 1.5}\n"),
    "splits-list": lambda w, d: _text(
        d / "bad.yaml", w.datasets.read_text().split("    splits:")[0] + "    splits: [apr, rpr]\n"
    ),
    "split-train-number": lambda w, d: _yaml_with(
        w, d, "apr: {default: {train: ['s1']", "apr: {default: {train: 5"
    ),
    "split-val-fraction-text": lambda w, d: _yaml_with(
        w, d, "apr: {default: {train: ['s1']", "apr: {default: {val_fraction: some, train: ['s1']"
    ),
    "split-unknown-sequence": lambda w, d: _yaml_with(
        w, d, "apr: {default: {train: ['s1']", "apr: {default: {train: ['s9']"
    ),
    "split-task-unknown": lambda w, d: _yaml_with(w, d, "      rpr: {default:", "      xyz: {default:"),
    "options-list": lambda w, d: _yaml_extra(w, d, "    options: [1, 2, 3]\n"),
    "options-text": lambda w, d: _yaml_extra(w, d, "    options: fast\n"),
    "recipe-text": lambda w, d: _yaml_extra(w, d, "    recipe: abc\n"),
    "recipe-list": lambda w, d: _yaml_extra(w, d, "    recipe: [[1, 2], [3]]\n"),
    "sequences-empty": lambda w, d: _yaml_with(w, d, "sequences: ['s1', 's2']", "sequences: []"),
    "sequences-number": lambda w, d: _yaml_with(w, d, "sequences: ['s1', 's2']", "sequences: 7"),
    "entry-not-mapping": lambda w, d: _text(d / "bad.yaml", "datasets:\n  tiny: 5\n"),
    "datasets-a-list": lambda w, d: _text(d / "bad.yaml", "datasets: [tiny]\n"),
    "unknown-field": lambda w, d: _yaml_extra(w, d, "    sequnces: [s1]\n"),
    "duplicate-dataset": lambda w, d: _text(
        d / "bad.yaml", w.datasets.read_text() + w.datasets.read_text().split("\n", 1)[1]
    ),
    "duplicate-field": lambda w, d: _yaml_extra(w, d, "    loader: euroc\n"),
    "not-yaml": lambda w, d: _text(d / "bad.yaml", "datasets:\n  tiny: {loader: [\n"),
    "binary": lambda w, d: _bytes(d / "bad.yaml", BINARY),
    "zero-bytes-top-level-text": lambda w, d: _text(d / "bad.yaml", "just words\n"),
}

YAML_CASES.update(
    {
        "sequence-folder-escapes": lambda w, d: _yaml_with(
            w, d, "sequences: ['s1', 's2']", "sequences: {s1: ../../s1, s2: s2}"
        ),
        "sequence-name-with-slash": lambda w, d: _yaml_with(
            w, d, "sequences: ['s1', 's2']", "sequences: {a/s1: s1, s2: s2}"
        ),
        "split-name-with-slash": lambda w, d: _yaml_with(w, d, "apr: {default:", "apr: {de/fault:"),
        "folder-name-absolute": lambda w, d: _yaml_with(
            w, d, "sequences: ['s1', 's2']", "sequences: {s1: /etc, s2: s2}"
        ),
    }
)

for _name, _make in YAML_CASES.items():
    case(f"datasets-yaml-{_name}")(lambda w, d, _make=_make: _datasets(_make(w, d)))


@case("datasets-yaml-is-a-folder")
def _(w, d):
    (d / "folder.yaml").mkdir()
    return _datasets(d / "folder.yaml")


@case("datasets-yaml-missing")
def _(w, d):
    return _datasets(d / "absent.yaml")


@case("data-check-yaml-rates-text")
def _(w, d):
    path = YAML_CASES["rates-value-text"](w, d)
    return Bad(["data", "check", "tiny", "--datasets", str(path)], path.name)


@case("train-yaml-options-list")
def _(w, d):
    path = YAML_CASES["options-list"](w, d)
    out = d / "runs"
    return Bad(
        ["train", "-m", "imunet", "-d", "tiny", "--datasets", str(path), "--out", str(out), "-q"],
        path.name,
        [out],
    )


@case("datasets-yaml-binary-process")
def _(w, d):
    path = _bytes(d / "bad.yaml", BINARY)
    return Bad(["datasets", "--datasets", str(path)], path.name, process=True)


# ------------------------------------------------------------------------------ eval


def _eval(
    w: World,
    est: Path,
    *extra: str,
    gt: Path | None = None,
    names: str | None = None,
    outputs: list[Path] | None = None,
    out: Path | None = None,
) -> Bad:
    out = out if out is not None else est.parent / "results.json"
    args = ["eval", str(est), "--gt", str(gt or w.gt), "--out", str(out), *extra]
    return Bad(args, names or est.name, [out, *(outputs or [])])


@case("eval-missing-file")
def _(w, d):
    return _eval(w, d / "absent.tum")


@case("eval-zero-bytes")
def _(w, d):
    return _eval(w, _bytes(d / "empty.tum", b""))


@case("eval-only-comments")
def _(w, d):
    return _eval(w, _text(d / "comments.tum", "# sequence: s2\n# nothing else\n"))


@case("eval-binary")
def _(w, d):
    return _eval(w, _bytes(d / "binary.tum", BINARY))


@case("eval-truncated-last-line")
def _(w, d):
    text = w.est.read_text()
    return _eval(w, _text(d / "truncated.tum", text[: len(text) - 25]))


@case("eval-text-value")
def _(w, d):
    lines = w.est.read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split()[2], "abc", 1)
    return _eval(w, _text(d / "word.tum", "\n".join(lines) + "\n"))


@case("eval-nan-pose")
def _(w, d):
    lines = w.est.read_text().splitlines()
    parts = lines[4].split()
    parts[1] = "nan"
    lines[4] = " ".join(parts)
    return _eval(w, _text(d / "nan.tum", "\n".join(lines) + "\n"))


@case("eval-zero-quaternion")
def _(w, d):
    lines = w.est.read_text().splitlines()
    parts = lines[3].split()
    parts[4:8] = ["0", "0", "0", "0"]
    lines[3] = " ".join(parts)
    return _eval(w, _text(d / "zeroq.tum", "\n".join(lines) + "\n"))


@case("eval-euroc-garbage")
def _(w, d):
    return _eval(w, _text(d / "data.csv", "#timestamp,p_x\n123,abc\n"), "--est-format", "euroc")


@case("eval-kitti-wrong-columns")
def _(w, d):
    return _eval(w, _text(d / "poses.txt", "1 0 0 0 0 1 0\n"), "--est-format", "kitti")


@case("eval-scored-against-itself")
def _(w, d):
    est = shutil.copy(w.est, d / "est.tum")
    out = d / "results.json"
    return Bad(["eval", str(est), "--gt", str(d), "--out", str(out)], "est.tum", [out])


@case("info-missing-file")
def _(w, d):
    return Bad(["info", str(w.gt), str(d / "absent.tum")], "absent.tum")


@case("info-garbage-line")
def _(w, d):
    return Bad(["info", str(_text(d / "bad.tum", "1 2 3 4 5 6 7 x\n"))], "bad.tum")


@case("info-unknown-output-format")
def _(w, d):
    return Bad(["info", str(w.gt), "--format", "html"], "html")


@case("eval-no-ground-truth")
def _(w, d):
    est = shutil.copy(w.est, d / "est.tum")
    out = d / "results.json"
    return Bad(["eval", str(est), "--out", str(out)], "est.tum", [out])


@case("eval-kitti-times-missing")
def _(w, d):
    poses = _text(d / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n" * 3)
    return _eval(w, poses, "--est-format", "kitti", "--est-times", str(d / "times.txt"), names="times.txt")


@case("eval-sequence-header-escapes")
def _(w, d):
    (d / "gts").mkdir()
    est = _text(d / "est.tum", "# sequence: ../../etc/passwd\n" + w.est.read_text())
    return _eval(w, est, gt=d / "gts", names="sequence")


@case("eval-datasets-env-binary")
def _(w, d):
    os.environ["VIBENCH_DATASETS"] = str(_bytes(d / "env.yaml", BINARY))  # restored by the test
    est = _text(d / "est.tum", "# dataset: tiny\n# sequence: s2\n" + w.est.read_text())
    out = d / "results.json"
    return Bad(["eval", str(est), "--out", str(out)], "env.yaml", [out])


@case("eval-gt-missing")
def _(w, d):
    return _eval(w, Path(shutil.copy(w.est, d / "est.tum")), gt=d / "absent_gt.txt", names="absent_gt.txt")


@case("eval-gt-zero-bytes")
def _(w, d):
    return _eval(w, Path(shutil.copy(w.est, d / "est.tum")), gt=_bytes(d / "gt.txt", b""), names="gt.txt")


@case("eval-gt-binary")
def _(w, d):
    return _eval(w, Path(shutil.copy(w.est, d / "est.tum")), gt=_bytes(d / "gt.txt", BINARY), names="gt.txt")


@case("eval-gt-folder-without-match")
def _(w, d):
    (d / "gts").mkdir()
    _text(d / "gts" / "other.txt", GOOD_TUM_LINE)
    return _eval(w, Path(shutil.copy(w.est, d / "est.tum")), gt=d / "gts", names="gts")


@case("eval-no-overlap")
def _(w, d):
    lines = [ln for ln in w.est.read_text().splitlines() if not ln.startswith("#")]
    shifted = [" ".join([repr(float(ln.split()[0]) + 1e6), *ln.split()[1:]]) for ln in lines]
    return _eval(w, _text(d / "late.tum", "\n".join(shifted) + "\n"))


@case("eval-folder-without-trajectories")
def _(w, d):
    (d / "empty").mkdir()
    return _eval(w, d / "empty", names="empty", out=d / "results.json")


@case("eval-out-is-a-folder")
def _(w, d):
    (d / "out.json").mkdir()
    return Bad(
        ["eval", str(w.est), "--gt", str(w.gt), "--out", str(d / "out.json")], "--out", [d / "out.json" / "x"]
    )


@case("eval-out-under-a-file")
def _(w, d):
    blocker = _text(d / "blocker", "x")
    return Bad(
        ["eval", str(w.est), "--gt", str(w.gt), "--out", str(blocker / "r.json")],
        "blocker",
        [blocker / "r.json"],
    )


@case("eval-out-unknown-suffix")
def _(w, d):
    return Bad(["eval", str(w.est), "--gt", str(w.gt), "--out", str(d / "r.xyz")], "r.xyz", [d / "r.xyz"])


@case("eval-save-results-is-a-file")
def _(w, d):
    blocker = _text(d / "zips", "x")
    return Bad(
        ["eval", str(w.est), "--gt", str(w.gt), "--save-results", str(blocker), "--out", str(d / "r.json")],
        "--save-results",
        [d / "r.json"],
    )


@case("eval-save-results-under-a-file")
def _(w, d):
    blocker = _text(d / "blocker", "x")
    return Bad(
        ["eval", str(w.est), "--gt", str(w.gt), "--save-results", str(blocker / "zips")],
        "blocker",
        [blocker / "zips"],
    )


@case("eval-save-trajectories-under-a-file")
def _(w, d):
    blocker = _text(d / "blocker", "x")
    return Bad(
        [
            "eval",
            str(w.est),
            "--gt",
            str(w.gt),
            "--save-trajectories",
            str(blocker / "evo"),
            "--save-results",
            str(d / "zips"),
        ],
        "blocker",
        [blocker / "evo", d / "zips"],
    )


@case("eval-bad-estimate-with-save-trajectories")
def _(w, d):
    est = _bytes(d / "binary.tum", BINARY)
    return Bad(
        ["eval", str(est), "--gt", str(w.gt), "--save-trajectories", str(d / "evo")],
        "binary.tum",
        [d / "evo"],
    )


def _eval_option(*extra: str, names: str) -> Callable[[World, Path], Bad]:
    return lambda w, d: _eval(w, Path(shutil.copy(w.est, d / "est.tum")), *extra, names=names)


for _name, _extra, _names in [
    ("unknown-metric", ["-m", "atee"], "atee"),
    ("unknown-align", ["--align", "sim4"], "sim4"),
    ("unknown-format", ["--format", "yaml"], "yaml"),
    ("unknown-est-format", ["--est-format", "ply"], "ply"),
    ("unknown-sync", ["--sync", "closest"], "closest"),
    ("unknown-duplicates", ["--duplicates", "last"], "last"),
    ("unknown-delta-unit", ["--delta-unit", "km"], "km"),
    ("max-diff-nan", ["--max-diff", "nan"], "--max-diff"),
    ("max-diff-negative", ["--max-diff", "-1"], "--max-diff"),
    ("max-diff-text", ["--max-diff", "soon"], "--max-diff"),
    ("t-offset-nan", ["--t-offset", "nan"], "--t-offset"),
    ("delta-tol-zero", ["--delta-tol", "0"], "--delta-tol"),
    ("delta-zero", ["-m", "rpe", "--delta", "0"], "--delta"),
    ("align-frames-zero", ["--align-frames", "0"], "--align-frames"),
]:
    case(f"eval-{_name}")(_eval_option(*_extra, names=_names))


# ------------------------------------------------------------------------------ table


def _table(path: Path, *extra: str, names: str | None = None) -> Bad:
    out = path.parent / "table.md"
    return Bad(["table", str(path), "--out", str(out), *extra], names or path.name, [out])


@case("table-binary-json")
def _(w, d):
    return _table(_bytes(d / "results.json", BINARY))


@case("table-zero-bytes-json")
def _(w, d):
    return _table(_bytes(d / "results.json", b""))


@case("table-truncated-json")
def _(w, d):
    text = w.results.read_text()
    return _table(_text(d / "results.json", text[: len(text) // 2]))


@case("table-json-of-numbers")
def _(w, d):
    return _table(_text(d / "results.json", "[1, 2, 3]\n"))


@case("table-json-records-without-fields")
def _(w, d):
    return _table(_text(d / "results.json", json.dumps([{"metric": "ate"}, {"foo": 1}])))


@case("table-json-values-not-numbers")
def _(w, d):
    records = json.loads(w.results.read_text())
    for r in records:
        r["rmse"] = "fast"
        r["stats"] = "fast" if "stats" in r else None
    return _table(_text(d / "results.json", json.dumps(records)))


@case("table-missing-file")
def _(w, d):
    return _table(d / "absent.json")


@case("table-folder-without-results")
def _(w, d):
    (d / "nothing").mkdir()
    _text(d / "nothing" / "notes.txt", "hello")
    out = d / "table.md"
    return Bad(["table", str(d / "nothing"), "--out", str(out)], "nothing", [out])


def _table_option(*extra: str, names: str) -> Callable[[World, Path], Bad]:
    return lambda w, d: _table(Path(shutil.copy(w.results, d / "results.json")), *extra, names=names)


for _name, _extra, _names in [
    ("unknown-format", ["--format", "html"], "html"),
    ("unknown-metric", ["-m", "atee"], "atee"),
    ("unknown-rows-field", ["--rows", "methd"], "methd"),
    ("unknown-stat", ["--stat", "rms"], "rms"),
    ("unknown-aggregate", ["--aggregate", "mode"], "mode"),
    ("decimals-negative", ["--decimals", "-1"], "--decimals"),
    ("unknown-quantity", ["--quantity", "yaw"], "yaw"),
]:
    case(f"table-{_name}")(_table_option(*_extra, names=_names))


@case("table-out-is-a-folder")
def _(w, d):
    (d / "table.md").mkdir()
    return Bad(["table", str(w.results), "--out", str(d / "table.md")], "table.md", [d / "table.md" / "x"])


@case("table-out-under-a-file")
def _(w, d):
    blocker = _text(d / "blocker", "x")
    return Bad(["table", str(w.results), "--out", str(blocker / "t.md")], "blocker", [blocker / "t.md"])


# ------------------------------------------------------------------------------ train


def _train(d: Path, *extra: str, names: str, method: str = "imunet") -> Bad:
    out = d / "runs"
    return Bad(
        [
            "train",
            "-m",
            method,
            "-d",
            "tiny",
            "--epochs",
            "1",
            "--out",
            str(out),
            "-q",
            "--set",
            "image_size=32",
            "--set",
            "max_batches=1",
            *extra,
        ],
        names,
        [out],
    )


for _name, _extra, _names in [
    ("lr-nan", ["--lr", "nan"], "--lr"),
    ("lr-inf", ["--lr", "inf"], "--lr"),
    ("lr-zero", ["--lr", "0"], "--lr"),
    ("max-batches-negative", ["--set", "max_batches=-1"], "max_batches"),
    ("dropout-1.5", ["--set", "dropout=1.5"], "dropout"),
    ("eval-batch-size-zero", ["--set", "eval_batch_size=0"], "eval_batch_size"),
    ("grad-clip-negative", ["--set", "grad_clip=-1"], "grad_clip"),
    ("num-workers-negative", ["--set", "num_workers=-2"], "num_workers"),
    ("samples-per-epoch-negative", ["--set", "samples_per_epoch=-5"], "samples_per_epoch"),
    ("set-unknown-key", ["--set", "learning_rat=0.1"], "learning_rat"),
    ("set-without-equals", ["--set", "dropout"], "dropout"),
    ("set-text-for-number", ["--set", "max_batches=many"], "max_batches"),
    ("batch-size-zero", ["--batch-size", "0"], "--batch-size"),
    ("epochs-negative", ["--epochs", "-1"], "--epochs"),
    ("unknown-split", ["--split", "nosplit"], "nosplit"),
    ("unknown-task", ["--task", "vo"], "vo"),
    ("unknown-preset", ["--preset", "huge"], "huge"),
    ("unknown-device", ["--device", "tpu"], "tpu"),
    ("unknown-logger", ["--log", "csv,tensorbord"], "tensorbord"),
]:
    case(f"train-{_name}")(lambda w, d, _extra=_extra, _names=_names: _train(d, *_extra, names=_names))


@case("train-unknown-method")
def _(w, d):
    return _train(d, names="imunett", method="imunett")


@case("train-unknown-dataset")
def _(w, d):
    out = d / "runs"
    return Bad(["train", "-m", "imunet", "-d", "tiniest", "--out", str(out), "-q"], "tiniest", [out])


@case("train-out-is-a-file")
def _(w, d):
    blocker = _text(d / "runs", "x")
    bad = _train(d, names="runs")
    bad.outputs = [blocker / "tiny"]
    return bad


@case("train-datasets-binary")
def _(w, d):
    path = _bytes(d / "bad.yaml", BINARY)
    out = d / "runs"
    return Bad(
        ["train", "-m", "imunet", "-d", "tiny", "--datasets", str(path), "--out", str(out), "-q"],
        "bad.yaml",
        [out],
    )


# ------------------------------------------------------------------------------ predict


def _link_checkpoints(src: str, dst: str) -> None:
    if src.endswith(".pt"):  # 14 MB each: hard links of the world's (read-only) checkpoints
        os.link(src, dst)
    else:
        shutil.copy2(src, dst)


def _run_copy(w: World, d: Path) -> Path:
    """A copy of the trained run to corrupt. Its checkpoints are links: a case replaces one with
    ``_bytes`` (a new file) or unlinks it; vibench replaces them by rename, never in place."""
    run = d / "run"
    shutil.copytree(w.run, run, copy_function=_link_checkpoints)
    return run


def _predict(run: Path, *extra: str, names: str) -> Bad:
    return Bad(["predict", str(run), *extra], names, [run / "predictions"])


@case("predict-config-datasets-file-missing")
def _(w, d):
    run = _run_copy(w, d)
    cfg = json.loads((run / "config.json").read_text())
    cfg["datasets_file"] = str(d / "gone.yaml")
    (run / "config.json").write_text(json.dumps(cfg))
    os.environ.pop("VIBENCH_DATASETS")  # restored by the test
    return _predict(run, names="gone.yaml")


@case("predict-missing-folder")
def _(w, d):
    return _predict(d / "norun", names="norun")


@case("predict-folder-without-config")
def _(w, d):
    run = _run_copy(w, d)
    (run / "config.json").unlink()
    return _predict(run, names="config.json")


@case("predict-binary-config")
def _(w, d):
    run = _run_copy(w, d)
    _bytes(run / "config.json", BINARY)
    return _predict(run, names="config.json")


@case("predict-truncated-config")
def _(w, d):
    run = _run_copy(w, d)
    text = (run / "config.json").read_text()
    (run / "config.json").write_text(text[: len(text) // 2])
    return _predict(run, names="config.json")


@case("predict-config-a-list")
def _(w, d):
    run = _run_copy(w, d)
    (run / "config.json").write_text("[1, 2]\n")
    return _predict(run, names="config.json")


def _config_edit(edit: Callable[[dict], None], names: str) -> Callable[[World, Path], Bad]:
    def build(w: World, d: Path) -> Bad:
        run = _run_copy(w, d)
        cfg = json.loads((run / "config.json").read_text())
        edit(cfg)
        (run / "config.json").write_text(json.dumps(cfg))
        return _predict(run, names=names)

    return build


for _name, _edit, _names in [
    ("method-missing", lambda c: c.pop("method"), "method"),
    ("method-a-number", lambda c: c.update(method=5), "method"),
    ("method-unknown", lambda c: c.update(method="imunett"), "imunett"),
    ("dataset-unknown", lambda c: c.update(dataset="tiniest"), "tiniest"),
    ("engine-a-list", lambda c: c.update(engine=[1]), "engine"),
    ("engine-image-size-text", lambda c: c["engine"].update(image_size="big"), "image_size"),
    ("options-a-list", lambda c: c.update(options=[1]), "options"),
    ("task-unknown", lambda c: c.update(task="vo"), "vo"),
    ("seed-text", lambda c: c.update(seed="zero"), "seed"),
]:
    case(f"predict-config-{_name}")(_config_edit(_edit, _names))


# (best.pt alone may be rebuilt from last.pt after a crash between their writes: break both)
@case("predict-missing-checkpoints")
def _(w, d):
    run = _run_copy(w, d)
    for which in ("best", "last"):
        (run / "checkpoints" / f"{which}.pt").unlink()
    return _predict(run, names="best.pt")


@case("predict-corrupt-checkpoints")
def _(w, d):
    run = _run_copy(w, d)
    for which in ("best", "last"):
        _bytes(run / "checkpoints" / f"{which}.pt", BINARY)
    return _predict(run, names="best.pt")


@case("predict-truncated-checkpoint")
def _(w, d):
    run = _run_copy(w, d)
    data = (run / "checkpoints" / "last.pt").read_bytes()
    _bytes(run / "checkpoints" / "last.pt", data[: len(data) // 2])
    return _predict(run, "--checkpoint", "last", names="last.pt")


for _name, _extra, _names in [
    ("unknown-checkpoint", ["--checkpoint", "worst"], "worst"),
    ("unknown-part", ["--part", "holdout"], "holdout"),
    ("unknown-corruption", ["--corrupt", "fog"], "fog"),
    ("corruption-severity", ["--corrupt", "blur:99"], "blur"),
    ("corruption-severity-text", ["--corrupt", "blur:hard"], "blur"),
    ("set-unknown-key", ["--set", "pgoo=none"], "pgoo"),
]:
    case(f"predict-{_name}")(
        lambda w, d, _extra=_extra, _names=_names: _predict(_run_copy(w, d), *_extra, names=_names)
    )


# ------------------------------------------------------------------------------ data


@case("data-fetch-bad-checksum-in-registry")
def _(w, d):
    path = d / "fetch.yaml"
    path.write_text(
        "datasets:\n  mine:\n    loader: euroc\n    sequences: [a]\n"
        "    download: {base: http://127.0.0.1:9/, files: {a: {path: a.zip, sha256: 1234}}}\n"
    )
    return Bad(["data", "fetch", "mine", "--datasets", str(path), "--dry-run"], path.name)


@case("data-fetch-missing-local-mirror-file")
def _(w, d):
    return Bad(
        ["data", "fetch", "euroc", "-s", "V1_01", "--root", str(d / "e"), "--from", str(d)], "V1_01_easy.zip"
    )


@case("data-convert-rosbag-not-a-bag")
def _(w, d):
    junk = d / "junk.bag"
    junk.write_bytes(b"#ROSBAG V2.0\n" + bytes(64))
    return Bad(["data", "convert", "rosbag", str(junk), str(d / "out")], "junk.bag")


@case("data-check-unknown-dataset")
def _(w, d):
    return Bad(["data", "check", "tiniest"], "tiniest")


@case("data-check-unknown-sequence")
def _(w, d):
    return Bad(["data", "check", "tiny", "-s", "s9"], "s9")


@case("data-check-missing-root")
def _(w, d):
    return Bad(["data", "check", "tiny", "--data-root", str(d / "nowhere")], "nowhere")


@case("data-check-corrupt-camera-csv")
def _(w, d):
    root = d / "copy"
    shutil.copytree(w.root / "tiny", root)
    _bytes(root / "s1" / "mav0" / "cam0" / "data.csv", BINARY)
    return Bad(["data", "check", "tiny", "--data-root", str(root)], "s1")


@case("data-check-binary-sensor-yaml")
def _(w, d):
    root = d / "copy"
    shutil.copytree(w.root / "tiny", root)
    _bytes(root / "s2" / "mav0" / "cam0" / "sensor.yaml", BINARY)
    return Bad(["data", "check", "tiny", "--data-root", str(root)], "s2")  # the report names it


def _synth(d: Path, *extra: str, names: str, name: str = "synthetic") -> Bad:
    out = d / "synth"
    return Bad(["data", "synth", name, "--out", str(out), "-q", "--duration", "1", *extra], names, [out])


for _name, _extra, _names in [
    ("size-text", ["--size", "big"], "--size"),
    ("size-zero", ["--size", "0x0"], "--size"),
    ("size-negative", ["--size", "-8x8"], "--size"),
    ("duration-negative", ["--duration", "-1"], "--duration"),
    ("duration-nan", ["--duration", "nan"], "--duration"),
    ("color-unknown", ["--color", "purple"], "purple"),
    ("preset-unknown", ["--preset", "car"], "car"),
    ("pace-unknown", ["--pace", "walking"], "walking"),
    ("trajectory-missing", ["--trajectory", "/nonexistent/route.txt"], "route.txt"),
]:
    case(f"data-synth-{_name}")(lambda w, d, _extra=_extra, _names=_names: _synth(d, *_extra, names=_names))


@case("data-synth-trajectory-binary")
def _(w, d):
    route = _bytes(d / "route.txt", BINARY)
    return _synth(d, "--trajectory", str(route), names="route.txt")


@case("data-synth-not-synthetic")
def _(w, d):
    return _synth(d, names="tiny", name="tiny")


@case("data-synth-out-is-a-file")
def _(w, d):
    blocker = _text(d / "synth", "x")
    bad = _synth(d, names="synth")
    bad.outputs = [blocker / "seq"]
    return bad


# ------------------------------------------------------------ listings, plugins, example, quickstart


@case("methods-extra-argument")
def _(w, d):
    return Bad(["methods", "imunet-x"], "imunet-x")


@case("metrics-unknown-option")
def _(w, d):
    return Bad(["metrics", "--jsn"], "--jsn")


@case("plugins-unknown-subcommand")
def _(w, d):
    return Bad(["plugins", "remove"], "remove")


@case("plugins-new-path-name")
def _(w, d):
    return Bad(["plugins", "new", "../evil", "--dir", str(d)], "../evil", [d.parent / "evil"])


@case("plugins-new-not-a-module-name")
def _(w, d):
    return Bad(
        ["plugins", "new", "vibench-9 lives", "--dir", str(d)], "vibench-9 lives", [d / "vibench-9 lives"]
    )


@case("plugins-new-empty-name")
def _(w, d):
    return Bad(["plugins", "new", "", "--dir", str(d)], "name", [d / "pyproject.toml"])


@case("plugins-new-shadows-vibench")
def _(w, d):
    return Bad(["plugins", "new", "vibench", "--dir", str(d)], "vibench", [d / "vibench"], process=True)


@case("plugins-new-dir-is-a-file")
def _(w, d):
    blocker = _text(d / "blocker", "x")
    return Bad(
        ["plugins", "new", "vibench-mine", "--dir", str(blocker)], "blocker", [blocker / "vibench-mine"]
    )


@case("plugins-new-target-exists")
def _(w, d):
    (d / "vibench-mine").mkdir()
    _text(d / "vibench-mine" / "keep.txt", "mine")
    return Bad(
        ["plugins", "new", "vibench-mine", "--dir", str(d)],
        "vibench-mine",
        [d / "vibench-mine" / "pyproject.toml"],
    )


@case("example-folder-is-a-file")
def _(w, d):
    blocker = _text(d / "example", "x")
    return Bad(["example", str(blocker)], "example", [blocker / "gt"])


@case("example-under-a-file")
def _(w, d):
    blocker = _text(d / "blocker", "x")
    return Bad(["example", str(blocker / "ex")], "blocker", [blocker / "ex"])


@case("quickstart-unknown-method")
def _(w, d):
    return Bad(["quickstart", "--out", str(d / "qs"), "-q", "-m", "posenett"], "posenett", [d / "qs"])


@case("quickstart-unknown-format")
def _(w, d):
    return Bad(["quickstart", "--out", str(d / "qs"), "-q", "--format", "html"], "html", [d / "qs"])


@case("quickstart-out-is-a-file")
def _(w, d):
    blocker = _text(d / "qs", "x")
    return Bad(["quickstart", "--out", str(blocker), "-q"], "qs", [blocker / "synthetic"])


@case("unknown-command-process")
def _(w, d):
    return Bad(["evaluate", "x.tum"], "evaluate", process=True)


@case("eval-binary-process")
def _(w, d):
    est = _bytes(d / "binary.tum", BINARY)
    out = d / "r.json"
    return Bad(["eval", str(est), "--gt", str(w.gt), "--out", str(out)], "binary.tum", [out], process=True)


# ------------------------------------------------------------------------------ bench, plot, report, tune
# (registered where the command exists: they come with their own branches)


def _has(*path: str) -> bool:
    import typer

    cmd = typer.main.get_command(app)
    for name in path:
        cmd = getattr(cmd, "commands", {}).get(name)  # a group (typer vendors click's classes)
    return cmd is not None


if _has("bench"):

    @case("bench-experiment-binary")
    def _(w, d):
        path = _bytes(d / "exp.yaml", BINARY)
        return Bad(["bench", str(path), "--dry-run", "--out", str(d / "b")], "exp.yaml", [d / "b"])

    @case("bench-experiment-missing")
    def _(w, d):
        return Bad(
            ["bench", str(d / "absent.yaml"), "--dry-run", "--out", str(d / "b")], "absent.yaml", [d / "b"]
        )

    @case("bench-status-missing-folder")
    def _(w, d):
        return Bad(["bench", "status", str(d / "nobench")], "nobench")


if _has("plot"):

    def _figure(*args: str, names: str) -> Callable[[World, Path], Bad]:
        def build(w: World, d: Path) -> Bad:
            out = d / "fig.png"
            binary = _bytes(d / "binary.tum", BINARY)
            records = _bytes(d / "results.json", BINARY)
            real = [a.format(binary=binary, records=records, gt=w.gt, d=d) for a in args]
            return Bad(["plot", *real, "--out", str(out)], names, [out])

        return build

    for _name, _args, _names in [
        ("traj-binary-estimate", ["traj", "{binary}", "--gt", "{gt}"], "binary.tum"),
        ("error-binary-estimate", ["error", "{binary}", "--gt", "{gt}"], "binary.tum"),
        ("box-binary-results", ["box", "{records}"], "results.json"),
        ("robustness-binary-results", ["robustness", "{records}"], "results.json"),
        ("curves-missing-run", ["curves", "{d}/norun"], "norun"),
        ("uncertainty-missing-run", ["uncertainty", "{d}/norun"], "norun"),
        ("gates-missing-run", ["gates", "{d}/norun"], "norun"),
        ("activations-missing-folder", ["activations", "{d}/norun"], "norun"),
    ]:
        if _has("plot", _name.split("-")[0]):
            case(f"plot-{_name}")(_figure(*_args, names=_names))


if _has("plot", "tune") and importlib.util.find_spec("optuna"):  # else: the install hint
    case("plot-tune-missing-study")(_figure("tune", "{d}/nostudy", names="nostudy"))

    @case("plot-tune-unknown-study-in-storage")
    def _(w, d):
        import optuna

        url = f"sqlite:///{d / 'store.db'}"
        optuna.logging.set_verbosity(optuna.logging.ERROR)
        optuna.create_study(study_name="other", storage=url)
        out = d / "fig.png"
        return Bad(["plot", "tune", "nostudy", "--storage", url, "--out", str(out)], "nostudy", [out])


if _has("report"):

    @case("report-missing-folder")
    def _(w, d):
        return Bad(["report", str(d / "nothing"), "--out", str(d / "r.html")], "nothing", [d / "r.html"])


if _has("tune"):

    @case("tune-space-binary")
    def _(w, d):
        space = _bytes(d / "space.yaml", BINARY)
        return Bad(
            [
                "tune",
                "-m",
                "imunet",
                "-d",
                "tiny",
                "--space",
                str(space),
                "--trials",
                "1",
                "--out",
                str(d / "tune"),
            ],
            "space.yaml",
            [d / "tune"],
        )

    @case("tune-unknown-logger")
    def _(w, d):
        return Bad(
            ["tune", "-m", "imunet", "-d", "tiny", "--log", "mlflo", "--trials", "1"]
            + ["--out", str(d / "tune")],
            "mlflo",
            [d / "tune"],
        )

    @case("tune-address-without-ray")
    def _(w, d):
        return Bad(
            [
                "tune",
                "-m",
                "imunet",
                "-d",
                "tiny",
                "--address",
                "127.0.0.1:6379",
                "--trials",
                "1",
                "--out",
                str(d / "tune"),
            ],
            "--address",
            [d / "tune"],
        )

    if _has("tune", "show"):

        @case("tune-show-missing-study")
        def _(w, d):
            return Bad(["tune", "show", str(d / "nostudy")], "nostudy")


# ------------------------------------------------------------------------------ the world and the test


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad-inputs")
    with pytest.MonkeyPatch.context() as mp:
        datasets = write_tiny_dataset(root)
        mp.setenv("VIBENCH_DATASETS", str(datasets))
        mp.setenv("VIBENCH_CACHE", str(root / "cache"))
        mp.setenv("VIBENCH_DATA", str(root / "data"))  # quickstart/synth never touch ~/.vibench
        mp.setenv("VIBENCH_LOAD_PLUGINS", "")
        gt_traj = smooth_trajectory(n=200, rate=20.0)
        gt = root / "gt.txt"
        write_tum(gt, gt_traj)
        est = root / "est.tum"
        write_tum(est, gt_traj.subset(list(range(0, 200, 2))))
        results = root / "results.json"
        runner = CliRunner()
        res = runner.invoke(
            app, ["eval", str(est), "--gt", str(gt), "-m", "ate", "-m", "rpe", "--out", str(results)]
        )
        assert res.exit_code == 0, res.output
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
                "--batch-size",
                "4",
                "--set",
                "image_size=32",
                "--set",
                "max_batches=2",
                "--no-eval",
                "-q",
                "--out",
                str(root / "runs"),
            ],
        )
        assert res.exit_code == 0, res.output
        (run,) = {p.parent for p in (root / "runs").rglob("config.json")}
        shutil.rmtree(run / "predictions", ignore_errors=True)
        checkpoints = sorted((run / "checkpoints").glob("*.pt"))
        for path in checkpoints:
            path.chmod(0o444)
        sums = [hashlib.sha256(p.read_bytes()).hexdigest() for p in checkpoints]
        yield World(root, datasets, gt, est, results, run)
        assert [hashlib.sha256(p.read_bytes()).hexdigest() for p in checkpoints] == sums, (
            "a case wrote into the checkpoints that every case's run folder links"
        )


def _invoke(bad: Bad, cwd: Path) -> tuple[int, str, str]:
    if bad.process:
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
            "COLUMNS": "120",
        }
        proc = subprocess.run(
            [sys.executable, "-m", "vibench", *bad.args],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
            cwd=cwd,
        )
        return proc.returncode, proc.stdout, proc.stderr
    res = CliRunner().invoke(app, bad.args, prog_name="vibench")
    stderr = res.stderr
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        stderr += "".join(traceback.format_exception(*res.exc_info))  # what a user would see
    return res.exit_code, res.stdout, stderr


def _leftovers(paths: list[Path]) -> list[str]:
    found = [str(p) for p in paths if p.exists() or p.is_symlink()]
    for folder in {p.parent for p in paths}:
        if folder.is_dir():
            found += [str(t) for t in folder.rglob("*.tmp")]
            found += [str(t) for t in folder.glob(".*tmp*")]
    return found


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_gives_one_line_error(world, tmp_path, monkeypatch, name):
    monkeypatch.setenv("VIBENCH_DATASETS", str(world.datasets))
    monkeypatch.setenv("VIBENCH_CACHE", str(world.root / "cache"))
    monkeypatch.setenv("VIBENCH_DATA", str(world.root / "data"))
    monkeypatch.chdir(tmp_path)
    bad = CASES[name](world, tmp_path)
    code, stdout, stderr = _invoke(bad, tmp_path)
    shown = f"exit {code}\nstdout: {stdout[-1500:]}\nstderr: {stderr[-3000:]}"
    assert code != 0, shown
    assert "Traceback" not in stdout + stderr, shown
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert 1 <= len(lines) <= MAX_ERROR_LINES, shown
    assert bad.names in stderr, f"the error does not name {bad.names!r}\n{shown}"
    assert _leftovers(bad.outputs) == [], shown


def _command_names() -> list[str]:
    """Every command and subcommand of ``vibench``, as case-name prefixes (``data-check``)."""
    import typer

    names = []
    for name, cmd in typer.main.get_command(app).commands.items():
        names += [name, *(f"{name}-{sub}" for sub in getattr(cmd, "commands", {}))]
    assert {"data-check", "data-synth", "plugins-new"} <= set(names), names
    return names


def test_the_table_is_big_and_covers_every_command():
    assert len(CASES) >= 60
    for command in _command_names():
        assert any(case_name.startswith(command + "-") for case_name in CASES), (
            f"no bad-input case for `vibench {command.replace('-', ' ')}`"
        )
