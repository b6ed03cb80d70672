"""vibench-xattn's own tests: run them with the plugin installed (``pip install -e .``)."""

from __future__ import annotations

import importlib.metadata
import json

import pytest

try:
    importlib.metadata.distribution("vibench-xattn")
except importlib.metadata.PackageNotFoundError:
    pytest.skip(
        "vibench-xattn is not installed (pip install -e plugins/vibench-xattn)", allow_module_level=True
    )


@pytest.fixture(autouse=True)
def _load_this_plugin(monkeypatch):
    """Load vibench-xattn even where VIBENCH_LOAD_PLUGINS hides third-party plugins."""
    from vibench import plugins

    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", "vibench-xattn")
    plugins.reset()
    yield
    plugins.reset()


def test_plugin_is_installed():
    from typer.testing import CliRunner

    from vibench.cli import app

    res = CliRunner().invoke(app, ["plugins", "-f", "json"])
    assert res.exit_code == 0, res.output
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    assert rows["vibench-xattn"]["status"] == "ok", rows["vibench-xattn"]["error"]
    assert rows["vibench-xattn"]["hooks"] == ["register_methods"]


def test_the_hook_module_does_not_import_torch():
    import subprocess
    import sys

    code = "import sys, vibench_xattn; print('TORCH', 'torch' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "TORCH False" in proc.stdout


@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_conformance(task, tmp_path):
    from vibench.testing import check_method

    result = check_method("xattn", task, workdir=tmp_path)
    assert set(result) == {task}
