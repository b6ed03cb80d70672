"""Shared by test_plot and test_report (``pytest_plugins``): tiny trained runs, the `vibench
example` folder scored, and the checks of a figure file and of a one-line error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import tiny_sets, write_tiny_dataset
from vibench.cli import app

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def one_line_error(res, *fragments: str) -> None:
    assert res.exit_code != 0, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "Traceback" not in res.output
    for f in fragments:
        assert f in lines[0], lines[0]


def pixels(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def assert_non_trivial_png(path: Path, min_colours: int = 8) -> np.ndarray:
    img = pixels(path)
    assert img.std() > 5, f"{path} is blank"
    colours = np.unique(img.reshape(-1, 3), axis=0)
    assert len(colours) >= min_colours, f"{path}: only {len(colours)} colours"
    return img


# ----------------------------------------------------------------------------- tiny runs


def make_runs(root: Path, mp: pytest.MonkeyPatch) -> dict[str, Path]:
    """bnn (apr), ssf (apr, gates recorded on clean and blurred images) and imunet (rpr), one
    epoch each on the tiny dataset; bnn also predicts blurred images. ~15 s on 2 cores."""
    from vibench.engine.predict import predict_run
    from vibench.engine.session import RunRequest
    from vibench.engine.train import train

    # IMU readings that vary: with the default constant stream and a barely trained visual trunk a
    # model's positions can be constant, and its se3-aligned ATE NaN (degenerate alignment)
    mp.setenv("VIBENCH_DATASETS", str(write_tiny_dataset(root, imu_noise=0.5)))
    mp.setenv("VIBENCH_CACHE", str(root / "cache"))
    mp.setenv("VIBENCH_LOAD_PLUGINS", "")
    out = root / "runs"
    runs = {}
    for method in ("bnn", "ssf", "imunet"):
        req = RunRequest(method=method, dataset="tiny", epochs=1, sets=tiny_sets(method), out=out, quiet=True)
        runs[method] = train(req).run_dir
    for corrupt in (None, "blur:2", "blur:4"):
        predict_run(runs["ssf"], corrupt=corrupt, record_gates=True)
    predict_run(runs["bnn"], corrupt="blur:4")
    return runs


@pytest.fixture(scope="session")
def runs(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        yield make_runs(tmp_path_factory.mktemp("plot-runs"), mp)


@pytest.fixture(scope="session")
def example(tmp_path_factory):
    """`vibench example` scored with ate and med: 3 methods x 3 seeds x 2 sequences."""
    folder = tmp_path_factory.mktemp("plot-example") / "demo"
    assert run("example", folder).exit_code == 0
    res = run(
        "eval",
        folder / "predictions",
        "--gt",
        folder / "gt",
        "-m",
        "ate",
        "-m",
        "med",
        "--out",
        folder / "results.json",
        "--format",
        "json",
    )
    assert res.exit_code == 0, res.output
    return folder
