"""The GPU path in one command: every baseline and MMTM at the paper's size, as the engine trains.

    python benchmarks/gpu_check.py                      # CUDA when available, else the CPU
    python benchmarks/gpu_check.py --device cpu --quick  # the suite's CPU run: seconds, tiny sizes
    python benchmarks/gpu_check.py --json gpu.json      # the numbers as JSON too

Made for a machine with a GPU and no network (a session with a device copies the project there):
it generates its own small synthetic dataset (:mod:`vibench.data.synth`, one process per
sequence) at the input size, unless ``--dataset`` names a registered one, then for each method
(``posenet`` apr, ``flownet`` rpr, ``imunet`` rpr, ``mmtm`` apr and rpr; the ``paper`` preset:
224x224 images, batch 50, the paper's architecture from scratch, no baseline runs needed):

- **throughput** of the engine's own loop: batches of the engine's loader
  (:func:`vibench.engine.train.build_training_data`, :func:`~vibench.engine.train.epoch_loader`,
  pinned memory on CUDA as ``vibench train`` does), each through
  :func:`vibench.engine.step.train_step` (the call ``vibench train`` makes); ``--warmup`` untimed
  steps, then ``--steps`` timed ones, the device synchronised before and after each step, so the
  time spent waiting for the next batch (the input pipeline) is told apart from the step. Samples/s
  is the timed samples over the timed wall time (loader waits and epoch restarts included);
- **variants**: ``fp32`` (TF32 off everywhere: what the equality check checks), ``tf32`` (CUDA
  only: TF32 matmuls and convolutions), ``bf16`` (autocast, the engine's ``amp=true``),
  ``channels_last`` (images and convolution weights, the engine's ``memory_format``), and
  ``bf16+channels_last``; layouts only on methods with 2-D convolutions. Torch's CUDA default,
  which ``vibench train`` inherits, is TF32 convolutions and fp32 matmuls: between the first two;
- **share of the device's peak**: FLOPs per training sample (one engine step under
  ``torch.utils.flop_counter.FlopCounterMode``) x samples/s over the peak of the variant's
  precision: the datasheet's dense peak for a known GPU (:data:`PEAKS`), else the matmul rate
  measured on the device; on a CPU the fp32 (bf16) matmul rate measured in the same run. The fp32
  matmul rate measured on the device is printed in any case;
- **peak device memory** of each variant (``torch.cuda.max_memory_allocated``; on a CPU the
  process's peak RSS so far, which only grows);
- **fp32 equality**: the same weights and the same ``--check-batches`` batches on the CPU and on
  the device, fp32 with TF32 off, models in eval mode: loss, outputs (``predict``) and gradients of
  the loss, max abs and relative difference (relative to the largest reference magnitude) against
  :data:`TOLERANCE`. On ``--device cpu`` the reference is the CPU on one thread and the "device"
  the CPU on all threads: the same code path, another summation order.

Exit status 1 when an equality check fails. ``--quick`` shrinks everything for a CPU test
(32x32 images, batch 4, 3 steps); every size can be set on its own.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import gc
import json
import multiprocessing
import os
import platform
import resource
import shutil
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vibench.engine import step as engine_step  # noqa: E402
from vibench.engine.batches import image_channels  # noqa: E402
from vibench.engine.session import RunRequest, open_session  # noqa: E402
from vibench.engine.train import build_training_data, epoch_loader  # noqa: E402

DEFAULT_METHODS = "posenet,flownet,imunet,mmtm:apr,mmtm:rpr"
DEFAULT_VARIANTS = "fp32,tf32,bf16,channels_last,bf16+channels_last"
KNOWN_PARTS = ("fp32", "tf32", "bf16", "channels_last")

#: Dense peak TFLOP/s by device name (NVIDIA datasheets; no sparsity): (substring of
#: ``torch.cuda.get_device_name()``, label, fp32 (no tensor cores), tf32, bf16). The first match wins,
#: so the specific names come first.
PEAKS: tuple[tuple[str, str, float, float, float], ...] = (
    ("H200 NVL", "H200 NVL", 60.0, 417.5, 835.0),
    ("H200", "H200 SXM", 67.0, 494.7, 989.4),
    ("H100 PCIe", "H100 PCIe", 51.2, 378.0, 756.0),
    ("H100 NVL", "H100 NVL", 60.0, 417.5, 835.0),
    ("H100", "H100 SXM", 67.0, 494.7, 989.4),
    ("GH200", "GH200", 67.0, 494.7, 989.4),
    ("A100", "A100", 19.5, 156.0, 312.0),
    ("L40S", "L40S", 91.6, 183.0, 362.0),
    ("A10G", "A10G", 31.2, 62.5, 125.0),
    ("L4", "L4", 30.3, 60.0, 121.0),
)

#: The fp32 equality check passes when every relative difference is at most this: the loss and
#: the outputs to 1e-4 of their largest magnitude, the gradients (a longer chain of sums) to 1e-3.
TOLERANCE = {"loss": 1e-4, "outputs": 1e-4, "grads": 1e-3}


# ----------------------------------------------------------------------------- the device


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


@contextlib.contextmanager
def tf32(enabled: bool):  # type: ignore[no-untyped-def]
    """TF32 matmuls and cuDNN convolutions on or off inside the block (CUDA; no-op elsewhere)."""
    old = torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32
    torch.backends.cuda.matmul.allow_tf32 = torch.backends.cudnn.allow_tf32 = enabled
    try:
        yield
    finally:
        torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32 = old


def matmul_rate(
    device: torch.device, dtype: torch.dtype, n: int, reps: int = 10, allow_tf32: bool = False
) -> float:
    """TFLOP/s of an ``n x n`` matrix product on ``device`` (median of ``reps``)."""
    a = torch.randn(n, n, device=device).to(dtype)
    b = torch.randn(n, n, device=device).to(dtype)
    times = []
    with tf32(allow_tf32):
        for k in range(reps + 2):
            sync(device)
            t0 = time.perf_counter()
            a @ b
            sync(device)
            if k >= 2:
                times.append(time.perf_counter() - t0)
    return 2 * n**3 / statistics.median(times) / 1e12


def device_name(device: torch.device) -> str:
    if device.type == "cuda":
        return torch.cuda.get_device_name(device)
    return f"CPU ({platform.processor() or platform.machine()}, {torch.get_num_threads()} threads)"


def peaks(device: torch.device, measured: dict[str, float]) -> dict[str, Any]:
    """Peak TFLOP/s per precision and where each figure comes from."""
    name = device_name(device)
    if device.type == "cuda":
        for key, label, fp32, tf32_, bf16 in PEAKS:
            if key in name:
                source = f"{label} datasheet, dense"
                return {"fp32": fp32, "tf32": tf32_, "bf16": bf16, "source": source}
        return {
            "fp32": measured["fp32"],
            "tf32": measured["tf32"],
            "bf16": measured["bf16"],
            "source": f"unknown GPU '{name}': matmul rates measured on it in this run",
        }
    return {
        "fp32": measured["fp32"],
        "tf32": float("nan"),  # a CUDA setting
        "bf16": measured.get("bf16", float("nan")),
        "source": "CPU: fp32 (bf16) matmul rates measured in this run on the same threads",
    }


def peak_memory_mib(device: torch.device) -> float:
    if device.type == "cuda":
        return torch.cuda.max_memory_allocated(device) / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


# ----------------------------------------------------------------------------- the data


DATASET = "gpu-check-synthetic"


def datasets_yaml(root: Path, size: int, sequences: int, seconds: float) -> str:
    """A registry file of one synthetic dataset: ``sequences`` training passes of ``seconds``
    and a short test pass, ``size`` x ``size`` gray images (the input size: no resizing)."""
    names = [f"train_{i}" for i in range(sequences)]
    seqs = ", ".join(f"{n}: {n}" for n in [*names, "test_0"])
    recipe = ", ".join(f"{n}: {{seed: {i + 1}, duration_s: {seconds}}}" for i, n in enumerate(names))
    split = f"{{train: [{', '.join(names)}], test: [test_0]}}"
    return f"""version: 1
