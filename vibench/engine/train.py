"""``vibench train``: fit a method on a dataset split, select the best epoch on validation data,
then predict and score the test split."""

from __future__ import annotations

import json
import math
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch.utils.data import DataLoader

from vibench.engine.batches import image_channels
from vibench.engine.error_summary import errors_of, main_error_key, summarize
from vibench.engine.loggers import Loggers, RunInfo, settings_of
from vibench.engine.runs import checkpoint as ckpt
from vibench.engine.runs.lifecycle import (
    check_out,
    check_resume,
    discard_unfinished,
    first_missing,
    holds_finished_run,
    remove_created,
)
from vibench.engine.schedule import apply_lr, lr_factor
from vibench.engine.selection import PHYSICS, fit_start, start_role, start_selectable
from vibench.engine.session import (
    RunRequest,
    Session,
    check_inputs,
    open_session,
    pick_device,
)
from vibench.engine.step import (
    MEMORY_FORMAT,
    check_amp,
    images_on_device,
    prepare_batch,
    prepare_model,
    shared_forward,
    train_step,
)
from vibench.errors import InputFileError, VibenchError
from vibench.files.locks import run_lock
from vibench.terminal.console import report_step

if TYPE_CHECKING:
    from vibench.samples.resident import ResidentLoader


#: Values that must match for --resume to continue a run (engine and options key by key).
@dataclass
class TrainResult:
    run_dir: Path
    best_epoch: int | None
    best_error: float | None
    records: list[dict[str, Any]]
    interrupted: bool = False


def build_training_data(session: Session) -> Any:
    from vibench import samples

    spec = session.sample_spec
    train_seqs = session.sequences("train")
    for seq in train_seqs[:1]:
        check_inputs(session.spec.name, session.inputs, seq)
    opts = dict(spec.options)
    if session.split.val:
        data = samples.load_data(spec.kind, train_seqs, image=session.image_options())
        ranges = [range(0, len(d)) for d in data]
        stats = samples.compute_stats(
            data,
            ranges,
            opts.get("window", samples.IMU_WINDOW),
            opts.get("imu_window", samples.DEFAULT_IMU_WINDOW),
        )
        train = samples.concat(
            [
                samples.make_dataset(spec.kind, d, r, stats=stats, **opts)
                for d, r in zip(data, ranges, strict=False)
            ]
        )
        val = samples.concat(
            samples.sequence_datasets(
                spec.kind, session.sequences("val"), stats=stats, image=session.image_options(), **opts
            )
        )
        return train, val, stats
    out = samples.training_datasets(
        spec.kind,
        train_seqs,
        val_fraction=float(session.engine["val_fraction"]),
        image=session.image_options(),
        **opts,
    )
    return out.train, out.val, out.stats


def epoch_loader(
    dataset: Any,
    batch_size: int,
    *,
    shuffle: bool,
    seed: int,
    epoch: int,
    workers: int,
    pin: bool,
    samples: int = 0,
    device_images: bool = False,
    device: torch.device | None = None,
) -> DataLoader | ResidentLoader:
    """The loader of one epoch (``samples`` > 0: that many drawn without replacement); seeded by
    (seed, epoch) only, so a resumed run draws the same batches. ``device_images``: batches for
    ``device`` (an accelerator): inertial samples resident there and gathered by index
    (:mod:`vibench.samples.resident`), others fetched a batch at a time with uint8 images for
    :func:`~vibench.engine.step.prepare_batch` to normalise there."""
    collate_fn = None
    on_device = None
    if device_images:
        from vibench.samples.device_images import collate, raw_images
        from vibench.samples.resident import resident

        on_device = resident(dataset, device or torch.device("cpu"))
        if on_device is None:
            dataset, collate_fn = raw_images(dataset), collate
    gen = torch.Generator()
    gen.manual_seed(seed * 7919 + epoch)
    sampler = None
    n = len(dataset)
    if shuffle:
        order = torch.randperm(n, generator=gen)
        if 0 < samples < n:
            order = order[:samples]
        sampler = order.tolist()
        n = len(sampler)
    if on_device is not None:
        from vibench.samples.resident import ResidentLoader

        return ResidentLoader(on_device, batch_size, sampler, drop_last=shuffle and n > batch_size)
    return DataLoader(
        dataset,
        batch_size=batch_size,
        sampler=sampler,
        num_workers=workers,
        pin_memory=pin,
        drop_last=shuffle and n > batch_size,
        persistent_workers=False,
        collate_fn=collate_fn,
    )


