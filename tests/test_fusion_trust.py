"""Comparisons that are evidence: a fusion run reports a trained model of its own (never a silent
copy of its baselines), apr fusion is multi-task, both modalities change the outputs, BNN
variances are learned, PGO lowers the error of noisy absolute poses, and quaternion labels are
sign-continuous in the simple-difference losses."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import tiny_sets  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402


def run(tiny, method, task, *sets, out="runs", epochs=1):
    req = RunRequest(
        method=method,
        dataset="tiny",
        task=task,
        epochs=epochs,
        batch_size=4,
        sets=tiny_sets(method, *sets),
        out=tiny / out,
        quiet=True,
    )
    return train(req).run_dir


def relative_rows(path):
    return np.array(
        [[float(x) for x in ln.split()[2:]] for ln in path.read_text().splitlines() if not ln.startswith("#")]
    )


@pytest.fixture
def rpr_baselines(tiny):
    return run(tiny, "imunet", "rpr", out="i"), run(tiny, "flownet", "rpr", out="f")


def test_fusion_from_baselines_reports_a_trained_model_not_its_start(tiny, rpr_baselines):
    imunet, flownet = rpr_baselines
    d = run(tiny, "concat", "rpr", f"init_imu={imunet}", f"init_visual={flownet}", "residual=true", out="c")
    rows = list(csv.DictReader(open(d / "metrics.csv")))
    assert [r["epoch"] for r in rows] == ["0", "1"]
    # the start is validated and recorded, but it is not a selection candidate
    assert rows[0]["best"] == "False" and rows[1]["best"] == "True"
    results = json.loads((d / "results.json").read_text())
    assert results["best_epoch"] == 1 and results["selected"] == "epoch 1"
    assert all(r["best_epoch"] == 1 and r["preset"] == "paper" for r in results["records"])
    mine = relative_rows(d / "predictions" / "s2.relative.txt")
    base = relative_rows(imunet / "predictions" / "s2.relative.txt")
    assert mine.shape == base.shape
    assert np.abs(mine - base).max() > 1e-5  # not IMUNet's predictions under another name


def test_a_run_that_reports_its_start_says_so(tiny, rpr_baselines):
    imunet, flownet = rpr_baselines
    d = run(
        tiny, "ssf", "rpr", f"init_imu={imunet}", f"init_visual={flownet}", "residual=true", out="s", epochs=0
    )
    results = json.loads((d / "results.json").read_text())
    assert results["best_epoch"] == 0 and results["selected"] == "epoch 0 = start"
    assert {r["selected"] for r in results["records"]} == {"epoch 0 = start"}


def test_a_fusion_run_stopped_before_its_first_epoch_reports_its_start_as_such(tiny, monkeypatch):
    """Ctrl-C in the first epoch, then ``vibench predict``: best.pt is still the baselines' copy,
    and the records say so (so ``vibench table`` marks the row)."""
    import vibench.engine.train as engine_train
    from vibench.engine.predict import predict_run, score_run

    imunet = run(tiny, "imunet", "rpr", out="i")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine_train, "train_step", interrupted)
    req = RunRequest(
        method="concat",
        dataset="tiny",
        task="rpr",
        epochs=2,
        batch_size=4,
        sets=tiny_sets("concat", f"init_imu={imunet}", "residual=true"),
        out=tiny / "c",
        quiet=True,
    )
    result = train(req)
    assert result.interrupted and result.best_epoch is None
    predict_run(result.run_dir, quiet=True)
    records = score_run(result.run_dir)
    assert {(r["best_epoch"], r["selected"]) for r in records} == {(0, "epoch 0 = start")}


def test_apr_fusion_is_multitask_and_its_relative_error_scores_its_relative_head(tiny):
    d = run(tiny, "concat", "apr")
    rel = d / "predictions" / "s2.relative.txt"
    assert rel.exists()
    rows = relative_rows(rel)
    assert rows.shape == (79, 7)  # every interval of the 80 test frames
    records = json.loads((d / "results.json").read_text())["records"]
    by_metric = {(r["metric"], r["scored"]): r for r in records}
    assert ("rel", "trajectory") not in by_metric  # the relative error is the head's only
    assert by_metric[("rel", "relative head")]["estimate"].endswith("s2.relative.txt")
    assert {("med", "trajectory"), ("ate", "trajectory"), ("atle", "trajectory")} <= set(by_metric)
    # the chained relative head has an ATE and ATLE of its own (the paper's MMTM module table)
    for metric in ("ate", "atle"):
        assert by_metric[(metric, "relative head")]["estimate"].endswith("s2.relative.txt")
    assert len([r for r in records if r["metric"] == "rel"]) == len(
        [r for r in records if r["metric"] == "med"]
    )
    from vibench.engine.runs import checkpoint as ckpt

    state = ckpt.load(d / "checkpoints" / "last.pt")["model"]
    assert "criteria.rel.s_x" in state and "net.rel_head.fc_p.weight" in state
    assert "net.base_abs.fc_p.weight" not in state  # the paper preset has no residual heads


#: the apr fusion methods of issue 11's multi-task item (apr-rpr-pgo and auxilearn were already)
APR_FUSION = ("concat", "concat-bilstm", "ssf", "ssf-bilstm", "mmtm", "bnn")


def _apr_batch(steps, b=2, size=32):
    from vibench.samples import NormStats

    g = torch.Generator().manual_seed(0)
    q = torch.nn.functional.normalize(torch.randn(b, steps, 4, generator=g), dim=-1)
    dq = torch.nn.functional.normalize(torch.randn(b, steps - 1, 4, generator=g), dim=-1)
    batch = {
        "images": torch.randn(b, steps, 1, size, size, generator=g),
        "gyro": torch.randn(b, steps, 200, 3, generator=g),
        "accel": torch.randn(b, steps, 200, 3, generator=g),
        "p": torch.randn(b, steps, 3, generator=g),
        "q": q,
        "dp": 0.1 * torch.randn(b, steps - 1, 3, generator=g),
        "dq": dq,
        "t_ns": torch.arange(b * steps).reshape(b, steps) * 50_000_000,
        "index": torch.arange(b * steps).reshape(b, steps),
    }
    return batch, NormStats.identity()


@pytest.mark.parametrize("name", APR_FUSION)
def test_every_apr_fusion_method_trains_its_relative_head_with_the_rpr_i_loss(name):
    """The loss is gamma * absolute + beta * relative (RPR_I): beta is an option, in the tuning
    space, and the relative head's only gradient comes from that term."""
    from vibench.engine.config import resolve
    from vibench.registry import methods
    from vibench.tune.space import method_space

    cls = methods().get(name).load()
    space = method_space(cls, name)
    for weight in ("gamma", "beta"):
        assert (space[weight].low, space[weight].high, space[weight].log) == (0.1, 10.0, True)
    losses, grads = {}, {}
    for beta in (0.0, 1.0, 3.0):
        _, options = resolve(cls, preset="paper", cli={}, sets=[f"beta={beta}"], task="apr")
        method = cls("apr", options)
        batch, stats = _apr_batch(method.steps)
        ctx = type("Ctx", (), {"stats": stats, "image_channels": 1, "config": {}})()
        torch.manual_seed(0)
        model = method.build(ctx).eval()  # dropout off: the same outputs for every beta
        assert set(model.criteria) == {"abs", "rel"} and model.net.rel_head is not None
        total, logs = method.loss(model, batch)
        assert {"loss_p", "loss_q", "loss_dp", "loss_dq"} <= set(logs)
        total.backward()
        losses[beta] = float(total.detach())
        grads[beta] = float(model.net.rel_head.fc_p.weight.grad.abs().sum())
        rel = float(model.criteria["rel"](torch.tensor(logs["loss_dp"]), torch.tensor(logs["loss_dq"])))
    assert grads[0.0] == 0.0 and grads[1.0] > 0  # only the RPR_I term trains the relative head
    assert losses[3.0] - losses[1.0] == pytest.approx(2 * rel, rel=1e-4)
    assert losses[1.0] - losses[0.0] == pytest.approx(rel, rel=1e-4)


