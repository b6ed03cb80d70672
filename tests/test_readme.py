"""README.md stays true: its main command runs, and every hook is documented with its signature."""

from __future__ import annotations

import inspect
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from vibench import hookspecs

README = Path(__file__).resolve().parents[1] / "README.md"


def _block_after(heading: str) -> str:
    text = README.read_text()
    start = text.index(heading)
    m = re.search(r"```\n(.*?)\n```", text[start:], re.S)
    assert m, heading
    return m.group(1).strip()


@pytest.mark.e2e
def test_readme_main_job_runs(tmp_path):
    """The README's main command, on a fresh data folder. The full job trains three networks for
    ~7 minutes; by default it runs with the trivial references only (set VIBENCH_FULL_MAIN_JOB=1
    for all of it), which still generates the dataset, trains, predicts, scores and tabulates."""
    import os

    if shutil.which("vibench") is None:
        pytest.skip("vibench is not installed as a command")
    cmd = _block_after("Run the main job")
    assert cmd == "vibench quickstart"
    if not os.environ.get("VIBENCH_FULL_MAIN_JOB"):
        cmd += " -m mean-pose -m zero-motion -m constant-velocity"
    env = {**os.environ, "VIBENCH_DATA": str(tmp_path / "data"),
           "VIBENCH_CACHE": str(tmp_path / "cache"), "VIBENCH_LOAD_PLUGINS": ""}
    proc = subprocess.run(cmd, shell=True, cwd=tmp_path, capture_output=True, text=True,
                          timeout=1800, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "| method |" in proc.stdout and "mean-pose" in proc.stdout
    assert (tmp_path / "data" / "synthetic" / "test_1" / "mav0" / "cam0" / "data.csv").exists()


@pytest.mark.e2e
def test_readme_evaluator_example_runs(tmp_path):
    if shutil.which("vibench") is None:
        pytest.skip("vibench is not installed as a command")
    cmd = _block_after("To try only the evaluator")
    proc = subprocess.run(cmd, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "| method |" in proc.stdout and "**" in proc.stdout
    assert (tmp_path / "demo" / "results.json").exists()


def test_readme_test_command_is_what_ci_runs():
    cmd = _block_after("Run the tests")
    ci = (README.parent / ".ci" / "run").read_text()
    assert cmd in ci


@pytest.mark.parametrize("hook", ["register_methods", "register_datasets", "register_metrics"])
def test_every_hook_is_documented_with_its_signature(hook):
    params = ", ".join(inspect.signature(getattr(hookspecs, hook)).parameters)
    assert f"{hook}({params})" in README.read_text()
    doc = inspect.getdoc(getattr(hookspecs, hook))
    call = re.search(r"register\([^)]*\)", doc).group(0)
    assert call in README.read_text(), call
