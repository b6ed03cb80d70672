"""Decoded, resized camera images, cached once per sequence as a uint8 memory-mapped array.

A cache file is a ``.npy`` array of shape ``(N, H, W, C)``, dtype uint8 (``C`` = 1 for ``gray``,
3 for ``rgb``, channels in RGB order), opened with ``np.load(mmap_mode="r")`` (a read-only
``numpy.memmap``), one row per image of the camera stream in ``data.csv`` order.

Key. The file name holds the sequence key (``<dataset>/<sequence>``), the size, the colour, a hash
of the image folder(s), and a fingerprint of the source: the image file list with each file's size
and modification time (ns). A changed, added or removed image changes the fingerprint, so the next
run rebuilds; the superseded cache of the same folder, size and colour is then deleted.

Location. ``cache_dir`` argument, else the ``VIBENCH_CACHE`` environment variable, else
``~/.cache/vibench/images``.

Atomicity. A build writes a temporary file in the cache folder and renames it into place
(``os.replace``) only when every image is decoded and flushed: an interrupted or failed build never
leaves a file under the final name (a killed process may leave a ``.*.tmp`` file, never read).
The file's space is reserved before the images are copied in, so a full disk is one error naming the
cache file, not a SIGBUS in the memory map.

Decoding: ``cv2.imread`` (grayscale or colour, converted BGR -> RGB), resized to the requested
``(width, height)`` with ``cv2.INTER_AREA`` (aspect ratio not preserved; no resize when the size
already matches). Decoding runs in a thread pool (OpenCV releases the GIL).

This module uses numpy and OpenCV only (no torch).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import uuid
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Protocol

import numpy as np

from vibench.errors import InputFileError, UnknownNameError, VibenchError
from vibench.files.atomic import raise_if_refused

#: Bumped when the cache layout or the decoding changes; part of every key.
CACHE_FORMAT = 1
DEFAULT_CACHE_DIR = Path("~/.cache/vibench/images")
CACHE_ENV = "VIBENCH_CACHE"
COLORS = ("gray", "rgb")

Size = tuple[int, int]  # (width, height), as cv2 and CameraStream.resolution
Progress = Callable[[int, int], None]  # (images done, images total)


# ----------------------------------------------------------------------------- small helpers


def as_size(size: int | tuple[int, int]) -> Size:
    """``(width, height)`` from an int (square) or a pair; both positive."""
    width, height = (size, size) if isinstance(size, int) else (int(size[0]), int(size[1]))
    if width <= 0 or height <= 0:
        raise VibenchError(f"image size must be positive, got {width}x{height}")
    return width, height


def check_color(color: str) -> str:
    if color not in COLORS:
        raise UnknownNameError("image colour", color, COLORS)
    return color


def channels(color: str) -> int:
    return 1 if check_color(color) == "gray" else 3


def resolve_cache_dir(cache_dir: str | Path | None = None) -> Path:
    """The cache folder: the argument, else ``$VIBENCH_CACHE``, else ``~/.cache/vibench/images``."""
    chosen = cache_dir if cache_dir is not None else os.environ.get(CACHE_ENV) or DEFAULT_CACHE_DIR
    return Path(chosen).expanduser()


def camera_listing(paths: list[Path]) -> Path | None:
    """The ``data.csv`` that lists ``paths`` in the EuRoC layout (``cam0/data/x.png``), if any."""
    if not paths:
        return None
    csv = Path(paths[0]).parent.parent / "data.csv"
    return csv if csv.exists() else None


def _missing(path: Path, listed_in: Path | None) -> InputFileError:
    where = str(listed_in) if listed_in is not None else "the camera stream"
    return InputFileError(path, f"image listed in {where} is missing")


def source_fingerprint(paths: Iterable[Path], listed_in: Path | None = None) -> str:
    """Hash of the image file list with each file's size and mtime; a missing file is an error."""
    digest = hashlib.sha256()
    for path in paths:
        try:
            st = os.stat(path)
        except FileNotFoundError:
            raise _missing(Path(path), listed_in) from None
        digest.update(f"{path}\t{st.st_size}\t{st.st_mtime_ns}\n".encode())
    return digest.hexdigest()


