from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vibench.testing import smooth_trajectory, write_euroc_sequence, write_tiny_dataset  # noqa: F401
from vibench.trajectory import Trajectory, write_tum

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

# The suite's run folders live for seconds (pytest removes a passed test's tmp_path at once):
# without fsync most of their checkpoints never reach the disk (vibench.files.atomic.durable). Set
# here, before any test, so that the CLI processes the tests start inherit it too.
os.environ.setdefault("VIBENCH_FSYNC", "0")


def shared(relpath: str) -> Path:
    """A file of ../shared/data, or skip the test when the shared data is absent."""
    path = SHARED_DATA / relpath
    if not path.exists():
        pytest.skip(f"shared data file {relpath} not present at {SHARED_DATA}")
    return path


@pytest.fixture(autouse=True)
def _isolate_plugins(monkeypatch):
    """Installed third-party plugins never leak into tests; every test gets a fresh manager."""
    from vibench import plugins

    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", "")
    monkeypatch.delenv("VIBENCH_STRICT_PLUGINS", raising=False)
    monkeypatch.setenv("TERMINAL_WIDTH", "200")
    plugins.reset()
    yield
    plugins.reset()


def perturb(
    traj: Trajectory,
    seed: int = 1,
    pos_noise: float = 0.05,
    rot_noise: float = 0.02,
    transform: bool = True,
    scale: float = 1.0,
) -> Trajectory:
    """A noisy estimate of ``traj``, optionally in another frame and scale."""
    rng = np.random.default_rng(seed)
    xyz = traj.xyz + rng.normal(0, pos_noise, traj.xyz.shape)
    noise = Rotation.from_rotvec(rng.normal(0, rot_noise, (len(traj), 3)))
    rot = noise * Rotation.from_quat(traj.q)
    if transform:
        g = Rotation.from_rotvec([0.2, -0.1, 1.1])
        xyz = scale * g.apply(xyz) + np.array([1.0, -2.0, 0.5])
        rot = g * rot
    return Trajectory(traj.t.copy(), xyz, rot.as_quat())


def write(tmp_path: Path, name: str, traj: Trajectory, meta: dict | None = None) -> Path:
    path = tmp_path / name
    write_tum(path, traj, meta)
    return path


#: A datasets.yaml of a small ``synthetic`` dataset (``.format(root=...)``): 16x16 images, one
#: 4 s training and one 3 s test pass; recipe keys may be appended (six-space indent).
SMALL_SYNTHETIC = """
datasets:
  synthetic:
    loader: synthetic
    root: {root}
    rates: {{camera: 20, imu: 200, groundtruth: 200}}
    sequences: {{train_0: train_0, test_0: test_0}}
    splits:
      apr:
        default: {{train: [train_0], test: [test_0]}}
      rpr:
        default: {{train: [train_0], test: [test_0]}}
    validation: {{fraction: 0.2}}
    recipe:
      width: 16
      height: 16
      sequences: {{train_0: {{seed: 1, duration_s: 4.0}}, test_0: {{seed: 2, duration_s: 3.0}}}}
"""


#: ``--set`` values that make a training run take a second: small images, two batches per epoch.
TINY_SETS = ["image_size=32", "max_batches=2", "eval_batch_size=16"]

#: The visual encoders' width multiplier of the suite's training runs: a quarter of the channels,
#: 1/16 of the parameters, so that the checkpoints are megabytes, not the paper networks' 100-220 MB
#: (the paper-size networks are pinned by tests/test_paper_counts.py, which builds them).
TINY_WIDTH = "width=0.25"


def tiny_sets(method: str, *extra: str) -> list[str]:
    """TINY_SETS, plus ``width=0.25`` where ``method`` has a visual encoder (a ``width`` option)."""
    from vibench.registry import methods

    has_width = "width" in getattr(methods().get(method).load(), "options", {})
    return [*TINY_SETS, *([TINY_WIDTH] if has_width else []), *extra]


@pytest.fixture(scope="session")
def _tiny_template(tmp_path_factory):
    """The tiny dataset, generated once per session; each test gets its own copy."""
    base = tmp_path_factory.mktemp("tiny-template")
    write_tiny_dataset(base)
    return base


@pytest.fixture
def tiny(tmp_path, monkeypatch, _tiny_template):
    """A tiny synthetic-style dataset ``tiny`` (sequences s1 train, s2 test, 80 frames each) as
    the active datasets file, with its own image cache. A copy of the session's template (tests
    may damage their copy): copying takes ~20 ms where generating took ~0.4 s."""
    import shutil

    shutil.copytree(_tiny_template / "tiny", tmp_path / "tiny")
    path = tmp_path / "tiny.yaml"
    path.write_text(
        (_tiny_template / "tiny.yaml")
        .read_text()
        .replace(str(_tiny_template / "tiny"), str(tmp_path / "tiny"))
    )
    monkeypatch.setenv("VIBENCH_DATASETS", str(path))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    return tmp_path


@pytest.fixture
def pair_files(tmp_path):
    """A reference (200 Hz) and a noisy, transformed estimate (20 Hz, jittered stamps)."""
    ref = smooth_trajectory(n=4000, rate=200.0)
    est_full = perturb(ref)
    idx = np.arange(3, 4000, 10)
    est = est_full.subset(idx)
    jitter = np.random.default_rng(5).uniform(-0.002, 0.002, len(idx))
    est = Trajectory(est.t + jitter, est.xyz, est.q)
    return write(tmp_path, "ref.txt", ref), write(tmp_path, "est.txt", est)


os.environ.setdefault("VIBENCH_LOAD_PLUGINS", "")


def compile_latex(body: str, folder: Path, preamble: str = "") -> Path:
    """``body`` in an article with booktabs and ulem (and ``preamble``), compiled by pdflatex in
    ``folder``: the PDF, or a failed assertion with pdflatex's last output."""
    import subprocess

    doc = folder / "doc.tex"
    doc.write_text(
        "\\documentclass{article}\n\\usepackage{booktabs}\n\\usepackage[normalem]{ulem}\n"
        + preamble
        + "\\begin{document}\n"
        + body
        + "\\end{document}\n",
        encoding="utf-8",
    )
    proc = subprocess.run(
        ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", doc.name],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout[-3000:]
    pdf = folder / "doc.pdf"
    assert pdf.stat().st_size > 0
    return pdf
