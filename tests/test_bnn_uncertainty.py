"""BNN predictive uncertainty: Monte-Carlo dropout (epistemic) on top of the aleatoric head, a
variance scale fitted on validation only, options checked, predictions repeatable."""

from __future__ import annotations

import csv
import math
from dataclasses import replace

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import tiny_sets  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.train import train  # noqa: E402
from vibench.errors import VibenchError  # noqa: E402


def run(tiny, task, *sets, out="runs"):
    req = RunRequest(
        method="bnn",
        dataset="tiny",
        task=task,
        epochs=1,
        batch_size=4,
        sets=tiny_sets("bnn", "max_batches=6", *sets),
        out=tiny / out,
        quiet=True,
    )
    return train(req).run_dir


def variances(path):
    rows = [ln.split() for ln in path.read_text().splitlines() if not ln.startswith("#")]
    return np.array([[int(r[0])] + [float(x) for x in r[1:]] for r in rows])


def _model_and_batch(d):
    from vibench import samples
    from vibench.engine.runs import checkpoint as ckpt
    from vibench.engine.session import session_from_run
    from vibench.engine.train import image_channels

    session, cfg = session_from_run(d)
    stats = samples.NormStats.from_dict(cfg["stats"])
    spec = session.sample_spec
    ds = samples.sequence_datasets(
        spec.kind, session.sequences("test"), stats=stats, image=session.image_options(), **spec.options
    )[0]
    model = session.method.build(session.model_context(stats, image_channels(ds)))
    ckpt.load_model_state(model, ckpt.load(session.run.checkpoint("best")), d)
    model.eval()
    batch = torch.utils.data.default_collate([ds[i] for i in range(0, 60, 3)])
    return session.method, model, batch


@pytest.mark.slow
@pytest.mark.parametrize("task", ["apr", "rpr"])
def test_calibrated_predictive_variance_of_a_trained_bnn(tiny, task):
    # the Monte-Carlo passes are an option (default 0); with the plain scale (no temperature)
    # the MC term can only add to the variance
    d = run(tiny, task, "mc_samples=16", "var_temper=false")
    check_calibration_is_fitted_on_validation_and_recorded(d)
    check_dropout_variance_is_positive_repeatable_and_zero_without_dropout(d, task)


def check_dropout_variance_is_positive_repeatable_and_zero_without_dropout(d, task):
    method, model, batch = _model_and_batch(d)
    m = batch["images"].shape[1] // 2 if task == "apr" else (batch["images"].shape[1] - 1) // 2
    before = torch.get_rng_state()
    with torch.no_grad():
        epi = method.dropout_variance(model, batch, m)
        again = method.dropout_variance(model, batch, m)
        ref = method.predict(model, batch)
    assert torch.equal(torch.get_rng_state(), before)  # the passes draw from a forked generator
    assert epi.shape == (batch["images"].shape[0], 3)
    assert (epi > 0).all()
    assert torch.equal(epi, again)  # seeded: a prediction is repeatable
    assert not model.net.training and not any(x.training for x in model.net.modules())
    # the reported pose is the deterministic one (dropout off), whatever the MC passes drew
    key = "p" if task == "apr" else "dp"
    with torch.no_grad():
        plain = type(method)(task, {**method.opts, "mc_samples": 0})
        plain.context = method.context
        assert torch.equal(plain.predict(model, batch)[key], ref[key])
        # the MC part is what the written variance adds to the aleatoric one
        var_key = "var_p" if task == "apr" else "var_dp"
        assert (ref[var_key] > plain.predict(model, batch)[var_key]).all()
        # without dropout every pass is the same network: no epistemic variance
        for x in model.net.modules():
            if isinstance(x, torch.nn.Dropout):
                x.p = 0.0
            elif isinstance(x, torch.nn.LSTM):
                x.dropout = 0.0
        assert float(method.dropout_variance(model, batch, m).abs().max()) < 1e-10
    # var_detach (the default): the log-variance's gradient stays out of the shared features
    for detach in (True, False):
        model.net.cfg = replace(model.net.cfg, variance_detach=detach)
        model.zero_grad()
        model.net(batch["images"], batch["gyro"], batch["accel"])["log_var"].sum().backward()
        grad = model.net.proj_i.weight.grad
        assert (grad is None or float(grad.abs().max()) == 0.0) == detach
        assert float(model.net.var_head.fc.weight.grad.abs().max()) > 0


