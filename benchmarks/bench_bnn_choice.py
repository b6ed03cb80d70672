"""How `bnn`'s variance-fit defaults were chosen: corrupted copies and their weight, on validation.

    python benchmarks/bench_bnn_choice.py RUN [RUN ...] [--weights 0,0.1,0.25,0.5,1]
        [--families salt-pepper+occlusion,salt-pepper+occlusion+patch] [--samples 1024]

For each finished `bnn` run (a run folder of `vibench train -m bnn` or of a bench), this takes its
selected checkpoint and replays what the run's variance fit (``BNN.end_epoch``) does with other
settings, without training: the head's input features and squared errors of ``--samples`` evenly
spaced training samples, clean and corrupted by each candidate corruption (a level 1-5 per
sample, the run's seed), are collected once; for each candidate family of corruptions and weight
the log-variance head is fitted on them (:func:`vibench.nn.heads.fit_log_variance`, the run's
``var_fit_l2``) and calibrated on the clean validation split (scale and temperature,
:meth:`~vibench.nn.heads.VarianceHead.fit_calibration`), as a run does. The poses do not depend on
the head, so this is the run the option would have given at that epoch.

It prints, on the **validation** split only: Spearman's ρ of the predicted variance against the
squared error, and the Gaussian NLL per sample (nats) on the clean validation samples and on
copies corrupted by salt-and-pepper and by occlusion (a level 1-5 per sample, another seed than
the fit's), and their mean -- the criterion the defaults were chosen by. Blur, the corruption
`bench_bnn.py` measures the rise on, is printed for reference and is in no criterion. Nothing is
read from the test split.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

CRITERION = ("clean", "salt_pepper", "occlusion")
SHOWN = ("blur",)


def features(run: Path, samples: int, names: list[str]) -> dict[str, tuple]:
    """{set: (features (N, D), squared errors (N, dims))} for the training samples clean
    (``train``) and corrupted (``train:NAME``), and validation clean (``val``) and corrupted
    (``val:NAME``); plus the head's running error variance (``err_var``) and the fit's L2."""
    import torch
    from torch.utils.data import DataLoader, Subset

    from vibench.engine.runs import checkpoint as ckpt
    from vibench.engine.session import session_from_run
    from vibench.engine.train import build_training_data, image_channels

    session, cfg = session_from_run(run)
    if session.spec.name != "bnn":
        sys.exit(f"error: {run}: a {session.spec.name} run, not bnn")
    train, val, stats = build_training_data(session)
    model = session.method.build(session.model_context(stats, image_channels(val)))
    ckpt.load_model_state(model, ckpt.load(session.run.checkpoint("best")), run)
    model.eval()
    method = session.method
    head = model.net.var_head
    seen: list = []
    head.register_forward_hook(lambda _m, inputs, _o: seen.append(inputs[0]))
    seed = int(cfg.get("seed", session.request.seed))

    def collect(dataset, name: str | None, rng_key: int) -> tuple:
        rng = np.random.default_rng([seed, rng_key])
        feats, errs = [], []
        with torch.inference_mode():
            for batch in DataLoader(dataset, batch_size=128, shuffle=False):
                if name:
                    levels = rng.integers(1, 6, size=batch["images"].shape[0])
                    batch = method.corrupted(batch, name, levels, seed)
                seen.clear()
                f, sq = method.fit_pair(method.forward(model, batch), batch, seen[-1])
                feats.append(f.double())
                errs.append(sq.double())
        return torch.cat(feats), torch.cat(errs)

    index = np.linspace(0, len(train) - 1, min(samples, len(train))).round().astype(int).tolist()
    fit_set = Subset(train, index)
    out: dict[str, tuple] = {"train": collect(fit_set, None, 5)}
    for k, name in enumerate(names):
        out[f"train:{name}"] = collect(fit_set, name, 100 + k)
    out["val"] = collect(val, None, 0)
    for k, name in enumerate(sorted(set(CRITERION[1:]) | set(SHOWN))):
        out[f"val:{name}"] = collect(val, name, 200 + k)
    out["err_var"] = (head.err_var.detach().clone(), float(method.opts["var_fit_l2"]))
    return out


def evaluate(data: dict[str, tuple], family: list[str], weight: float) -> dict[str, float]:
    import torch

    from vibench.methods.bnn import rank_correlation
    from vibench.nn.heads import VarianceHead, fit_log_variance, gaussian_nll

    err_var, l2 = data["err_var"]
    parts = [("train", 1.0)] + [(f"train:{n}", weight) for n in family]
    x = torch.cat([data[p][0] for p, _ in parts])
    e = torch.cat([data[p][1] for p, _ in parts])
    w = torch.cat([torch.full((len(data[p][0]),), wt, dtype=torch.float64) for p, wt in parts])
    head = VarianceHead(x.shape[1], e.shape[1]).double()
    head.err_var.copy_(err_var)
    fit_log_variance(head, x, e, l2, weight=w)

    def variance(key: str) -> torch.Tensor:
        with torch.no_grad():
            return torch.exp(head(data[key][0]))

    fit = head.fit_calibration(data["val"][1], variance("val"))
    res = {
        "temper": fit["temper"],
        "rho": rank_correlation(head.calibrated(variance("val")).sum(1), data["val"][1].sum(1)),
    }
    for name in CRITERION + SHOWN:
        key = "val" if name == "clean" else f"val:{name}"
        res[name] = gaussian_nll(data[key][1], head.calibrated(variance(key)))
    res["criterion"] = float(np.mean([res[n] for n in CRITERION]))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="finished bnn run folders")
    ap.add_argument("--weights", default="0,0.1,0.25,0.5,1")
    ap.add_argument("--families", default="salt-pepper+occlusion,salt-pepper+occlusion+patch")
    ap.add_argument("--samples", type=int, default=1024)
    args = ap.parse_args()
    families = [
        [n.strip().replace("-", "_") for n in f.split("+") if n.strip()]
        for f in args.families.split(",")
        if f.strip()
    ]
    weights = [float(w) for w in args.weights.split(",") if w.strip()]
    names = sorted({n for f in families for n in f})
    for run in args.runs:
        if not (run / "results.json").is_file():
            sys.exit(f"error: {run}: not a finished run")
        data = features(run, args.samples, names)
        print(f"\n### {run} (validation split only)\n")
        print(
            "| fitted on | weight | temperature | ρ clean | NLL clean | NLL salt-pepper | "
            "NLL occlusion | **mean (criterion)** | NLL blur (not a criterion) |"
        )
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for family in families:
            for weight in weights:
                if weight == 0 and family is not families[0]:
                    continue  # weight 0 is the clean fit whatever the family
                r = evaluate(data, family, weight)
                label = "clean only" if weight == 0 else "clean + " + " + ".join(family)
                print(
                    f"| {label} | {weight:g} | {r['temper']:.2f} | {r['rho']:.3f} | "
                    f"{r['clean']:.3f} | {r['salt_pepper']:.3f} | {r['occlusion']:.3f} | "
                    f"**{r['criterion']:.3f}** | {r['blur']:.3f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
