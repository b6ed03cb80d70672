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


def test_the_first_line_estimates_the_time_and_the_overall_bar_reports_in_logs(tmp_path, monkeypatch):
    """Not quiet: the first line names what will run and about how long on this machine (the
    probe scales the measured run times); in a log the overall progress is a line per part."""
    from vibench.quickstart import PLAN, REFERENCE_SECONDS, estimate_seconds

    same = estimate_seconds(PLAN, 1.0)
    assert same == [REFERENCE_SECONDS[p] for p in PLAN]
    slow = estimate_seconds(PLAN, 2.0, with_data=True)
    assert len(slow) == len(PLAN) + 1 and slow[1:] == [2 * s for s in same]  # twice as slow
    # each learned part by its own encoders' factor; the references by the median factor
    mixed = dict(
        zip(PLAN, estimate_seconds(PLAN, {"googlenet": 3.0, "flownet": 1.0, "imu": 2.0}), strict=True)
    )
    assert mixed[("posenet", "apr")] == 3 * REFERENCE_SECONDS[("posenet", "apr")]
    assert mixed[("flownet", "rpr")] == REFERENCE_SECONDS[("flownet", "rpr")]
    assert mixed[("mean-pose", "apr")] == 2 * REFERENCE_SECONDS[("mean-pose", "apr")]
    user = tmp_path / "datasets.yaml"
    user.write_text(SMALL.format(root=tmp_path / "synthetic"))
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    res = CliRunner().invoke(
        app, ["quickstart", "--out", str(tmp_path / "runs"), "-m", "mean-pose", "-m", "constant-velocity"]
    )
    assert res.exit_code == 0, res.output
    lines = res.stderr.splitlines()
    assert lines[0].startswith(
        "quickstart: generates the synthetic dataset, trains and scores "
        "mean-pose, constant-velocity (quick preset, on the quickstart's short budget)"
    )
    assert "on this machine (its training steps " in lines[0] and "the reference machine's)" in lines[0]
    done = [ln for ln in lines if ln.startswith("quickstart: ") and " done, about " in ln]
    assert [d.split(",")[0] for d in done] == [
        "quickstart: 1/3 done",
        "quickstart: 2/3 done",
        "quickstart: 3/3 done",
    ]


def test_the_budget_reaches_the_runs_and_only_camera_runs_get_small_images(tmp_path, monkeypatch):
    """The quickstart's budget (chosen on validation) is a set of --set values on top of quick:
    48 px images for the camera methods, PoseNet 2 and FlowNet 8 epochs (2 of warps); the
    baseline initialisation of the fusion runs comes after it."""
    import vibench.engine.train as engine_train
    from vibench.quickstart import FUSION_PLAN, PLAN, budget_sets, run_quickstart

    assert budget_sets("flownet") == ["image_size=48", "epochs=8", "pretrain_epochs=2"]
    assert budget_sets("posenet") == ["image_size=48", "epochs=2"]
    assert budget_sets("ssf") == budget_sets("concat") == ["image_size=48"]
    assert budget_sets("imunet") == budget_sets("gyro-integration") == []
    user = tmp_path / "datasets.yaml"
    user.write_text(SMALL.format(root=tmp_path / "synthetic"))
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    seen = {}

    def fake_train(req, progress=None):
        seen[req.method] = (req.preset, list(req.sets))
        raise KeyboardInterrupt  # stop before any training

    monkeypatch.setattr(engine_train, "train", fake_train)
    for method, task in PLAN + FUSION_PLAN:
        with pytest.raises(KeyboardInterrupt):
            run_quickstart(
                tmp_path / "runs", plan=((method, task),), quiet=True, sets=lambda m, t: ["max_batches=1"]
            )
    assert seen["flownet"] == ("quick", ["image_size=48", "epochs=8", "pretrain_epochs=2", "max_batches=1"])
    assert seen["imunet"] == ("quick", ["max_batches=1"])
    assert seen["concat"] == ("quick", ["image_size=48", "max_batches=1"])


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _bar(estimates, clock):
    import io

    from rich.console import Console

    from vibench.terminal.console import OverallBar

    return OverallBar("q", estimates, Console(file=io.StringIO()), clock=clock)


def test_time_left_only_falls_while_the_speed_holds():
    """Parts whose estimates are a little off (here 1.3x over and under, in turn) and epochs that
    finish in bursts move the time left no more than a countdown: it never rises."""
    clock = _Clock()
    bar = _bar([100.0] * 6, clock)
    shown, measured = [bar.remaining_s()], [bar.measured_s()]
    assert shown[0] == 600.0  # nothing done: the estimate
    for part in range(6):
        took = 130.0 if part % 2 == 0 else 70.0
        for k in range(1, 6):  # five epochs per part, each reported at its end
            clock.t += took / 5
            bar.advance(part, k / 5)
            measured.append(bar.measured_s())
            shown.append(bar.remaining_s())
        bar.part_done(part)
    assert all(b <= a + 1e-9 for a, b in zip(shown, shown[1:], strict=False)), shown
    assert shown[-1] == 0.0
    # the figure before (the estimate left times elapsed / done) went up and down
    assert any(b > a for a, b in zip(measured, measured[1:], strict=False))


def test_time_left_rises_when_the_machine_really_slows_down():
    """The machine gets 3x slower halfway (another job): once the work's speed is more than 1.5x
    below what the figure shown assumed, the time left rises to the new speed's, and falls again."""
    from vibench.terminal.console import ETA_RISE

    clock = _Clock()
    bar = _bar([100.0] * 4, clock)
    shown = []
    for part in range(4):
        took = 100.0 if part < 2 else 300.0
        for k in range(1, 11):
            clock.t += took / 10
            bar.advance(part, k / 10)
            shown.append(bar.remaining_s())
    rises = [i for i in range(1, len(shown)) if shown[i] > shown[i - 1]]
    # only in the slow half, each above 1.5x the countdown (30 s a step in the slow half)
    assert rises and all(i > 20 and shown[i] > ETA_RISE * (shown[i - 1] - 30.0) for i in rises), shown
    assert len(rises) <= 3 and shown[-1] == 0.0
    assert all(b <= a + 1e-9 for a, b in zip(shown[:21], shown[1:21], strict=False))  # steady half
