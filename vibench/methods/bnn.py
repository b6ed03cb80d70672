"""``bnn``: Bayesian late fusion (the paper's uncertainty-aware fusion) -- soft mask + BiLSTM
predicting a mean and a per-axis log-variance, the variance written beside the trajectory and
calibrated on validation."""

from __future__ import annotations

import math
from collections.abc import Sized
from typing import Any, Literal, cast

import numpy as np
import torch

from vibench.api import Batch
from vibench.errors import VibenchError
from vibench.methods._common import built_context
from vibench.methods.fusion import FusionModel, SSFBiLSTM
from vibench.methods.fusion_net import VIFusionNet
from vibench.methods.fusion_terms import interval_mask
from vibench.nn.heads import gaussian_nll
from vibench.nn.inputs import normalize_position

#: BNN's uncertainty options: ``mc_samples`` Monte-Carlo dropout passes at prediction (0:
#: aleatoric only, as the paper), ``calibrate`` the variance's calibration on validation (a scale
#: per axis and, with ``var_temper``, a temperature of the log-variances), ``var_lr_mult`` the
#: log-variance head's rate (times the encoders'), ``var_detach`` the head reading the fused
#: feature without back-propagating into it, ``var_fit`` the head fitted to convergence after
#: every epoch on ``var_fit_samples`` training samples in eval mode (L2 ``var_fit_l2`` on
#: standardised features; :meth:`BNN.end_epoch`), each also entering corrupted by every corruption
#: of ``var_fit_corrupt`` with the weight ``var_fit_corrupt_weight``. Chosen on the validation
#: split of the synthetic dataset (bnn, seed 0, quick; benchmarks/README.md, bench_bnn.py): with
#: the head's gradient steps alone Spearman's rho of variance against squared error was 0.14 on
#: validation; fitted on eval-mode training features 0.48 (l2 1e-3) to 0.57 (1e-4); fitted on
#: training-mode features (dropout on) only 0.23. Fitted on clean images only, the head was
#: overconfident on corrupted ones (apr validation NLL 55.9 and 30.9 nats on salt-and-pepper and
#: occlusion copies, against 1.75 clean); the corruptions and their weight are those of least mean
#: validation NLL over the clean, salt-and-pepper and occlusion copies of the validation split
#: (``benchmarks/bench_bnn_choice.py``, seed 0: apr 4.39 nats with weight 0.25, 4.49 with 0.5,
#: 4.68 with 1, 5.09 adding ``patch``; rpr within 0.04 nats of each other; least sum of both).
#: Blur is in neither the fit nor the choice. Monte-Carlo dropout passes made validation worse
#: (rho -0.25 with 16 passes against -0.05 without, before the fit), so they are off unless asked
#: for.
#: ``attenuate`` (the paper's loss): the mean's errors weighted by the predicted ``exp(-s)``; off,
#: the mean trains on the fusion methods' own loss (L1 of Δp, PoseNet's position error) and the
#: log-variance on the detached mean, outside the task weighting -- with the fitted head the
#: attenuated loss let Δp's NLL (variances of ~1e-5 m²) dominate the shared features: validation
#: Δe_med,q of rpr 0.32° (3 seeds) against 0.22° for ssf-bilstm, the same network without the
#: variance, and 0.26° for IMUNet.
BNN_OPTIONS = {
    "mc_samples": 0,
    "calibrate": True,
    "var_temper": True,
    "var_lr_mult": 10.0,
    "var_detach": True,
    "var_fit": True,
    "var_fit_samples": 1024,
    "var_fit_l2": 1e-4,
    "attenuate": False,
    "var_fit_corrupt": "salt-pepper,occlusion",
    "var_fit_corrupt_weight": 0.25,
}
#: corruptions ``var_fit_corrupt`` may name (those that need no other image of the sequence)
FIT_CORRUPTIONS = ("salt_pepper", "blur", "noise_blur", "occlusion", "patch")


