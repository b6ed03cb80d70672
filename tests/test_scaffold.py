"""``vibench plugins new``: names, refusal to overwrite, and (e2e) a generated plugin that installs,
is discovered and passes its own tests."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from vibench.cli import app
from vibench.errors import VibenchError
from vibench.scaffold import PluginNames, new_plugin, render
from vibench.testing import make_venv, offline_build_problem, pip_install_offline

runner = CliRunner()


def test_names_are_derived_from_the_distribution():
    n = PluginNames.of("vibench-demo")
    assert (n.distribution, n.module, n.method, n.cls) == ("vibench-demo", "vibench_demo", "demo", "Demo")
    n = PluginNames.of("my-imu-mlp")
    assert (n.module, n.method, n.cls) == ("my_imu_mlp", "my-imu-mlp", "MyImuMlp")


@pytest.mark.parametrize(
    "bad",
    ["Vibench-Demo", "1demo", "demo-", "de mo", "vibench", "vibench_", "demo--x", "", "import", "vibench-ü"],
)
def test_bad_names_are_refused_with_one_line(bad, tmp_path):
    with pytest.raises(VibenchError, match="invalid plugin name"):
        new_plugin(bad, tmp_path)
    res = runner.invoke(app, ["plugins", "new", bad, "--dir", str(tmp_path)])
    assert res.exit_code == 1
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: invalid plugin name")
    assert not any(tmp_path.iterdir())


def test_new_writes_a_package_and_refuses_to_overwrite(tmp_path):
    res = runner.invoke(app, ["plugins", "new", "vibench-demo", "--dir", str(tmp_path)])
    assert res.exit_code == 0, res.output
    root = tmp_path / "vibench-demo"
    files = sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())
    assert files == [
        ".gitignore",
        "CHANGELOG.md",
        "README.md",
        "pyproject.toml",
        "src/vibench_demo/__init__.py",
        "src/vibench_demo/method.py",
        "tests/test_vibench_demo.py",
    ]
    py = (root / "pyproject.toml").read_text()
    assert 'name = "vibench-demo"' in py and 'requires = ["setuptools>=70.1"]' in py
    assert "[project.entry-points.vibench]\n" in py and 'vibench_demo = "vibench_demo"' in py
    for path in root.rglob("*.py"):
        ast.parse(path.read_text())  # every template renders to valid Python
    hook = (root / "src" / "vibench_demo" / "__init__.py").read_text()
    assert "import torch" not in hook and '"vibench_demo.method:Demo"' in hook
    assert 'check_method("demo"' in (root / "tests" / "test_vibench_demo.py").read_text()
    before = (root / "README.md").read_text()
    res = runner.invoke(app, ["plugins", "new", "vibench-demo", "--dir", str(tmp_path)])
    assert res.exit_code == 1 and "already exists" in res.stderr
    assert (root / "README.md").read_text() == before


def test_templates_use_the_public_api_only():
    for path, text in render(PluginNames.of("vibench-demo")).items():
        if not path.endswith(".py"):
            continue
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("vibench"):
                assert not any(p.startswith("_") for p in node.module.split(".")), (path, node.module)


def test_bare_plugins_still_lists():
    res = runner.invoke(app, ["plugins", "-f", "json"])
    assert res.exit_code == 0, res.output
    assert {r["name"] for r in json.loads(res.stdout)} == {"vibench"}
    res = runner.invoke(app, ["plugins"])
    assert res.exit_code == 0 and "vibench.default_plugins.methods" in res.stdout


@pytest.mark.slow
@pytest.mark.e2e
def test_generated_plugin_installs_is_discovered_and_passes_its_tests(tmp_path):
    problem = offline_build_problem()
    if problem:
        pytest.skip(problem)
    pytest.importorskip("torch")
    res = runner.invoke(app, ["plugins", "new", "vibench-demo", "--dir", str(tmp_path / "src")])
    assert res.exit_code == 0, res.output
    project = tmp_path / "src" / "vibench-demo"
    python = make_venv(tmp_path / "venv")
    pip_install_offline(python, project)
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("VIBENCH_LOAD_PLUGINS", "VIBENCH_STRICT_PLUGINS", "PYTHONPATH")
    }
    env["VIBENCH_CACHE"] = str(tmp_path / "cache")

    def vibench(*args: str) -> str:
        proc = subprocess.run(
            [str(python), "-m", "vibench", *args],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp_path,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        return proc.stdout

    rows = {r["name"]: r for r in json.loads(vibench("plugins", "-f", "json"))}
    assert rows["vibench-demo"]["version"] == "0.1.0" and rows["vibench-demo"]["status"] == "ok"
    methods = {m["name"]: m for m in json.loads(vibench("methods", "-f", "json"))}
    assert methods["demo"]["source"] == "vibench-demo" and methods["demo"]["tasks"] == ["rpr"]
    # the generated tests, with the venv's pytest, against the installed plugin
    proc = subprocess.run(
        [str(python), "-m", "pytest", "-q", "-p", "no:cacheprovider", str(project / "tests")],
        capture_output=True,
        text=True,
        env=env,
        cwd=project,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 passed" in proc.stdout, proc.stdout
    assert sys.executable != str(python)