# ----------------------------------------------------------------------------- decoding


def decode_image(
    path: Path, size: int | tuple[int, int], color: str = "gray", listed_in: Path | None = None
) -> np.ndarray:
    """One image as uint8 ``(H, W, C)``: ``cv2.imread`` (gray, or colour in RGB order), INTER_AREA."""
    import cv2

    width, height = as_size(size)
    gray = check_color(color) == "gray"
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
    if image is None:
        if not Path(path).exists():
            raise _missing(Path(path), listed_in)
        raise InputFileError(path, "cannot be decoded as an image")
    if not gray:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    if image.shape[1] != width or image.shape[0] != height:
        image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    return image.reshape(height, width, 1 if gray else 3)


# ----------------------------------------------------------------------------- image stores


class ImageStore(Protocol):
    """Row-indexed uint8 images ``(H, W, C)`` of one camera stream."""

    @property
    def frame_shape(self) -> tuple[int, int, int]: ...

    def __len__(self) -> int: ...

    def __getitem__(self, row: int) -> np.ndarray: ...

    def read(self, rows: np.ndarray) -> np.ndarray: ...


class CachedImages:
    """Images from a cache file, memory-mapped lazily (picklable: DataLoader workers reopen it)."""

    def __init__(self, path: Path, shape: tuple[int, int, int, int]) -> None:
        self.path = Path(path)
        self.shape = shape
        self._array: np.ndarray | None = None

    @property
    def array(self) -> np.ndarray:
        if self._array is None:
            self._array = np.load(self.path, mmap_mode="r")
        return self._array

    @property
    def frame_shape(self) -> tuple[int, int, int]:
        return self.shape[1], self.shape[2], self.shape[3]

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, row: int) -> np.ndarray:
        return np.asarray(self.array[int(row)])

    def read(self, rows: np.ndarray) -> np.ndarray:
        return np.asarray(self.array[np.asarray(rows, dtype=np.int64)])

    def __getstate__(self) -> dict[str, object]:
        return {"path": self.path, "shape": self.shape, "_array": None}


class DecodedImages:
    """Images decoded from their files on every access (the uncached path, and the reference)."""

    def __init__(
        self,
        paths: list[Path],
        size: int | tuple[int, int],
        color: str = "gray",
        listed_in: Path | None = None,
    ) -> None:
        self.paths = [Path(p) for p in paths]
        self.size = as_size(size)
        self.color = check_color(color)
        self.listed_in = listed_in

    @property
    def frame_shape(self) -> tuple[int, int, int]:
        return self.size[1], self.size[0], channels(self.color)

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, row: int) -> np.ndarray:
        return decode_image(self.paths[int(row)], self.size, self.color, self.listed_in)

    def read(self, rows: np.ndarray) -> np.ndarray:
        shape = (len(rows), *self.frame_shape)
        out = np.empty(shape, dtype=np.uint8)
        for i, row in enumerate(np.asarray(rows, dtype=np.int64)):
            out[i] = self[row]
        return out


# ----------------------------------------------------------------------------- the cache


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_")[:80] or "images"


def cache_file(
    directory: Path, key: str, paths: list[Path], size: Size, color: str, fingerprint: str
) -> Path:
    """Path of the cache of ``paths``: ``<key>-<folder hash>-<W>x<H>-<colour>-<fingerprint>.npy``."""
    folders = sorted({str(Path(p).parent) for p in paths})
    folder_hash = hashlib.sha256("\n".join(folders).encode()).hexdigest()[:8]
    full = hashlib.sha256(
        json.dumps([CACHE_FORMAT, key, list(size), color, fingerprint]).encode()
    ).hexdigest()[:16]
    return directory / f"{_safe(key)}-{folder_hash}-{size[0]}x{size[1]}-{color}-{full}.npy"