def test_rpr_relative_records_score_the_trajectory(tiny):
    d = run(tiny, "concat", "rpr")
    records = json.loads((d / "results.json").read_text())["records"]
    assert {r["scored"] for r in records} == {"trajectory"}


@pytest.fixture
def tiny_imu(tmp_path, monkeypatch):
    """The tiny dataset with IMU readings that vary (the default stream is constant)."""
    from vibench.testing import write_tiny_dataset

    monkeypatch.setenv("VIBENCH_DATASETS", str(write_tiny_dataset(tmp_path, imu_noise=0.5)))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    return tmp_path


def _trained_model(tiny, method, task, *sets, out=None):
    from vibench import samples
    from vibench.engine.runs import checkpoint as ckpt
    from vibench.engine.session import session_from_run
    from vibench.engine.train import image_channels

    d = run(tiny, method, task, "max_batches=20", *sets, out=out or f"{method}-{task}")
    session, cfg = session_from_run(d)
    stats = samples.NormStats.from_dict(cfg["stats"])
    spec = session.sample_spec
    test, other = (
        samples.sequence_datasets(
            spec.kind, session.sequences(part), stats=stats, image=session.image_options(), **spec.options
        )[0]
        for part in ("test", "train")
    )
    model = session.method.build(session.model_context(stats, image_channels(test)))
    ckpt.load_model_state(model, ckpt.load(session.run.checkpoint("best")), d)
    model.eval()
    batch, other = (
        torch.utils.data.default_collate([ds[i] for i in range(0, 79, 3)]) for ds in (test, other)
    )
    return session.method, model, batch, other


