"""``vibench predict``: run a trained model over a split's sequences and write TUM trajectories;
``score_run``: evaluate them against the dataset's ground truth (``results.json``)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader

from vibench import __version__, geometry
from vibench.engine.batches import image_channels
from vibench.engine.runs import checkpoint as ckpt
from vibench.engine.session import pick_device, session_from_run
from vibench.engine.step import MEMORY_FORMAT, images_on_device, prepare_batch, prepare_model
from vibench.errors import VibenchError
from vibench.files.atomic import atomic_open, write_text_atomic
from vibench.files.locks import run_lock
from vibench.samples.corruptions import corrupt_folder_name
from vibench.terminal.console import report_step
from vibench.trajectory import Trajectory, write_tum

TASK_METRICS = {"apr": ("med", "rel", "ate", "atle"), "rpr": ("rel", "ate", "atle")}
#: what the relative head of a multi-task apr model is scored with, on its chained poses (the
#: paper's MMTM module table reports e_ATE and e_ATLE of both the absolute and relative outputs)
RELATIVE_HEAD_METRICS = ("rel", "ate", "atle")


def integrate(
    p0: np.ndarray, q0: np.ndarray, dp: np.ndarray, dq: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Chain relative poses from (p0, q0): ``p <- p + R(q) dp``, ``q <- q dq`` (normalised)."""
    n = len(dp)
    xyz = np.empty((n + 1, 3))
    q = np.empty((n + 1, 4))
    xyz[0], q[0] = p0, geometry.normalize(q0)
    dq = geometry.normalize(dq)
    for k in range(n):
        xyz[k + 1] = xyz[k] + geometry.rotate(q[k], dp[k])
        q[k + 1] = geometry.normalize(geometry.mul(q[k], dq[k]))
    return xyz, q


def collect_outputs(
    session: Any,
    model: torch.nn.Module,
    dataset: Any,
    device: torch.device,
    record_gates: bool,
    progress: Any = None,
    stage: str = "predict",
) -> dict[str, np.ndarray]:
    """The method's outputs over ``dataset`` in order, concatenated per key (``t_ns`` added when
    the method gives none; gates only with ``record_gates``)."""
    collate_fn = None
    batch_size = int(session.engine["eval_batch_size"])
    on_device = None
    if images_on_device(device):  # inertial samples resident there, else uint8 images
        from vibench.samples.device_images import collate, raw_images
        from vibench.samples.resident import resident

        on_device = resident(dataset, device)
        if on_device is None:
            dataset, collate_fn = raw_images(dataset), collate
    loader: Any
    if on_device is not None:
        from vibench.samples.resident import ResidentLoader

        loader = ResidentLoader(on_device, batch_size)
    else:
        loader = DataLoader(
            dataset,
            batch_size=batch_size,
            shuffle=False,
            num_workers=int(session.engine["num_workers"]),
            collate_fn=collate_fn,
        )
    parts: dict[str, list[np.ndarray]] = {}
    model.eval()
    with torch.inference_mode():
        for b, batch in enumerate(loader):
            batch = prepare_batch(batch, device, MEMORY_FORMAT)
            out = session.method.predict(model, batch)
            out = {k: v for k, v in out.items() if record_gates or not k.startswith("gate")}
            out.setdefault("t_ns", batch["t_ns"])
            for k, v in out.items():
                v = v.detach().cpu()  # integer outputs (stamps, frame indices) keep their type
                parts.setdefault(k, []).append(v.float().numpy() if v.is_floating_point() else v.numpy())
            report_step(progress, stage, b + 1, len(loader))
    return {k: np.concatenate(v) for k, v in parts.items()}


def _header(session: Any, seq: Any, kind: str, part: str, which: str, corrupt: str | None) -> dict[str, Any]:
    meta = {
        "dataset": session.loader.config.name,
        "sequence": seq.name,
        "method": session.spec.name,
        "task": session.task,
        "kind": kind,
        "split": session.split.name,
        "part": part,
        "seed": session.request.seed,
        "checkpoint": which,
        "vibench": __version__,
    }
    if corrupt:
        meta["corruption"] = corrupt
    return meta


