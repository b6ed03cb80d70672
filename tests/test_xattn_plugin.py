"""plugins/vibench-xattn: a real third-party method, shipped and discovered as a stranger would.

Default suite: the plugin registered through a real entry point without pip (its source folder on
``sys.path`` plus a fake dist-info), ``vibench.testing.check_method`` for both tasks, the network's
wiring and parameter counts, and its imports (vibench's public API only).

``e2e``: a virtual environment that sees the installed vibench and torch, the plugin installed
into it with pip offline, then the command line in subprocesses: discovery, train / predict / eval,
a broken plugin, ``VIBENCH_LOAD_PLUGINS=""``, and a name clash resolved by ``vibench-xattn:xattn``.
"""

from __future__ import annotations

import ast
import importlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from vibench import plugins, registry
from vibench.testing import (
    TINY_SETS,
    check_method,
    make_venv,
    offline_build_problem,
    pip_install_offline,
    write_tiny_dataset,
)

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "plugins" / "vibench-xattn"
SRC = PLUGIN / "src"


def fake_dist(site: Path, dist: str, version: str, module: str) -> None:
    """A dist-info folder declaring entry point ``module = module`` in group ``vibench``."""
    info = site / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[vibench]\n{module} = {module}\n")


@pytest.fixture
def xattn_registered(tmp_path, monkeypatch):
    """vibench-xattn discovered through its entry point, without pip."""
    site = tmp_path / "site"
    fake_dist(site, "vibench-xattn", "0.1.0", "vibench_xattn")
    monkeypatch.syspath_prepend(str(SRC))
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", "vibench-xattn")
    importlib.invalidate_caches()
    plugins.reset()
    yield
    plugins.reset()


# ----------------------------------------------------------------------------- default suite


def test_xattn_is_registered_lazily(xattn_registered):
    info = next(i for i in plugins.get_plugins().infos if i.name == "vibench-xattn")
    assert info.version == "0.1.0" and info.status == "ok" and info.hooks == ["register_methods"]
    spec = registry.methods().get("xattn")
    assert spec.source == "vibench-xattn" and spec.target == "vibench_xattn.method:CrossAttention"
    assert spec.extra["tasks"] == ("apr", "rpr") and spec.extra["inputs"] == ("camera", "imu")
    assert registry.methods().get("vibench-xattn:xattn") is spec
    code = "import sys, vibench_xattn; print('TORCH', 'torch' in sys.modules)"
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(SRC)},
    )
    assert proc.returncode == 0, proc.stderr
    assert "TORCH False" in proc.stdout


@pytest.mark.slow
@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_xattn_conformance(xattn_registered, tmp_path, task):
    pytest.importorskip("torch")
    result = check_method("xattn", task, workdir=tmp_path / "check")
    assert set(result) == {task}
    assert result[task]["trajectory"].name == "s2.tum"


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names.append(node.module or "")
            names += [f"{node.module}.{a.name}" for a in node.names]
    return names


def test_xattn_uses_the_public_api_only():
    files = sorted((SRC / "vibench_xattn").glob("*.py"))
    assert {f.name for f in files} == {"__init__.py", "method.py"}
    for path in files:
        for name in _imports(path):
            if name.startswith("vibench.") or name == "vibench":
                private = [p for p in name.split(".") if p.startswith("_")]
                assert not private, f"{path.name} imports private vibench API: {name}"
    top = _imports(SRC / "vibench_xattn" / "__init__.py")
    assert not any(n.split(".")[0] in ("torch", "numpy") for n in top), top


