"""Sample loading: memory-mapped image cache vs decoding the PNGs at every access, side by side.

    python benchmarks/bench_samples.py            # 300 frames of 752x480 gray PNGs (EuRoC cam0)
    python benchmarks/bench_samples.py --quick    # 100 frames, shorter timing budgets

Writes its own EuRoC-layout sequence into a temporary folder (textured 752x480 gray PNGs at 20 Hz,
IMU and ground truth at 200 Hz; generation is not timed) and a cache folder beside it. For each
working size (64x64, 224x224) it builds the cache once (timed: the one-off cost of a new size),
then measures, in this one process, single-threaded, over a shuffled order of samples:

- ``cache``: ``dataset[i]`` of APR (one image) and RPR_V (an image pair) samples from the cache;
- ``cache, DataLoader``: the same through ``torch.utils.data.DataLoader(batch_size=50,
  num_workers=0)`` (adds collation);
- ``decode``: ``dataset[i]`` with ``ImageOptions(cache=False)``, i.e. ``cv2.imread`` + resize of
  every image of every sample -- the reference.

The target is the training speed the loader must not limit: PoseNet trains at ~140 images/s at
64x64 on this CPU (reference/methods.md §11); an RPR_V sample holds two images.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402 - after the sys.path entry above
import torch  # noqa: E402

from vibench import samples as S  # noqa: E402
from vibench.data.euroc import load_sequence  # noqa: E402

POSENET_IMAGES_PER_S = 140.0  # methods.md §11, 64x64, batch 50
T0 = 1_403_715_524_000_000_000
SOURCE_W, SOURCE_H = 752, 480
SIZES = (64, 224)
KINDS = {"apr": 1, "rpr_v": 2}  # images per sample
BATCH = 50


# ----------------------------------------------------------------------------- synthetic sequence


def _frame(rng: np.random.Generator, k: int) -> np.ndarray:
    """A textured gray frame: smooth blobs drifting with k, plus sensor-like noise."""
    coarse = rng.uniform(0, 255, (15, 24)).astype(np.float32)
    smooth = cv2.resize(coarse, (SOURCE_W, SOURCE_H), interpolation=cv2.INTER_CUBIC)
    smooth = np.roll(smooth, 4 * k, axis=1)
    noisy = smooth + rng.normal(0, 6, smooth.shape)
    return np.clip(noisy, 0, 255).astype(np.uint8)


def write_sequence(root: Path, frames: int, seed: int = 0) -> None:
    mav0 = root / "mav0"
    (mav0 / "cam0" / "data").mkdir(parents=True)
    (mav0 / "imu0").mkdir()
    (mav0 / "state_groundtruth_estimate0").mkdir()
    rng = np.random.default_rng(seed)
    cam_t = T0 + 500_000_000 + 50_000_000 * np.arange(frames, dtype=np.int64)
    with open(mav0 / "cam0" / "data.csv", "w") as fh:
        fh.write("#timestamp [ns],filename\n")
        for k, t in enumerate(cam_t):
            cv2.imwrite(str(mav0 / "cam0" / "data" / f"{t}.png"), _frame(rng, k))
            fh.write(f"{t},{t}.png\n")
    imu_t = T0 + 5_000_000 * np.arange(frames * 10 + 200, dtype=np.int64)
    s = (imu_t - T0) / 1e9
    with open(mav0 / "imu0" / "data.csv", "w") as fh:
        fh.write("#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n")
        for t, v in zip(imu_t, s, strict=False):
            fh.write(f"{t},{0.1 * np.sin(v)},0.0,0.05,0.0,0.0,9.81\n")
    with open(mav0 / "state_groundtruth_estimate0" / "data.csv", "w") as fh:
        fh.write("#timestamp,p(3),q(w,x,y,z),v(3),b_w(3),b_a(3)\n")
        for t, v in zip(imu_t, s, strict=False):
            yaw = 0.05 * v
            fh.write(
                f"{t},{np.cos(v)},{np.sin(v)},{0.1 * v},{np.cos(yaw / 2)},0,0,{np.sin(yaw / 2)}"
                + ",0" * 9
                + "\n"
            )


# ----------------------------------------------------------------------------- timing


def rate(dataset: torch.utils.data.Dataset, order: np.ndarray, budget_s: float) -> float:
    """Samples per second of ``dataset[i]`` along ``order`` (cycled), for about ``budget_s``."""
    dataset[int(order[0])]  # warm-up: memmap opened, first page faults
    done, start = 0, time.perf_counter()
    while True:
        for i in order:
            dataset[int(i)]
            done += 1
            if done % 16 == 0 and time.perf_counter() - start >= budget_s:
                return done / (time.perf_counter() - start)


def loader_rate(dataset: torch.utils.data.Dataset, budget_s: float) -> float:
    """Samples per second through a shuffling DataLoader (batch 50, no workers)."""
    loader = torch.utils.data.DataLoader(dataset, batch_size=BATCH, shuffle=True, num_workers=0)
    done, start = 0, time.perf_counter()
    while True:
        for batch in loader:
            done += len(batch["index"])
            if time.perf_counter() - start >= budget_s:
                return done / (time.perf_counter() - start)


@dataclass
class Row:
    kind: str
    size: int
    build_s: float
    cache: float
    loader: float
    decode: float


def measure(seq_root: Path, cache_dir: Path, size: int, budget_s: float) -> list[Row]:
    seq = load_sequence("bench", "SEQ", seq_root)
    start = time.perf_counter()
    cached_data = S.SequenceData(seq, images=S.ImageOptions(size=size, cache_dir=cache_dir))
    build_s = time.perf_counter() - start
    plain_data = S.SequenceData(seq, images=S.ImageOptions(size=size, cache=False))
    stats = S.compute_stats([cached_data], [range(len(cached_data))])
    rows = []
    for kind in KINDS:
        cached = S.make_dataset(kind, cached_data, stats=stats)
        plain = S.make_dataset(kind, plain_data, stats=stats)
        order = np.random.default_rng(1).permutation(len(cached))
        rows.append(
            Row(
                kind,
                size,
                build_s,
                rate(cached, order, budget_s),
                loader_rate(cached, budget_s),
                rate(plain, order, budget_s),
            )
        )
    return rows


# ----------------------------------------------------------------------------- table


def render(rows: list[Row]) -> str:
    header = (
        "sample",
        "size",
        "cache (samples/s)",
        "cache, DataLoader bs 50",
        "decode PNG (samples/s)",
        "cache vs decode",
        "cache build (one-off)",
        "target",
        "met?",
    )
    cells = [header]
    for r in rows:
        images = KINDS[r.kind]
        need = POSENET_IMAGES_PER_S / images
        cells.append(
            (
                r.kind,
                f"{r.size}x{r.size}",
                f"{r.cache:,.0f}",
                f"{r.loader:,.0f}",
                f"{r.decode:,.0f}",
                f"{r.cache / r.decode:.0f}x faster",
                f"{r.build_s:.2f} s",
                f">= {need:.0f} samples/s",
                "yes" if min(r.cache, r.loader) >= need else "NO",
            )
        )
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]

    def line(row: tuple[str, ...]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(row, widths, strict=False)) + " |"

    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(cells[0]), rule, *(line(c) for c in cells[1:])])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="100 frames, 0.5 s per measurement")
    parser.add_argument("--frames", type=int, default=None, help="frames to generate (default 300)")
    args = parser.parse_args()
    frames = args.frames or (100 if args.quick else 300)
    budget = 0.5 if args.quick else 2.0
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="vibench-bench-samples-") as tmp:
        seq_root, cache_dir = Path(tmp) / "SEQ", Path(tmp) / "cache"
        print(f"[bench] writing {frames} frames of {SOURCE_W}x{SOURCE_H} gray PNG", file=sys.stderr)
        write_sequence(seq_root, frames)
        png_kb = np.mean([p.stat().st_size for p in (seq_root / "mav0/cam0/data").iterdir()]) / 1024
        rows = [row for size in SIZES for row in measure(seq_root, cache_dir, size, budget)]
    print(
        f"Sample loading, {frames} frames of {SOURCE_W}x{SOURCE_H} gray PNG (~{png_kb:.0f} KB each); "
        f"one process, {BATCH}-sample batches, torch {torch.__version__}, OpenCV {cv2.__version__}, "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores (cache build uses "
        "a thread pool; the timed loops one thread)."
    )
    print(
        f"Reference: decoding the PNG at every access. Target: PoseNet trains at "
        f"~{POSENET_IMAGES_PER_S:.0f} images/s at 64x64 (methods.md §11); RPR_V samples hold 2 images."
    )
    print()
    print(render(rows))


if __name__ == "__main__":
    main()
