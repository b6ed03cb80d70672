"""vibench.testing: the helpers plugin authors use (and vibench's own tests)."""

from __future__ import annotations

import importlib
import os
import textwrap

import pytest

import conftest
import vibench.testing as vt
from vibench import plugins


def test_conftest_uses_the_public_helpers():
    assert conftest.write_tiny_dataset is vt.write_tiny_dataset
    assert conftest.write_euroc_sequence is vt.write_euroc_sequence
    assert conftest.smooth_trajectory is vt.smooth_trajectory


def test_environment_sets_and_restores(monkeypatch):
    monkeypatch.setenv("VIBENCH_T1", "old")
    monkeypatch.delenv("VIBENCH_T2", raising=False)
    with vt.environment(VIBENCH_T1="new", VIBENCH_T2="x"):
        assert os.environ["VIBENCH_T1"] == "new" and os.environ["VIBENCH_T2"] == "x"
    assert os.environ["VIBENCH_T1"] == "old" and "VIBENCH_T2" not in os.environ
    with pytest.raises(RuntimeError), vt.environment(VIBENCH_T1=None):
        assert "VIBENCH_T1" not in os.environ
        raise RuntimeError
    assert os.environ["VIBENCH_T1"] == "old"


def test_tiny_dataset_is_a_vibench_dataset(tmp_path, monkeypatch):
    path = vt.write_tiny_dataset(tmp_path)
    monkeypatch.setenv("VIBENCH_DATASETS", str(path))
    from vibench.data.loaders import open_dataset

    loader = open_dataset(vt.TINY_DATASET)
    assert tuple(loader.config.split("rpr").test) == ("s2",)
    seq = loader.sequence("s2")
    assert seq.has_camera and seq.has_imu and len(seq.frame_index) == vt.TINY_FRAMES


def test_read_tum_strict_sees_what_was_written(tmp_path):
    path = tmp_path / "x.tum"
    path.write_text("# method: m\n# task: apr\n1.0 0 0 0 0 0 0 2\n")
    meta, rows = vt.read_tum_strict(path)
    assert meta == {"method": "m", "task": "apr"} and rows.shape == (1, 8) and rows[0, 7] == 2.0
    path.write_text("1.0 0 0\n")
    with pytest.raises(AssertionError, match="expected 8 columns"):
        vt.read_tum_strict(path)


def test_offline_build_problem(monkeypatch):
    monkeypatch.setattr(vt.importlib.metadata, "version", lambda name: "65.5.0")
    monkeypatch.setattr(vt.importlib.util, "find_spec", lambda name: None)
    problem = vt.offline_build_problem()
    assert "65.5.0 < 70.1" in problem and "bdist_wheel" in problem
    monkeypatch.setattr(vt.importlib.metadata, "version", lambda name: "70.1.0")
    assert vt.offline_build_problem() is None


# ----------------------------------------------------------------------------- check_method

torch_needed = pytest.mark.skipif(importlib.util.find_spec("torch") is None, reason="needs torch")

BAD_METHODS = '''
import torch
from torch import nn
from vibench import hookimpl
from vibench.api import Method, SampleSpec


class Net(nn.Module):
    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(3))


class NonUnit(Method):
    """Absolute poses with quaternions of norm 2: the TUM file is not valid."""

    tasks = ("apr",)

    def sample_spec(self):
        return SampleSpec("apr")

    def build(self, context):
        self.context = context
        return Net()

    def loss(self, model, batch):
        return (model.w ** 2).sum(), {}

    def predict(self, model, batch):
        n = len(batch["p"])
        return {"p": model.w.expand(n, 3), "q": torch.tensor([[0.0, 0.0, 0.0, 2.0]]).expand(n, 4)}


class Crashes(NonUnit):
    def loss(self, model, batch):
        raise RuntimeError("my bug")


@hookimpl
def register_methods(register):
    register("nonunit", NonUnit, summary="bad", tasks=("apr",), inputs=("camera",))
    register("crashes", Crashes, summary="bad", tasks=("apr",), inputs=("camera",))
    register("overclaims", NonUnit, summary="bad", tasks=("apr", "rpr"), inputs=("camera",))
'''


@pytest.fixture
def bad_plugin(tmp_path, monkeypatch):
    site = tmp_path / "site"
    info = site / "vibench_bad-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: vibench-bad\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[vibench]\nvibench_bad_checks = vibench_bad_checks\n")
    (site / "vibench_bad_checks.py").write_text(textwrap.dedent(BAD_METHODS))
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", "vibench-bad")
    importlib.invalidate_caches()
    plugins.reset()
    return tmp_path


@torch_needed
def test_check_method_passes_a_builtin_and_restores_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("VIBENCH_DATASETS", "/nowhere.yaml")
    monkeypatch.delenv("VIBENCH_CACHE", raising=False)
    result = vt.check_method("imunet", workdir=tmp_path)
    assert set(result) == {"rpr"}
    rec = result["rpr"]
    assert rec["trajectory"].exists() and rec["rel"]["position"]["pairs"] == vt.TINY_FRAMES
    assert {r["metric"] for r in rec["records"]} >= {"rel", "ate"}
    assert os.environ["VIBENCH_DATASETS"] == "/nowhere.yaml" and "VIBENCH_CACHE" not in os.environ
    again = vt.check_method("imunet", "rpr", workdir=tmp_path)  # a second call gets a fresh run
    assert again["rpr"]["run_dir"] != rec["run_dir"]


@torch_needed
def test_check_method_reports_what_is_wrong(bad_plugin):
    with pytest.raises(
        AssertionError,
        match=r"check_method\('nonunit', task='apr'\).*quaternion 0 "
        r"has norm 2",
    ):
        vt.check_method("nonunit", workdir=bad_plugin / "w1")
    with pytest.raises(AssertionError, match="training failed: RuntimeError: my bug"):
        vt.check_method("crashes", workdir=bad_plugin / "w2")
    with pytest.raises(AssertionError, match="registered for task 'rpr' but the class declares"):
        vt.check_method("overclaims")
    with pytest.raises(AssertionError, match="task 'rpr' is not one the method registers"):
        vt.check_method("nonunit", "rpr")
    with pytest.raises(AssertionError, match="cannot be loaded.*did you mean 'nonunit'"):
        vt.check_method("nonunitt")