@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_both_modalities_change_the_outputs_of_a_trained_fusion_model(tiny_imu, task):
    method, model, batch, other = _trained_model(tiny_imu, "ssf", task)
    key = "p" if task == "apr" else "dp"
    assert not torch.equal(other["gyro"], batch["gyro"])  # the training sequence's own IMU
    with torch.no_grad():
        ref = method.predict(model, batch)
        spread = ref[key].std(0).mean()
        for field in ("gyro", "accel", "images"):
            # zeros, other frames of the sequence, and the other sequence's readings (the tiny
            # dataset's sequences share their random images, so for images only the first two)
            replacements = [torch.zeros_like(batch[field]), batch[field].flip(0)]
            if field != "images":
                replacements.append(other[field])
            for replacement in replacements:
                out = method.predict(model, {**batch, field: replacement})
                change = (out[key] - ref[key]).abs().mean()
                assert change > 1e-3 * spread, (field, float(change), float(spread))
    mask = ref["gate_ssf"]
    assert mask.shape[0] == batch["images"].shape[0]
    assert mask.std(0).mean() > 1e-4  # the soft mask is not constant over the sequence


def test_mmtm_excitations_vary_over_a_sequence(tiny_imu):
    method, model, batch, _ = _trained_model(tiny_imu, "mmtm", "rpr", "modules=F-F", "width=0.5")
    with torch.no_grad():
        out = method.predict(model, batch)
    for name in ("gate_mmtm1_visual", "gate_mmtm1_imu", "gate_mmtm3_visual", "gate_mmtm3_imu"):
        g = out[name]
        assert g.std(0).mean() > 1e-5, name  # moved away from the identity start, per sample
        assert (g - 1).abs().mean() > 1e-5, name


@pytest.mark.slow
@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_the_bnn_per_sample_head_ranks_the_errors_a_constant_cannot(tiny, task):
    """What the per-sample head adds over the running error variance and its calibration: the
    variance it writes for each sample ranks that sample's squared error (Spearman rho, every
    axis; 0.51-0.94 measured over seeds 0-2 and both tasks), where the head without its fit
    gives one constant variance (rho is then noise around 0)."""
    from scipy.stats import spearmanr

    def rho_and_spread(fit):
        method, model, batch, _ = _trained_model(
            tiny, "bnn", task, "var_temper=false", f"var_fit={fit}", out=f"fit-{fit}"
        )
        with torch.no_grad():
            out = method.predict(model, batch)
        if task == "apr":
            m = batch["images"].shape[1] // 2
            sq, var = (out["p"] - batch["p"][:, m]) ** 2, out["var_p"]
        else:
            m = (batch["images"].shape[1] - 1) // 2
            sq, var = (out["dp"] - batch["dp"][:, m]) ** 2, out["var_dp"]
        rho = [spearmanr(var[:, k], sq[:, k]).statistic for k in range(3)]
        return np.array(rho), float((var.std(0) / var.mean(0)).max())

    rho, spread = rho_and_spread("true")
    assert rho.min() > 0.3 and rho.mean() > 0.5, rho
    assert spread > 0.1  # per-sample, not one number
    _, flat = rho_and_spread("false")
    assert flat < 1e-3  # without the fit the head's variance is (nearly) one constant


