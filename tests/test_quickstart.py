"""``vibench quickstart`` end to end on a small synthetic dataset (same entry name, tiny recipe)."""

from __future__ import annotations

import pytest

pytest.importorskip("torch")

from typer.testing import CliRunner  # noqa: E402

from conftest import SMALL_SYNTHETIC as SMALL  # noqa: E402
from vibench.cli import app  # noqa: E402


def test_quickstart_generates_data_trains_and_prints_tables(tmp_path, monkeypatch):
    user = tmp_path / "datasets.yaml"
    user.write_text(SMALL.format(root=tmp_path / "synthetic"))
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "runs"
    args = [
        "quickstart",
        "--out",
        str(out),
        "-q",
        "-m",
        "mean-pose",
        "-m",
        "zero-motion",
        "-m",
        "constant-velocity",
    ]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert (tmp_path / "synthetic" / "test_0" / "mav0" / "cam0" / "data.csv").exists()
    assert "**APR: med**" in res.stdout and "**RPR: rel**" in res.stdout
    assert "mean-pose" in res.stdout and "constant-velocity" in res.stdout
    results = sorted(p.relative_to(out).as_posix() for p in out.rglob("results.json"))
    assert results == [
        "synthetic/default/apr/mean-pose/seed-0/results.json",
        "synthetic/default/rpr/constant-velocity/seed-0/results.json",
        "synthetic/default/rpr/zero-motion/seed-0/results.json",
    ]
    # a second call reuses the finished runs
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0 and again.stdout == res.stdout
    bad = CliRunner().invoke(app, ["quickstart", "--out", str(out), "-q", "-m", "nosuch"])
    assert bad.exit_code == 1 and "nosuch" in bad.stderr


def test_fusion_runs_start_from_the_quickstart_baselines(tmp_path):
    from vibench.quickstart import FUSION_PLAN, PLAN, baseline_init_sets

    base = tmp_path / "synthetic" / "default"
    sets = baseline_init_sets(tmp_path, seed=3)
    assert sets("ssf", "apr") == [
        f"init_visual={base / 'apr' / 'posenet' / 'seed-3'}",
        f"init_imu={base / 'rpr' / 'imunet' / 'seed-3'}",
    ]
    assert sets("concat", "rpr")[0] == f"init_visual={base / 'rpr' / 'flownet' / 'seed-3'}"
    assert sets("mapnet", "apr") == [f"init_visual={base / 'apr' / 'posenet' / 'seed-3'}"]
    assert sets("posenet", "apr") == [] and sets("imunet", "rpr") == []
    # every fusion run of `--fusion` finds its baselines in the plan before it
    planned = [m for m, _ in PLAN]
    assert all(m not in planned for m, _ in FUSION_PLAN)
    assert {"posenet", "imunet", "flownet"} <= set(planned)