def _drop_zero_intervals(t_ns: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """Tuples repeat their end frames: zero-length intervals carry no motion and are dropped."""
    keep = t_ns[:, 1] != t_ns[:, 0]
    return (t_ns[keep], *(a[keep] for a in arrays))


def _write_relative(path: Path, t_ns: np.ndarray, dp: np.ndarray, dq: np.ndarray) -> None:
    rel = np.column_stack([dp, geometry.normalize(dq)])
    lines = ["# relative poses from frame a to frame b, in frame a", "# t_a_ns t_b_ns dx dy dz qx qy qz qw"]
    lines += [
        f"{a} {b} " + " ".join(map(repr, r))
        for a, b, r in zip(t_ns[:, 0].tolist(), t_ns[:, 1].tolist(), rel.tolist(), strict=False)
    ]
    write_text_atomic(path, "\n".join(lines) + "\n")


def _write_sequence(
    out_dir: Path, session: Any, seq: Any, outputs: dict[str, np.ndarray], meta: dict[str, Any]
) -> Path:
    t_ns = outputs["t_ns"].astype(np.int64)
    if session.method.output_kind() == "absolute":
        stamps = t_ns if t_ns.ndim == 1 else t_ns[:, t_ns.shape[1] // 2]
        traj = Trajectory(stamps / 1e9, outputs["p"], geometry.canonical(outputs["q"]), stamps)
        extra_var = outputs.get("var_p")
        if "rel_dp" in outputs and "rel_t_ns" in outputs:  # a multi-task model's relative head
            rel_t, dp, dq = _drop_zero_intervals(
                outputs["rel_t_ns"].astype(np.int64), outputs["rel_dp"], outputs["rel_dq"]
            )
            _write_relative(out_dir / f"{seq.name}.relative.txt", rel_t, dp, dq)
    else:
        if t_ns.ndim != 2 or t_ns.shape[1] != 2:
            raise VibenchError("relative predictions need (t_a, t_b) stamps per sample")
        keep = t_ns[:, 1] != t_ns[:, 0]
        if not keep.all():
            n = len(keep)
            outputs = {k: v[keep] if len(v) == n else v for k, v in outputs.items()}
            t_ns = t_ns[keep]
        start = seq.poses_at(t_ns[:1, 0])
        xyz, q = integrate(start.xyz[0], start.q[0], outputs["dp"], outputs["dq"])
        stamps = np.concatenate([t_ns[:1, 0], t_ns[:, 1]])
        traj = Trajectory(stamps / 1e9, xyz, geometry.canonical(q), stamps)
        _write_relative(out_dir / f"{seq.name}.relative.txt", t_ns, outputs["dp"], outputs["dq"])
        extra_var = outputs.get("var_dp")
    path = out_dir / f"{seq.name}.tum"
    write_tum(path, traj, meta)
    if extra_var is not None:
        var_stamps = stamps if session.method.output_kind() == "absolute" else t_ns[:, 1]
        lines = [
            "# predicted variances per axis (the method's predictive variance), m^2",
            "# t_ns var_x var_y var_z",
        ]
        lines += [
            f"{t} " + " ".join(map(repr, v))
            for t, v in zip(var_stamps.tolist(), np.asarray(extra_var).tolist(), strict=False)
        ]
        write_text_atomic(out_dir / f"{seq.name}.variance.txt", "\n".join(lines) + "\n")
    # values typed Any: mypy also matches a **-unpacked dict against savez's `allow_pickle: bool`
    gates: dict[str, Any] = {k: v for k, v in outputs.items() if k.startswith("gate")}
    if gates:
        with atomic_open(out_dir / f"{seq.name}.gates.npz", "wb") as fh:
            np.savez(fh, t_ns=t_ns, **gates)
    return path


def predict_run(
    run_path: str | Path,
    *,
    part: str = "test",
    which: str = "best",
    corrupt: str | None = None,
    device: str = "auto",
    quiet: bool = True,
    record_gates: bool = False,
    sets: list[str] | None = None,
    progress: Any = None,
    perturb: list[str] | None = None,
) -> list[Path]:
    """Predict every sequence of ``part`` (train | val | test) with checkpoint ``which``.

    ``perturb``: IMU perturbations of the predicted sequences (``["gyro_bias=0.05"]``,
    :mod:`vibench.samples.perturbations`); the predictions then go to
    ``predictions/perturb-<name>-<value>/``.

    ``progress`` hears ``step("predict <sequence>", done, total)`` per batch
    (:func:`vibench.terminal.console.report_step`).

    ``sets``: method options changed for this prediction only (``["pgo=none"]``, PGO sigmas...);
    the predictions then go to ``predictions/set-<key>-<value>.../`` and the run is unchanged.
    The run folder is locked meanwhile (a training or another prediction in it is refused).
    """
    if part not in ("train", "val", "test"):
        from vibench.errors import UnknownNameError

        raise UnknownNameError("split part", part, ("train", "val", "test"))
    if which not in ("best", "last"):
        from vibench.errors import UnknownNameError

        raise UnknownNameError("checkpoint", which, ("best", "last"))
    session, cfg = session_from_run(Path(run_path), device=device)
    with run_lock(session.run.path):
        return _predict_locked(
            session,
            cfg,
            part=part,
            which=which,
            corrupt=corrupt,
            device=device,
            record_gates=record_gates,
            sets=sets,
            progress=progress,
            perturb=perturb,
        )


def _predict_locked(
    session: Any,
    cfg: dict[str, Any],
    *,
    part: str,
    which: str,
    corrupt: str | None,
    device: str,
    record_gates: bool,
    sets: list[str] | None,
    progress: Any,
    perturb: list[str] | None = None,
) -> list[Path]:
    from vibench import samples
    from vibench.samples.perturbations import parse_perturbations, perturb_sequence

    perturbation = parse_perturbations(perturb or [])

    if sets:
        from vibench.engine.config import check_options, parse_sets

        changed = parse_sets(sets, session.method.opts)
        check_options(changed, session.method.opts)
        session.method = type(session.method)(session.task, {**session.method.opts, **changed})
        session.sample_spec = session.method.sample_spec()
    dev = pick_device(device)
    corruption = None
    if corrupt:
        from vibench.samples.corruptions import parse_corruption

        corruption = parse_corruption(corrupt, seed=session.request.seed)
    try:
        stats = samples.NormStats.from_dict(cfg["stats"])
    except VibenchError as exc:
        from vibench.errors import InputFileError

        raise InputFileError(session.run.config_file, f"field 'stats': {exc}") from None
    path = session.run.checkpoint(which)
    if which == "best" and session.run.checkpoint("last").exists():
        try:  # a crash between the writes of last.pt and best.pt: best.pt follows last.pt
            ckpt.reconcile(session.run)
        except VibenchError:
            pass  # an unreadable last.pt says nothing about best.pt, which is loaded next
    state = ckpt.load(path)
    seqs = [perturb_sequence(seq, perturbation) for seq in session.sequences(part)]
    if not seqs:
        raise VibenchError(f"split '{session.split.name}' has no {part} sequences")
    spec = session.sample_spec
    datasets = samples.sequence_datasets(
        spec.kind, seqs, stats=stats, image=session.image_options(), corruption=corruption, **spec.options
    )
    model = session.method.build(session.model_context(stats, image_channels(datasets[0])))
    ckpt.load_model_state(model, state, path)
    model = prepare_model(model, dev, MEMORY_FORMAT)
    kind = "absolute" if session.method.output_kind() == "absolute" else "integrated-relative"
    out_dir = session.run.predictions
    if corrupt:
        out_dir = out_dir / corrupt_folder_name(corrupt)
    if sets:
        out_dir = out_dir / ("set-" + "_".join(sorted(x.replace("=", "-").replace("/", "-") for x in sets)))
    if perturbation.active:
        out_dir = out_dir / f"perturb-{perturbation.label}"
    if part != "test":
        out_dir = out_dir / part
    written = []
    for seq, ds in zip(seqs, datasets, strict=False):
        outputs = collect_outputs(session, model, ds, dev, record_gates, progress, f"predict {seq.name}")
        outputs = session.method.postprocess(outputs, seq)
        meta = _header(session, seq, kind, part, which, corrupt)
        if sets:
            meta["options"] = ", ".join(sets)
        if perturbation.active:
            meta["perturbation"] = perturbation.label
        written.append(_write_sequence(out_dir, session, seq, outputs, meta))
    return written


def read_relative(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A ``<sequence>.relative.txt`` file: (t_ns (N, 2), dp (N, 3), dq (N, 4))."""
    from vibench.errors import InputFileError

    try:
        data = np.loadtxt(path, comments="#", dtype=object, ndmin=2)
        t_ns = data[:, :2].astype(np.int64)
        values = data[:, 2:9].astype(np.float64)
    except (ValueError, IndexError, OSError) as exc:
        raise InputFileError(path, f"not a relative-pose file: {exc}") from None
    if values.shape[1] != 7:
        raise InputFileError(path, "expected 9 columns: t_a_ns t_b_ns dx dy dz qx qy qz qw")
    return t_ns, values[:, :3], values[:, 3:]


def relative_head_results(evaluator: Any, tum: Path, rel_path: Path) -> list[Any]:
    """Score the relative poses a multi-task apr model wrote beside its absolute trajectory: they
    are chained into a trajectory (from the identity: relative errors do not depend on the start)
    and its consecutive poses are scored with the evaluator's relative metrics."""
    from vibench.trajectory import associate, read_trajectory

    t_ns, dp, dq = read_relative(rel_path)
    est_abs = read_trajectory(tum)
    xyz, q = integrate(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), dp, dq)
    stamps = np.concatenate([t_ns[:1, 0], t_ns[:, 1]])
    meta = {**est_abs.meta, "kind": "integrated-relative"}
    est = Trajectory(stamps / 1e9, xyz, geometry.canonical(q), stamps, meta, str(rel_path))
    ref_path = evaluator.resolve_reference(tum, est_abs, None)
    ref = evaluator.read_reference(ref_path)
    s = evaluator.settings
    assoc = associate(ref, est, max_diff=s.max_diff, t_offset=s.t_offset, sync=s.sync)
    return evaluator.evaluate_association(assoc, rel_path, ref_path)


def selection_info(run: Any, role: str | None = None) -> dict[str, Any]:
    """What model selection chose: ``best_epoch`` and ``selected`` ("epoch N", or for epoch 0
    "epoch 0 = start" when the reported model is the run's initialisation: ``--epochs 0``, or no
    finished epoch -- for a run that started from trained weights, e.g. a fusion method's
    baselines, a copy of them -- and "epoch 0 = physics start" when ``role`` is a physics start
    (:mod:`vibench.engine.selection`) that no trained epoch beat on validation)."""
    from vibench.engine.selection import selection_label

    # the last epoch marked best in metrics.csv is best.pt's (reconciled on resume); reading it
    # spares loading the whole checkpoint again right after prediction did
    best = next((int(r["epoch"]) for r in reversed(run.read_metrics()) if str(r.get("best")) == "True"), None)
    if best is None and run.checkpoint("best").exists():
        # no epoch improved on the start, or none finished (a run stopped by Ctrl-C): best.pt is
        # still the state committed before training -- for a fusion method, its baselines
        best = 0
    return {"best_epoch": best, "selected": selection_label(best, role)}


def score_run(run_path: str | Path, *, folder: str | Path | None = None) -> list[dict[str, Any]]:
    """Score a run's test predictions; write ``results.json`` and return its records.

    Every record says what it scored (``scored``): the written ``trajectory``, or, for the
    relative error of an apr model with a relative head, the ``relative head``'s own poses
    (``<sequence>.relative.txt``; its chained poses are also scored with ATE and ATLE, records
    ``scored: relative head`` beside the trajectory's); and what model selection chose
    (``best_epoch``, ``selected``) and the ``preset``."""
    from vibench.evaluation.evaluate import EvalSettings, Evaluator, evaluate

    session, cfg = session_from_run(Path(run_path))
    pred = Path(folder) if folder else session.run.predictions
    files = sorted(pred.glob("*.tum"))
    if not files:
        raise VibenchError(f"{pred}: no predictions to score (run `vibench predict` first)")
    settings = EvalSettings(
        metrics=TASK_METRICS[session.task],
        sync="interpolate",
        data_root=cfg.get("data_root"),
        datasets_file=cfg.get("datasets_file"),
        on_degenerate="nan",
    )
    results = evaluate(files, None, settings)
    records = [r.record for r in results]
    for rec in records:
        rec["scored"] = "trajectory"
    if session.task == "apr":
        rel_settings = replace(settings, metrics=RELATIVE_HEAD_METRICS)
        evaluator = Evaluator(rel_settings)
        for tum in files:
            rel_path = tum.with_name(tum.stem + ".relative.txt")
            if not rel_path.exists():
                continue
            head = [r.record for r in relative_head_results(evaluator, tum, rel_path)]
            for rec in head:
                rec["scored"] = "relative head"
            records = [r for r in records if not (r["estimate"] == str(tum) and r["metric"] == "rel")]
            records.extend(head)
    from vibench.engine.selection import start_role

    info = selection_info(session.run, start_role(session.method))
    for rec in records:
        rec["split"] = session.split.name
        rec["preset"] = cfg.get("preset")
        rec.update(info)
    payload = {
        "run": str(session.run.path),
        "method": cfg["method"],
        "dataset": cfg["dataset"],
        "split": cfg["split"],
        "task": cfg["task"],
        "seed": cfg["seed"],
        "preset": cfg.get("preset"),
        **info,
        "records": records,
    }
    if folder is None:
        with run_lock(session.run.path):
            write_text_atomic(session.run.results_file, json.dumps(payload, indent=2, default=str) + "\n")
    return records
