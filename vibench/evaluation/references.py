"""Finding an estimate's ground truth in a folder: by sequence name (file stem, sub-folder, the
folder name datasets.yaml gives the sequence), by evo-style ``<prefix>-groundtruth.txt`` names,
and never the estimate itself (the same file, or a copy with the same bytes)."""

from __future__ import annotations

import os
from pathlib import Path

from vibench.errors import InputFileError

#: Suffixes of the files an estimate folder holds (``vibench.evaluation.evaluate`` scores them).
TRAJECTORY_SUFFIXES = (".tum", ".txt", ".csv")

_GT_INSIDE = (
    "mav0/state_groundtruth_estimate0/data.csv",
    "state_groundtruth_estimate0/data.csv",
    "mav0/mocap0/data.csv",  # TUM-VI's EuRoC export
    "groundtruth.txt",
    "groundtruth.tum",
    "pose.txt",
    "data.csv",
)
_GT_SUFFIXES = ("", "_gt", "_groundtruth", "-groundtruth", ".gt")


def _reference_candidates(gt_dir: Path, name: str) -> list[Path]:
    hits: list[Path] = []
    for suffix in _GT_SUFFIXES:
        for ext in TRAJECTORY_SUFFIXES:
            cand = gt_dir / f"{name}{suffix}{ext}"
            if cand.is_file():
                hits.append(cand)
    sub = gt_dir / name
    if sub.is_dir():
        hits.extend(sub / rel for rel in _GT_INSIDE if (sub / rel).is_file())
    return hits


def is_reference_name(stem: str) -> bool:
    """``x_gt``, ``x-groundtruth``, ...: a file its name marks as ground truth."""
    return any(stem.endswith(suffix) and len(stem) > len(suffix) for suffix in _GT_SUFFIXES if suffix)


def _named_references(gt_dir: Path, sequence: str) -> list[Path]:
    """Ground-truth files named for a prefix of ``sequence`` at a ``-``/``_`` boundary
    (``freiburg1_xyz-groundtruth.txt`` for the estimate ``freiburg1_xyz-rgbdslam``), longest
    prefix first: how evo users name an estimate beside its reference."""
    found: list[tuple[int, Path]] = []
    for suffix in _GT_SUFFIXES[1:]:
        for ext in TRAJECTORY_SUFFIXES:
            for cand in gt_dir.glob(f"*{suffix}{ext}"):
                base = cand.name[: -len(suffix + ext)]
                if base and sequence.startswith(base) and sequence[len(base) : len(base) + 1] in "-_":
                    if sequence != base and cand.is_file():
                        found.append((len(base), cand))
    return [p for _, p in sorted(found, key=lambda x: (-x[0], str(x[1])))]


def sequence_folders(
    sequence: str, dataset: str | None = None, datasets_file: str | None = None
) -> list[str]:
    """The folder names datasets.yaml maps ``sequence`` to (``V1_02`` -> ``V1_02_medium``): of
    ``dataset`` when known, else of every dataset that has the sequence."""
    from vibench.data.registry import load_registry

    entries = load_registry(datasets_file)
    if dataset in entries:
        entries = {dataset: entries[dataset]}
    folders = [cfg.sequences[sequence] for cfg in entries.values() if sequence in cfg.sequences]
    return [f for f in dict.fromkeys(folders) if f != sequence and "/" not in f and ".." not in f]


def same_file(a: Path, b: Path) -> bool:
    """Whether two paths are one file, or two files with the same bytes (an estimate copied into
    the ground-truth folder): such a pair is never scored against itself."""
    try:
        if a.resolve() == b.resolve() or os.path.samefile(a, b):
            return True
        if a.stat().st_size != b.stat().st_size:
            return False
        with a.open("rb") as fa, b.open("rb") as fb:
            while True:
                block_a, block_b = fa.read(1 << 20), fb.read(1 << 20)
                if block_a != block_b:
                    return False
                if not block_a:
                    return True
    except OSError:
        return False


def find_reference(
    gt_dir: Path,
    sequence: str,
    dataset: str | None = None,
    datasets_file: str | None = None,
    estimate: Path | None = None,
) -> Path:
    """The ground-truth file for ``sequence`` in a folder (by file stem or sub-folder name; a
    sequence's folder name from datasets.yaml, e.g. ``V1_02_medium`` for ``V1_02``, also counts).
    A candidate that is the ``estimate`` itself (same file or same bytes) is never chosen."""
    from vibench.data.registry import path_component

    path_component(sequence, "sequence name (a '# sequence:' header or the file name)")
    hits = _reference_candidates(gt_dir, sequence)
    folders: list[str] = []
    if not hits:
        folders = sequence_folders(sequence, dataset, datasets_file)
        for folder in folders:
            hits.extend(_reference_candidates(gt_dir, folder))
    if estimate is not None:
        others = [h for h in hits if not same_file(h, estimate)]
        if not others:
            others = [h for h in _named_references(gt_dir, sequence) if not same_file(h, estimate)]
        if not others and hits:
            raise InputFileError(
                estimate,
                f"the only ground truth for sequence '{sequence}' in {gt_dir} is this estimate "
                f"itself ({hits[0].name}); name the reference file with `gt`",
            )
        hits = others
    if not hits:
        also = "".join(f", {f}/mav0/..." for f in folders)
        raise InputFileError(
            gt_dir,
            f"no ground truth for sequence '{sequence}' (looked for {sequence}.txt/.tum/.csv, "
            f"{sequence}_gt.*, and {sequence}/mav0/state_groundtruth_estimate0/data.csv, "
            f"{sequence}/pose.txt{also})",
        )
    return hits[0]
