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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vibench import geometry
from vibench.errors import InputFileError, UnknownNameError, VibenchError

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


class TrajectoryWarning(UserWarning):
    """Something in an input file was repaired (e.g. non-unit quaternions normalised)."""


@dataclass
class Trajectory:
    """Timestamped poses ``T_WB``.

    ``t`` float64 seconds ``(N,)``; ``xyz`` positions ``(N, 3)``; ``q`` unit quaternions xyzw
    ``(N, 4)``; ``t_ns`` int64 nanoseconds when the source had them exactly (written back
    without loss); ``stamped`` is False for KITTI files without a times file (``t`` is then the
    pose index).
    """

    t: np.ndarray
    xyz: np.ndarray
    q: np.ndarray
    t_ns: np.ndarray | None = None
    meta: dict[str, str] = field(default_factory=dict)
    path: str | None = None
    stamped: bool = True

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=np.float64)
        self.xyz = np.asarray(self.xyz, dtype=np.float64).reshape(-1, 3)
        self.q = np.asarray(self.q, dtype=np.float64).reshape(-1, 4)
        if self.t_ns is not None:
            self.t_ns = np.asarray(self.t_ns, dtype=np.int64)
        n = len(self.t)
        if len(self.xyz) != n or len(self.q) != n or (self.t_ns is not None and len(self.t_ns) != n):
            raise ValueError("t, xyz, q (and t_ns) must have the same length")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def name(self) -> str:
        if self.meta.get("sequence"):
            return self.meta["sequence"]
        return Path(self.path).stem if self.path else "trajectory"

    def subset(self, idx: Any) -> Trajectory:
        return Trajectory(
            self.t[idx],
            self.xyz[idx],
            self.q[idx],
            None if self.t_ns is None else self.t_ns[idx],
            dict(self.meta),
            self.path,
            self.stamped,
        )

    def with_poses(self, xyz: np.ndarray, q: np.ndarray) -> Trajectory:
        return Trajectory(self.t, xyz, q, self.t_ns, dict(self.meta), self.path, self.stamped)

    def path_length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.xyz, axis=0), axis=1)))

    def distances(self) -> np.ndarray:
        """Travelled distance from the first pose, per pose."""
        steps = np.linalg.norm(np.diff(self.xyz, axis=0), axis=1)
        return np.concatenate(([0.0], np.cumsum(steps)))


# ----------------------------------------------------------------------------- reading helpers


def _check_file(path: Path) -> None:
    if not path.exists():
        raise InputFileError(path, "no such file")
    if path.is_dir():
        raise InputFileError(path, "is a folder, expected a trajectory file")
    if path.stat().st_size == 0:
        raise InputFileError(path, "file is empty")


def _data_lines(path: Path, delimiter: str | None) -> Any:
    """Yield ``(line_number, fields)`` of the data lines (slow path, used to locate errors)."""
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            if delimiter is None:
                yield lineno, text.split()
            else:
                yield lineno, [f.strip() for f in text.split(delimiter)]


def _diagnose(path: Path, delimiter: str | None, ncols: tuple[int, ...], what: str) -> InputFileError:
    """Find the first bad line of a file the fast parser rejected, and describe it."""
    count = 0
    for lineno, fields in _data_lines(path, delimiter):
        count += 1
        if delimiter is not None and fields and fields[-1] == "":
            return InputFileError(path, "trailing delimiter at the end of the line", lineno)
        if len(fields) not in ncols:
            want = " or ".join(str(n) for n in ncols)
            hint = ""
            if delimiter is None and any("," in f for f in fields):
                hint = ("; the line is comma-separated, but this format is space-separated "
                        "(convert the commas to spaces, or name the format with --est-format/--gt-format)")
            return InputFileError(
                path, f"expected {want} columns ({what}), found {len(fields)}{hint}", lineno
            )
        for col, token in enumerate(fields, start=1):
            try:
                value = float(token)
            except ValueError:
                return InputFileError(path, f"column {col}: '{token}' is not a number", lineno)
            if not np.isfinite(value):
                return InputFileError(path, f"column {col}: {token} is not a finite number", lineno)
    if count == 0:
        return InputFileError(path, "no data lines (only comments or blank lines)")
    return InputFileError(path, f"cannot be parsed as {what}")


