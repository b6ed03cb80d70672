"""The frames a planned run will see -- training, validation and test samples of its split --
counted from the data on disk, else from the paper's datasets' published counts
(:data:`NOMINAL_FRAMES`), so that :mod:`vibench.bench.estimate` can price a grid before its data
is fetched."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vibench.bench.plan import Run


@dataclass(frozen=True)
class Frames:
    """Samples of a run's split: training (before samples_per_epoch), validation, test;
    ``nominal``: counted from :data:`NOMINAL_FRAMES`, the data not on disk."""

    train: int
    val: int
    test: int
    nominal: bool = False


#: Camera frames of the paper's sequences, for estimates before the data are on disk. EuRoC: cam0
#: images per sequence (the ASL zips' mav0/cam0/data.csv); the paper's Sec. 4 counts agree: 14,566
#: training and 12,481 test images for the rpr split (these give 14,567 and 12,482).
#: PennCOSYVIO: the paper's 5,035 training (af + as) and 5,369 test (bf + bs) images, shared in
#: proportion to each sequence's ground-truth length (pose.txt: af 2,885 and as 4,657 rows at
#: 30 Hz; bf and bs by their files' sizes, 568 and 936 kB against af's 539 kB). IndustryVI: the
#: paper's 55,973 training and 13,990 test images, half per sequence (the paper gives no split).
NOMINAL_FRAMES: dict[str, dict[str, int]] = {
    "euroc": {
        "MH_01": 3682,
        "MH_02": 3040,
        "MH_03": 2700,
        "MH_04": 2033,
        "MH_05": 2273,
        "V1_01": 2912,
        "V1_02": 1710,
        "V1_03": 2149,
        "V2_01": 2280,
        "V2_02": 2348,
        "V2_03": 1922,
    },
    "penncosyvio": {"af": 1926, "as": 3109, "bf": 2029, "bs": 3340},
    "industryvi": {"train1": 27987, "train2": 27986, "test1": 6995, "test2": 6995},
}


def _count(loader: Any, dataset: str, names: tuple[str, ...] | list[str]) -> tuple[int, bool]:
    """Frames of ``names`` and whether any came from :data:`NOMINAL_FRAMES`."""
    total, nominal = 0, False
    for name in names:
        if not loader.is_present(name):
            if name not in NOMINAL_FRAMES.get(dataset, {}):
                raise FileNotFoundError(name)
            total += NOMINAL_FRAMES[dataset][name]
            nominal = True
            continue
        seq = loader.sequence(name)
        total += len(seq.camera) if seq.camera is not None else len(seq.frame_index())
    return total, nominal


def split_frames(run: Run, cache: dict[tuple[str, str, str, float], Frames | None]) -> Frames | None:
    """Frames of the run's training, validation and test sequences (None: data neither on disk
    nor in :data:`NOMINAL_FRAMES`)."""
    fraction = float(run.engine.get("val_fraction", 0.1))
    key = (run.dataset, run.split, run.task, fraction)
    if key not in cache:
        try:
            from vibench.data.loaders import config_of, open_dataset

            loader = open_dataset(run.dataset)
            split = config_of(loader).split(run.task, run.split)
            train, n1 = _count(loader, run.dataset, split.train)
            n2 = False
            if split.val:
                val, n2 = _count(loader, run.dataset, split.val)
            else:
                val = int(train * fraction + 0.5)
                train -= val
            test, n3 = _count(loader, run.dataset, split.test)
            cache[key] = Frames(train, val, test, nominal=n1 or n2 or n3)
        except Exception:  # absent or unreadable data: no estimate from frames
            cache[key] = None
    return cache[key]