def _open_valid(path: Path, shape: tuple[int, ...]) -> bool:
    """Whether ``path`` is a readable cache of the expected shape."""
    try:
        array = np.load(path, mmap_mode="r")
    except (OSError, ValueError):
        return False
    return array.shape == shape and array.dtype == np.uint8


def _reserve(path: Path) -> None:
    """Allocate the blocks of ``path`` now: writing a memory map of a sparse file on a full disk
    kills the process with SIGBUS, where ``posix_fallocate`` raises ENOSPC."""
    if not hasattr(os, "posix_fallocate"):
        return
    fd = os.open(path, os.O_RDWR)
    try:
        os.posix_fallocate(fd, 0, os.fstat(fd).st_size)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.EOPNOTSUPP):  # a filesystem without fallocate
            raise
    finally:
        os.close(fd)


def _build(
    path: Path,
    paths: list[Path],
    size: Size,
    color: str,
    listed_in: Path | None,
    workers: int | None,
    progress: Progress | None,
) -> None:
    """Decode every image into a temporary file, then rename it into place."""
    shape = (len(paths), size[1], size[0], channels(color))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp")
    try:
        array = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=shape)
        _reserve(tmp)
        pool = ThreadPoolExecutor(max_workers=workers or min(8, os.cpu_count() or 1))
        try:
            decoded = pool.map(lambda p: decode_image(p, size, color, listed_in), paths)
            for i, image in enumerate(decoded):
                array[i] = image
                if progress is not None:
                    progress(i + 1, len(paths))
        finally:  # on an error or Ctrl-C, drop the images not yet decoded
            pool.shutdown(wait=True, cancel_futures=True)
        array.flush()
        del array
        os.replace(tmp, path)
    except OSError as exc:
        raise_if_refused(exc, path, tmp)
        raise
    finally:
        tmp.unlink(missing_ok=True)


def _remove_superseded(path: Path) -> None:
    """Delete older caches of the same folder, size and colour (their fingerprint changed)."""
    prefix = path.name.rsplit("-", 1)[0] + "-"
    for old in path.parent.glob(f"{prefix}*.npy"):
        if old != path and old.name.startswith(prefix):
            old.unlink(missing_ok=True)


def cached_images(
    paths: list[Path],
    *,
    key: str,
    size: int | tuple[int, int],
    color: str = "gray",
    cache_dir: str | Path | None = None,
    listed_in: Path | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> CachedImages:
    """The cache of ``paths`` at ``size`` and ``color``, built now if absent or out of date.

    ``key`` names the sequence (e.g. ``"euroc/MH_01_easy"``); ``listed_in`` is the csv that lists
    the images, named in the error for a missing image (guessed from the EuRoC layout if None).
    """
    if not paths:
        raise VibenchError(f"{key}: the camera stream lists no images")
    size = as_size(size)
    color = check_color(color)
    listed_in = listed_in if listed_in is not None else camera_listing(paths)
    fingerprint = source_fingerprint(paths, listed_in)
    path = cache_file(resolve_cache_dir(cache_dir), key, paths, size, color, fingerprint)
    shape = (len(paths), size[1], size[0], channels(color))
    if not (path.exists() and _open_valid(path, shape)):
        _build(path, paths, size, color, listed_in, workers, progress)
        _remove_superseded(path)
    return CachedImages(path, shape)


def open_images(
    paths: list[Path],
    *,
    key: str,
    size: int | tuple[int, int],
    color: str = "gray",
    cache: bool = True,
    cache_dir: str | Path | None = None,
    listed_in: Path | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> CachedImages | DecodedImages:
    """An image store: the memory-mapped cache (``cache=True``), or decoding on every access."""
    if cache:
        return cached_images(
            paths,
            key=key,
            size=size,
            color=color,
            cache_dir=cache_dir,
            listed_in=listed_in,
            workers=workers,
            progress=progress,
        )
    listed_in = listed_in if listed_in is not None else camera_listing(paths)
    source_fingerprint(paths, listed_in)  # the same clear error for a missing image, up front
    return DecodedImages(paths, size, color, listed_in)
