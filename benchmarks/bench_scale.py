"""vibench at the size its users run: the EuRoC-sized synthetic workload, each stage's cost and how
it grows, beside the machine's own limits measured in the same run.

    vibench data synth synthetic-euroc          # once: 27,040 frames at 752x480, about 3.6 GB
    python benchmarks/bench_scale.py [--growth 1,3,11] [--workers 1,2] [--batches 30] [--steps 6]

Needs the ``synthetic-euroc`` entry generated under the data root (``--data-root`` or
``$VIBENCH_DATA``). Each size of the growth table runs in a child process of its own (a fresh
image cache folder, its own peak RSS). In one run it measures:

- **the machine**: cores, fp32 matmul GFLOP/s on all threads (2048^3, median of 10);
- **decode limit**: ``cv2.imread`` + ``INTER_AREA`` resize to the paper's 224x224 of the same
  PNGs in a tight loop on a thread pool of every core (OpenCV releases the GIL) -- the fastest a
  cache build could go;
- **transfer limit**: samples/s of batches that come already collated (the paper's apr shape,
  uint8) through 1 and 2 worker processes -- what the DataLoader's passing of a batch from a
  worker costs, with no sample code; and **first touch**: rows/s of random batches of a cache
  file read for the first time and once mapped (a page fault's cost on this machine);
- **image cache build** at 1, 3 and 11 sequences: frames/s against that limit, bytes per frame on
  disk, peak RSS of the process that built it;
- **input pipeline**: samples/s the engine's loader (``vibench.engine.train.epoch_loader``, the
  paper's batch of 50, shuffled) delivers for each sample kind the methods train on -- ``apr``
  (PoseNet: one image), ``rpr_v`` (FlowNet: an image pair), ``rpr_i`` (IMUNet: two 200-sample IMU
  windows) and ``fusion`` (MMTM apr: an image tuple with IMU windows) -- with the model replaced by
  nothing (each batch is only touched), at 1 and 2 worker processes, and at each growth size,
  normalised on the loader (the CPU path) and through the device path (uint8 batches; rpr_i
  samples resident on the device, gathered by index in the measuring process);
- **what a GPU would consume**: FLOPs per training sample of one engine training step
  (``FlopCounterMode``, as bench_throughput.py counts them) at the paper's size, divided into an
  assumed 400 TFLOP/s (an H100's dense bf16 peak is 989; 400 is a well-fed convolutional
  network's share of it) -- the samples/s the input pipeline must deliver; the margin is the
  pipeline's rate extrapolated to 16 cores over that (extrapolation: the per-worker rate at 2
  workers times 16, i.e. linear in cores at the 2-worker efficiency; it assumes memory bandwidth
  for ``16 x`` the bytes a worker reads, printed beside it);
- **training and prediction** on this CPU at the paper's size: samples/s of the engine's
  training step (``--steps`` steps after one warm-up) and of ``method.predict``, for PoseNet,
  FlowNet, IMUNet and MMTM apr (MMTM from scratch here: its baselines' weights change no cost).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DATASET = "synthetic-euroc"
SIZE = 224  # the paper preset's input side
BATCH = 50  # the paper preset's batch
GPU_TFLOPS = 400.0  # assumed achieved bf16 rate of one H100 (dense peak 989 TFLOP/s)
TARGET_CORES = 16  # the GPU machine's cores the pipeline is extrapolated to
#: (label, method, task) of the input-pipeline table: one per sample kind
KINDS = (
    ("apr", "posenet", "apr"),
    ("rpr_v", "flownet", "rpr"),
    ("rpr_i", "imunet", "rpr"),
    ("fusion", "mmtm", "apr"),
)
TRAINED = (("posenet", "apr"), ("flownet", "rpr"), ("imunet", "rpr"), ("mmtm", "apr"), ("mmtm", "rpr"))


def peak_rss_mb() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, children) / 1024  # KiB on Linux


_ANON_PEAK = [0.0]


def anon_rss_mb() -> float:
    """This process's anonymous resident memory (RssAnon: heap and arrays, not the pages of
    memory-mapped files, which the kernel may drop and re-read), the largest seen so far."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("RssAnon:"):
                _ANON_PEAK[0] = max(_ANON_PEAK[0], int(line.split()[1]) / 1024)
    except OSError:  # not Linux: unknown
        return float("nan")
    return _ANON_PEAK[0]