def _postprocesses(method: Any) -> bool:
    from vibench.api import Method

    return type(method).postprocess is not Method.postprocess


def _calibrates(method: Any) -> bool:
    from vibench.api import Method

    return type(method).calibrate is not Method.calibrate


def _ends_epochs(method: Any) -> bool:
    from vibench.api import Method

    return type(method).end_epoch is not Method.end_epoch


_LABEL_KEYS = ("p", "q", "dp", "dq", "t_ns")


def validate(
    session: Session, model: torch.nn.Module, val: Any, device: torch.device, progress: Any = None
) -> dict[str, float]:
    """Validation errors of the poses the method reports: for a method that post-processes whole
    sequences (PGO), each validation sequence is predicted, post-processed, then scored. A method
    that calibrates (:meth:`~vibench.api.Method.calibrate`) then sees the whole split's outputs.
    ``progress`` hears ``step("validation", done, total)`` per batch."""
    model.eval()
    method = session.method
    per_sequence = _postprocesses(method) and hasattr(val, "datasets")
    calibrates = _calibrates(method)
    cal_out: dict[str, list[torch.Tensor]] = {}
    cal_labels: dict[str, list[torch.Tensor]] = {}
    parts, losses = [], []
    loaders = [
        epoch_loader(
            ds,
            int(session.engine["eval_batch_size"]),
            shuffle=False,
            seed=0,
            epoch=0,
            workers=int(session.engine["num_workers"]),
            pin=device.type == "cuda",
            device_images=images_on_device(device),
            device=device,
        )
        for ds in (val.datasets if per_sequence else [val])
    ]
    total, done = sum(len(ld) for ld in loaders), 0
    # predict and loss share one forward pass per batch (shared_forward: same inputs, eval mode)
    with torch.inference_mode(), shared_forward(model):
        for loader in loaders:
            outs: dict[str, list[torch.Tensor]] = {}
            labels: dict[str, list[torch.Tensor]] = {}
            for batch in loader:
                batch = prepare_batch(batch, device, MEMORY_FORMAT)
                outputs = method.predict(model, batch)
                loss, _ = method.loss(model, batch)
                losses.append(float(loss))
                done += 1
                report_step(progress, "validation", done, total)
                if calibrates:
                    for k, v in outputs.items():
                        cal_out.setdefault(k, []).append(v.detach().cpu())
                    for k in _LABEL_KEYS:
                        if k in batch:
                            cal_labels.setdefault(k, []).append(batch[k].detach().cpu())
                if not per_sequence:
                    parts.append(errors_of(outputs, batch))
                    continue
                for k, v in outputs.items():
                    outs.setdefault(k, []).append(v.detach().cpu())
                for k in ("p", "q", "dp", "dq"):
                    if k in batch:
                        labels.setdefault(k, []).append(batch[k].detach().cpu())
            if per_sequence and outs:
                merged = {k: torch.cat(v).numpy() for k, v in outs.items()}
                post = method.postprocess(merged, None)
                post_t = {k: torch.as_tensor(np.asarray(v)) for k, v in post.items()}
                parts.append(errors_of(post_t, {k: torch.cat(v) for k, v in labels.items()}))
    out = summarize(parts)
    out["val_loss"] = float(np.mean(losses)) if losses else math.nan
    if cal_out:
        out.update(
            method.calibrate(
                model,
                {k: torch.cat(v) for k, v in cal_out.items()},
                {k: torch.cat(v) for k, v in cal_labels.items()},
            )
        )
    return out


def preflight(session: Session, model: torch.nn.Module, dataset: Any, device: torch.device) -> None:
    """One sample through the network before anything is written: an image size the network
    cannot take is an error naming ``image_size``, not a traceback deep inside the first epoch."""
    batch = prepare_batch(next(iter(DataLoader(dataset, batch_size=1))), device, MEMORY_FORMAT)
    was_training = model.training
    model.eval()
    try:
        with torch.inference_mode():
            session.method.predict(model, batch)
    except RuntimeError as exc:
        text = str(exc)
        if "size" not in text and "kernel" not in text.lower():
            raise
        raise VibenchError(
            f"option `image_size={session.engine['image_size']}` is too small for method "
            f"'{session.spec.name}' ({text.strip().splitlines()[0][:160]}); use a larger image_size"
        ) from None
    finally:
        model.train(was_training)


