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

GOOD_PLUGIN = """
from vibench import hookimpl

@hookimpl
def register_metrics(register):
    register("{metric}", "{module}_impl:Const", summary="a constant metric", unit="m")

@hookimpl
def register_methods(register):
    register("{method}", "{module}_impl:Method", summary="a method", tasks=("apr",),
             inputs=("camera",))
"""

IMPL = """
import numpy as np
from vibench.api import Metric, MetricValue

class Const(Metric):
    default_align = "none"
    def compute(self, pair, options):
        return [MetricValue("translation", "m", np.full(len(pair.est), {value}), pair.est.t)]

class Method:
    pass
"""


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
    make_dist(
        site,
        "vibench-const",
        "vibench_const",
        GOOD_PLUGIN.format(metric="const", method="m1", module="vibench_const"),
        impl=IMPL.format(value=0.5),
    )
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
    make_dist(
        site,
        "vibench-const",
        "vibench_const2",
        GOOD_PLUGIN.format(metric="const", method="m1", module="vibench_const2"),
        impl=IMPL.format(value=0.25),
    )
    ref, est = pair_files
    res = runner.invoke(app, ["eval", str(est), "--gt", str(ref), "-m", "const", "--format", "json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)[0]["rmse"] == pytest.approx(0.25)


def test_broken_plugin_does_not_break_the_cli(site):
    make_dist(site, "vibench-broken", "vibench_broken", "raise ImportError('no module named torchx')\n")
    res = runner.invoke(app, ["plugins", "-f", "json"])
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
    make_dist(
        site,
        "vibench-a",
        "vibench_a",
        GOOD_PLUGIN.format(metric="ma", method="xa", module="vibench_a"),
        impl=IMPL.format(value=1),
    )
    make_dist(
        site,
        "vibench-b",
        "vibench_b",
        GOOD_PLUGIN.format(metric="mb", method="xb", module="vibench_b"),
        impl=IMPL.format(value=1),
    )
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
        make_dist(
            site,
            dist,
            mod,
            GOOD_PLUGIN.format(metric="same", method="dup", module=mod),
            impl=IMPL.format(value=1),
        )
    reg = registry.metrics()
    assert reg.get("ate").name == "ate"  # unrelated names keep working
    with pytest.raises(VibenchError, match="'vibench-one'.*'vibench-two'"):
        reg.get("same")
    assert reg.get("vibench-two:same").source == "vibench-two"
    assert registry.methods().get("vibench-one:dup").source == "vibench-one"
    with pytest.raises(UnknownNameError):
        reg.get("vibench-three:same")


def test_a_plugin_may_shadow_nothing_builtin_silently(site):
    make_dist(
        site,
        "vibench-ate",
        "vibench_ate",
        GOOD_PLUGIN.format(metric="ate", method="q", module="vibench_ate"),
        impl=IMPL.format(value=1),
    )
    with pytest.raises(VibenchError, match="registered by 'vibench'.*'vibench-ate'"):
        registry.metrics().get("ate")
    assert registry.metrics().get("vibench:ate").source == "vibench"


def test_bad_registration_is_attributed_to_the_plugin(site):
    make_dist(
        site,
        "vibench-sloppy",
        "vibench_sloppy",
        """
from vibench import hookimpl

@hookimpl
def register_metrics(register):
    register("x", "no_colon_here", summary="s", unit="m")
""",
    )
    reg = registry.metrics()
    assert "x" not in reg.names() and "ate" in reg.names()
    info = next(i for i in plugins.get_plugins().infos if i.name == "vibench-sloppy")
    assert info.status == "error" and "not 'module:Attribute'" in info.error


def test_unknown_metric_suggests_closest():
    with pytest.raises(UnknownNameError, match="did you mean 'kitti'"):
        registry.metrics().get("kiti")


def test_help_does_not_import_torch_or_numpy():
    code = (
        "import sys; from vibench.cli import app\n"
        "try:\n    app(['--help'])\nexcept SystemExit:\n    pass\n"
        "bad = [m for m in ('torch', 'numpy', 'pandas', 'evo', 'scipy') if m in sys.modules]\n"
        "print('LOADED', bad)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "LOADED []" in proc.stdout


def test_listing_commands_do_not_import_torch():
    code = (
        "import sys; from vibench.cli import app\n"
        "for cmd in (['plugins'], ['methods'], ['datasets'], ['metrics']):\n"
        "    try:\n        app(cmd)\n    except SystemExit:\n        pass\n"
        "print('TORCH', 'torch' in sys.modules)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "TORCH False" in proc.stdout


# ------------------------------------------------------------------ plugins cannot take the CLI down

#: Plugins that must be skipped with one warning line; (module body, text the warning must name).
HOSTILE = {
    "misspelled-hook": (
        """
from vibench import hookimpl

@hookimpl
def register_method(register):
    register("m", "x:Y", summary="s", tasks=("apr",), inputs=("camera",))
""",
        "unknown hook 'register_method'; did you mean 'register_methods'?",
    ),
    "wrong-hook-argument": (
        """
from vibench import hookimpl

@hookimpl
def register_metrics(reg):
    reg("m", "x:Y", summary="s", unit="m")
""",
        "invalid hook: PluginValidationError",
    ),
    "sys-exit-at-import": ("import sys\nsys.exit(3)\n", "failed to load: SystemExit: sys.exit(3)"),
    "system-exit-at-import": ("raise SystemExit\n", "failed to load: SystemExit: sys.exit()"),
    "keyboard-interrupt-at-import": ("raise KeyboardInterrupt\n", "failed to load: KeyboardInterrupt"),
    "hook-returns-garbage": (
        """
from vibench import hookimpl

@hookimpl
def register_metrics(register):
    return ["ate2", "vibench.evaluation.metrics:ATE"]
""",
        "register_metrics: returned list",
    ),
    "hook-registers-garbage": (
        """
from vibench import hookimpl

@hookimpl
def register_methods(register):
    register("m", 42, summary="s", tasks=("apr",), inputs=("camera",))
""",
        "target 42 is neither 'module:Attribute' nor a class",
    ),
    "tasks-as-a-string": (
        """
from vibench import hookimpl

@hookimpl
def register_methods(register):
    register("m", "x:Y", summary="s", tasks="apr", inputs=("camera",))
""",
        "tasks must be a non-empty tuple of names, not 'apr'",
    ),
    "hook-calls-sys-exit": (
        """
import sys
from vibench import hookimpl

@hookimpl
def register_metrics(register):
    sys.exit("bye")
""",
        "register_metrics: SystemExit: sys.exit('bye')",
    ),
    "no-hookimpl-marker": (
        """
def register_metrics(register):
    register("m", "x:Y", summary="s", unit="m")
""",
        "register_metrics not decorated with @vibench.hookimpl",
    ),
}

#: Commands that must still work with each hostile plugin installed, and what their output shows.
COMMANDS = [
    (["plugins", "-f", "json"], '"name": "vibench"'),
    (["methods"], "posenet"),
    (["metrics"], "ate"),
    (["datasets"], "synthetic"),
    (["--help"], "Usage: vibench"),
]


def _child_env(site, strict=False):
    import os

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), *sys.path]), "COLUMNS": "120"}
    env.pop("VIBENCH_LOAD_PLUGINS", None)
    env.pop("VIBENCH_STRICT_PLUGINS", None)
    if strict:
        env["VIBENCH_STRICT_PLUGINS"] = "1"
    return env