def test_xattn_network_wiring_and_size():
    torch = pytest.importorskip("torch")
    sys.path.insert(0, str(SRC))
    try:
        from vibench.nn.model import WithLoss
        from vibench_xattn.method import CrossAttention
    finally:
        sys.path.remove(str(SRC))
    from vibench.api import ModelContext
    from vibench.samples import NormStats

    counts = {}
    torch.manual_seed(0)
    for task in ("apr", "rpr"):
        method = CrossAttention(task, {})
        stats = NormStats.identity(1)
        model = method.build(ModelContext(task, 1, (32, 32), stats, {}))
        assert isinstance(model, WithLoss)
        counts[task] = sum(p.numel() for p in model.parameters())
        model.eval()
        if task == "apr":
            batch = {
                "images": torch.randn(2, 2, 1, 32, 32),
                "gyro": torch.randn(2, 1, 200, 3),
                "accel": torch.randn(2, 1, 200, 3),
            }
        else:
            batch = {
                "images": torch.randn(2, 2, 1, 32, 32),
                "gyro": torch.randn(2, 200, 3),
                "accel": torch.randn(2, 200, 3),
            }
        with torch.no_grad():
            out = method.predict(model, batch)
            keys = ("p", "q") if task == "apr" else ("dp", "dq")
            assert set(out) == set(keys)
            assert out[keys[0]].shape == (2, 3) and out[keys[1]].shape == (2, 4)
            assert torch.allclose(out[keys[1]].norm(dim=-1), torch.ones(2), atol=1e-5)
            # both modalities reach the output through the cross-attention
            imu = method.predict(model, {**batch, "gyro": batch["gyro"] + 1.0})
            img = method.predict(model, {**batch, "images": batch["images"].flip(-1)})
        assert not torch.allclose(imu[keys[0]], out[keys[0]])
        assert not torch.allclose(img[keys[0]], out[keys[0]])
        inertial = model.net.inertial(batch["gyro"].flatten(0, -3)[:2], batch["accel"].flatten(0, -3)[:2])
        assert inertial.shape == (2, 256, 60)  # IMUNet's conv features: 60 inertial tokens
    # GoogLeNet 5,599,904 / FlowNetS-BN 14,616,320 + IMU convs 369,408 + fusion 957,952 +
    # PoseHead(256, 2048) 540,679 (+ relative head 1,799 for apr) + 2 loss weights
    assert counts == {"apr": 7_469_744, "rpr": 16_484_361}


def test_sample_specs():
    sys.path.insert(0, str(SRC))
    try:
        from vibench_xattn.method import CrossAttention
    finally:
        sys.path.remove(str(SRC))
    assert CrossAttention("apr", {}).sample_spec().kind == "fusion"
    assert CrossAttention("apr", {}).sample_spec().options == {"steps": 2}
    assert CrossAttention("rpr", {}).sample_spec().options == {"with_imu": True}
    from vibench.methods.baselines import QUICK

    # the baselines' budget, at a constant rate (trained from scratch)
    assert CrossAttention.presets["quick"] == {**QUICK, "lr_schedule": "constant"}


# ----------------------------------------------------------------------------- e2e: pip install


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    problem = offline_build_problem()
    if problem:
        pytest.skip(problem)
    pytest.importorskip("torch")
    root = tmp_path_factory.mktemp("xattn-venv")
    python = make_venv(root / "venv")
    pip_install_offline(python, PLUGIN)
    data = root / "data"
    data.mkdir()
    yaml_path = write_tiny_dataset(data)
    return python, root, yaml_path


def _env(root: Path, yaml_path: Path, extra_path: Path | None = None, **values: str) -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("VIBENCH_LOAD_PLUGINS", "VIBENCH_STRICT_PLUGINS", "PYTHONPATH")
    }
    env.update(
        {"VIBENCH_DATASETS": str(yaml_path), "VIBENCH_CACHE": str(root / "cache"), "TERMINAL_WIDTH": "200"}
    )
    if extra_path is not None:
        env["PYTHONPATH"] = str(extra_path)
    env.update(values)
    return env