def _line_of_row(path: Path, delimiter: str | None, row: int) -> int | None:
    for i, (lineno, _) in enumerate(_data_lines(path, delimiter)):
        if i == row:
            return lineno
    return None


def _read_matrix(path: Path, delimiter: str | None, ncols: tuple[int, ...], what: str) -> np.ndarray:
    """Parse a numeric text matrix fast (pandas' C parser); diagnose precisely on failure."""
    import pandas as pd

    _check_file(path)
    try:
        frame = pd.read_csv(
            path,
            sep=r"\s+" if delimiter is None else delimiter,
            comment="#",
            header=None,
            dtype=np.float64,
            engine="c",
            skip_blank_lines=True,
            skipinitialspace=delimiter is not None,
        )
    except Exception:
        raise _diagnose(path, delimiter, ncols, what) from None
    mat = frame.to_numpy(dtype=np.float64, copy=False)
    if mat.ndim != 2 or mat.shape[0] == 0 or mat.shape[1] not in ncols or not np.isfinite(mat).all():
        raise _diagnose(path, delimiter, ncols, what)
    return mat


def _check_rotations(path: Path, rot: np.ndarray, delimiter: str | None) -> None:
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
            _line_of_row(path, delimiter, row),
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


def _header_meta(path: Path) -> dict[str, str]:
    """``# key: value`` lines at the top of a file."""
    meta: dict[str, str] = {}
    pattern = re.compile(r"^#\s*([A-Za-z_][\w.-]*)\s*:\s*(.*?)\s*$")
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            stripped = line.strip()
            if not stripped:
                continue
            if not stripped.startswith("#"):
                break
            m = pattern.match(stripped)
            if m:
                meta[m.group(1).lower()] = m.group(2)
    return meta


