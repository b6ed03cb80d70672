"""Test helpers for vibench and its plugins (opt-in; not a pytest plugin that loads itself).

A method plugin's test suite needs two lines::

    from vibench.testing import check_method

    def test_conformance():
        check_method("mymethod")          # every task the method registers

:func:`check_method` runs the checks vibench's own suite runs on every built-in method: it
writes a tiny EuRoC-layout dataset (two 4-second sequences, 8x8 gray images, 20 Hz camera, 200 Hz
IMU), trains one epoch on it (32x32 input, 2 batches of 4), predicts the test sequence, checks the
TUM file (header, 80 poses, unit quaternions, increasing stamps) and scores it with ``rel``. A
failure raises ``AssertionError`` naming the method, the task and what went wrong.

The dataset writers (:func:`write_tiny_dataset`, :func:`write_euroc_sequence`) and the
trajectory generator (:func:`smooth_trajectory`) are public too: they are what vibench's tests use.
For an end-to-end test of a real install, :func:`make_venv` and :func:`pip_install_offline` create a
virtual environment that sees the installed vibench and torch and ``pip install`` a plugin into it
without network (:func:`offline_build_problem` says when this Python cannot build one).
Importing this module needs numpy, not torch (torch is imported by ``check_method``).
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import os
import shutil
import site
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

#: ``--set`` values of the conformance run: tiny images, two batches per epoch.
TINY_SETS: tuple[str, ...] = ("image_size=32", "max_batches=2", "eval_batch_size=16")
#: Name of the dataset :func:`check_method` writes (an entry of its own datasets.yaml).
TINY_DATASET = "tiny"
#: Frames of the test sequence of the tiny dataset (4 s at 20 Hz): poses in every prediction.
TINY_FRAMES = 80


def smooth_trajectory(
    n: int = 500, rate: float = 20.0, t0: float = 1403715524.0, seed: int = 0, scale: float = 3.0
) -> Any:
    """A smooth 6-DoF :class:`vibench.trajectory.Trajectory`: a wandering 3-D curve with varying
    orientation (deterministic for a ``seed``)."""
    from scipy.spatial.transform import Rotation

    from vibench.trajectory import Trajectory

    rng = np.random.default_rng(seed)
    t = t0 + np.arange(n) / rate
    s = np.linspace(0.0, 1.0, n)
    freqs = rng.uniform(0.5, 2.0, size=3)
    phases = rng.uniform(0, 2 * np.pi, size=3)
    xyz = scale * np.stack(
        [np.sin(2 * np.pi * f * s + p) for f, p in zip(freqs, phases, strict=False)], axis=1
    )
    xyz[:, 2] *= 0.3
    rotvec = np.stack([0.4 * np.sin(3 * s + 1), 0.3 * np.cos(2 * s), 2.5 * np.sin(1.3 * s + 0.2)], 1)
    q = Rotation.from_rotvec(rotvec).as_quat()
    return Trajectory(t, xyz, q)


def write_euroc_sequence(
    root: str | Path,
    name: str,
    *,
    seconds: float = 4.0,
    cam_rate: float = 20.0,
    imu_rate: float = 200.0,
    gt_offset: float = 0.0,
    images: bool = True,
    drop_image: int | None = None,
    imu_noise: float = 0.0,
) -> Path:
    """Write sequence ``name`` in EuRoC ASL layout under ``root`` and return its ``mav0`` folder.

    Ground truth at 200 Hz (starting 0.1 s before the first camera frame, shifted by
    ``gt_offset`` seconds), a constant IMU stream at ``imu_rate`` (plus seeded Gaussian noise of
    std ``imu_noise``, so that models see IMU input that varies), random 8x8 gray images at
    ``cam_rate`` (none with ``images=False``; frame ``drop_image`` listed but missing).
    """
    import cv2

    mav0 = Path(root) / name / "mav0"
    t0 = 1403715273262142976
    gt = smooth_trajectory(n=int(seconds * 200) + 40, rate=200.0)
    gt_ns = t0 - 100_000_000 + int(gt_offset * 1e9) + np.arange(len(gt)) * 5_000_000
    (mav0 / "state_groundtruth_estimate0").mkdir(parents=True)
    rows = [
        "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
        "q_RS_z [], v_x, v_y, v_z, bw_x, bw_y, bw_z, ba_x, ba_y, ba_z"
    ]
    for ns, p, q in zip(gt_ns.tolist(), gt.xyz.tolist(), gt.q.tolist(), strict=False):
        rows.append(",".join([str(ns), *map(repr, p), repr(q[3]), *map(repr, q[:3])] + ["0"] * 9))
    (mav0 / "state_groundtruth_estimate0" / "data.csv").write_text("\n".join(rows) + "\n")
    imu_dir = mav0 / "imu0"
    imu_dir.mkdir()
    n_imu = int(seconds * imu_rate)
    imu_ns = t0 + np.round(np.arange(n_imu) * 1e9 / imu_rate).astype(np.int64)
    lines = ["#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z"]
    imu = np.tile([0.1, 0.2, 0.3, 0.0, 0.0, 9.81], (n_imu, 1))
    if imu_noise:
        imu = imu + np.random.default_rng(sum(map(ord, name))).normal(0, imu_noise, imu.shape)
    lines += [
        f"{ns}," + ",".join(map(repr, row)) for ns, row in zip(imu_ns.tolist(), imu.tolist(), strict=False)
    ]
    (imu_dir / "data.csv").write_text("\n".join(lines) + "\n")
    (imu_dir / "sensor.yaml").write_text("%YAML:1.0\nsensor_type: imu\nrate_hz: 200\n")
    cam = mav0 / "cam0"
    (cam / "data").mkdir(parents=True)
    cam_ns = t0 + np.round(np.arange(int(seconds * cam_rate)) * 1e9 / cam_rate).astype(np.int64)
    lines = ["#timestamp [ns],filename"]
    rng = np.random.default_rng(0)
    for k, ns in enumerate(cam_ns):
        lines.append(f"{ns},{ns}.png")
        if images and k != drop_image:
            cv2.imwrite(str(cam / "data" / f"{ns}.png"), rng.integers(0, 255, (8, 8), dtype=np.uint8))
    (cam / "data.csv").write_text("\n".join(lines) + "\n")
    (cam / "sensor.yaml").write_text(
        "%YAML:1.0\nrate_hz: 20\nresolution: [8, 8]\nintrinsics: [8.0, 8.0, 4.0, 4.0]\n"
    )
    return mav0


def write_tiny_dataset(
    tmp_path: str | Path,
    name: str = TINY_DATASET,
    sequences: tuple[str, ...] | list[str] = ("s1", "s2"),
    **kw: Any,
) -> Path:
    """A tiny EuRoC-layout dataset and a datasets.yaml naming it; returns the yaml path.

    All sequences but the last train, the last tests (both tasks, split ``default``). Point
    ``VIBENCH_DATASETS`` (or ``--datasets``) at the returned file. ``kw`` go to
    :func:`write_euroc_sequence`.
    """
    tmp_path = Path(tmp_path)
    root = tmp_path / name
    for seq in sequences:
        write_euroc_sequence(root, seq, **kw)
    train, test = list(sequences[:-1]), [sequences[-1]]
    path = tmp_path / f"{name}.yaml"
    path.write_text(
        f"datasets:\n  {name}:\n    loader: euroc\n    root: {root}\n"
        "    rates: {camera: 20, imu: 200, groundtruth: 200}\n"
        f"    sequences: {list(sequences)}\n"
        f"    splits:\n      apr: {{default: {{train: {train}, test: {test}}}}}\n"
        f"      rpr: {{default: {{train: {train}, test: {test}}}}}\n"
    )
    return path


@contextlib.contextmanager
def environment(**values: str | None) -> Iterator[None]:
    """Set (a value) or unset (``None``) environment variables for the block, then restore them."""
    old = {k: os.environ.get(k) for k in values}
    try:
        for k, v in values.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _fail(method: str, task: str, what: str) -> AssertionError:
    return AssertionError(f"vibench.testing.check_method('{method}', task='{task}'): {what}")


def read_tum_strict(path: str | Path) -> tuple[dict[str, str], np.ndarray]:
    """A TUM file's ``# key: value`` header and its ``(N, 8)`` rows, without any repair (vibench's
    reader normalises quaternions; a conformance check must see them as written)."""
    meta: dict[str, str] = {}
    rows: list[list[float]] = []
    for k, line in enumerate(Path(path).read_text().splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep:
                meta[key.strip()] = value.strip()
            continue
        parts = line.split()
        if len(parts) != 8:
            raise AssertionError(f"{path}:{k}: expected 8 columns, got {len(parts)}")
        rows.append([float(x) for x in parts])
    return meta, np.asarray(rows, dtype=np.float64).reshape(-1, 8)


def _check_tum(path: Path, method: str, task: str, sequence: str) -> dict[str, Any]:
    if not path.exists():
        raise _fail(method, task, f"predict wrote no trajectory {path}")
    meta, rows = read_tum_strict(path)
    expected = {"dataset": TINY_DATASET, "sequence": sequence, "method": method, "task": task}
    for key, value in expected.items():
        if meta.get(key) != value:
            raise _fail(
                method, task, f"{path.name}: header '# {key}:' is {meta.get(key)!r}, expected {value!r}"
            )
    if len(rows) != TINY_FRAMES:
        raise _fail(
            method, task, f"{path.name} holds {len(rows)} poses, expected {TINY_FRAMES} (one per test frame)"
        )
    if not np.isfinite(rows).all():
        bad = int(np.flatnonzero(~np.isfinite(rows).all(axis=1))[0])
        raise _fail(method, task, f"{path.name}: pose {bad} is not finite: {rows[bad].tolist()}")
    if not (np.diff(rows[:, 0]) > 0).all():
        raise _fail(method, task, f"{path.name}: timestamps do not increase")
    norms = np.linalg.norm(rows[:, 4:8], axis=1)
    if not np.allclose(norms, 1.0, atol=1e-6):
        k = int(np.argmax(np.abs(norms - 1.0)))
        raise _fail(method, task, f"{path.name}: quaternion {k} has norm {norms[k]:.6g}, not 1")
    return meta


def check_method(
    name: str, task: str | None = None, *, workdir: str | Path | None = None
) -> dict[str, dict[str, Any]]:
    """Conformance of registered method ``name`` for each of its tasks (or only ``task``).

    Per task: build the model, train one epoch (``batch_size`` 4, :data:`TINY_SETS`), check both
    checkpoints, predict the test split, check the TUM file, score it with vibench's evaluator
    (``rel``; the run's own ``results.json`` must hold ``rel`` and ``ate`` over all 80 frames).
    ``workdir`` keeps the dataset and runs there (default: a temporary folder, removed after).
    ``VIBENCH_DATASETS`` and ``VIBENCH_CACHE`` are set for the duration and restored afterwards.

    Returns ``{task: {"run_dir", "trajectory", "best_epoch", "records", "rel"}}`` (``records``:
    the run's ``results.json`` records; ``rel``: quantity -> record); raises
    ``AssertionError`` with a message naming the method, the task and the failed check.
    """
    import json

    from vibench import registry
    from vibench.api import Method
    from vibench.engine.factory import method_class, method_tasks
    from vibench.engine.predict import predict_run, score_run
    from vibench.engine.session import RunRequest
    from vibench.engine.train import train
    from vibench.evaluation.evaluate import EvalSettings, evaluate

    try:
        spec, cls = method_class(name)
    except Exception as exc:
        known = ", ".join(registry.methods().names())
        raise AssertionError(
            f"vibench.testing.check_method('{name}'): the method cannot be "
            f"loaded: {exc} (registered methods: {known})"
        ) from exc
    if not issubclass(cls, Method):  # method_class checks too; keep the contract explicit
        raise AssertionError(f"method '{name}' is not a vibench.api.Method subclass")
    tasks = method_tasks(spec)
    if task is not None:
        if task not in tasks:
            raise AssertionError(
                f"vibench.testing.check_method('{name}'): task '{task}' is not "
                f"one the method registers ({', '.join(tasks)})"
            )
        tasks = (task,)
    declared = getattr(cls, "tasks", ())  # a plugin may also declare them on the class
    for t in tasks:
        if declared and t not in declared:
            raise _fail(name, t, f"registered for task '{t}' but the class declares tasks={declared!r}")

    with contextlib.ExitStack() as stack:
        if workdir is None:
            work = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="vibench-check-")))
        else:
            work = Path(workdir)
            work.mkdir(parents=True, exist_ok=True)
        yaml_path = work / f"{TINY_DATASET}.yaml"
        if not yaml_path.exists():
            yaml_path = write_tiny_dataset(work)
        stack.enter_context(environment(VIBENCH_DATASETS=str(yaml_path), VIBENCH_CACHE=str(work / "cache")))
        out: dict[str, dict[str, Any]] = {}
        for t in tasks:
            (work / "runs").mkdir(exist_ok=True)
            runs = Path(tempfile.mkdtemp(prefix=f"{t}-", dir=work / "runs"))  # fresh per call
            req = RunRequest(
                method=name,
                dataset=TINY_DATASET,
                task=t,
                epochs=1,
                batch_size=4,
                sets=list(TINY_SETS),
                out=runs,
                quiet=True,
                evaluate=False,
            )
            try:
                result = train(req)
            except Exception as exc:
                raise _fail(name, t, f"training failed: {type(exc).__name__}: {exc}") from exc
            run = result.run_dir
            for which in ("best", "last"):
                if not (run / "checkpoints" / f"{which}.pt").exists():
                    raise _fail(name, t, f"no checkpoints/{which}.pt after training")
            try:
                written = predict_run(run, quiet=True)
            except Exception as exc:
                raise _fail(name, t, f"predict failed: {type(exc).__name__}: {exc}") from exc
            test_seq = "s2"
            pred = run / "predictions" / f"{test_seq}.tum"
            if pred not in [Path(p) for p in written]:
                raise _fail(name, t, f"predict wrote {[str(p) for p in written]}, not {pred}")
            _check_tum(pred, spec.name, t, test_seq)
            try:
                results = evaluate(
                    [pred], None, EvalSettings(metrics=("rel",), sync="interpolate", on_degenerate="nan")
                )
                records = score_run(run)
            except Exception as exc:
                raise _fail(name, t, f"scoring failed: {type(exc).__name__}: {exc}") from exc
            rel = {r.record["quantity"]: r.record for r in results}
            if not rel or any(r.get("pairs") != TINY_FRAMES for r in rel.values()):
                raise _fail(
                    name,
                    t,
                    f"rel scored {[(q, r.get('pairs')) for q, r in rel.items()]}, "
                    f"expected {TINY_FRAMES} pairs",
                )
            saved = json.loads((run / "results.json").read_text())["records"]
            metrics = {r["metric"] for r in saved}
            if not metrics >= {"rel", "ate"}:
                raise _fail(name, t, f"results.json scores {sorted(metrics)}, expected rel and ate")
            if not all(r["pairs"] == TINY_FRAMES for r in saved):
                raise _fail(name, t, f"results.json: not every record covers {TINY_FRAMES} poses")
            out[t] = {
                "run_dir": run,
                "trajectory": pred,
                "best_epoch": result.best_epoch,
                "records": records,
                "rel": rel,
            }
        return out


# ----------------------------------------------------------------------------- real installs


def _version_tuple(text: str) -> tuple[int, ...]:
    """Leading numeric release parts: ``"70.1.0rc1"`` -> (70, 1, 0)."""
    import re

    m = re.match(r"\d+(\.\d+)*", text.strip())
    return tuple(int(p) for p in m.group(0).split(".")) if m else ()


def offline_build_problem() -> str | None:
    """Why ``pip install --no-build-isolation`` of a setuptools project would fail here, or None.

    setuptools below 70.1 needs the ``wheel`` package for ``bdist_wheel``; without it an offline
    install fails with ``invalid command 'bdist_wheel'``.
    """
    try:
        version = importlib.metadata.version("setuptools")
    except importlib.metadata.PackageNotFoundError:
        return "setuptools is not installed (pip install 'setuptools>=70.1')"
    if _version_tuple(version) >= (70, 1) or importlib.util.find_spec("wheel") is not None:
        return None
    return (
        f"setuptools {version} < 70.1 without the 'wheel' package cannot build wheels offline "
        "(invalid command 'bdist_wheel'); pip install 'setuptools>=70.1'"
    )


def make_venv(path: str | Path) -> Path:
    """A virtual environment at ``path`` that sees this interpreter's packages (vibench, torch,
    pip, setuptools) through ``--system-site-packages``; returns its ``python``.

    When this interpreter is itself a virtual environment (whose packages ``--system-site-packages``
    would not see), a ``.pth`` file adds its site folders to the new one.
    """
    path = Path(path)
    subprocess.run(
        [sys.executable, "-m", "venv", "--without-pip", "--system-site-packages", str(path)],
        check=True,
        capture_output=True,
        timeout=120,
    )
    python = path / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    if sys.prefix != sys.base_prefix:
        purelib = subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True,
            capture_output=True,
            text=True,
            timeout=60,
        ).stdout.strip()
        lines = [f"import site; site.addsitedir({d!r})" for d in site.getsitepackages()]
        Path(purelib, "_vibench_parent_env.pth").write_text("\n".join(lines) + "\n")
    return python


def pip_install_offline(python: str | Path, project: str | Path) -> None:
    """``python -m pip install --no-deps --no-index --no-build-isolation`` of the project folder.

    The project is copied first, so the build leaves no ``build/`` or ``*.egg-info`` in the
    source tree. Raises ``AssertionError`` with pip's output when the install fails.
    """
    project = Path(project)
    with tempfile.TemporaryDirectory(prefix="vibench-build-") as tmp:
        copy = Path(tmp) / project.name
        shutil.copytree(
            project,
            copy,
            ignore=shutil.ignore_patterns(
                "__pycache__", "*.egg-info", "build", "dist", ".pytest_cache", "runs"
            ),
        )
        proc = subprocess.run(
            [
                str(python),
                "-m",
                "pip",
                "install",
                "--no-deps",
                "--no-index",
                "--no-build-isolation",
                "--no-cache-dir",
                "--disable-pip-version-check",
                "--quiet",
                str(copy),
            ],
            capture_output=True,
            text=True,
            timeout=600,
        )
    if proc.returncode != 0:
        raise AssertionError(
            f"pip install of {project} failed (exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
        )


__all__ = [
    "TINY_DATASET",
    "TINY_FRAMES",
    "TINY_SETS",
    "check_method",
    "environment",
    "make_venv",
    "offline_build_problem",
    "pip_install_offline",
    "read_tum_strict",
    "smooth_trajectory",
    "write_euroc_sequence",
    "write_tiny_dataset",
]
