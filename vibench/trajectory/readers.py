"""The :class:`Trajectory` type, its file formats, and association of two trajectories.

Formats (``read_trajectory(path, fmt="auto")``):

``tum``          ``t tx ty tz qx qy qz qw`` per line, whitespace-separated, exactly 8 columns, seconds.
                 ``#`` starts a comment; ``# key: value`` lines before the first pose are kept as
                 metadata (vibench writes ``dataset``, ``sequence``, ``method``, ``task``, ``kind``).
``euroc``        EuRoC ASL csv (``state_groundtruth_estimate0/data.csv``): 17 comma-separated
                 columns ``t[ns], p(3), q(w,x,y,z), v(3), b_w(3), b_a(3)``, or the 8-column variant
                 ``t[ns], p(3), q(w,x,y,z)`` (ORB-SLAM3). Timestamps are parsed as int64 ns exactly.
``kitti``        12 values per line, the first three rows of ``T_WB`` row-major. Timestamps come
                 from a times file (``<stem>_times.txt`` or ``times.txt`` beside it, or ``times=``);
                 without one, poses are matched by index.
``penncosyvio``  13 values per line: ``t r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz``
                 (PennCOSYVIO ``pose.txt``; seconds from the start of the sequence).

Every reader validates: missing or empty file, wrong column count, non-numeric fields, NaN/inf,
zero-norm quaternions, rotation blocks that are not rotations (KITTI, PennCOSYVIO), decreasing
timestamps -- each a one-line :class:`~vibench.errors.InputFileError` naming the file and line.
Non-unit quaternions are normalised, with a warning when any deviates from unit norm by more than
``1e-3``. A TUM file whose quaternions look w-first gets a warning. Files that look like another
format (seconds in a EuRoC csv, commas in a TUM file) get a hint saying so.

Duplicate timestamps (``duplicates=``): ``keep`` (default) keeps every pose, as evo does, with one
warning naming the file and the count; the association then pairs every pose of a repeated stamp
with that stamp's partner, as evo's does, so the numbers equal evo's. ``first`` keeps the first
pose of each stamp; ``error`` refuses the file.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from vibench import geometry
from vibench.errors import InputFileError, UnknownNameError
from vibench.trajectory.bag import is_bag_spec, read_bag
from vibench.trajectory.core import Trajectory, TrajectoryWarning
from vibench.trajectory.text import (
    check_file,
    data_lines,
    header_meta,
    line_of_row,
    read_matrix,
)

FORMATS = ("tum", "euroc", "kitti", "penncosyvio")
_QUAT_WARN_TOL = 1e-3
#: A 3x3 block is a rotation when ``max |R^T R - I| <= tol`` and ``det R > 0`` (text files with
#: six decimals are orthonormal to ~1e-6; KITTI's own files to 1e-6).
_ROTATION_TOL = 1e-2
#: TUM quaternions look w-first when ``|qx| > _W_FIRST_MIN`` in this share of the poses: read as
#: xyzw every pose is then turned ~180 degrees about x, read w-first every pose is within ~50
#: degrees of the identity (an estimate that starts at the identity, an attitude near level).
#: ``|qx|`` merely being the largest is common in honest files (EuRoC's body frame, TUM fr1).
_W_FIRST_SHARE = 0.99
_W_FIRST_MIN = 0.9


def check_rotations(path: Path, rot: np.ndarray, delimiter: str | None) -> None:
    """Refuse 3x3 blocks that are not rotations (zeros, ``2 I``, reflections), naming the line."""
    gram = np.einsum("nji,njk->nik", rot, rot) - np.eye(3)
    err = np.abs(gram).max(axis=(1, 2))
    det = np.linalg.det(rot)
    bad = np.flatnonzero((err > _ROTATION_TOL) | (det <= 0) | ~np.isfinite(err))
    if bad.size:
        row = int(bad[0])
        raise InputFileError(
            path,
            f"rotation block is not a rotation (max |R^T R - I| = {err[row]:.3g}, det {det[row]:.3g}; "
            f"{bad.size} such pose(s)); expected an orthonormal 3x3 block with det +1",
            line_of_row(path, delimiter, row),
        )


def _warn_if_w_first(path: Path, q: np.ndarray, meta: dict[str, str]) -> None:
    """Warn when the ``qx`` column of a TUM file behaves like the scalar ``w``."""
    if len(q) < 3 or "kind" in meta:  # vibench's own predictions are xyzw by construction
        return
    share = float(np.mean(np.abs(q[:, 0]) > _W_FIRST_MIN))  # q is normalised
    if share >= _W_FIRST_SHARE:
        warnings.warn(
            f"{path}: the quaternions look w-first (|qx| > {_W_FIRST_MIN} in {100 * share:.0f}% "
            "of the poses, as a scalar would be); TUM is 't tx ty tz qx qy qz qw' (scalar last): "
            "if the file is 't tx ty tz qw qx qy qz', move the qw column to the end",
            TrajectoryWarning,
            stacklevel=4,
        )


def finish(
    path: Path,
    t: np.ndarray,
    xyz: np.ndarray,
    q: np.ndarray,
    delimiter: str | None,
    *,
    t_ns: np.ndarray | None = None,
    meta: dict[str, str] | None = None,
    stamped: bool = True,
    duplicates: str = "keep",
) -> Trajectory:
    """Validate quaternions and timestamps, normalise, and build the Trajectory."""
    norms = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(norms < 1e-12)
    if bad.size:
        raise InputFileError(path, "quaternion has zero norm", line_of_row(path, delimiter, bad[0]))
    dev = np.abs(norms - 1.0)
    if dev.max(initial=0.0) > _QUAT_WARN_TOL:
        row = int(np.argmax(dev))
        warnings.warn(
            f"{path}: {int(np.sum(dev > _QUAT_WARN_TOL))} non-unit quaternion(s) normalised "
            f"(largest norm deviation {dev[row]:.3g} at line {line_of_row(path, delimiter, row)})",
            TrajectoryWarning,
            stacklevel=3,
        )
    q = q / norms[:, None]
    traj = Trajectory(t, xyz, q, t_ns, meta or {}, str(path), stamped)
    if stamped and len(t) > 1:
        steps = np.diff(t_ns) if t_ns is not None else np.diff(t)
        bad = np.flatnonzero(steps <= 0 if duplicates == "error" else steps < 0)
        if bad.size:
            i = int(bad[0]) + 1
            kind = "duplicate" if steps[bad[0]] == 0 else "decreasing"
            if kind == "duplicate":
                hint = (
                    "; timestamps must not repeat with `duplicates=error` (the default, keep, "
                    "keeps every pose as evo does; first keeps the first of each)"
                )
            else:
                hint = "; timestamps must not decrease"
            raise InputFileError(
                path,
                f"{kind} timestamp {t[i]:.9f} (previous {t[i - 1]:.9f} at line "
                f"{line_of_row(path, delimiter, i - 1)}){hint}",
                line_of_row(path, delimiter, i),
            )
        repeated = int(np.sum(steps == 0))
        if repeated and duplicates == "first":
            warnings.warn(
                f"{path}: dropped {repeated} pose(s) with a duplicate timestamp (kept the first of each)",
                TrajectoryWarning,
                stacklevel=3,
            )
            traj = traj.subset(np.concatenate(([0], np.flatnonzero(steps != 0) + 1)))
        elif repeated:
            warnings.warn(
                f"{path}: {repeated} pose(s) repeat the previous pose's timestamp; kept every pose, "
                "as evo does (`duplicates=first` keeps the first of each, `duplicates=error` refuses)",
                TrajectoryWarning,
                stacklevel=3,
            )
    return traj


_NS_TEXT = re.compile(r"^\d+\.\d{7,9}$")


def _first_data_token(path: Path) -> str | None:
    for _, fields in data_lines(path, None):
        return fields[0] if fields else None
    return None


def _exact_ns(tokens: np.ndarray) -> np.ndarray | None:
    """int64 ns from decimal second strings like ``1403636580.838555050``; None if not all fit."""
    s = tokens.astype(str)
    parts = np.char.partition(s, ".")
    ints, fracs = parts[:, 0], parts[:, 2]
    if not (np.char.isdigit(ints).all() and np.char.isdigit(fracs).all()):
        return None
    if np.char.str_len(fracs).max() > 9:
        return None
    frac_ns = np.char.ljust(fracs, 9, "0").astype(np.int64)
    return ints.astype(np.int64) * 1_000_000_000 + frac_ns


def _exact_ns_fixed_width(path: Path, rows: int) -> np.ndarray | None:
    """int64 ns of the first column when every data line starts with ``<int>.<frac>`` of one
    fixed width (what vibench and most tools write), decoded from the raw bytes in one vectorised
    pass; None when the layout is irregular (the caller then parses text)."""
    raw = np.fromfile(path, dtype=np.uint8)
    if raw.size == 0:
        return None
    nl = np.flatnonzero(raw == 10)
    starts = np.concatenate(([0], nl + 1))
    starts = starts[starts < raw.size]
    first = raw[starts]
    starts = starts[(first != ord("#")) & (first != 10) & (first != 13)]
    if len(starts) != rows:
        return None  # blank-with-spaces lines, comments after data, ...: let pandas decide
    head = raw[starts[0] : starts[0] + 40].tobytes().split(maxsplit=1)[0]
    width, dot = len(head), head.find(b".")
    if dot <= 0 or dot > 10 or width - dot - 1 > 9:  # more than 10 integer digits: int64 overflow
        return None
    if (starts[-1] + width + 1 > raw.size) or (len(starts) > 1 and np.any(np.diff(starts) <= width)):
        return None
    cols = raw[starts[:, None] + np.arange(width + 1)]  # the token and the separator after it
    if not (np.all(cols[:, dot] == ord(".")) and np.all((cols[:, width] == 32) | (cols[:, width] == 9))):
        return None
    digits = np.delete(cols[:, :width], dot, axis=1) - np.uint8(48)  # uint8: 0..9, else wrapped
    if digits.max() > 9:
        return None
    frac_len = width - dot - 1
    # column by column: int64 work arrays of one column each, not a (rows x width) int64 matrix
    ns = np.zeros(len(digits), dtype=np.int64)
    for k in range(digits.shape[1]):
        ns *= 10
        ns += digits[:, k]
    return ns * 10 ** (9 - frac_len)


def read_tum(path: str | Path, duplicates: str = "keep") -> Trajectory:
    """Read a TUM trajectory file (strict 8 columns)."""
    path = Path(path)
    mat = read_matrix(path, None, (8,), "TUM: t tx ty tz qx qy qz qw")
    t_ns = None
    token = _first_data_token(path)
    if token is not None and _NS_TEXT.match(token):
        t_ns = _exact_ns_fixed_width(path, len(mat))
        if t_ns is None:  # irregular layout: parse the column as text
            import pandas as pd

            col = pd.read_csv(path, sep=r"\s+", comment="#", header=None, usecols=[0], dtype=str)
            t_ns = _exact_ns(col[0].to_numpy())
    meta = header_meta(path)
    traj = finish(
        path,
        mat[:, 0],
        mat[:, 1:4],
        mat[:, 4:8],
        None,
        t_ns=t_ns,
        meta=meta,
        duplicates=duplicates,
    )
    _warn_if_w_first(path, traj.q, meta)
    return traj


def read_euroc(path: str | Path, duplicates: str = "keep") -> Trajectory:
    """Read an EuRoC ASL ground-truth csv (17 or 8 columns; ns timestamps; w-first quaternions)."""
    import pandas as pd

    path = Path(path)
    what = "EuRoC csv: t[ns], p_x, p_y, p_z, q_w, q_x, q_y, q_z[, ...]"
    mat = read_matrix(path, ",", (17, 8), what)
    stamps = (
        pd.read_csv(path, sep=",", comment="#", header=None, usecols=[0], dtype=str, skipinitialspace=True)[0]
        .to_numpy()
        .astype(str)
    )
    stamps = np.char.strip(stamps)
    if np.char.isdigit(stamps).all():
        t_ns = stamps.astype(np.int64)
    else:  # ns written as floats (e.g. "1.403636580838555e+18"): exact only to float precision
        fractional = np.flatnonzero(mat[:, 0] != np.round(mat[:, 0]))
        if fractional.size:
            row = int(fractional[0])
            raise InputFileError(
                path,
                f"timestamp {stamps[row]} has a fractional part: EuRoC csv timestamps are integer "
                "nanoseconds, these look like seconds (multiply them by 1e9); a TUM file "
                "('t tx ty tz qx qy qz qw', seconds) must be space-separated, not comma-separated",
                line_of_row(path, ",", row),
            )
        t_ns = np.round(mat[:, 0]).astype(np.int64)
    t = t_ns / 1e9
    q = mat[:, [5, 6, 7, 4]]  # w,x,y,z -> x,y,z,w
    return finish(path, t, mat[:, 1:4], q, ",", t_ns=t_ns, meta=header_meta(path), duplicates=duplicates)


def find_times_file(path: Path) -> Path | None:
    for candidate in (path.with_name(f"{path.stem}_times.txt"), path.with_name("times.txt")):
        if candidate.exists() and candidate != path:
            return candidate
    return None


def read_kitti(path: str | Path, times: str | Path | None = None, duplicates: str = "keep") -> Trajectory:
    """Read KITTI poses (3x4 row-major per line), with timestamps from a times file if any."""
    path = Path(path)
    mat = read_matrix(path, None, (12,), "KITTI: 3x4 pose matrix, row-major")
    rot = mat[:, [0, 1, 2, 4, 5, 6, 8, 9, 10]].reshape(-1, 3, 3)
    check_rotations(path, rot, None)
    xyz = mat[:, [3, 7, 11]]
    q = geometry.from_matrix(rot)
    times_path = Path(times) if times is not None else find_times_file(path)
    meta = header_meta(path)
    if times_path is None:
        t = np.arange(len(mat), dtype=np.float64)
        return finish(path, t, xyz, q, None, meta=meta, stamped=False)
    tmat = read_matrix(times_path, None, (1,), "KITTI times: one timestamp per line")
    if len(tmat) != len(mat):
        raise InputFileError(times_path, f"has {len(tmat)} timestamps but {path} has {len(mat)} poses")
    meta["times"] = str(times_path)
    return finish(path, tmat[:, 0], xyz, q, None, meta=meta, duplicates=duplicates)


def read_penncosyvio(path: str | Path, duplicates: str = "keep") -> Trajectory:
    """Read PennCOSYVIO ground truth ``pose.txt`` (t + 3x4 row-major, seconds from start)."""
    path = Path(path)
    mat = read_matrix(path, None, (13,), "PennCOSYVIO: t r11 r12 r13 tx r21 ... r33 tz")
    rot = mat[:, [1, 2, 3, 5, 6, 7, 9, 10, 11]].reshape(-1, 3, 3)
    check_rotations(path, rot, None)
    xyz = mat[:, [4, 8, 12]]
    return finish(
        path,
        mat[:, 0],
        xyz,
        geometry.from_matrix(rot),
        None,
        meta=header_meta(path),
        duplicates=duplicates,
    )


def detect_format(path: str | Path) -> str:
    """Guess a trajectory file's format from its suffix and first data line."""
    path = Path(path)
    check_file(path)
    first: list[str] | None = None
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            text = line.split("#", 1)[0].strip()
            if text:
                first = [f for f in re.split(r"[\s,]+", text) if f]
                comma = "," in text
                break
    if first is None:
        raise InputFileError(path, "no data lines (only comments or blank lines)")
    if comma or path.suffix.lower() == ".csv":
        return "euroc"
    by_cols = {8: "tum", 12: "kitti", 13: "penncosyvio"}
    if len(first) in by_cols:
        return by_cols[len(first)]
    raise InputFileError(
        path,
        f"cannot detect the format from {len(first)} columns (TUM has 8, KITTI 12, "
        "PennCOSYVIO 13, EuRoC csv is comma-separated); name it with `est_format`/`gt_format`",
        line_of_row(path, None, 0),
    )