@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_bnn_variance_file_is_calibrated_to_the_scale_of_the_errors(tiny, task):
    """The written ``.variance.txt`` is in the errors' units (m², or m² of Δp) and at their
    scale -- which the running error variance and the calibration on validation give it by
    construction: a check of the file and its units, not of the per-sample head (above)."""
    from vibench.trajectory import read_trajectory

    d = run(tiny, "bnn", task, "max_batches=6")
    lines = [
        ln
        for ln in (d / "predictions" / "s2.variance.txt").read_text().splitlines()
        if not ln.startswith("#")
    ]
    var = np.array([[float(x) for x in ln.split()[1:]] for ln in lines])
    assert var.shape == ((80, 3) if task == "apr" else (79, 3))
    from vibench.engine.runs import checkpoint as ckpt

    state = ckpt.load(d / "checkpoints" / "last.pt")["model"]
    assert bool(state["net.var_head.observed"])
    assert state["net.var_head.fc.weight"].abs().sum() > 0  # the per-sample part trained
    # squared errors of the mean prediction on the test sequence
    gt_poses = json.loads((d / "config.json").read_text())
    if task == "apr":
        from vibench.data.loaders import open_dataset

        seq = open_dataset(gt_poses["dataset"]).sequence("s2")
        est = read_trajectory(d / "predictions" / "s2.tum")
        gt = seq.poses_at(est.t_ns)
        sq = (est.xyz - gt.xyz) ** 2
    else:
        from vibench.data.loaders import open_dataset
        from vibench.geometry import relative

        seq = open_dataset(gt_poses["dataset"]).sequence("s2")
        rows = [
            ln.split()
            for ln in (d / "predictions" / "s2.relative.txt").read_text().splitlines()
            if not ln.startswith("#")
        ]
        t = np.array([[int(r[0]), int(r[1])] for r in rows])
        dp = np.array([[float(x) for x in r[2:5]] for r in rows])
        a, b = seq.poses_at(t[:, 0]), seq.poses_at(t[:, 1])
        sq = (dp - relative(a.xyz, a.q, b.xyz, b.q)[0]) ** 2
    ratio = np.median(var) / np.median(sq)
    # an untrained head predicts a variance of 1 m^2 (apr: one position spread squared), orders
    # of magnitude from the errors; a calibrated one is at their scale
    assert 0.05 < ratio < 20, ratio


def _noisy_graph(n=60, seed=0):
    from vibench import geometry

    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n)
    xyz = np.column_stack([3 * np.cos(t), 3 * np.sin(t), 0.2 * t])
    yaw = t + np.pi / 2
    q = np.column_stack([np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)])
    dp, dq = geometry.relative(xyz[:-1], q[:-1], xyz[1:], q[1:])
    noisy_p = xyz + rng.normal(0, 0.4, xyz.shape)
    outputs = {
        "p": noisy_p.astype(np.float32),
        "q": q.astype(np.float32),
        "rel_dp": (dp + rng.normal(0, 0.005, dp.shape)).astype(np.float32),
        "rel_dq": dq.astype(np.float32),
        "rel_index": np.column_stack([np.arange(n - 1), np.arange(1, n)]),
        "rel_t_ns": np.column_stack([np.arange(n - 1), np.arange(1, n)]) * 50_000_000,
        "node": np.arange(n),
        "t_ns": np.arange(n) * 50_000_000,
    }
    return xyz, outputs