datasets:
  {DATASET}:
    loader: synthetic
    root: {root}
    rates: {{camera: 20, imu: 200, groundtruth: 200}}
    sequences: {{{seqs}}}
    splits:
      apr:
        default: {split}
      rpr:
        default: {split}
    validation: {{fraction: 0.1}}
    recipe:
      width: {size}
      height: {size}
      sequences: {{{recipe}, test_0: {{seed: 99, duration_s: 2.0}}}}
"""


def _generate_one(root: str, recipe: Any) -> None:
    from vibench.data.synth import generate

    generate(Path(root), recipe, regenerate=True)


def make_dataset(datasets_file: Path) -> tuple[float, int]:
    """Generate the dataset of ``datasets_file``, one process per sequence (a sequence's files
    depend on the recipe and its own spec only): (seconds, frames); (0, frames) when present."""
    from vibench.data.loaders import open_dataset
    from vibench.data.synth import writer

    loader: Any = open_dataset(DATASET, user_file=datasets_file)
    recipe = loader.recipe()
    frames = sum(writer.frame_count(recipe, n, None) for n in recipe.sequences)
    if loader.is_current():
        return 0.0, frames
    t0 = time.perf_counter()
    singles = [recipe.replace(sequences={n: s}) for n, s in recipe.sequences.items()]
    workers = min(len(singles), os.cpu_count() or 1)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_generate_one, [str(loader.config.root)] * len(singles), singles))
    loader.prepare()  # checks that every sequence is there and current
    return time.perf_counter() - t0, frames


# ----------------------------------------------------------------------------- one method


class Setup:
    """One method as ``vibench train`` would train it with the paper preset: session, samples."""

    def __init__(self, name: str, args: argparse.Namespace, data: dict[str, Any]) -> None:
        method, _, task = name.partition(":")
        sets = [f"image_size={args.image_size}", f"num_workers={args.workers}", *args.set]
        req = RunRequest.of(
            method,
            data["dataset"],
            task=task or None,
            preset="paper",
            batch_size=args.batch_size,
            sets=sets,
            quiet=True,
            evaluate=False,
            data_root=data.get("data_root"),
            datasets_file=data.get("datasets_file"),
        )
        self.name = name
        self.session = open_session(req)
        self.method = self.session.method
        t0 = time.perf_counter()
        self.train_set, self.val_set, self.stats = build_training_data(self.session)
        self.channels = image_channels(self.train_set)
        self.data_s = time.perf_counter() - t0  # samples and their image cache
        engine = self.session.engine
        self.batch_size = int(engine["batch_size"])
        self.lr = float(engine["lr"])
        self.workers = int(engine["num_workers"])
        self.image_size = int(engine["image_size"])
        self.method.grad_clip = float(engine["grad_clip"])
        # FlowNet's pose epochs, after its warp pre-training (none in the paper preset)
        self.method.epoch = int(self.method.opts.get("pretrain_epochs", 0) or 0)

    def model(self) -> torch.nn.Module:
        torch.manual_seed(0)
        return self.method.build(self.session.model_context(self.stats, self.channels))

    def has_conv2d(self) -> bool:
        return any(isinstance(m, torch.nn.Conv2d) for m in self.model().modules())

    def batches(self, device: torch.device, batch_size: int, epoch: int = 0) -> Any:
        while True:
            yield from epoch_loader(
                self.train_set,
                batch_size,
                shuffle=True,
                seed=0,
                epoch=epoch,
                workers=self.workers,
                pin=device.type == "cuda",
                samples=int(self.session.engine["samples_per_epoch"]),
                device_images=engine_step.images_on_device(device),  # uint8 to a GPU, as the engine
                device=device,  # IMU samples resident there
            )
            epoch += 1


def run_variant(
    setup: Setup, spec: str, device: torch.device, steps: int, warmup: int, count: bool
) -> dict[str, Any]:
    """Train ``warmup`` + ``steps`` engine steps of one variant; the timed figures."""
    parts = spec.split("+")
    memory_format = "channels_last" if "channels_last" in parts else "contiguous"
    amp = engine_step.check_amp("bf16" in parts, device)
    precision = "bf16" if amp else "tf32" if "tf32" in parts else "fp32"
    gc.collect()
    if device.type == "cuda":
        torch.cuda.empty_cache()
        torch.cuda.reset_peak_memory_stats(device)
    net = engine_step.prepare_model(setup.model(), device, memory_format)
    optimizer = setup.method.configure_optimizer(net, setup.lr)
    net.train()
    batches = setup.batches(device, setup.batch_size)
    flops = float("nan")
    wait = busy = 0.0
    with tf32(precision == "tf32"):
        if count:  # one untimed step under the FLOP counter: training FLOPs per sample
            with FlopCounterMode(display=False) as counter:
                engine_step.train_step(
                    setup.method, net, next(batches), optimizer, device, memory_format=memory_format
                )
            flops = counter.get_total_flops() / setup.batch_size
        for k in range(warmup + steps):
            sync(device)
            t0 = time.perf_counter()
            batch = next(batches)
            t1 = time.perf_counter()
            logs = engine_step.train_step(
                setup.method, net, batch, optimizer, device, amp=amp, memory_format=memory_format
            )
            sync(device)
            t2 = time.perf_counter()
            if k >= warmup:
                wait += t1 - t0
                busy += t2 - t1
    total = wait + busy
    out = {
        "method": setup.name,
        "variant": spec,
        "precision": precision,
        "batch": setup.batch_size,
        "steps": steps,
        "samples_per_s": steps * setup.batch_size / total,
        "step_ms": 1e3 * busy / steps,
        "wait_ms": 1e3 * wait / steps,
        "wait_share": wait / total,
        "peak_mib": peak_memory_mib(device),
        "last_loss": float(logs["loss"]),
        "flops_per_sample": flops,
    }
    del net, optimizer, batches
    return out


# ----------------------------------------------------------------------------- fp32 equality


def _flat(tensors: list[torch.Tensor]) -> torch.Tensor:
    return torch.cat([t.detach().reshape(-1).double().cpu() for t in tensors]) if tensors else torch.zeros(0)


def evaluate_on(
    setup: Setup, model: torch.nn.Module, batches: list[dict[str, Any]], device: torch.device
) -> list[dict[str, torch.Tensor]]:
    """Per batch: the loss, the outputs of ``predict`` and the gradients of the loss, in fp32
    with TF32 off, ``model`` in eval mode (no dropout, batch-norm running statistics)."""
    model = engine_step.prepare_model(model, device).eval()
    results = []
    with tf32(False):
        for batch in batches:
            b = engine_step.prepare_batch(batch, device)
            model.zero_grad(set_to_none=True)
            loss, _ = setup.method.loss(model, b)
            loss.backward()
            grads = [p.grad for p in model.parameters() if p.grad is not None]
            with torch.no_grad():
                outputs = setup.method.predict(model, b)
            floats = {
                f"outputs.{k}": _flat([v])
                for k, v in sorted(outputs.items())
                if isinstance(v, torch.Tensor) and v.is_floating_point()
            }
            results.append({"loss": _flat([loss]), "grads": _flat(grads), **floats})
    sync(device)
    return results


def compare(reference: list[dict[str, torch.Tensor]], other: list[dict[str, torch.Tensor]]) -> dict[str, Any]:
    """Per quantity over all batches: the max abs difference, and that difference over the
    reference's largest magnitude (each output of ``predict`` on its own scale, the worst one
    reported); ``passed`` against :data:`TOLERANCE`, NaN failing."""
    out: dict[str, Any] = {}
    for r, o in zip(reference, other, strict=True):
        if r.keys() != o.keys():
            raise SystemExit(f"equality check: outputs {sorted(r)} against {sorted(o)}")
    for key in TOLERANCE:
        abs_diff = rel_diff = 0.0
        for name in [k for k in reference[0] if k == key or k.startswith(key + ".")]:
            diff = scale = 0.0
            for r, o in zip(reference, other, strict=True):
                if r[name].shape != o[name].shape:
                    raise SystemExit(
                        f"equality check: {name} differ in shape, {r[name].shape} against {o[name].shape}"
                    )
                if r[name].numel():
                    diff = max(diff, float((r[name] - o[name]).abs().max()))
                    scale = max(scale, float(r[name].abs().max()))
            abs_diff = max(abs_diff, diff)
            rel_diff = max(rel_diff, diff / scale if scale > 0 else diff)
        out[f"{key}_abs"], out[f"{key}_rel"] = abs_diff, rel_diff
    finite = all(out[f"{k}_rel"] == out[f"{k}_rel"] for k in TOLERANCE)  # max() keeps a NaN only first
    nan_free = all(not torch.isnan(t).any() for d in (*reference, *other) for t in d.values())
    out["passed"] = finite and nan_free and all(out[f"{k}_rel"] <= tol for k, tol in TOLERANCE.items())
    return out


def equality(setup: Setup, device: torch.device, n_batches: int, batch_size: int) -> dict[str, Any]:
    """The same weights and batches on the CPU (reference) and on ``device``, in fp32."""
    batches = []
    loader = setup.batches(torch.device("cpu"), batch_size)
    for _ in range(n_batches):
        batches.append(next(loader))
    model = setup.model()
    threads = torch.get_num_threads()
    if device.type == "cpu":  # the reference on one thread, the "device" on all of them
        torch.set_num_threads(1)
        try:
            reference = evaluate_on(setup, copy.deepcopy(model), batches, torch.device("cpu"))
        finally:
            torch.set_num_threads(threads)
        ref_label = "CPU, 1 thread"
    else:
        reference = evaluate_on(setup, copy.deepcopy(model), batches, torch.device("cpu"))
        ref_label = f"CPU, {threads} threads"
    other = evaluate_on(setup, model, batches, device)
    return {
        "method": setup.name,
        "reference": ref_label,
        "batches": n_batches,
        "batch": batch_size,
        **compare(reference, other),
    }


# ----------------------------------------------------------------------------- output


def fmt(x: float, digits: int = 1) -> str:
    return "-" if x != x else f"{x:,.{digits}f}"


def tables(result: dict[str, Any]) -> str:
    lines = []
    dev, mm, pk = result["device"], result["matmul_tflops"], result["peaks"]
    lines.append(
        f"## Training throughput on {dev['name']} ({result['image_size']}x{result['image_size']} input, "
        f"{result['steps']} timed steps after {result['warmup']} warm-up)\n"
    )
    lines.append(
        f"fp32 matmul {mm['n']}x{mm['n']} measured in this run: {1e3 * mm['fp32']:,.0f} GFLOP/s"
        + (f"; bf16: {1e3 * mm['bf16']:,.0f} GFLOP/s" if mm.get("bf16") == mm.get("bf16") else "")
        + f". Peaks used (TFLOP/s): fp32 {fmt(pk['fp32'], 2)}, tf32 {fmt(pk['tf32'], 2)}, "
        f"bf16 {fmt(pk['bf16'], 2)} ({pk['source']}).\n"
    )
    memory = "peak device memory [MiB]" if dev["type"] == "cuda" else "peak RSS so far [MiB]"
    lines.append(
        f"| method | variant | batch | train GFLOP/sample | samples/s | vs fp32 | share of peak | "
        f"input wait share | step ms | {memory} |"
    )
    lines.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in result["rows"]:
        lines.append(
            f"| {r['method']} | {r['variant']} | {r['batch']} | {fmt(r['flops_per_sample'] / 1e9, 3)} | "
            f"{fmt(r['samples_per_s'])} | {fmt(r['vs_fp32'], 2)}x | {fmt(100 * r['share_of_peak'], 1)} % | "
            f"{fmt(100 * r['wait_share'], 1)} % | {fmt(r['step_ms'])} | {fmt(r['peak_mib'], 0)} |"
        )
    for reason, which in result["skipped"].items():
        lines.append(f"\nskipped ({reason}): {', '.join(which)}")
    lines.append(
        f"\n## fp32 equality: CPU against {dev['name']} (TF32 off, eval mode; tolerance: relative "
        f"difference <= {TOLERANCE['loss']:g} loss, {TOLERANCE['outputs']:g} outputs, "
        f"{TOLERANCE['grads']:g} gradients)\n"
    )
    lines.append(
        "| method | reference | batches x samples | loss abs | loss rel | outputs abs | outputs rel | "
        "grads abs | grads rel | passed |"
    )
    lines.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for e in result["equality"]:
        lines.append(
            f"| {e['method']} | {e['reference']} | {e['batches']} x {e['batch']} | {e['loss_abs']:.2e} | "
            f"{e['loss_rel']:.2e} | {e['outputs_abs']:.2e} | {e['outputs_rel']:.2e} | "
            f"{e['grads_abs']:.2e} | {e['grads_rel']:.2e} | {'yes' if e['passed'] else 'NO'} |"
        )
    d = result["data"]
    lines.append(
        f"\ndata: {d['what']}; generated in {d['generate_s']:.1f} s ({d['frames']} frames"
        f"{', already present' if d['present'] else ''}); samples and image caches "
        f"{d['samples_s']:.1f} s; loader workers {result['workers']}"
    )
    lines.append(
        f"machine: {dev['name']}, {os.cpu_count()} CPUs, torch {torch.__version__}"
        + (f", CUDA {torch.version.cuda}" if dev["type"] == "cuda" else "")
        + f"; load average {result['load'][0]:.2f} before, {result['load'][1]:.2f} after; "
        f"total {result['total_s']:.0f} s"
    )
    return "\n".join(lines)


# ----------------------------------------------------------------------------- main


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--methods", default=DEFAULT_METHODS, help="method[:task],...")
    ap.add_argument("--variants", default=DEFAULT_VARIANTS, help="comma-separated, + combines")
    ap.add_argument("--steps", type=int, help="timed steps per variant (200; --quick 3)")
    ap.add_argument("--warmup", type=int, help="untimed steps per variant first (10; --quick 1)")
    ap.add_argument("--image-size", type=int, help="input side (the paper's 224; --quick 32)")
    ap.add_argument("--batch-size", type=int, help="training batch (the paper's 50; --quick 4)")
    ap.add_argument("--workers", type=int, default=0, help="loader workers (the engine's default 0)")
    ap.add_argument("--check-batches", type=int, help="batches of the equality check (3; --quick 1)")
    ap.add_argument("--check-batch-size", type=int, help="their samples (8; --quick 2)")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE for the runs (as vibench train)")
    ap.add_argument("--dataset", help="a registered dataset instead of the generated one")
    ap.add_argument("--data-root", help="its root; without --dataset, where the generated one goes")
    ap.add_argument("--sequences", type=int, help="generated training passes (4; --quick 1)")
    ap.add_argument("--seconds", type=float, help="length of each pass (15 s; --quick 4 s)")
    ap.add_argument("--workdir", help="folder for the generated data and its cache (kept)")
    ap.add_argument("--threads", type=int, default=0, help="torch CPU threads (default: all cores)")
    ap.add_argument("--json", help="write the results here too")
    ap.add_argument("--quick", action="store_true", help="tiny sizes for a CPU test")
    args = ap.parse_args(argv)
    quick = {
        "steps": (200, 3),
        "warmup": (10, 1),
        "image_size": (224, 32),
        "batch_size": (50, 4),
        "check_batches": (3, 1),
        "check_batch_size": (8, 2),
        "sequences": (4, 1),
        "seconds": (15.0, 4.0),
    }
    for key, (full, small) in quick.items():
        if getattr(args, key) is None:
            setattr(args, key, small if args.quick else full)
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    t_start = time.perf_counter()
    load0 = os.getloadavg()
    torch.set_num_threads(args.threads or os.cpu_count() or 1)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit("--device cuda: no CUDA device is available (use --device cpu)")
    n = 8192 if device.type == "cuda" else (1024 if args.quick else 2048)
    measured = {"fp32": matmul_rate(device, torch.float32, n)}
    if device.type == "cuda":
        measured["tf32"] = matmul_rate(device, torch.float32, n, allow_tf32=True)
        measured["bf16"] = matmul_rate(device, torch.bfloat16, n)
    elif engine_step.cpu_has_bf16():
        measured["bf16"] = matmul_rate(device, torch.bfloat16, n)
    else:
        measured["bf16"] = float("nan")

    workdir = Path(args.workdir) if args.workdir else Path(tempfile.mkdtemp(prefix="gpu-check-"))
    workdir.mkdir(parents=True, exist_ok=True)
    data: dict[str, Any]
    try:
        if args.dataset:
            data = {"dataset": args.dataset, "data_root": args.data_root}
            gen_s, frames, what = 0.0, 0, f"dataset '{args.dataset}'"
        else:
            root = Path(args.data_root) if args.data_root else workdir / DATASET
            file = workdir / "datasets.yaml"
            file.write_text(datasets_yaml(root.resolve(), args.image_size, args.sequences, args.seconds))
            os.environ.setdefault("VIBENCH_CACHE", str(workdir / "cache"))
            print(f"generating the synthetic data under {root}", file=sys.stderr, flush=True)
            gen_s, frames = make_dataset(file)
            data = {"dataset": DATASET, "datasets_file": str(file)}
            what = (
                f"synthetic, {args.sequences} training passes of {args.seconds:g} s and a 2 s test pass, "
                f"{args.image_size}x{args.image_size} gray"
            )
        rows: list[dict[str, Any]] = []
        checks: list[dict[str, Any]] = []
        skipped: dict[str, list[str]] = {}  # reason -> "method variant"
        samples_s = 0.0
        specs = [s.strip() for s in args.variants.split(",") if s.strip()]
        for spec in specs:
            bad = [p for p in spec.split("+") if p not in KNOWN_PARTS]
            if bad:
                raise SystemExit(f"unknown variant part '{bad[0]}' (known: {', '.join(KNOWN_PARTS)})")
        for name in [m.strip() for m in args.methods.split(",") if m.strip()]:
            print(f"{name}: building", file=sys.stderr, flush=True)
            setup = Setup(name, args, data)
            samples_s += setup.data_s
            conv = setup.has_conv2d()
            flops = float("nan")
            for spec in specs:
                parts = spec.split("+")
                if "channels_last" in parts and not conv:
                    continue  # no 2-D convolutions: the layout changes nothing
                if "tf32" in parts and device.type != "cuda":
                    skipped.setdefault("TF32 is a CUDA setting", []).append(f"{name} {spec}")
                    continue
                if "tf32" in parts and "bf16" in parts:
                    skipped.setdefault("bf16 autocast or TF32", []).append(f"{name} {spec}")
                    continue
                try:
                    row = run_variant(setup, spec, device, args.steps, args.warmup, count=flops != flops)
                except Exception as exc:  # a variant this device cannot run is reported, not fatal
                    reason = str(exc).splitlines()[0][:200] or type(exc).__name__
                    skipped.setdefault(reason, []).append(f"{name} {spec}")
                    continue
                if flops != flops:
                    flops = row["flops_per_sample"]
                row["flops_per_sample"] = flops
                rows.append(row)
                print(
                    f"  {name} {spec}: {row['samples_per_s']:.1f} samples/s, "
                    f"wait {100 * row['wait_share']:.1f} %",
                    file=sys.stderr,
                    flush=True,
                )
            print(f"{name}: fp32 equality check", file=sys.stderr, flush=True)
            checks.append(equality(setup, device, args.check_batches, args.check_batch_size))
            del setup
        pk = peaks(device, measured)
        for r in rows:
            base = next(
                (x["samples_per_s"] for x in rows if x["method"] == r["method"] and x["variant"] == "fp32"),
                float("nan"),
            )
            r["vs_fp32"] = r["samples_per_s"] / base
            r["peak_tflops"] = pk[r["precision"]]
            r["share_of_peak"] = r["flops_per_sample"] * r["samples_per_s"] / (pk[r["precision"]] * 1e12)
        result = {
            "device": {"type": device.type, "name": device_name(device)},
            "torch": torch.__version__,
            "image_size": args.image_size,
            "steps": args.steps,
            "warmup": args.warmup,
            "workers": args.workers,
            "matmul_tflops": {"n": n, **measured},
            "peaks": pk,
            "tolerance": TOLERANCE,
            "data": {
                "what": what,
                "generate_s": gen_s,
                "frames": frames,
                "present": gen_s == 0.0 and not args.dataset,
                "samples_s": samples_s,
            },
            "rows": rows,
            "skipped": skipped,
            "equality": checks,
            "load": [load0[0], os.getloadavg()[0]],
            "total_s": time.perf_counter() - t_start,
        }
    finally:
        if not args.workdir:
            shutil.rmtree(workdir, ignore_errors=True)
    print(tables(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return 0 if all(c["passed"] for c in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