def train(req: RunRequest, progress: Any = None) -> TrainResult:
    """Train, select, and (unless ``req.evaluate`` is False) predict and score the test split.

    Options are checked, and every split's data opened, before anything is written. The run folder
    is locked while this runs; a run that fails before its first finished epoch leaves no folder
    behind (when this call created it)."""
    session = open_session(req)
    loggers = Loggers.of(req.log)  # unknown loggers and missing packages before anything is written
    run = session.run
    check_out(req.out, run.path)
    device = pick_device(req.device)
    check_amp(bool(session.engine["amp"]), device)
    # without evaluation (tuning) the test split is never opened, so it need not be on disk
    if req.evaluate or not all(
        session.loader.is_present(n) for n in (*session.split.train, *session.split.val)
    ):
        session.loader.prepare(progress=None)
    session.check_data(test=req.evaluate)
    created = first_missing(run.path)
    run.path.mkdir(parents=True, exist_ok=True)
    with run_lock(run.path), loggers:
        try:
            return _train_locked(session, device, progress, loggers)
        except BaseException as exc:
            loggers.close()
            # the folder this call created goes, unless an epoch was finished (read from disk)
            if created is not None and not isinstance(exc, KeyboardInterrupt) and not holds_finished_run(run):
                remove_created(run.path, created)
            raise


