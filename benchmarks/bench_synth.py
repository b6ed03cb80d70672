"""Synthetic generator throughput: frames per second, render only and full ``generate``.

    python benchmarks/bench_synth.py            # 64x64: 3,000 frames; 640x480: 40 frames
    python benchmarks/bench_synth.py --quick    # a few seconds
    python benchmarks/bench_synth.py --threads 0   # let OpenCV use every core (default: 1)

Rows:

- *render* -- :meth:`Renderer.render` of camera poses along the default route (ray casting +
  ``cv2.remap``), after one warm-up call; the texture atlas is built before timing.
- *generate* -- :func:`vibench.data.synth.generate` of one sequence into a fresh folder: scene
  and atlas, motion, IMU, ground truth, rendering, photometric effects, PNG encoding and writing,
  CSV/YAML files, the atomic rename. Frames per second of wall time.

The reference is the throwaway prototype of methods.md section 11 (ray-cast textured box room,
64x64, one process, 2-core CPU of this kind): 1,200-1,700 frames/s. It is a recorded figure, not
re-measured here (the prototype is not part of vibench); the "met?" column compares the 64x64
render row with its lower end. By default OpenCV runs on one thread, so every number is one core.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vibench.data.synth import (
    Renderer,
    SynthRecipe,
    build_world,
    default_recipe,
    generate,
    writer,
)

REFERENCE_FPS = (1200.0, 1700.0)  # methods.md section 11, 64x64, one process


def poses(recipe: SynthRecipe, n: int) -> tuple[np.ndarray, np.ndarray, Renderer]:
    world = build_world(recipe)
    name = next(iter(recipe.sequences))
    tl = writer.timeline(recipe, world, name)
    motion = writer.motion_of(recipe, world, name)
    t = tl.motion_time(tl.camera_ns)[np.arange(n) % len(tl.camera_ns)]
    st = motion.state(t)
    c, r = world.renderer.camera_poses(st.p, st.q)
    return c, r, world.renderer


def render_fps(recipe: SynthRecipe, n: int) -> float:
    c, r, renderer = poses(recipe, n)
    renderer.render(c[:16], r[:16])  # warm-up
    start = time.perf_counter()
    renderer.render(c, r)
    return n / (time.perf_counter() - start)


def generate_fps(recipe: SynthRecipe) -> tuple[float, int]:
    frames = writer.frame_count(recipe, next(iter(recipe.sequences)), None)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        generate(Path(tmp), recipe)
        wall = time.perf_counter() - start
    return frames / wall, frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames (a few seconds)")
    ap.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (0: all cores)")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    small_n, big_n = (600, 8) if args.quick else (3000, 40)
    base = default_recipe()
    small = base.replace(sequences={"bench": {"seed": 1, "duration_s": small_n / 20.0}})
    big = small.replace(width=640, height=480, sequences={"bench": {"seed": 1, "duration_s": big_n / 20.0}})
    rows = []
    for label, recipe, n in (
        ("render 64x64 gray", small, small_n),
        ("render 640x480 gray", big, big_n),
        ("render 640x480 rgb", big.replace(color="rgb"), big_n),
    ):
        rows.append((label, n, render_fps(recipe, n)))
    for label, recipe in (
        ("generate 64x64 gray (PNG, IMU, GT)", small),
        ("generate 640x480 gray (PNG, IMU, GT)", big),
        ("generate 640x480 rgb (PNG, IMU, GT)", big.replace(color="rgb")),
        ("generate 64x64 gray, blur x5 + exposure", small.replace(blur=True, exposure=True)),
    ):
        fps, frames = generate_fps(recipe)
        rows.append((label, frames, fps))

    lo, hi = REFERENCE_FPS
    print(
        f"# vibench synthetic generator throughput ({platform.processor() or platform.machine()}, "
        f"python {platform.python_version()}, cv2 {cv2.__version__}, cv2 threads {cv2.getNumThreads()})"
    )
    print()
    print("| case | frames | vibench (frames/s) | reference (frames/s) | met? |")
    print("|---|---:|---:|---|---|")
    for label, frames, fps in rows:
        ref = f"{lo:,.0f}-{hi:,.0f} (methods.md §11, recorded)" if label.startswith("render 64x64") else ""
        met = ("yes" if fps >= lo else "no") if ref else ""
        print(f"| {label} | {frames} | {fps:,.0f} | {ref} | {met} |")


if __name__ == "__main__":
    main()