def test_variance_scale_fitted_on_validation_has_the_least_nll():
    from vibench.nn.heads import VarianceHead, gaussian_nll

    gen = torch.Generator().manual_seed(0)
    var = torch.rand(500, 3, generator=gen) + 0.1
    sq = (torch.randn(500, 3, generator=gen) ** 2) * var * torch.tensor([4.0, 0.25, 1.0])
    head = VarianceHead(8, 3)
    head.calib.fill_(2.0)  # a previous fit is replaced, not compounded
    fit = head.fit_calibration(sq, var, temper=False)
    assert fit["temper"] == 1.0 and float(head.temper) == 1.0
    assert torch.allclose(head.calib, (sq / var).mean(0))
    assert torch.allclose(head.calibrated(var), var * (sq / var).mean(0), rtol=1e-5)
    assert 2.5 < float(head.calib[0]) < 5.5 and 0.15 < float(head.calib[1]) < 0.35
    best = gaussian_nll(sq, head.calibrated(var))
    assert fit["nll"] == pytest.approx(best, rel=1e-6)
    for k in (0.7, 1.4):
        assert gaussian_nll(sq, head.calibrated(var) * k) > best
    assert gaussian_nll(sq, var) > best + 0.1


def test_the_temperature_fitted_on_held_out_errors_undoes_an_overspread_log_variance():
    """A head whose log-variances spread twice as wide as the errors' (the true variance is
    ``v ** 0.5`` up to a scale) is calibrated by a temperature near 0.5, which beats any plain
    scale on new samples; on a well-spread head the temperature stays near 1."""
    from vibench.nn.heads import VarianceHead, gaussian_nll

    gen = torch.Generator().manual_seed(4)
    log_v = 3.0 * torch.randn(4000, 3, generator=gen) - 6.0  # the head's (too wide) log-variances
    true_var = 0.01 * torch.exp(0.5 * log_v)
    sq = true_var * torch.randn(4000, 3, generator=gen) ** 2
    v = torch.exp(log_v)
    head = VarianceHead(8, 3)
    fit = head.fit_calibration(sq[:2000], v[:2000])
    assert 0.42 <= fit["temper"] <= 0.58
    plain = VarianceHead(8, 3)
    plain.fit_calibration(sq[:2000], v[:2000], temper=False)
    held_out = gaussian_nll(sq[2000:], head.calibrated(v[2000:]))
    assert held_out < gaussian_nll(sq[2000:], plain.calibrated(v[2000:])) - 0.5
    assert held_out < gaussian_nll(sq[2000:], true_var[2000:]) + 0.05  # as good as the truth
    right = VarianceHead(8, 3)
    assert 0.9 <= right.fit_calibration(sq[:2000], true_var[:2000])["temper"] <= 1.1
    # a checkpoint written before the temperature existed loads as the plain scale
    old = {k: t for k, t in plain.state_dict().items() if k.split(".")[-1] not in ("temper", "centre")}
    loaded = VarianceHead(8, 3)
    loaded.load_state_dict(old)
    assert torch.allclose(loaded.calibrated(v), plain.calibrated(v))


def test_rank_correlation_is_spearmans():
    from scipy.stats import spearmanr

    from vibench.methods.bnn import rank_correlation

    gen = torch.Generator().manual_seed(1)
    a = torch.rand(200, generator=gen)
    b = a + 0.3 * torch.rand(200, generator=gen)
    assert math.isclose(rank_correlation(a, b), spearmanr(a, b).statistic, rel_tol=1e-9)
    assert math.isclose(rank_correlation(a, -a), -1.0, rel_tol=1e-9)