def _train_locked(session: Session, device: torch.device, progress: Any, loggers: Loggers) -> TrainResult:
    req, run = session.request, session.run
    last_path = run.checkpoint("last")
    resuming = req.resume and last_path.exists()
    if not req.resume and holds_finished_run(run):
        raise VibenchError(
            f"{run.path} already holds a run; continue it with `resume`, or give another `out` for a new one"
        )
    run.remove_stale_temporaries()
    if not resuming:
        discard_unfinished(run)
    random.seed(req.seed)  # python's own, as --seed says (samplers or plugins may use it)
    torch.manual_seed(req.seed)
    np.random.seed(req.seed % 2**32)
    train_set, val_set, stats = build_training_data(session)
    if len(train_set) == 0 or len(val_set) == 0:
        raise VibenchError(
            f"no training or validation samples for {session.spec.name} on "
            f"{session.loader.config.name}/{session.split.name}"
        )
    channels = image_channels(train_set)
    method = session.method
    model = prepare_model(method.build(session.model_context(stats, channels)), device, MEMORY_FORMAT)
    preflight(session, model, val_set, device)
    optimizer = method.configure_optimizer(model, float(session.engine["lr"]))
    config = session.config_record(stats)
    rows: list[dict[str, Any]] = []
    start_epoch, best_error, best_epoch = 0, math.inf, None
    if resuming:
        saved = ckpt.reconcile(run)
        check_resume(session, saved, last_path)
        ckpt.load_model_state(model, saved, last_path)
        try:
            optimizer.load_state_dict(saved["optimizer"])
        except (ValueError, KeyError) as exc:
            raise InputFileError(last_path, f"optimizer state does not fit: {exc}") from None
        start_epoch = int(saved["epoch"])
        best_error = float(saved.get("best_error", math.inf))
        best_epoch = saved.get("best_epoch")
        rows = ckpt.metrics_of(saved, run)
    run.write_config(config)

    kind = method.output_kind()
    key = main_error_key(kind)
    # the loggers hear each epoch after its commit (last.pt); a resumed run's rows first
    loggers.start(RunInfo(run.path, settings_of(config), key, tuple(rows)))
    epochs = int(session.engine["epochs"])
    bs = int(session.engine["batch_size"])
    max_batches = int(session.engine["max_batches"])
    amp = check_amp(bool(session.engine["amp"]), device)
    method.grad_clip = float(session.engine["grad_clip"])
    interrupted = False

    def state(epoch: int) -> dict[str, Any]:
        # the metrics history travels inside the checkpoint: last.pt is the commit point of an
        # epoch, and metrics.csv / best.pt are rebuilt from it after a crash (ckpt.reconcile)
        return {
            "model": model.state_dict(),
            "optimizer": optimizer.state_dict(),
            "epoch": epoch,
            "best_error": best_error,
            "best_epoch": best_epoch,
            "config_json": json.dumps(config, default=str),
            "metrics": list(rows),
        }

    if start_epoch == 0:
        role = start_role(method)
        if role is not None:
            # a start from trained weights (a fusion method from its baselines) is validated and
            # recorded as epoch 0, but it is not a selection candidate: the run reports a trained
            # model of its own, never a silent copy of its start (only with --epochs 0 is the start
            # the result: "epoch 0 = start"). A physics start is a candidate like any epoch: a
            # trained epoch must beat it on validation ("epoch 0 = physics start" otherwise).
            t0 = time.perf_counter()
            start_fit = fit_start(method, model, train_set, device) if role == PHYSICS else {}
            val = {**start_fit, **validate(session, model, val_set, device, progress)}
            error = val.get(key, math.nan)
            if start_selectable(role, epochs) and math.isfinite(error):
                best_error, best_epoch = error, 0
            rows.append(
                {
                    "epoch": 0,
                    "train_loss": math.nan,
                    **val,
                    "samples_per_s": math.nan,
                    "data_wait_share": math.nan,
                    "seconds": time.perf_counter() - t0,
                    "lr": float(optimizer.param_groups[0]["lr"]),
                    "best": best_epoch == 0,
                }
            )
        # epochs=0 still gives a usable checkpoint, and Ctrl-C in the first epoch leaves last.pt
        ckpt.commit_epoch(run, state(0), best=True)
        if method.initialised():
            loggers.epoch(rows[-1])
    try:
        for epoch in range(start_epoch, epochs):
            # Every epoch's randomness depends only on (seed, epoch): resuming is exact.
            torch.manual_seed(req.seed * 100_003 + epoch)
            method.epoch = epoch
            model.train()
            loader = epoch_loader(
                train_set,
                bs,
                shuffle=True,
                seed=req.seed,
                epoch=epoch,
                workers=int(session.engine["num_workers"]),
                pin=device.type == "cuda",
                samples=int(session.engine["samples_per_epoch"]),
                device_images=images_on_device(device),
                device=device,
            )
            n_batches = len(loader) if not max_batches else min(max_batches, len(loader))
            if progress is not None:
                progress.start_epoch(epoch + 1, epochs, n_batches)
            t0 = time.perf_counter()
            wait = 0.0
            seen = 0
            losses: list[float] = []
            t_ready = time.perf_counter()
            for b, batch in enumerate(loader):
                if b >= n_batches:
                    break
                wait += time.perf_counter() - t_ready
                apply_lr(
                    optimizer,
                    lr_factor(
                        epoch * n_batches + b,
                        epochs * n_batches,
                        session.engine["lr_schedule"],
                        warmup=float(session.engine["warmup"]),
                        final=float(session.engine["lr_final"]),
                    ),
                )
                logs = train_step(
                    method, model, batch, optimizer, device, amp=amp, memory_format=MEMORY_FORMAT
                )
                if not math.isfinite(logs["loss"]):
                    raise VibenchError(
                        f"training diverged at epoch {epoch + 1}, batch {b + 1} "
                        f"(loss {logs['loss']}); lower `lr`"
                    )
                losses.append(logs["loss"])
                seen += len(next(v for v in batch.values() if isinstance(v, torch.Tensor)))
                if progress is not None:
                    progress.batch(b + 1, logs["loss"], seen / max(time.perf_counter() - t0, 1e-9))
                t_ready = time.perf_counter()
            train_s = time.perf_counter() - t0
            fitted: dict[str, float] = {}
            if _ends_epochs(method):
                model.eval()
                fitted = method.end_epoch(model, train_set, device)
            val = {**fitted, **validate(session, model, val_set, device, progress)}
            seconds = time.perf_counter() - t0
            error = val.get(key, math.nan)
            improved = math.isfinite(error) and error < best_error
            if improved:
                best_error, best_epoch = error, epoch + 1
            row = {
                "epoch": epoch + 1,
                "train_loss": float(np.mean(losses)) if losses else math.nan,
                **val,
                "samples_per_s": seen / max(train_s, 1e-9),
                "data_wait_share": wait / max(train_s, 1e-9),
                "seconds": seconds,
                "train_seconds": train_s,
                "val_seconds": seconds - train_s,
                "lr": float(optimizer.param_groups[0]["lr"]),
                "best": improved,
            }
            rows.append(row)
            ckpt.commit_epoch(run, state(epoch + 1), best=improved)
            loggers.epoch(row)
            if progress is not None:
                progress.end_epoch(row, key)
    except KeyboardInterrupt:
        interrupted = True
    loggers.close()
    records: list[dict[str, Any]] = []
    if not interrupted and req.evaluate:
        from vibench.engine.predict import predict_run, score_run

        predict_run(run.path, device=req.device, quiet=req.quiet, progress=progress)
        records = score_run(run.path)
    return TrainResult(run.path, best_epoch, None if best_epoch is None else best_error, records, interrupted)
