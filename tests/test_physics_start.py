"""A learned correction must not make the physics worse: a method whose untrained model is a
physics reference (``imunet-residual``: the bias-calibrated gyroscope integration, constant
velocity's Δp) keeps that start when no trained epoch beats it on validation, and says so in its
records; a fusion run from trained baselines still never selects epoch 0."""

from __future__ import annotations

import csv
import json

import pytest

torch = pytest.importorskip("torch")

from conftest import SMALL_SYNTHETIC, tiny_sets  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402


def _run(root, method, *sets, out, epochs=2, dataset="tiny", seed=0, batch_size=4):
    req = RunRequest(
        method=method,
        dataset=dataset,
        task="rpr",
        epochs=epochs,
        batch_size=batch_size,
        sets=tiny_sets(method, *sets) if dataset == "tiny" else list(sets),
        out=root / out,
        quiet=True,
        seed=seed,
    )
    return train(req).run_dir


def _rows(run_dir):
    return list(csv.DictReader(open(run_dir / "metrics.csv")))


def _records(run_dir):
    return json.loads((run_dir / "results.json").read_text())


def _rel(run_dir, quantity):
    (rec,) = [r for r in _records(run_dir)["records"] if r["metric"] == "rel" and r["quantity"] == quantity]
    return rec["median"]


@pytest.fixture
def worse_training(monkeypatch):
    """Every training step makes the model worse (noise on every parameter)."""
    import vibench.engine.train as engine_train

    def harmful_step(method, model, batch, optimizer, device, **kwargs):
        with torch.no_grad():
            for p in model.parameters():
                if p.is_floating_point():
                    p.add_(torch.randn_like(p) * 0.5)
        return {"loss": 0.0}

    monkeypatch.setattr(engine_train, "train_step", harmful_step)


def test_the_untrained_imunet_residual_is_gyro_calibrated(tiny):
    d = _run(tiny, "imunet-residual", out="r", epochs=0)
    rows = _rows(d)
    assert [r["epoch"] for r in rows] == ["0"] and rows[0]["best"] == "True"
    assert float(rows[0]["gyro_bias_x"]) != 0.0  # fitted on the training split before training
    results = _records(d)
    assert results["best_epoch"] == 0 and results["selected"] == "epoch 0 = physics start"
    # the reference over the whole training split, as fit_start sees it (batches of 1: none dropped)
    ref = _run(tiny, "gyro-calibrated", "max_batches=0", out="g", epochs=1, batch_size=1)
    for quantity in ("position", "orientation"):
        assert _rel(d, quantity) == pytest.approx(_rel(ref, quantity), rel=1e-4, abs=1e-7)


def test_the_physics_start_is_kept_when_no_trained_epoch_beats_it(tiny, worse_training):
    d = _run(tiny, "imunet-residual", out="r", epochs=2)
    rows = _rows(d)
    assert [r["epoch"] for r in rows] == ["0", "1", "2"]
    assert rows[0]["best"] == "True" and rows[1]["best"] == rows[2]["best"] == "False"
    assert float(rows[1]["val_dp_median"]) > float(rows[0]["val_dp_median"])
    results = _records(d)
    assert results["best_epoch"] == 0 and results["selected"] == "epoch 0 = physics start"
    assert {(r["best_epoch"], r["selected"]) for r in results["records"]} == {(0, "epoch 0 = physics start")}

    from vibench.results.formats import to_markdown
    from vibench.results.table import pivot

    md = to_markdown(pivot(results["records"], metric="rel"))
    assert "imunet-residual ‡" in md and "physics start" in md
    assert "initialisation (e.g. its baselines)" not in md


def test_a_fusion_run_from_baselines_never_selects_epoch_0_even_when_training_is_worse(tiny, monkeypatch):
    imunet = _run(tiny, "imunet", out="i", epochs=1)
    import vibench.engine.train as engine_train

    def harmful_step(method, model, batch, optimizer, device, **kwargs):
        with torch.no_grad():
            for p in model.parameters():
                if p.is_floating_point() and p.requires_grad:
                    p.add_(torch.randn_like(p) * 0.5)
        return {"loss": 0.0}

    monkeypatch.setattr(engine_train, "train_step", harmful_step)
    d = _run(tiny, "concat", f"init_imu={imunet}", "residual=true", out="c", epochs=1)
    rows = _rows(d)
    assert rows[0]["epoch"] == "0" and rows[0]["best"] == "False"
    assert float(rows[1]["val_dp_median"]) > float(rows[0]["val_dp_median"])  # worse, still chosen
    results = _records(d)
    assert results["best_epoch"] == 1 and results["selected"] == "epoch 1"


def test_selection_labels_and_roles():
    from vibench.engine.factory import create_method
    from vibench.engine.selection import PHYSICS, TRAINED, selection_label, start_role, start_selectable

    def role(name, *sets):
        return start_role(create_method(name, "rpr", sets=list(sets)).method)

    assert role("imunet-residual") == PHYSICS and role("imunet") is None
    # a fusion method on the gyroscope is not declared a physics start: its Δp head is random, or
    # its start is its trained baselines (then the rule of trained starts holds)
    assert role("concat", "gyro_residual=true") is None
    assert role("concat", "gyro_residual=true", "init_imu=x") == TRAINED
    assert start_selectable(PHYSICS, 6) and not start_selectable(TRAINED, 6) and start_selectable(TRAINED, 0)
    assert selection_label(0, PHYSICS) == "epoch 0 = physics start"
    assert selection_label(0, TRAINED) == "epoch 0 = start" and selection_label(3, PHYSICS) == "epoch 3"


@pytest.mark.parametrize("seed", range(5))  # about 2 s each on 2 cores: in the default suite
def test_imunet_residual_is_never_worse_than_its_physics_start_on_validation(tmp_path, monkeypatch, seed):
    """Synthetic data with the generator's EuRoC-size gyroscope bias (0.0786 rad/s), a small
    budget: on the validation-selected epoch, Δp and Δq are no worse than the start's
    (gyro-calibrated Δq, constant velocity's Δp)."""
    path = tmp_path / "synth.yaml"
    path.write_text(SMALL_SYNTHETIC.format(root=tmp_path / "synthetic"))
    monkeypatch.setenv("VIBENCH_DATASETS", str(path))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    d = _run(
        tmp_path,
        "imunet-residual",
        "max_batches=6",
        "width=0.25",
        "lr=1e-3",
        "lr_schedule=cosine",
        out="runs",
        epochs=3,
        dataset="synthetic",
        seed=seed,
        batch_size=16,
    )
    rows = _rows(d)
    start = rows[0]
    (best,) = [r for r in rows if r["epoch"] == str(_records(d)["best_epoch"])]
    assert abs(float(start["gyro_bias_x"])) + abs(float(start["gyro_bias_y"])) > 0.01  # real-size bias
    for key in ("val_dp_median", "val_dq_median_deg"):
        assert float(best[key]) <= float(start[key]) + 1e-9, (key, best[key], start[key])