def check_calibration_is_fitted_on_validation_and_recorded(d):
    from vibench.engine.predict import predict_run
    from vibench.engine.runs import checkpoint as ckpt

    rows = list(csv.DictReader(open(d / "metrics.csv")))
    last = rows[-1]
    scale = [float(last[f"var_scale_{a}"]) for a in "xyz"]
    assert all(math.isfinite(s) and s > 0 for s in scale)
    assert any(abs(s - 1.0) > 1e-3 for s in scale)  # a fit, not the initial 1
    assert math.isfinite(float(last["val_nll"])) and -1 <= float(last["val_var_rho"]) <= 1
    state = ckpt.load(d / "checkpoints" / "best.pt")["model"]
    assert np.allclose(state["net.var_head.calib"].numpy(), scale, rtol=1e-5)
    assert float(last["var_temper"]) == 1.0  # var_temper=false
    assert float(state["net.var_head.temper"]) == pytest.approx(float(last["var_temper"]))
    # the calibrated variance is written, and the MC passes are seeded: predicting again with
    # the same run gives the same file; without the MC passes every variance is smaller
    written = variances(d / "predictions" / "s2.variance.txt")
    predict_run(d)
    assert np.array_equal(variances(d / "predictions" / "s2.variance.txt"), written)
    predict_run(d, sets=["mc_samples=0"])
    aleatoric = variances(d / "predictions" / "set-mc_samples-0" / "s2.variance.txt")
    assert np.array_equal(aleatoric[:, 0], written[:, 0])
    assert (written[:, 1:] > aleatoric[:, 1:]).all()


@pytest.mark.slow
def test_calibration_off_keeps_the_scale_at_one(tiny):
    from vibench.engine.runs import checkpoint as ckpt

    d = run(tiny, "rpr", "calibrate=false")
    state = ckpt.load(d / "checkpoints" / "best.pt")["model"]
    assert torch.equal(state["net.var_head.calib"], torch.ones(3))
    assert float(state["net.var_head.temper"]) == 1.0


@pytest.mark.parametrize(
    "sets, message",
    [
        ({"mc_samples": 1}, "mc_samples=1"),
        ({"mc_samples": -2}, "mc_samples=-2"),
        ({"var_lr_mult": 0.0}, "var_lr_mult=0.0"),
        ({"var_fit_samples": 1}, "var_fit_samples"),
        ({"var_fit_l2": -1.0}, "var_fit_l2"),
        ({"var_fit_corrupt_weight": -0.5}, "var_fit_corrupt_weight=-0.5"),
        ({"var_fit_corrupt": "rain"}, "rain"),
    ],
)
def test_bad_uncertainty_options_are_refused(sets, message):
    from vibench.methods.bnn import BNN

    with pytest.raises(VibenchError, match=message):
        BNN("apr", sets)


def test_the_log_variance_head_trains_at_its_own_rate():
    from vibench.methods.bnn import BNN
    from vibench.methods.fusion import FusionModel
    from vibench.methods.fusion_net import VIFusionNet

    method = BNN("rpr", {"var_lr_mult": 7.0, "head_lr_mult": 2.0})
    model = FusionModel(VIFusionNet(method.config()), method.loss_weights())
    groups = method.param_groups(model, 1e-4)
    var_ids = {id(p) for p in model.net.var_head.parameters()}
    (var_group,) = [g for g in groups if {id(p) for p in g["params"]} == var_ids]
    assert math.isclose(var_group["lr"], 7e-4)
    assert all(id(p) not in var_ids for g in groups if g is not var_group for p in g["params"])


def test_fit_log_variance_recovers_a_variance_that_depends_on_the_features():
    from scipy.stats import spearmanr

    from vibench.nn.heads import VarianceHead, fit_log_variance, gaussian_nll

    gen = torch.Generator().manual_seed(3)
    x = torch.randn(2000, 6, generator=gen) * torch.tensor([1.0, 3.0, 0.1, 1.0, 1.0, 1.0]) + 5.0
    true_log_var = torch.stack([1.2 * (x[:, 0] - 5), -0.4 * (x[:, 1] - 5), 0.0 * x[:, 2]], 1) - 4
    sq = torch.exp(true_log_var) * torch.randn(2000, 3, generator=gen) ** 2
    head = VarianceHead(6, 3)
    head.observe(sq[:100])  # the running error variance the head starts from
    fitted = fit_log_variance(head, x[:1000], sq[:1000], l2=1e-4)
    assert fitted["var_fit_steps"] > 1
    with torch.no_grad():
        log_var = head(x[1000:])  # the head's own forward, on samples the fit did not see
    var = torch.exp(log_var)
    for axis in (0, 1):
        rho = spearmanr(var[:, axis], torch.exp(true_log_var[1000:, axis])).statistic
        assert rho > 0.95
    # the weights are those of the raw features (standardisation folded in): slope 1.2 and -0.4
    assert head.fc.weight[0, 0].item() == pytest.approx(1.2, rel=0.25)
    assert head.fc.weight[1, 1].item() == pytest.approx(-0.4, rel=0.25)
    const = sq[:1000].mean(0).expand_as(sq[1000:])
    assert gaussian_nll(sq[1000:], var) < gaussian_nll(sq[1000:], const) - 0.3


