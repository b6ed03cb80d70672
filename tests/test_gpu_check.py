"""benchmarks/gpu_check.py, the GPU path, kept from rotting by its CPU run: every method trains,
is timed and passes the fp32 equality check, and what it prints is what its JSON says."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "gpu_check.py"
METHODS = ("posenet", "flownet", "imunet", "mmtm:apr", "mmtm:rpr")


def _gpu_check():
    spec = importlib.util.spec_from_file_location("gpu_check", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_equality_check_fails_on_a_difference_or_a_nan() -> None:
    import torch

    gc = _gpu_check()
    ref = [{"loss": torch.tensor([2.0]), "grads": torch.ones(5), "outputs.p": torch.full((4, 3), 10.0)}]
    same = gc.compare(ref, [{k: v.clone() for k, v in r.items()} for r in ref])
    assert same["passed"] and same["outputs_rel"] == 0.0
    off = [{**ref[0], "outputs.p": ref[0]["outputs.p"] + torch.tensor([0.0, 0.0, 0.01])}]
    worse = gc.compare(ref, off)
    assert not worse["passed"]
    assert worse["outputs_abs"] == pytest.approx(0.01, rel=1e-4)
    assert worse["outputs_rel"] == pytest.approx(1e-3, rel=1e-4)
    nan = [{**ref[0], "grads": torch.tensor([1.0, 1.0, math.nan, 1.0, 1.0])}]
    assert not gc.compare(ref, nan)["passed"]


def _rows(text: str, header: str) -> list[list[str]]:
    """The body rows of the Markdown table under the heading that starts with ``header``."""
    lines = text[text.index(header) :].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|---"))
    rows = []
    for line in lines[start + 1 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def _number(cell: str) -> float:
    return float(cell.replace(",", "").rstrip("x%").strip())


@pytest.mark.slow
def test_gpu_check_runs_every_method_on_the_cpu(tmp_path: Path) -> None:
    out = tmp_path / "gpu.json"
    env = {**os.environ, "VIBENCH_CACHE": str(tmp_path / "cache"), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--device", "cpu", "--quick", "--steps", "2", "--json", str(out)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    result = json.loads(out.read_text())

    # every method trained in fp32, with real figures
    fp32 = {r["method"]: r for r in result["rows"] if r["variant"] == "fp32"}
    assert set(fp32) == set(METHODS)
    for r in result["rows"]:
        assert r["steps"] == 2 and r["batch"] == 4
        assert r["samples_per_s"] > 0 and math.isfinite(r["samples_per_s"])
        assert r["flops_per_sample"] > 1e6  # the paper's architectures: >= 0.1 GFLOP at 32x32
        assert 0 < r["share_of_peak"] < 5  # of the fp32 matmul rate measured in the run
        assert 0 <= r["wait_share"] < 1 and r["peak_mib"] > 0 and math.isfinite(r["last_loss"])
    # layouts only where there are 2-D convolutions; TF32 is CUDA's
    assert {r["variant"] for r in result["rows"] if r["method"] == "imunet"} <= {"fp32", "bf16"}
    assert any(r["variant"] == "channels_last" for r in result["rows"] if r["method"] == "posenet")
    assert all("tf32" not in r["variant"] for r in result["rows"])
    assert result["matmul_tflops"]["fp32"] > 0 and result["peaks"]["fp32"] == result["matmul_tflops"]["fp32"]
    assert result["data"]["frames"] > 0 and result["data"]["generate_s"] > 0

    # the equality check ran on every method and passed within the stated tolerance
    checks = {e["method"]: e for e in result["equality"]}
    assert set(checks) == set(METHODS)
    for e in checks.values():
        assert e["passed"] and e["reference"] == "CPU, 1 thread"
        for key, tol in result["tolerance"].items():
            assert 0 <= e[f"{key}_rel"] <= tol

    # the printed tables say the same
    text = proc.stdout
    assert re.search(r"fp32 matmul \d+x\d+ measured in this run: [\d,]+ GFLOP/s", text)
    printed = {(row[0], row[1]): row for row in _rows(text, "## Training throughput")}
    for r in result["rows"]:
        row = printed[(r["method"], r["variant"])]
        assert _number(row[4]) == pytest.approx(r["samples_per_s"], abs=0.051)
        assert _number(row[6]) == pytest.approx(100 * r["share_of_peak"], abs=0.051)
        assert _number(row[7]) == pytest.approx(100 * r["wait_share"], abs=0.051)
    eq = {row[0]: row for row in _rows(text, "## fp32 equality")}
    assert set(eq) == set(METHODS) and all(row[-1] == "yes" for row in eq.values())