def corrupt_images(
    images: torch.Tensor, stats: Any, names: tuple[str, ...], levels: np.ndarray, keys: np.ndarray, seed: int
) -> torch.Tensor:
    """Normalised image tuples (B, S, C, H, W) corrupted as ``vibench predict --corrupt`` would
    corrupt the uint8 images they were made from: sample ``b`` by ``names[b % len(names)]`` at
    level ``levels[b]`` (1-5), keyed by ``keys[b]`` (its frame rows), seeded by ``seed``."""
    from vibench.samples.corruptions import Corruption

    mean = torch.as_tensor(stats.image_mean, dtype=images.dtype).view(-1, 1, 1)
    std = torch.as_tensor(stats.image_std, dtype=images.dtype).view(-1, 1, 1)
    raw = ((images.detach().cpu() * std + mean) * 255.0).round().clamp(0, 255).to(torch.uint8)
    out = raw.numpy().copy()
    for b in range(out.shape[0]):
        fn = Corruption(names[b % len(names)], int(levels[b]), seed)
        for t in range(out.shape[1]):
            frame = np.moveaxis(out[b, t], 0, -1)  # (H, W, C)
            out[b, t] = np.moveaxis(fn(frame, key=int(keys[b, t])), -1, 0)
    back = (torch.from_numpy(out).to(images.dtype) / 255.0 - mean) / std
    return back.to(images.device)


def rank_correlation(a: torch.Tensor, b: torch.Tensor) -> float:
    """Spearman's rho of two 1-d tensors (ranks by sorting; ties are measure-zero here)."""
    if len(a) < 2:
        return math.nan
    ra = torch.argsort(torch.argsort(a)).double()
    rb = torch.argsort(torch.argsort(b)).double()
    return float(torch.corrcoef(torch.stack([ra, rb]))[0, 1])