@pytest.mark.slow
def test_the_head_is_fitted_after_every_epoch_and_changes_only_the_variance(tiny):
    from vibench.methods.bnn import BNN

    assert BNN.options["var_fit"] and not BNN.presets["paper"]["var_fit"]
    # the tiny dataset's default preset is `paper`, whose bnn has no fit: ask for it
    # the plain scale: on tiny data the temperature fitted on validation may flatten everything
    fitted = run(tiny, "apr", "var_fit=true", "var_temper=false", out="fit")
    plain = run(tiny, "apr", "var_fit=false", "var_temper=false", out="plain")
    rows = list(csv.DictReader(open(fitted / "metrics.csv")))
    assert math.isfinite(float(rows[-1]["var_fit_nll"]))
    assert float(rows[-1]["var_fit_steps"]) > 1
    assert "var_fit_nll" not in next(csv.DictReader(open(plain / "metrics.csv")))
    # the fit reads detached features: the poses are the same, the variances are not
    assert (fitted / "predictions" / "s2.tum").read_text() == (plain / "predictions" / "s2.tum").read_text()
    a = variances(fitted / "predictions" / "s2.variance.txt")
    b = variances(plain / "predictions" / "s2.variance.txt")
    assert np.array_equal(a[:, 0], b[:, 0]) and not np.allclose(a[:, 1:], b[:, 1:])
    assert np.std(np.log(a[:, 1:]), axis=0).min() > 1e-3  # per-sample, not one constant
    with pytest.raises(VibenchError, match="var_detach=true"):
        run(tiny, "apr", "var_fit=true", "var_detach=false", out="attached")
    assert not (tiny / "attached").exists()  # refused before anything was written


@pytest.mark.parametrize("attenuate", [True, False])
def test_without_attenuation_the_mean_trains_on_the_fusion_loss_and_the_variance_apart(attenuate):
    from types import SimpleNamespace

    from vibench.methods.bnn import BNN
    from vibench.nn.heads import VarianceHead

    method = BNN("rpr", {"attenuate": attenuate})
    head = VarianceHead(4, 3)
    model = SimpleNamespace(training=True, net=SimpleNamespace(var_head=head))
    t_ns = torch.tensor([[0, 50, 100]] * 5)
    batch = {"dp": torch.zeros(5, 2, 3), "dq": torch.tensor([0.0, 0, 0, 1]).expand(5, 2, 4), "t_ns": t_ns}
    grads = []
    for level in (0.0, 3.0):
        dp = torch.full((5, 2, 3), 2.0, requires_grad=True)
        log_var = torch.full((5, 2, 3), level, requires_grad=True)
        method.variance_terms = []
        out = {"dp": dp, "dq": batch["dq"].clone(), "log_var": log_var}
        lp, _, valid = method.relative_terms(model, out, batch)
        total = lp[valid].mean() + sum(method.variance_terms, torch.zeros(()))
        total.backward()
        grads.append(dp.grad.clone())
        assert float(log_var.grad.abs().max()) > 0  # the log-variance always learns
        assert (len(method.variance_terms) == 1) != attenuate
    # without attenuation the mean's gradient is the L1 loss's, whatever the variance
    assert torch.allclose(grads[0], grads[1]) != attenuate
    if not attenuate:
        assert torch.allclose(grads[0], torch.full_like(grads[0], 1.0 / 30))