def _vibench(
    python: Path, args: list[str], env: dict[str, str], cwd: Path, ok: bool = True
) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(
        [str(python), "-m", "vibench", *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=600
    )
    if ok:
        assert proc.returncode == 0, f"vibench {' '.join(args)}:\n{proc.stdout}\n{proc.stderr}"
    return proc


def _train_args(method: str, task: str, out: Path) -> list[str]:
    args = [
        "train",
        "--method",
        method,
        "--dataset",
        "tiny",
        "--task",
        task,
        "--epochs",
        "1",
        "--batch-size",
        "4",
        "--out",
        str(out),
        "-q",
        "--no-eval",
    ]
    for item in TINY_SETS:
        args += ["--set", item]
    return args


def _predict_and_eval(python: Path, run: Path, env: dict[str, str], cwd: Path) -> None:
    _vibench(python, ["predict", str(run)], env, cwd)
    pred = run / "predictions" / "s2.tum"
    assert pred.exists()
    res = _vibench(python, ["eval", str(pred), "--format", "json", "-m", "rel", "-m", "ate"], env, cwd)
    rows = json.loads(res.stdout)
    assert {r["metric"] for r in rows} == {"rel", "ate"}
    assert all(r["pairs"] == 80 for r in rows)


@pytest.mark.e2e
def test_installed_plugin_is_discovered(venv):
    python, root, yaml_path = venv
    env = _env(root, yaml_path)
    rows = {r["name"]: r for r in json.loads(_vibench(python, ["plugins", "-f", "json"], env, root).stdout)}
    assert rows["vibench-xattn"]["version"] == "0.1.0"
    assert rows["vibench-xattn"]["status"] == "ok" and not rows["vibench-xattn"]["builtin"]
    methods = {
        m["name"]: m for m in json.loads(_vibench(python, ["methods", "-f", "json"], env, root).stdout)
    }
    assert methods["xattn"]["source"] == "vibench-xattn" and methods["xattn"]["tasks"] == ["apr", "rpr"]
    assert "xattn" in _vibench(python, ["methods"], env, root).stdout
    # installed, not imported from the source tree
    where = subprocess.run(
        [str(python), "-c", "import vibench_xattn; print(vibench_xattn.__file__)"],
        capture_output=True,
        text=True,
        env=env,
        cwd=root,
        timeout=60,
    )
    assert str(root / "venv") in where.stdout, where.stdout + where.stderr


@pytest.mark.slow
@pytest.mark.e2e
def test_installed_plugin_trains_predicts_and_evaluates(venv):
    python, root, yaml_path = venv
    env = _env(root, yaml_path)
    out = root / "runs-apr"
    _vibench(python, _train_args("xattn", "apr", out), env, root)
    run = out / "tiny" / "default" / "apr" / "xattn" / "seed-0"
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["method_source"] == "vibench-xattn"
    assert cfg["versions"]["plugins"]["vibench-xattn"] == "0.1.0"
    _predict_and_eval(python, run, env, root)


@pytest.mark.e2e
def test_broken_plugin_and_load_plugins_selection(venv, tmp_path):
    python, root, yaml_path = venv
    site = tmp_path / "site"
    fake_dist(site, "vibench-broken", "0.0.1", "vibench_broken_e2e")
    (site / "vibench_broken_e2e.py").write_text("raise ImportError('no module named torchx')\n")
    env = _env(root, yaml_path, extra_path=site)
    res = _vibench(python, ["methods"], env, root)
    assert "xattn" in res.stdout and "posenet" in res.stdout
    assert "vibench-broken" in res.stderr and "failed to load" in res.stderr
    rows = {r["name"]: r for r in json.loads(_vibench(python, ["plugins", "-f", "json"], env, root).stdout)}
    assert rows["vibench-broken"]["status"] == "error"
    assert "no module named torchx" in rows["vibench-broken"]["error"]
    assert rows["vibench-xattn"]["status"] == "ok"
    hidden = _env(root, yaml_path, extra_path=site, VIBENCH_LOAD_PLUGINS="")
    res = _vibench(python, ["plugins", "-f", "json"], hidden, root)
    assert {r["name"] for r in json.loads(res.stdout)} == {"vibench"}
    assert "vibench-broken" not in res.stderr
    names = {m["name"] for m in json.loads(_vibench(python, ["methods", "-f", "json"], hidden, root).stdout)}
    assert "xattn" not in names and "posenet" in names
    only = _env(root, yaml_path, extra_path=site, VIBENCH_LOAD_PLUGINS="vibench-xattn")
    res = _vibench(python, ["plugins", "-f", "json"], only, root)
    assert {r["name"] for r in json.loads(res.stdout)} == {"vibench", "vibench-xattn"}


@pytest.mark.slow
@pytest.mark.e2e
def test_name_clash_is_resolved_by_the_qualified_name(venv, tmp_path):
    python, root, yaml_path = venv
    site = tmp_path / "site"
    fake_dist(site, "vibench-other", "2.0.0", "vibench_other_e2e")
    (site / "vibench_other_e2e.py").write_text(
        textwrap.dedent("""
        from vibench import hookimpl

        @hookimpl
        def register_methods(register):
            register("xattn", "vibench_other_e2e:Nothing", summary="another xattn",
                     tasks=("rpr",), inputs=("imu",))
        """)
    )
    env = _env(root, yaml_path, extra_path=site)
    out = root / "runs-rpr"
    res = _vibench(python, _train_args("xattn", "rpr", out), env, root, ok=False)
    assert res.returncode == 1
    assert "'vibench-xattn'" in res.stderr and "'vibench-other'" in res.stderr
    assert "qualified name" in res.stderr and "Traceback" not in res.stderr
    _vibench(python, _train_args("vibench-xattn:xattn", "rpr", out), env, root)
    run = out / "tiny" / "default" / "rpr" / "xattn" / "seed-0"
    assert json.loads((run / "config.json").read_text())["method_source"] == "vibench-xattn"
    _predict_and_eval(python, run, env, root)