def matmul_rate() -> float:
    from bench_throughput import matmul_rate as rate

    return rate()


def open_session(method: str, task: str, data_root: str | None) -> Any:
    from vibench.engine.session import RunRequest, open_session

    req = RunRequest.of(
        method, DATASET, task=task, preset="paper", data_root=data_root, quiet=True, evaluate=False
    )
    return open_session(req)


def sequences(data_root: str | None, n: int) -> list[Any]:
    from vibench.data.loaders import open_dataset

    loader = open_dataset(DATASET, data_root=data_root)
    names = list(loader.config.sequences)[:n]
    missing = [s for s in names if not loader.is_present(s)]
    if missing:
        raise SystemExit(
            f"{DATASET} is not generated ({', '.join(missing)} missing): vibench data synth {DATASET}"
        )
    return [loader.sequence(s) for s in names]


# ----------------------------------------------------------------------------- limits


def decode_limit(seqs: list[Any], frames: int, threads: int) -> float:
    """frames/s of cv2.imread + INTER_AREA to SIZE on ``threads`` threads, the same PNGs."""
    import cv2

    paths = [p for s in seqs for p in s.camera.paths][:frames]

    def one(path: Path) -> None:
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        cv2.resize(image, (SIZE, SIZE), interpolation=cv2.INTER_AREA)

    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(one, paths[: threads * 4]))  # warm the page cache and the pool
        t0 = time.perf_counter()
        list(pool.map(one, paths))
    return len(paths) / (time.perf_counter() - t0)


class _Collated:
    """A dataset whose every batch comes collated and fresh, of the paper's apr shape: what a
    worker process sends, without any sample code (the transfer limit)."""

    def __len__(self) -> int:
        return 10**6

    def __getitems__(self, indices: list[int]) -> dict[str, Any]:
        import torch

        n = len(indices)
        return {
            "image": torch.zeros(n, SIZE, SIZE, 1, dtype=torch.uint8),
            "p": torch.zeros(n, 3),
            "q": torch.zeros(n, 4),
            "t_ns": torch.zeros(n, 1, dtype=torch.int64),
        }


def transfer_limit(workers: int, batches: int) -> float:
    """samples/s of already-collated batches through ``workers`` worker processes."""
    from torch.utils.data import DataLoader

    from vibench.samples.device_images import collate

    sampler = range(BATCH * (batches + 2))
    loader = iter(
        DataLoader(_Collated(), batch_size=BATCH, num_workers=workers, sampler=sampler, collate_fn=collate)
    )  # type: ignore[arg-type]
    next(loader), next(loader)
    t0 = time.perf_counter()
    n = sum(1 for _ in loader)
    return n * BATCH / (time.perf_counter() - t0)


def first_touch(path: Path, batches: int = 40) -> tuple[float, float]:
    """rows/s of random batches of a cache file read for the first time, and read again."""
    import numpy as np

    array = np.load(path, mmap_mode="r")
    rng = np.random.default_rng(0)
    picks = [np.sort(rng.integers(0, len(array), BATCH)) for _ in range(batches)]
    rates = []
    for _ in range(2):
        t0 = time.perf_counter()
        for rows in picks:
            np.asarray(array[rows])
        rates.append(len(picks) * BATCH / (time.perf_counter() - t0))
    return rates[0], rates[1]


# ----------------------------------------------------------------------------- one growth size


def touch(batch: dict[str, Any]) -> None:
    """The no-op model: read one value of each tensor (the batch is collated and delivered)."""
    for value in batch.values():
        if hasattr(value, "reshape"):
            value.reshape(-1)[:1].sum()