def test_corrupted_fit_samples_are_the_corruptions_of_their_uint8_images():
    from vibench.methods.bnn import corrupt_images
    from vibench.samples import NormStats
    from vibench.samples.corruptions import Corruption

    stats = NormStats(image_mean=(0.4,), image_std=(0.2,))
    gen = np.random.default_rng(0)
    raw = gen.integers(0, 256, size=(2, 3, 1, 16, 16), dtype=np.uint8)
    images = (torch.from_numpy(raw).float() / 255.0 - 0.4) / 0.2
    keys = np.arange(6).reshape(2, 3)
    out = corrupt_images(images, stats, ("salt_pepper", "blur"), np.array([5, 2]), keys, seed=7)
    back = ((out * 0.2 + 0.4) * 255.0).round().numpy().astype(np.uint8)
    for b, (name, level) in enumerate([("salt_pepper", 5), ("blur", 2)]):
        for t in range(3):
            want = Corruption(name, level, 7)(raw[b, t, 0][..., None], key=int(keys[b, t]))[..., 0]
            assert np.array_equal(back[b, t, 0], want)
    # salt and pepper at level 5: a quarter of the pixels at 0 or 255
    changed = (back[0] != raw[0]) & ((back[0] == 0) | (back[0] == 255))
    assert 0.15 < changed.mean() < 0.3


@pytest.mark.slow
def test_the_head_fitted_on_corrupted_copies_too(tiny):
    from vibench.methods.bnn import BNN

    assert BNN.options["var_fit_corrupt"] == "salt-pepper,occlusion"  # the default fits on both
    plain = "var_temper=false"  # tiny data's validation may fit a temperature of 0: a constant
    clean = run(tiny, "apr", "var_fit=true", "var_fit_corrupt=", plain, out="clean")
    noisy = run(tiny, "apr", "var_fit=true", plain, out="noisy")
    unweighted = run(tiny, "apr", "var_fit=true", "var_fit_corrupt_weight=0", plain, out="zero")
    a = variances(clean / "predictions" / "s2.variance.txt")
    b = variances(noisy / "predictions" / "s2.variance.txt")
    assert (clean / "predictions" / "s2.tum").read_text() == (
        noisy / "predictions" / "s2.tum"
    ).read_text()  # the poses do not learn from them
    assert not np.allclose(a[:, 1:], b[:, 1:])
    # a weight of 0 leaves the corrupted copies out of the fit
    assert np.allclose(variances(unweighted / "predictions" / "s2.variance.txt"), a, rtol=1e-5)
    with pytest.raises(VibenchError, match="var_fit_corrupt"):
        run(tiny, "apr", "var_fit_corrupt=other-image", out="refused")
    assert not (tiny / "refused").exists()


def test_fit_weights_count_each_sample_by_its_weight():
    from vibench.nn.heads import VarianceHead, fit_log_variance

    gen = torch.Generator().manual_seed(5)
    x = torch.randn(600, 4, generator=gen)
    sq = torch.exp(0.8 * x[:, :1].expand(600, 2)) * torch.randn(600, 2, generator=gen) ** 2
    noise = torch.exp(-0.8 * x[:, :1].expand(600, 2)) * torch.randn(600, 2, generator=gen) ** 2

    def fitted(features, errors, weight=None):
        head = VarianceHead(4, 2)
        head.observe(sq[:50])
        fit_log_variance(head, features, errors, l2=0.0, weight=weight)
        return head

    alone = fitted(x, sq)
    # the same samples with other samples of weight 0 beside them: the same fit
    zero = fitted(torch.cat([x, x]), torch.cat([sq, noise]), torch.cat([torch.ones(600), torch.zeros(600)]))
    assert torch.allclose(zero.fc.weight, alone.fc.weight, atol=1e-4)
    # weighted in, the opposite trend pulls the slope down; duplicating a sample = weight 2
    mixed = fitted(
        torch.cat([x, x]), torch.cat([sq, noise]), torch.cat([torch.ones(600), torch.full((600,), 0.25)])
    )
    assert 0 < mixed.fc.weight[0, 0] < alone.fc.weight[0, 0] - 0.1
    twice = fitted(torch.cat([x, x[:300]]), torch.cat([sq, sq[:300]]))
    weighted = fitted(x, sq, torch.cat([torch.full((300,), 2.0), torch.ones(300)]))
    assert torch.allclose(twice.fc.weight, weighted.fc.weight, atol=1e-3)