@pytest.mark.parametrize("method", ["apr-rpr-pgo", "mapnet-pgo"])
@pytest.mark.parametrize("mode", ["window", "full"])
def test_pgo_lowers_the_error_of_noisy_absolute_poses_with_accurate_relative_ones(method, mode):
    from vibench.methods.fusion import AprRprPGO
    from vibench.methods.mapnet import MapNetPGO

    cls = {"apr-rpr-pgo": AprRprPGO, "mapnet-pgo": MapNetPGO}[method]
    xyz, outputs = _noisy_graph()
    m = cls("apr", {"pgo": mode})
    before = np.linalg.norm(outputs["p"] - xyz, axis=1).mean()
    out = m.postprocess(dict(outputs), None)
    after = np.linalg.norm(out["p"] - xyz, axis=1).mean()
    assert after < 0.6 * before, (before, after)
    assert "rel_dp" in out and "rel_index" not in out  # relative poses kept for the side file
    none = cls("apr", {"pgo": "none"}).postprocess(dict(outputs), None)
    np.testing.assert_array_equal(none["p"], outputs["p"])


def test_model_selection_of_pgo_methods_scores_the_postprocessed_poses(tiny, monkeypatch):
    from vibench.methods.fusion import AprRprPGO

    real = AprRprPGO.postprocess

    def shifted(self, outputs, sequence):
        out = real(self, outputs, sequence)
        out["p"] = out["p"] + np.array([100.0, 0.0, 0.0], dtype=out["p"].dtype)
        return out

    monkeypatch.setattr(AprRprPGO, "postprocess", shifted)
    d = run(tiny, "apr-rpr-pgo", "apr", out="pgo-shift")
    rows = list(csv.DictReader(open(d / "metrics.csv")))
    assert float(rows[-1]["val_p_median"]) > 90  # validation saw the post-processed poses


def _yaw_quats(yaw):
    return np.column_stack([np.zeros(len(yaw)), np.zeros(len(yaw)), np.sin(yaw / 2), np.cos(yaw / 2)])


def test_simple_differences_have_no_jump_at_180_degrees_yaw():
    from vibench.methods.fusion_terms import simple_difference_terms

    def loss(yaw_deg, offset_deg=0.0, flip=(1.0, 1.0, 1.0)):
        """The orientation term of a tuple at ``yaw_deg`` whose predictions are off by a
        constant ``offset_deg`` of yaw, with the signs ``flip`` (q and -q are one rotation)."""
        yaw = np.radians(np.asarray(yaw_deg))
        labels = _yaw_quats(yaw)
        labels = np.where(labels[:, 3:] < 0, -labels, labels)  # canonical labels: w >= 0
        pred = _yaw_quats(yaw + np.radians(offset_deg)) * np.array(flip)[:, None]
        as_t = lambda a: torch.tensor(a, dtype=torch.float32)[None]  # noqa: E731
        p = torch.zeros(1, 3, 3)
        return float(simple_difference_terms(p, as_t(pred), p, as_t(labels), torch.tensor([[0, 1, 2]]))[1])

    crossing = [178.0, 180.5, 183.0]
    labels = _yaw_quats(np.radians(crossing))
    labels = np.where(labels[:, 3:] < 0, -labels, labels)
    assert labels[0] @ labels[1] < 0  # canonical labels flip sign past 180 degrees
    assert loss(crossing, flip=(1.0, -1.0, 1.0)) < 1e-6
    # a constant yaw error of 2 degrees costs the same across 180 degrees as far from it: a
    # global yaw is an isometry of the quaternions, so only a sign jump could tell them apart
    far = loss([18.0, 20.5, 23.0], offset_deg=2.0)
    assert far < 1e-3
    for flip in ((1.0, 1.0, 1.0), (1.0, -1.0, 1.0), (-1.0, -1.0, 1.0)):
        assert loss(crossing, offset_deg=2.0, flip=flip) == pytest.approx(far, rel=1e-3, abs=1e-7)
    # a wrong motion (5 degrees too much per interval) is still penalised
    wrong = loss(crossing, offset_deg=np.array([0.0, 5.0, 10.0]))
    assert wrong > 1e-2 and wrong > 20 * far