DUPLICATE_POLICIES = ("keep", "first", "error")


def read_trajectory(
    path: str | Path,
    fmt: str = "auto",
    times: str | Path | None = None,
    duplicates: str = "keep",
) -> Trajectory:
    """Read a trajectory file in any supported format (``fmt="auto"`` detects it).

    Duplicate timestamps: ``duplicates="keep"`` keeps every pose (evo's behaviour), ``"first"``
    drops poses whose timestamp repeats the previous one, both with a warning; ``"error"``
    refuses the file.
    """
    if duplicates not in DUPLICATE_POLICIES:
        raise UnknownNameError("duplicates policy", duplicates, DUPLICATE_POLICIES)
    if fmt in ("auto", "bag") and is_bag_spec(path):
        poses = read_bag(path)
        return finish(
            poses.where,
            poses.t_ns / 1e9,
            poses.xyz,
            poses.q,
            None,
            t_ns=poses.t_ns,
            meta=poses.meta,
            duplicates=duplicates,
        )
    if fmt == "bag":
        raise InputFileError(Path(path), "is not BAG:/TOPIC (a ROS bag file or folder, then its topic)")
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt == "tum":
        return read_tum(path, duplicates)
    if fmt == "euroc":
        return read_euroc(path, duplicates)
    if fmt == "kitti":
        return read_kitti(path, times, duplicates)
    if fmt == "penncosyvio":
        return read_penncosyvio(path, duplicates)
    raise UnknownNameError("trajectory format", fmt, (*FORMATS, "bag", "auto"))