def run_vibench(site, args, strict=False):
    """``python -m vibench ARGS`` in a child process that sees the plugin folder ``site``."""
    return subprocess.run(
        [sys.executable, "-m", "vibench", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=_child_env(site, strict),
    )


#: Runs several commands in one child process, each as a fresh start of vibench (the plugin
#: manager is rebuilt, so the plugin is imported and registered again), and prints their results.
RUN_COMMANDS = """
import contextlib, io, json, sys
from vibench import plugins
from vibench.cli import app
results = []
for args in json.loads(sys.argv[1]):
    plugins.reset()
    out, err, code = io.StringIO(), io.StringIO(), 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            app(args, prog_name="vibench")
        except SystemExit as exc:
            code = exc.code or 0
    results.append({"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()})
print(json.dumps(results))
"""


def run_commands(site, commands):
    proc = subprocess.run(
        [sys.executable, "-c", RUN_COMMANDS, json.dumps(commands)],
        capture_output=True,
        text=True,
        timeout=300,
        env=_child_env(site),
    )
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_plugin_is_skipped_with_one_warning_and_every_command_works(tmp_path, case):
    body, named = HOSTILE[case]
    module = "vibench_" + case.replace("-", "_")
    make_dist(tmp_path, f"vibench-{case}", module, body)
    results = run_commands(tmp_path, [args for args, _ in COMMANDS])
    for (args, shown), res in zip(COMMANDS, results, strict=False):
        assert res["code"] == 0, (args, res["stderr"])
        assert shown in res["stdout"], (args, res["stdout"][-500:])
        assert "Traceback" not in res["stderr"], res["stderr"]
        warnings = [line for line in res["stderr"].splitlines() if f"vibench-{case}" in line]
        if args == ["--help"]:  # help loads no plugins
            assert warnings == []
            continue
        # a broken hook shows where its registry is used; `plugins` runs every hook
        assert len(warnings) == 1 if args[0] == "plugins" else len(warnings) <= 1, res["stderr"]
        for line in warnings:
            assert line.startswith("vibench: warning: plugin ") and named in line, warnings
    rows = {r["name"]: r for r in json.loads(results[0]["stdout"])}
    assert rows[f"vibench-{case}"]["status"] == "error"
    assert named in rows[f"vibench-{case}"]["error"]
    assert rows["vibench"]["status"] == "ok"
    # and a real process start (`python -m vibench`) says the same
    proc = run_vibench(tmp_path, ["plugins", "-f", "json"])
    assert proc.returncode == 0, proc.stderr
    assert len([ln for ln in proc.stderr.splitlines() if f"vibench-{case}" in ln]) == 1, proc.stderr
    assert json.loads(proc.stdout) == json.loads(results[0]["stdout"])


@pytest.mark.parametrize(
    "case", ["misspelled-hook", "sys-exit-at-import", "keyboard-interrupt-at-import", "hook-returns-garbage"]
)
def test_strict_plugins_reraise(tmp_path, case):
    body, _ = HOSTILE[case]
    make_dist(tmp_path, f"vibench-{case}", "vibench_" + case.replace("-", "_"), body)
    proc = run_vibench(tmp_path, ["metrics"], strict=True)
    # the plugin's own exception comes through: pluggy's error, its exit status, the interrupt
    # (which the CLI reports as such), the registration error (a one-line user error)
    expected, code = {
        "misspelled-hook": ("PluginValidationError: unknown hook 'register_method'", 1),
        "sys-exit-at-import": ("", 3),
        "keyboard-interrupt-at-import": ("error: interrupted", 130),
        "hook-returns-garbage": ("error: returned list", 1),
    }[case]
    assert proc.returncode == code, proc.stderr
    assert expected in proc.stderr


def test_good_plugin_keeps_working_beside_a_hostile_one(site):
    make_dist(
        site,
        "vibench-const",
        "vibench_const3",
        GOOD_PLUGIN.format(metric="const3", method="m3", module="vibench_const3"),
        impl=IMPL.format(value=0.5),
    )
    make_dist(site, "vibench-typo", "vibench_typo", HOSTILE["misspelled-hook"][0])
    assert registry.metrics().get("const3").source == "vibench-const"
    infos = {i.name: i for i in plugins.get_plugins().infos}
    assert infos["vibench-const"].status == "ok"
    assert sorted(infos["vibench-const"].hooks) == ["register_methods", "register_metrics"]
    assert infos["vibench-typo"].status == "error" and infos["vibench-typo"].hooks == []


def test_a_lazily_loaded_target_calling_sys_exit_is_an_error_not_an_exit(site):
    make_dist(
        site,
        "vibench-exits",
        "vibench_exits",
        """
from vibench import hookimpl

@hookimpl
def register_metrics(register):
    register("exits", "vibench_exits_impl:M", summary="s", unit="m")
""",
        impl="import sys\nsys.exit(4)\n",
    )
    with pytest.raises(VibenchError, match=r"metric 'exits' .* cannot be loaded .*SystemExit: sys.exit\(4\)"):
        registry.metrics().get("exits").load()
    res = runner.invoke(app, ["metrics"])
    assert res.exit_code == 0 and "sys.exit(4)" in res.stdout


def test_registries_follow_the_plugin_manager(site):
    before = registry.metrics()
    assert registry.metrics() is before
    make_dist(
        site,
        "vibench-late",
        "vibench_late",
        GOOD_PLUGIN.format(metric="late", method="m4", module="vibench_late"),
        impl=IMPL.format(value=1),
    )
    assert "late" not in before.names()
    plugins.reset()  # a new manager: the registries are collected again
    assert "late" in registry.metrics().names()