def _finish(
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
        raise InputFileError(path, "quaternion has zero norm", _line_of_row(path, delimiter, bad[0]))
    dev = np.abs(norms - 1.0)
    if dev.max(initial=0.0) > _QUAT_WARN_TOL:
        row = int(np.argmax(dev))
        warnings.warn(
            f"{path}: {int(np.sum(dev > _QUAT_WARN_TOL))} non-unit quaternion(s) normalised "
            f"(largest norm deviation {dev[row]:.3g} at line {_line_of_row(path, delimiter, row)})",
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
                hint = ("; timestamps must not repeat with --duplicates error (the default, keep, "
                        "keeps every pose as evo does; first keeps the first of each)")
            else:
                hint = "; timestamps must not decrease"
            raise InputFileError(
                path,
                f"{kind} timestamp {t[i]:.9f} (previous {t[i - 1]:.9f} at line "
                f"{_line_of_row(path, delimiter, i - 1)}){hint}",
                _line_of_row(path, delimiter, i),
            )
        repeated = int(np.sum(steps == 0))
        if repeated and duplicates == "first":
            warnings.warn(
                f"{path}: dropped {repeated} pose(s) with a duplicate timestamp "
                "(kept the first of each)",
                TrajectoryWarning,
                stacklevel=3,
            )
            traj = traj.subset(np.concatenate(([0], np.flatnonzero(steps != 0) + 1)))
        elif repeated:
            warnings.warn(
                f"{path}: {repeated} pose(s) repeat the previous pose's timestamp; kept every pose, "
                "as evo does (--duplicates first keeps the first of each, --duplicates error refuses)",
                TrajectoryWarning,
                stacklevel=3,
            )
    return traj


# ----------------------------------------------------------------------------- readers


_NS_TEXT = re.compile(r"^\d+\.\d{7,9}$")


def _first_data_token(path: Path) -> str | None:
    for _, fields in _data_lines(path, None):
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
    head = raw[starts[0]: starts[0] + 40].tobytes().split(maxsplit=1)[0]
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
    mat = _read_matrix(path, None, (8,), "TUM: t tx ty tz qx qy qz qw")
    t_ns = None
    token = _first_data_token(path)
    if token is not None and _NS_TEXT.match(token):
        t_ns = _exact_ns_fixed_width(path, len(mat))
        if t_ns is None:  # irregular layout: parse the column as text
            import pandas as pd

            col = pd.read_csv(path, sep=r"\s+", comment="#", header=None, usecols=[0], dtype=str)
            t_ns = _exact_ns(col[0].to_numpy())
    meta = _header_meta(path)
    traj = _finish(
        path, mat[:, 0], mat[:, 1:4], mat[:, 4:8], None,
        t_ns=t_ns, meta=meta, duplicates=duplicates,
    )
    _warn_if_w_first(path, traj.q, meta)
    return traj


def read_euroc(path: str | Path, duplicates: str = "keep") -> Trajectory:
    """Read an EuRoC ASL ground-truth csv (17 or 8 columns; ns timestamps; w-first quaternions)."""
    import pandas as pd

    path = Path(path)
    what = "EuRoC csv: t[ns], p_x, p_y, p_z, q_w, q_x, q_y, q_z[, ...]"
    mat = _read_matrix(path, ",", (17, 8), what)
    stamps = pd.read_csv(
        path, sep=",", comment="#", header=None, usecols=[0], dtype=str, skipinitialspace=True
    )[0].to_numpy().astype(str)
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
                _line_of_row(path, ",", row),
            )
        t_ns = np.round(mat[:, 0]).astype(np.int64)
    t = t_ns / 1e9
    q = mat[:, [5, 6, 7, 4]]  # w,x,y,z -> x,y,z,w
    return _finish(path, t, mat[:, 1:4], q, ",", t_ns=t_ns, meta=_header_meta(path), duplicates=duplicates)


def find_times_file(path: Path) -> Path | None:
    for candidate in (path.with_name(f"{path.stem}_times.txt"), path.with_name("times.txt")):
        if candidate.exists() and candidate != path:
            return candidate
    return None


def read_kitti(
    path: str | Path, times: str | Path | None = None, duplicates: str = "keep"
) -> Trajectory:
    """Read KITTI poses (3x4 row-major per line), with timestamps from a times file if any."""
    path = Path(path)
    mat = _read_matrix(path, None, (12,), "KITTI: 3x4 pose matrix, row-major")
    rot = mat[:, [0, 1, 2, 4, 5, 6, 8, 9, 10]].reshape(-1, 3, 3)
    _check_rotations(path, rot, None)
    xyz = mat[:, [3, 7, 11]]
    q = geometry.from_matrix(rot)
    times_path = Path(times) if times is not None else find_times_file(path)
    meta = _header_meta(path)
    if times_path is None:
        t = np.arange(len(mat), dtype=np.float64)
        return _finish(path, t, xyz, q, None, meta=meta, stamped=False)
    tmat = _read_matrix(times_path, None, (1,), "KITTI times: one timestamp per line")
    if len(tmat) != len(mat):
        raise InputFileError(
            times_path, f"has {len(tmat)} timestamps but {path} has {len(mat)} poses"
        )
    meta["times"] = str(times_path)
    return _finish(path, tmat[:, 0], xyz, q, None, meta=meta, duplicates=duplicates)


def read_penncosyvio(path: str | Path, duplicates: str = "keep") -> Trajectory:
    """Read PennCOSYVIO ground truth ``pose.txt`` (t + 3x4 row-major, seconds from start)."""
    path = Path(path)
    mat = _read_matrix(path, None, (13,), "PennCOSYVIO: t r11 r12 r13 tx r21 ... r33 tz")
    rot = mat[:, [1, 2, 3, 5, 6, 7, 9, 10, 11]].reshape(-1, 3, 3)
    _check_rotations(path, rot, None)
    xyz = mat[:, [4, 8, 12]]
    return _finish(
        path, mat[:, 0], xyz, geometry.from_matrix(rot), None,
        meta=_header_meta(path), duplicates=duplicates,
    )


def detect_format(path: str | Path) -> str:
    """Guess a trajectory file's format from its suffix and first data line."""
    path = Path(path)
    _check_file(path)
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
        "PennCOSYVIO 13, EuRoC csv is comma-separated); name it with --est-format/--gt-format",
        _line_of_row(path, None, 0),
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
    raise UnknownNameError("trajectory format", fmt, (*FORMATS, "auto"))


# ----------------------------------------------------------------------------- writing


def format_tum(traj: Trajectory, meta: dict[str, Any] | None = None) -> str:
    """TUM text with ``# key: value`` header lines; timestamps exact from ns when known."""
    header = dict(traj.meta)
    header.update({k: str(v) for k, v in (meta or {}).items()})
    lines = [f"# {k}: {v}" for k, v in header.items() if k and "\n" not in str(v)]
    lines.append("# timestamp tx ty tz qx qy qz qw")
    if traj.t_ns is not None:
        ns = traj.t_ns
        stamps = [f"{s // 1_000_000_000}.{s % 1_000_000_000:09d}" for s in ns.tolist()]
    else:
        stamps = [f"{s:.9f}" for s in traj.t.tolist()]
    body = np.column_stack((traj.xyz, traj.q))
    # repr() is the shortest text that reads back to the same float: no precision is lost.
    rows = [" ".join([st, *map(repr, row)]) for st, row in zip(stamps, body.tolist())]
    return "\n".join(lines + rows) + "\n"


def write_tum(path: str | Path, traj: Trajectory, meta: dict[str, Any] | None = None) -> None:
    """Write a TUM file atomically (temporary file + rename)."""
    from vibench.io_utils import write_text_atomic

    write_text_atomic(path, format_tum(traj, meta))


# ----------------------------------------------------------------------------- association


SYNC_MODES = ("nearest", "interpolate")


@dataclass
class Association:
    """Two trajectories of equal length whose poses correspond one to one."""

    ref: Trajectory
    est: Trajectory
    sync: str  # "nearest" | "interpolate" | "index"
    max_diff: float
    t_offset: float

    @property
    def pairs(self) -> int:
        return len(self.est)


def _nearest(s1: np.ndarray, s2: np.ndarray, max_diff: float) -> tuple[np.ndarray, np.ndarray]:
    """evo's ``matching_time_indices`` (nearest stamp in sorted ``s2`` within ``max_diff``), vectorised."""
    if len(s1) == 0 or len(s2) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    in_range = (s1 >= s2[0] - max_diff) & (s1 <= s2[-1] + max_diff)
    idx = np.searchsorted(s2, s1, side="right")
    idx = np.minimum(idx, len(s2) - 1)
    diff_ub = s2[idx] - s1
    prev = np.maximum(idx - 1, 0)
    diff_lb = np.where(idx > 0, s1 - s2[prev], np.inf)
    take_ub = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    take_lb = ~take_ub & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    ok = in_range & (take_ub | take_lb)
    i1 = np.flatnonzero(ok)
    i2 = np.where(take_ub, idx, prev)[ok]
    return i1, i2


def _one_to_one(
    i_short: np.ndarray, i_long: np.ndarray, dt: np.ndarray, stamps_short: np.ndarray
) -> np.ndarray:
    """Mask keeping, for every long-side index used more than once, only its closest pair.

    Poses of the short side that share one timestamp (duplicates kept, as evo keeps them) are one
    instant: they all keep the partner of that instant, as in evo.
    """
    keep = np.ones(len(i_short), dtype=bool)
    if len(i_long) < 2:
        return keep
    order = np.lexsort((dt, i_long))  # by long index, then by time difference
    sorted_long = i_long[order]
    first = np.concatenate(([True], sorted_long[1:] != sorted_long[:-1]))
    best = order[np.flatnonzero(first)[np.cumsum(first) - 1]]  # closest pair of each group
    keep[order] = stamps_short[i_short[order]] == stamps_short[i_short[best]]
    return keep


def _time_ranges_message(ref: Trajectory, est: Trajectory, max_diff: float, t_offset: float) -> str:
    r0, r1 = ref.t[0], ref.t[-1]
    e0, e1 = est.t[0] + t_offset, est.t[-1] + t_offset
    msg = (
        f"no matching timestamps between estimate {est.path or 'estimate'} "
        f"[{e0:.6f}, {e1:.6f}] s and reference {ref.path or 'reference'} [{r0:.6f}, {r1:.6f}] s "
        f"(max diff {max_diff} s, t_offset {t_offset} s)"
    )
    ratio = max(abs(r0), abs(e0), 1e-300) / max(min(abs(r0), abs(e0)), 1e-300)
    if 1e7 < ratio < 1e11:
        msg += "; the ranges differ by ~1e9: one file is in nanoseconds, the other in seconds"
    elif min(r0, e0) < 1e6 <= max(r0, e0):
        msg += "; one file counts seconds from its start, the other uses absolute time"
    return msg


def associate(
    ref: Trajectory,
    est: Trajectory,
    *,
    max_diff: float = 0.01,
    t_offset: float = 0.0,
    sync: str = "nearest",
) -> Association:
    """Pair estimate poses with reference poses.

    ``nearest`` follows evo's ``associate_trajectories``: starting from the trajectory with fewer
    poses, each pose takes the nearest-in-time pose of the other within ``max_diff`` (after adding
    ``t_offset`` to the estimate's stamps). Unlike evo, pairs are one to one: if two poses would
    take the same partner, only the closer pair is kept (evo would use that partner twice) --
    except poses that share one timestamp (duplicates), which all keep that stamp's partner, as
    in evo, so a file with duplicate stamps scores exactly as evo scores it.

    ``interpolate`` keeps the estimate poses that have a reference pose within ``max_diff`` and
    interpolates the reference at their stamps (linear position, slerp rotation; evo's
    ``--sync_method interpolation`` when the reference is the denser trajectory).

    Trajectories without timestamps (KITTI without a times file) are paired by index.
    """
    if sync not in SYNC_MODES:
        raise UnknownNameError("sync mode", sync, SYNC_MODES)
    if len(ref) == 0 or len(est) == 0:
        raise VibenchError("cannot associate an empty trajectory")
    if not (ref.stamped and est.stamped):
        if len(ref) != len(est):
            unstamped = est if not est.stamped else ref
            raise InputFileError(
                unstamped.path or "trajectory",
                f"has no timestamps (no times file) and {len(unstamped)} poses, while the other "
                f"trajectory has {len(ref) if unstamped is est else len(est)}: pairing by index "
                "needs equal lengths (give a times file with --est-times/--gt-times)",
            )
        return Association(ref, est, "index", max_diff, t_offset)

    est_t = est.t + t_offset
    if len(ref) > len(est):
        i_est, i_ref = _nearest(est_t, ref.t, max_diff)
        dt = np.abs(ref.t[i_ref] - est_t[i_est])
        keep = _one_to_one(i_est, i_ref, dt, est_t)
    else:
        i_ref, i_est = _nearest(ref.t, est_t, max_diff)
        dt = np.abs(ref.t[i_ref] - est_t[i_est])
        keep = _one_to_one(i_ref, i_est, dt, ref.t)
    i_ref, i_est = i_ref[keep], i_est[keep]
    if len(i_est) == 0:
        raise VibenchError(_time_ranges_message(ref, est, max_diff, t_offset))
    order = np.argsort(i_est, kind="stable")
    i_ref, i_est = i_ref[order], i_est[order]
    est_m = est.subset(i_est)
    if sync == "nearest":
        return Association(ref.subset(i_ref), est_m, sync, max_diff, t_offset)
    return Association(interpolate(ref, est_m.t + t_offset), est_m, sync, max_diff, t_offset)


def interpolate(traj: Trajectory, stamps: np.ndarray) -> Trajectory:
    """Poses of ``traj`` at ``stamps``: linear position, slerp rotation, clamped at the ends."""
    if len(traj) < 2:
        raise VibenchError(f"{traj.path or 'trajectory'}: cannot interpolate fewer than two poses")
    stamps = np.asarray(stamps, dtype=np.float64)
    idx = np.clip(np.searchsorted(traj.t, stamps, side="left"), 1, len(traj) - 1)
    t0, t1 = traj.t[idx - 1], traj.t[idx]
    span = t1 - t0
    frac = np.where(span > 0, (stamps - t0) / np.where(span > 0, span, 1.0), 0.0)
    frac = np.clip(frac, 0.0, 1.0)
    xyz = traj.xyz[idx - 1] + frac[:, None] * (traj.xyz[idx] - traj.xyz[idx - 1])
    q = geometry.slerp(traj.q[idx - 1], traj.q[idx], frac)
    return Trajectory(stamps, xyz, q, None, dict(traj.meta), traj.path, True)