def loader_rate(dataset: Any, workers: int, batches: int, device_images: bool = False) -> float:
    from vibench.engine.train import epoch_loader

    total = min(batches + 2, len(dataset) // BATCH)  # a tiny test dataset has fewer
    loader = epoch_loader(
        dataset,
        BATCH,
        shuffle=True,
        seed=0,
        epoch=0,
        workers=workers,
        pin=False,
        samples=BATCH * total,
        device_images=device_images,
    )
    it = iter(loader)
    for _ in range(min(2, total - 1)):  # worker start-up and first batches are not the steady rate
        touch(next(it))
    t0 = time.perf_counter()
    n = 0
    for batch in it:
        touch(batch)
        n += 1
    return n * BATCH / (time.perf_counter() - t0)


def stage_growth(args: argparse.Namespace) -> dict[str, Any]:
    import torch

    from vibench import samples

    torch.set_num_threads(1)
    seqs = sequences(args.data_root, args.n)
    frames = sum(len(s.camera) for s in seqs)
    cache = Path(tempfile.mkdtemp(prefix="vibench-scale-cache-", dir=args.scratch))
    out: dict[str, Any] = {"sequences": args.n, "frames": frames}
    try:
        image = samples.ImageOptions(size=SIZE, cache_dir=cache, workers=os.cpu_count())
        t0 = time.perf_counter()
        samples.load_data("apr", seqs, image=image)  # builds every sequence's cache file
        out["cache_s"] = time.perf_counter() - t0
        out["cache_bytes"] = sum(p.stat().st_size for p in cache.rglob("*.npy"))
        out["rss_after_cache_mb"] = peak_rss_mb()
        out["first_touch"], out["mapped"] = first_touch(sorted(cache.rglob("*.npy"))[0])
        anon_rss_mb()
        from vibench.samples.device_images import raw_images
        from vibench.samples.resident import resident

        for label, method, task in KINDS:
            spec = open_session(method, task, args.data_root).sample_spec
            built = samples.training_datasets(spec.kind, seqs, image=image, **dict(spec.options))
            out[f"{label}_samples"] = len(built.train)
            first = built.train[0]  # a sample's bytes as they cross: uint8 images
            first = raw_images(built.train)[0] if "image" in first or "images" in first else first
            out[f"{label}_bytes"] = sum(
                v.numel() * v.element_size() for v in first.values() if hasattr(v, "numel")
            )
            on_device = resident(built.train, torch.device("cpu")) is not None
            out[f"{label}_resident"] = on_device
            for w in [0, *args.workers]:
                out[f"{label}_cpu_w{w}"] = loader_rate(built.train, w, args.batches)
                if on_device and w:  # resident: no workers; the gather's rate is the one at 0
                    out[f"{label}_dev_w{w}"] = out[f"{label}_dev_w0"]
                else:
                    out[f"{label}_dev_w{w}"] = loader_rate(built.train, w, args.batches, device_images=True)
                anon_rss_mb()
        out["rss_mb"] = peak_rss_mb()
        out["anon_mb"] = anon_rss_mb()
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return out


# ----------------------------------------------------------------------------- model costs


def stage_models(args: argparse.Namespace) -> dict[str, Any]:
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from vibench.engine import step as engine_step
    from vibench.engine.batches import image_channels
    from vibench.engine.train import build_training_data, epoch_loader

    device = torch.device("cpu")
    out: dict[str, Any] = {}
    for method, task in TRAINED:
        session = open_session(method, task, args.data_root)
        train_set, _val, stats = build_training_data(session)
        torch.manual_seed(0)
        net = session.method.build(session.model_context(stats, image_channels(train_set)))
        model = engine_step.prepare_model(net, device, "contiguous")
        optimizer = session.method.configure_optimizer(model, float(session.engine["lr"]))

        def batches(size: int, count: int, data: Any = train_set) -> Any:
            loader = epoch_loader(
                data, size, shuffle=True, seed=0, epoch=0, workers=0, pin=False, samples=size * count
            )
            return iter(loader)

        session.method.epoch = int(session.method.opts.get("pretrain_epochs", 0) or 0)  # FlowNet: pose epochs
        with FlopCounterMode(display=False) as counter:
            engine_step.train_step(session.method, model, next(batches(4, 1)), optimizer, device)
        flops = counter.get_total_flops() / 4  # FLOPs are linear in the batch
        loader = batches(args.cpu_batch, args.steps + 1)
        engine_step.train_step(session.method, model, next(loader), optimizer, device)  # warm-up
        times = []
        for batch in loader:
            t0 = time.perf_counter()
            engine_step.train_step(session.method, model, batch, optimizer, device)
            times.append(time.perf_counter() - t0)
        model.eval()
        batch = engine_step.prepare_batch(next(batches(args.cpu_batch, 1)), device, "contiguous")
        with torch.inference_mode():
            session.method.predict(model, batch)
            t0 = time.perf_counter()
            session.method.predict(model, batch)
            predict_s = time.perf_counter() - t0
        out[f"{method}:{task}"] = {
            "flops": flops,
            "train_per_s": args.cpu_batch * len(times) / sum(times),
            "predict_per_s": args.cpu_batch / predict_s,
        }
    out["rss_mb"] = peak_rss_mb()
    return out


# ----------------------------------------------------------------------------- the parent


def child(stage: str, args: argparse.Namespace, *extra: str) -> dict[str, Any]:
    cmd = [
        sys.executable,
        __file__,
        "--stage",
        stage,
        "--batches",
        str(args.batches),
        "--steps",
        str(args.steps),
    ]
    cmd += ["--cpu-batch", str(args.cpu_batch)]
    cmd += ["--workers", ",".join(map(str, args.workers)), "--scratch", args.scratch, *extra]
    if args.data_root:
        cmd += ["--data-root", args.data_root]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"{stage} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def report(args: argparse.Namespace) -> None:
    import torch

    cores = os.cpu_count() or 1
    torch.set_num_threads(cores)
    rate = matmul_rate()
    print(f"# bench_scale: {DATASET} at the paper's size ({SIZE}x{SIZE}, batch {BATCH})")
    print(f"machine: {platform.processor() or platform.machine()}, {cores} cores, torch {torch.__version__}")
    print(f"fp32 matmul: {rate:.0f} GFLOP/s on {cores} threads (2048^3, median of 10)")
    print(f"load average at the start: {os.getloadavg()[0]:.2f}")
    seqs = sequences(args.data_root, max(args.growth))
    limit = decode_limit(seqs, args.decode_frames, cores)
    print(f"decode limit: {limit:.0f} frames/s (cv2.imread + INTER_AREA to {SIZE}x{SIZE}, {cores} threads)")

    transfer = {w: transfer_limit(w, args.batches) for w in args.workers}
    print(
        "transfer limit: "
        + ", ".join(f"{r:,.0f} samples/s with {w} worker(s)" for w, r in transfer.items())
        + f" (collated {BATCH}x{SIZE}x{SIZE} uint8 batches, no sample code)"
    )
    grown = [child("growth", args, "--n", str(n)) for n in args.growth]
    g0 = grown[0]
    print(
        f"cache rows read for the first time: {g0['first_touch']:,.0f} rows/s; once mapped: "
        f"{g0['mapped']:,.0f} rows/s ({BATCH}-row random batches of one sequence's cache file)"
    )
    print("\n## Image cache build, by size\n")
    print("| sequences | frames | cache frames/s | of decode limit | KB/frame | peak RSS MB |")
    print("|---:|---:|---:|---:|---:|---:|")
    for g in grown:
        fps = g["frames"] / g["cache_s"]
        kb = g["cache_bytes"] / g["frames"] / 1e3
        print(
            f"| {g['sequences']} | {g['frames']} | {fps:.0f} | {fps / limit:.0%} | {kb:.1f} "
            f"| {g['rss_after_cache_mb']:.0f} |"
        )
    ws = [0, *args.workers]  # 0: in the measuring process itself, the sample code's own rate on one core
    print("\n## Input pipeline, by size: samples/s with no model (1 thread per worker process)\n")
    head = [
        "sequences",
        "kind",
        "samples",
        *[f"normalised, {w} w" for w in ws],
        *[f"device path, {w} w" for w in ws],
    ]
    print("| " + " | ".join(head) + " |")
    print("|---:|---|" + "---:|" * (len(head) - 2))
    for g in grown:
        for label, *_ in KINDS:
            rates = [g[f"{label}_{mode}_w{w}"] for mode in ("cpu", "dev") for w in ws]
            cells = [f"{r:,.0f}" for r in rates]
            if g[f"{label}_resident"]:  # one gather in the measuring process, whatever the workers
                cells[len(ws) :] = [f"{rates[len(ws)]:,.0f} †"] + ["†"] * (len(ws) - 1)
            row = [g["sequences"], label, g[f"{label}_samples"], *cells]
            print("| " + " | ".join(map(str, row)) + " |")
    print(
        "\ndevice path: what the engine's loader gives on an accelerator (forced here on the CPU): "
        "uint8 images fetched a batch at a time, normalised on the device; † rpr_i samples resident "
        "on the device, each batch gathered there by index (vibench.samples.resident), no loader "
        "workers: the rate is this CPU's gather on one thread"
    )
    first, last = grown[0], grown[-1]
    per_frame = (last["cache_s"] / last["frames"]) / (first["cache_s"] / first["frames"])
    w = ws[-1]
    ratios = ", ".join(
        f"{label} x{first[f'{label}_dev_w{w}'] / last[f'{label}_dev_w{w}']:.2f}" for label, *_ in KINDS
    )
    print(
        f"\ngrowth {first['sequences']} -> {last['sequences']} sequences: cache time per frame "
        f"x{per_frame:.2f}; time per sample (device path, {w} workers) {ratios}; "
        f"peak RSS {first['rss_mb']:.0f} -> {last['rss_mb']:.0f} MB (anonymous, the measuring process: "
        f"{first['anon_mb']:.0f} -> {last['anon_mb']:.0f} MB; the rest is pages of the memory-mapped caches)"
    )

    models = child("models", args)
    print(f"\n## The input pipeline against one GPU ({GPU_TFLOPS:.0f} TFLOP/s assumed), and this CPU\n")
    head = [
        "method",
        "kind",
        "GFLOP/sample",
        "GPU consumes/s",
        f"device path/s, {w} w",
        f"{TARGET_CORES} cores (extrap.)",
    ]
    head += ["margin", "margin at the transfer limit", "host bytes/s"]
    head += [f"CPU train/s (batch {args.cpu_batch})", "CPU predict/s"]
    cap = max(transfer.values())
    print("| " + " | ".join(head) + " |")
    print("|---|---|" + "---:|" * (len(head) - 2))
    for label, method, task in KINDS:
        m = models[f"{method}:{task}"]
        consumes = GPU_TFLOPS * 1e12 / m["flops"]
        here = last[f"{label}_dev_w{w}"]
        on_device = last[f"{label}_resident"]  # nothing crosses per batch; no cores to scale
        there = here if on_device else here / w * TARGET_CORES
        row = [
            f"{method} {task}",
            label,
            f"{m['flops'] / 1e9:.2f}",
            f"{consumes:,.0f}",
            f"{here:,.0f}",
            f"{there:,.0f}",
        ]
        row += [f"{there / consumes:.2f}x", f"{(there if on_device else min(there, cap)) / consumes:.2f}x"]
        row += ["0 (resident)" if on_device else f"{there * last[f'{label}_bytes'] / 1e9:.1f} GB/s"]
        row += [f"{m['train_per_s']:.1f}", f"{m['predict_per_s']:.1f}"]
        print("| " + " | ".join(row) + " |")
    for key, m in models.items():  # methods beyond one per kind (MMTM rpr)
        if key in {f"{me}:{t}" for _, me, t in KINDS} or not isinstance(m, dict):
            continue
        consumes = GPU_TFLOPS * 1e12 / m["flops"]
        row = [key.replace(":", " "), "", f"{m['flops'] / 1e9:.2f}", f"{consumes:,.0f}", "", "", "", "", ""]
        print("| " + " | ".join([*row, f"{m['train_per_s']:.1f}", f"{m['predict_per_s']:.1f}"]) + " |")
    print(f"\ntraining and prediction peak RSS: {models['rss_mb']:.0f} MB (all methods in one process)")
    after = matmul_rate()
    print(f"fp32 matmul after: {after:.0f} GFLOP/s; load average at the end: {os.getloadavg()[0]:.2f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-root", default=None)
    parser.add_argument("--growth", default="1,3,11", help="numbers of sequences (EuRoC's order)")
    parser.add_argument("--workers", default="1,2", help="loader worker processes to measure")
    parser.add_argument("--batches", type=int, default=30, help="loader batches timed per setting")
    parser.add_argument("--steps", type=int, default=4, help="training steps timed per method")
    parser.add_argument("--cpu-batch", type=int, default=10, help="batch of the CPU training timing")
    parser.add_argument("--decode-frames", type=int, default=800)
    parser.add_argument("--scratch", default=None, help="folder for the temporary image caches")
    parser.add_argument("--stage", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--n", type=int, default=1, help=argparse.SUPPRESS)
    args = parser.parse_args()
    args.growth = [int(x) for x in str(args.growth).split(",")]
    args.workers = [int(x) for x in str(args.workers).split(",")]
    args.scratch = args.scratch or tempfile.gettempdir()
    if args.stage == "growth":
        print(json.dumps(stage_growth(args)))
    elif args.stage == "models":
        print(json.dumps(stage_models(args)))
    else:
        report(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
