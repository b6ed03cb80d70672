"""The engine's settings and presets as plain data: defaults of every engine key, the paper's
set-up and a CPU-sized one. Below the engine and the results wing alike (the tables name the
paper's set-up; :mod:`vibench.engine.config` parses and resolves them)."""

from __future__ import annotations

from typing import Any

#: Engine keys, their defaults and meaning (``vibench train --set`` accepts these and the method's).
ENGINE_DEFAULTS: dict[str, Any] = {
    "epochs": 1000,
    "batch_size": 50,
    "lr": 1e-4,
    "image_size": 224,  # square input side in pixels (width = height)
    "val_fraction": 0.1,
    "num_workers": 0,  # DataLoader workers; 0 loads in the main process (fast from the cache)
    "amp": False,  # bf16 autocast of training steps (CUDA; CPUs with AVX512-BF16/AMX)
    "max_batches": 0,  # >0: stop each epoch after that many batches (smoke tests)
    "samples_per_epoch": 0,  # >0: each epoch draws that many training samples (seeded), 0: all
    "eval_batch_size": 128,
    "grad_clip": 0.0,  # >0: clip the gradient norm
    "lr_schedule": "constant",  # "constant" | "cosine" (per step, from lr down to lr * lr_final)
    "lr_final": 0.05,  # cosine: the last step's rate as a fraction of lr
    "warmup": 0.0,  # share of the run's steps with a linear warm-up from 0 (both schedules)
}

LR_SCHEDULES = ("constant", "cosine")

#: The paper's set-up, and a CPU-sized one that keeps the architectures.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"epochs": 1000, "batch_size": 50, "lr": 1e-4, "image_size": 224},
    "quick": {"epochs": 5, "batch_size": 32, "lr": 3e-4, "image_size": 64, "lr_schedule": "cosine"},
}


#: Engine values of the paper's budget beside its preset: every training sample of every epoch.
PAPER_BUDGET: dict[str, Any] = {"max_batches": 0, "samples_per_epoch": 0}
