"""Plugin discovery through real entry points (fake distributions on sys.path)."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
import textwrap

import pytest
from typer.testing import CliRunner

from vibench import plugins, registry
from vibench.cli import app
from vibench.errors import UnknownNameError, VibenchError

runner = CliRunner()

GOOD_PLUGIN = '''
from vibench import hookimpl

@hookimpl
def register_metrics(register):
    register("{metric}", "{module}_impl:Const", summary="a constant metric", unit="m")

@hookimpl
def register_methods(register):
    register("{method}", "{module}_impl:Method", summary="a method", tasks=("apr",),
             inputs=("camera",))
'''

IMPL = '''
import numpy as np
from vibench.api import Metric, MetricValue

class Const(Metric):
    default_align = "none"
    def compute(self, pair, options):
        return [MetricValue("translation", "m", np.full(len(pair.est), {value}), pair.est.t)]

class Method:
    pass
'''


def make_dist(root, dist, module, body, version="1.2.3", impl=None):
    """A distribution with one entry point in group 'vibench', installed as a dist-info folder."""
    (root / f"{module}.py").write_text(textwrap.dedent(body))
    if impl is not None:
        (root / f"{module}_impl.py").write_text(textwrap.dedent(impl))
    info = root / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[vibench]\n{module} = {module}\n")


@pytest.fixture
def site(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("VIBENCH_LOAD_PLUGINS", raising=False)
    importlib.invalidate_caches()
    plugins.reset()
    return tmp_path


def test_builtins_come_through_the_hooks():
    loaded = plugins.get_plugins()
    assert {i.name for i in loaded.infos} == {"vibench"}
    hooks = {h for i in loaded.infos for h in i.hooks}
    assert {"register_metrics", "register_datasets"} <= hooks
    assert registry.datasets().get("euroc").source == "vibench"
    spec = registry.metrics().get("ate")
    assert spec.source == "vibench" and spec.target == "vibench.evaluation.metrics:ATE"


def test_third_party_plugin_is_discovered(site):
    make_dist(site, "vibench-const", "vibench_const",
              GOOD_PLUGIN.format(metric="const", method="m1", module="vibench_const"),
              impl=IMPL.format(value=0.5))
    loaded = plugins.get_plugins()
    info = next(i for i in loaded.infos if i.name == "vibench-const")
    assert info.version == "1.2.3" and info.status == "ok"
    spec = registry.metrics().get("const")
    assert spec.source == "vibench-const" and spec.extra["unit"] == "m"
    assert registry.methods().get("m1").extra["tasks"] == ("apr",)
    # the target module is imported only on first use
    assert "vibench_const_impl" not in sys.modules
    spec.load()
    assert "vibench_const_impl" in sys.modules


def test_plugin_metric_is_used_by_eval(site, pair_files):
    make_dist(site, "vibench-const", "vibench_const2",
              GOOD_PLUGIN.format(metric="const", method="m1", module="vibench_const2"),
              impl=IMPL.format(value=0.25))
    ref, est = pair_files
    res = runner.invoke(app, ["eval", str(est), "--gt", str(ref), "-m", "const", "--format", "json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)[0]["rmse"] == pytest.approx(0.25)


def test_broken_plugin_does_not_break_the_cli(site):
    make_dist(site, "vibench-broken", "vibench_broken", "raise ImportError('no module named torchx')\n")
    res = runner.invoke(app, ["plugins", "--json"])
    assert res.exit_code == 0, res.output
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    assert rows["vibench-broken"]["status"] == "error"
    assert "no module named torchx" in rows["vibench-broken"]["error"]
    assert res.stderr.count("vibench-broken") == 1
    assert "failed to load" in res.stderr
    res = runner.invoke(app, ["metrics"])
    assert res.exit_code == 0 and "ate" in res.stdout


def test_strict_mode_reraises(site, monkeypatch):
    make_dist(site, "vibench-broken", "vibench_broken2", "raise RuntimeError('boom')\n")
    monkeypatch.setenv("VIBENCH_STRICT_PLUGINS", "1")
    with pytest.raises(RuntimeError, match="boom"):
        plugins.get_plugins()


def test_load_plugins_allowlist(site, monkeypatch):
    make_dist(site, "vibench-a", "vibench_a",
              GOOD_PLUGIN.format(metric="ma", method="xa", module="vibench_a"), impl=IMPL.format(value=1))
    make_dist(site, "vibench-b", "vibench_b",
              GOOD_PLUGIN.format(metric="mb", method="xb", module="vibench_b"), impl=IMPL.format(value=1))
    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", "")
    plugins.reset()
    assert {i.name for i in plugins.get_plugins().infos} == {"vibench"}
    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", "vibench_b")
    plugins.reset()
    assert {i.name for i in plugins.get_plugins().infos} == {"vibench", "vibench-b"}
    monkeypatch.delenv("VIBENCH_LOAD_PLUGINS")
    plugins.reset()
    assert {"vibench-a", "vibench-b"} <= {i.name for i in plugins.get_plugins().infos}


def test_name_clash_errors_only_when_used_and_qualified_name_resolves(site):
    for dist, mod in (("vibench-one", "vibench_one"), ("vibench-two", "vibench_two")):
        make_dist(site, dist, mod, GOOD_PLUGIN.format(metric="same", method="dup", module=mod),
                  impl=IMPL.format(value=1))
    reg = registry.metrics()
    assert reg.get("ate").name == "ate"  # unrelated names keep working
    with pytest.raises(VibenchError, match="'vibench-one'.*'vibench-two'"):
        reg.get("same")
    assert reg.get("vibench-two:same").source == "vibench-two"
    assert registry.methods().get("vibench-one:dup").source == "vibench-one"
    with pytest.raises(UnknownNameError):
        reg.get("vibench-three:same")


def test_a_plugin_may_shadow_nothing_builtin_silently(site):
    make_dist(site, "vibench-ate", "vibench_ate",
              GOOD_PLUGIN.format(metric="ate", method="q", module="vibench_ate"), impl=IMPL.format(value=1))
    with pytest.raises(VibenchError, match="registered by 'vibench'.*'vibench-ate'"):
        registry.metrics().get("ate")
    assert registry.metrics().get("vibench:ate").source == "vibench"


def test_bad_registration_is_attributed_to_the_plugin(site):
    make_dist(site, "vibench-sloppy", "vibench_sloppy", '''
from vibench import hookimpl

@hookimpl
def register_metrics(register):
    register("x", "no_colon_here", summary="s", unit="m")
''')
    reg = registry.metrics()
    assert "x" not in reg.names() and "ate" in reg.names()
    info = next(i for i in plugins.get_plugins().infos if i.name == "vibench-sloppy")
    assert info.status == "error" and "not 'module:Attribute'" in info.error


def test_unknown_metric_suggests_closest():
    with pytest.raises(UnknownNameError, match="did you mean 'kitti'"):
        registry.metrics().get("kiti")


def test_help_does_not_import_torch_or_numpy():
    code = ("import sys; from vibench.cli import app\n"
            "try:\n    app(['--help'])\nexcept SystemExit:\n    pass\n"
            "bad = [m for m in ('torch', 'numpy', 'pandas', 'evo', 'scipy') if m in sys.modules]\n"
            "print('LOADED', bad)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "LOADED []" in proc.stdout


def test_listing_commands_do_not_import_torch():
    code = ("import sys; from vibench.cli import app\n"
            "for cmd in (['plugins'], ['methods'], ['datasets'], ['metrics']):\n"
            "    try:\n        app(cmd)\n    except SystemExit:\n        pass\n"
            "print('TORCH', 'torch' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "TORCH False" in proc.stdout