class BNN(SSFBiLSTM):
    """Bayesian late fusion: soft mask + BiLSTM predicting the position (apr) or Δp (rpr) with a
    per-axis log-variance, trained with Kendall & Gal's aleatoric loss; the predicted variances are
    written beside the trajectory (``<sequence>.variance.txt``, m²).

    The written variance is Kendall & Gal's (2017) predictive variance ``v = aleatoric +
    epistemic``, calibrated on validation: ``calib * exp(centre + temper * (log v - centre))``
    (:meth:`~vibench.nn.heads.VarianceHead.calibrated`).

    - aleatoric: ``exp(s)`` of the log-variance head (:class:`~vibench.nn.heads.VarianceHead`),
      with dropout off. It learns what is hard *in the training data*.
    - epistemic (``--set mc_samples=T``, 0 turns it off): the variance of the position (Δp) over
      ``T`` passes with the training-time dropout of the layers after the encoders on
      (Monte-Carlo dropout; the encoders run once, see
      :meth:`~vibench.methods.fusion_net.VIFusionNet.dropout_samples`). It is meant to grow where
      the model is unsure of its own weights, e.g. on inputs unlike the training images, which
      the aleatoric head never saw. The passes are seeded by the run's seed and the batch, so a
      prediction is repeatable; the reported pose stays the deterministic (dropout off) one, so
      the accuracy does not depend on ``T``.
    - calibration (``--set calibrate=true``): fitted at every validation, on the validation split
      only: the temperature ``temper`` of the log-variances (``var_temper``; 0-2, 1 when off) and
      one scale ``calib`` per axis of least Gaussian NLL, saved in the checkpoint and recorded per
      epoch in ``metrics.csv`` (``var_scale_x/y/z``, ``var_temper``, with the validation NLL
      ``val_nll`` and Spearman's ``val_var_rho`` of variance against squared error). A
      temperature below 1 says the head's log-variances spread wider than the errors' do on
      held-out data; the outputs ``var_p_raw`` / ``var_dp_raw`` are the uncalibrated ones.

    ``var_lr_mult`` and ``var_detach`` give the per-sample head its own rate and keep its gradient
    out of the shared features (the mean's accuracy is then what the other losses make it).
    """

    variance = True
    options = {**SSFBiLSTM.options, **BNN_OPTIONS}
    #: ``paper``: the paper's loss (attenuated by the predicted variance) and no fit of the head
    #: (a 1000-epoch training has the steps to train it); ``quick`` keeps the defaults above.
    presets = {
        **SSFBiLSTM.presets,
        "paper": {**SSFBiLSTM.presets.get("paper", {}), "attenuate": True, "var_fit": False},
    }

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        passes = int(self.opts["mc_samples"])
        if passes < 0 or passes == 1:
            raise VibenchError(
                f"option `mc_samples={passes}`: 0 (aleatoric variance only) or at "
                "least 2 Monte-Carlo dropout passes"
            )
        if not float(self.opts["var_lr_mult"]) > 0:
            raise VibenchError(f"option `var_lr_mult={self.opts['var_lr_mult']}`: must be > 0")
        self.fit_corruptions()  # an unknown name is refused before anything runs
        if self.opts["var_fit"] and not self.opts["var_detach"]:
            raise VibenchError(
                "option `var_fit=true` needs option `var_detach=true` (the fit replaces the "
                "head, which would otherwise shape the shared features)"
            )
        if int(self.opts["var_fit_samples"]) < 2 or not float(self.opts["var_fit_l2"]) >= 0:
            raise VibenchError(
                "option `var_fit_samples` must be >= 2 and option `var_fit_l2` >= 0 (got "
                f"{self.opts['var_fit_samples']}, {self.opts['var_fit_l2']})"
            )
        if not float(self.opts["var_fit_corrupt_weight"]) >= 0:
            raise VibenchError(
                f"option `var_fit_corrupt_weight={self.opts['var_fit_corrupt_weight']}`: must be >= 0"
            )

    def predictive_variance(
        self, model: FusionModel[VIFusionNet], batch: Batch, out: dict[str, Any], m: int
    ) -> torch.Tensor:
        """Per-axis *uncalibrated* variance of step ``m``'s position (apr, m²) or Δp (rpr, m²),
        (B, 3); :meth:`~vibench.nn.heads.VarianceHead.calibrated` gives the written one."""
        var = torch.exp(out["log_var"][:, m])
        if int(self.opts["mc_samples"]):
            var = var + self.dropout_variance(model, batch, m)
        if self.task == "apr":  # normalised units -> metres
            std = torch.as_tensor(built_context(self).stats.position_std, dtype=var.dtype, device=var.device)
            var = var * std**2
        return var

    def end_epoch(
        self, model: FusionModel[VIFusionNet], train: torch.utils.data.Dataset[Any], device: torch.device
    ) -> dict[str, float]:
        """``var_fit``: fit the log-variance head to convergence on the training split.

        ``var_fit_samples`` training samples, evenly spaced (the same every epoch), run through
        the model in eval mode -- the features the head reads at prediction, without dropout --
        and the head's linear layer is fitted to their squared errors (the units of the loss:
        normalised positions for apr, metres for rpr Δp) by :func:`~vibench.nn.heads.
        fit_log_variance`. The head reads detached features (``var_detach``), so the fit changes
        no prediction of the pose, only its variance.

        ``var_fit_corrupt`` (comma-separated names of :mod:`vibench.samples.corruptions`; default
        ``salt-pepper,occlusion``, empty for none): each fit sample also enters corrupted by each
        of those corruptions, at a level 1-5 drawn per sample and corruption once per run seed,
        weighted ``var_fit_corrupt_weight`` against its clean copy's 1, so the head sees what
        errors degraded images give -- a clean training split has none. Only the variance learns
        from them; the poses never see them.
        """
        if not self.opts["var_fit"]:
            return {}
        from torch.utils.data import DataLoader, Subset

        from vibench.nn.heads import fit_log_variance

        size = len(cast(Sized, train))  # the engine's sample datasets are map-style
        n = min(int(self.opts["var_fit_samples"]), size)
        if n < 2:
            return {}
        corrupt = self.fit_corruptions()
        weight_corrupt = float(self.opts["var_fit_corrupt_weight"])
        seed = int(self.context.config.get("seed", 0)) if self.context is not None else 0
        levels = np.random.default_rng([seed, 5]).integers(1, 6, size=(max(len(corrupt), 1), n))
        index = np.linspace(0, size - 1, n).round().astype(int).tolist()
        head = self.variance_head(model)
        seen: list[torch.Tensor] = []
        hook = head.register_forward_hook(lambda _m, inputs, _o: seen.append(inputs[0]))
        feats, errs, weights = [], [], []

        def passes(batch: Batch, first: int) -> list[tuple[dict[str, Any], float]]:
            """The clean batch (weight 1), then a copy per corruption of ``var_fit_corrupt``."""
            out = [(batch, 1.0)]
            if not corrupt or weight_corrupt == 0:
                return out
            b = batch["images"].shape[0]
            for k, name in enumerate(corrupt):
                out.append((self.corrupted(batch, name, levels[k, first : first + b], seed), weight_corrupt))
            return out

        try:
            with torch.inference_mode():
                first = 0
                for clean in DataLoader(Subset(train, index), batch_size=128, shuffle=False):
                    clean = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in clean.items()}
                    for batch, weight in passes(clean, first):
                        seen.clear()
                        f, sq = self.fit_pair(self.forward(model, batch), batch, seen[-1])
                        feats.append(f.float().cpu())
                        errs.append(sq.float().cpu())
                        weights.append(torch.full((len(f),), weight))
                    first += clean["images"].shape[0]
        finally:
            hook.remove()
        return fit_log_variance(
            head, torch.cat(feats), torch.cat(errs), float(self.opts["var_fit_l2"]), weight=torch.cat(weights)
        )

    def corrupted(self, batch: Batch, name: str, levels: np.ndarray, seed: int) -> dict[str, Any]:
        """``batch`` with its images corrupted by ``name`` at ``levels`` (one per sample, 1-5),
        keyed by their frame rows, as :func:`corrupt_images` does."""
        images = batch["images"]
        b = images.shape[0]
        keys = batch["index"].cpu().numpy() if "index" in batch else np.zeros((b, 1), int)
        keys = np.broadcast_to(keys, images.shape[:2])
        return {
            **batch,
            "images": corrupt_images(images, built_context(self).stats, (name,), levels, keys, seed),
        }

    def fit_pair(
        self, out: dict[str, Any], batch: Batch, f: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The head's features at the predicted step and their squared errors, in the loss's
        units (normalised positions for apr, metres of Δp for rpr; rpr's empty intervals left out)."""
        if self.task == "apr":
            m = batch["images"].shape[1] // 2
            target = normalize_position(batch["p"], built_context(self).stats)[:, m]
            return f[:, m], (out["p"][:, m] - target) ** 2
        m = (batch["images"].shape[1] - 1) // 2
        keep = interval_mask(batch["t_ns"])[:, m]
        return f[:, m][keep], ((out["dp"][:, m] - batch["dp"][:, m]) ** 2)[keep]

    def fit_corruptions(self) -> tuple[str, ...]:
        """``var_fit_corrupt``: comma-separated corruption names, or empty."""
        names = tuple(
            n.strip().lower().replace("-", "_")
            for n in str(self.opts["var_fit_corrupt"]).split(",")
            if n.strip()
        )
        for name in names:
            if name not in FIT_CORRUPTIONS:
                from vibench.errors import UnknownNameError

                raise UnknownNameError("var_fit_corrupt corruption", name, FIT_CORRUPTIONS)
        return names

    def dropout_variance(self, model: FusionModel[VIFusionNet], batch: Batch, m: int) -> torch.Tensor:
        """Variance over ``mc_samples`` dropout passes of step ``m``'s position output, (B, 3)."""
        images = batch["images"]
        seed = int(built_context(self).config.get("seed", 0)) * 1_000_003 + int(batch["index"][0, 0])
        with torch.random.fork_rng(devices=[images.device] if images.is_cuda else []):
            torch.manual_seed(seed)
            passes = model.net.dropout_samples(
                images,
                batch["gyro"],
                batch["accel"],
                int(self.opts["mc_samples"]),
                batch.get("gyro_dq"),
                batch.get("gyro_dq_jac"),
            )
        key: Literal["p", "dp"] = "p" if self.task == "apr" else "dp"
        return torch.stack([o[key][:, m] for o in passes]).var(0)

    def calibrate(
        self,
        model: FusionModel[VIFusionNet],
        outputs: dict[str, torch.Tensor],
        labels: dict[str, torch.Tensor],
    ) -> dict[str, float]:
        """Fit the variance's calibration on the validation predictions (``calibrate``: a scale
        per axis and, with ``var_temper``, a temperature) and report the validation NLL, rank
        correlation, scale and temperature."""
        head = self.variance_head(model)
        if self.task == "apr":
            target, pred, raw, keep = labels["p"], outputs["p"], outputs["var_p_raw"], None
        else:
            target, pred, raw = labels["dp"], outputs["dp"], outputs["var_dp_raw"]
            keep = outputs["t_ns"][:, 0] != outputs["t_ns"][:, 1]
        sq = (pred.double() - target[:, target.shape[1] // 2].double()) ** 2
        raw = raw.double()
        if keep is not None:
            sq, raw = sq[keep], raw[keep]
        if self.opts["calibrate"] and len(sq):
            head.fit_calibration(sq, raw, temper=bool(self.opts["var_temper"]))
        var = head.calibrated(raw)
        scale = head.calib.detach().cpu().tolist()
        return {
            "val_nll": gaussian_nll(sq, var),
            "val_var_rho": rank_correlation(var.sum(1), sq.sum(1)),
            **{f"var_scale_{axis}": float(v) for axis, v in zip("xyz", scale, strict=False)},
            "var_temper": float(head.temper),
        }
