"""README.md stays true: its main command runs, its test command is CI's, and every hook is
documented with its signature (in docs/plugins.md, the page README.md points plugin authors to)."""

from __future__ import annotations

import inspect
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from vibench import hookspecs

README = Path(__file__).resolve().parents[1] / "README.md"
PLUGINS_DOC = README.parent / "docs" / "plugins.md"


def _block_after(heading: str) -> str:
    text = README.read_text()
    start = text.index(heading)
    m = re.search(r"```[a-z]*\n(.*?)\n```", text[start:], re.S)
    assert m, heading
    return m.group(1).strip()


@pytest.mark.slow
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
    env = {
        **os.environ,
        "VIBENCH_DATA": str(tmp_path / "data"),
        "VIBENCH_CACHE": str(tmp_path / "cache"),
        "VIBENCH_LOAD_PLUGINS": "",
    }
    proc = subprocess.run(
        cmd, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=1800, env=env
    )
    assert proc.returncode == 0, proc.stderr
    assert "| method |" in proc.stdout and "mean-pose" in proc.stdout
    assert (tmp_path / "data" / "synthetic" / "test_1" / "mav0" / "cam0" / "data.csv").exists()


@pytest.mark.e2e
def test_readme_evaluator_example_runs(tmp_path):
    if shutil.which("vibench") is None:
        pytest.skip("vibench is not installed as a command")
    cmd = " && ".join(_block_after("To try only the evaluator").splitlines())
    proc = subprocess.run(cmd, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "| method |" in proc.stdout and "**" in proc.stdout
    assert (tmp_path / "demo" / "results.json").exists()


def test_readme_test_command_is_what_ci_runs():
    cmd = _block_after("Run the tests")
    ci = (README.parent / ".ci" / "run").read_text()
    assert cmd in ci


def test_readme_points_plugin_authors_to_the_plugin_page():
    assert "(docs/plugins.md)" in README.read_text()


@pytest.mark.parametrize("hook", ["register_methods", "register_datasets", "register_metrics"])
def test_every_hook_is_documented_with_its_signature(hook):
    params = ", ".join(inspect.signature(getattr(hookspecs, hook)).parameters)
    assert f"{hook}({params})" in PLUGINS_DOC.read_text()
    doc = inspect.getdoc(getattr(hookspecs, hook))
    call = re.search(r"register\([^)]*\)", doc).group(0)
    assert call in PLUGINS_DOC.read_text(), call
