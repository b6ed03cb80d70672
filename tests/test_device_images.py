"""Images normalised on the device: uint8 samples and a batch-wise normalisation that give the
per-sample path's numbers exactly, for every sample kind, and a run that trains and predicts the
same through either path."""

from __future__ import annotations

import json

import pytest

torch = pytest.importorskip("torch")

from torch.utils.data import default_collate  # noqa: E402

from conftest import tiny_sets  # noqa: E402
from vibench import samples  # noqa: E402
from vibench.data.loaders import open_dataset  # noqa: E402
from vibench.engine import predict as engine_predict  # noqa: E402
from vibench.engine import train as engine_train  # noqa: E402
from vibench.engine.session import RunRequest  # noqa: E402
from vibench.engine.step import images_on_device, prepare_batch  # noqa: E402
from vibench.samples.device_images import normalize_batch, raw_images  # noqa: E402
from vibench.samples.resident import ResidentLoader, resident  # noqa: E402

KINDS = [
    ("apr", {}),
    ("apr", {"steps": 3, "gap": 2}),
    ("rpr_v", {}),
    ("rpr_v", {"with_imu": True}),
    ("rpr_i", {}),
    ("rpr_i", {"gyro_rotation": True, "imu_window": "causal"}),
    ("fusion", {"steps": 3}),
    ("fusion", {"steps": 4, "imu_per_frame": True, "gyro_rotation": True}),
    ("fusion", {"steps": 3, "gap": 2, "window": 40}),
    ("apr", {"corruption": "blur:3"}),
]


@pytest.fixture
def tiny_sequences(tiny):
    loader = open_dataset("tiny")
    return [loader.sequence(s) for s in loader.config.sequences]


@pytest.mark.parametrize(("kind", "options"), KINDS, ids=[f"{k}{o or ''}" for k, o in KINDS])
def test_raw_batches_normalised_on_the_device_equal_the_per_sample_path(tiny_sequences, kind, options):
    built = samples.training_datasets(
        kind, tiny_sequences[:1], image=samples.ImageOptions(size=24), **options
    )
    ds = built.train
    picks = [0, 5, len(ds) - 1, 3]
    normal = default_collate([ds[i] for i in picks])
    raw = default_collate([raw_images(ds)[i] for i in picks])
    images = [k for k in ("image", "images") if k in normal]
    assert bool(images) == (kind != "rpr_i")
    for key in images:
        assert raw[key].dtype == torch.uint8 and raw[key].shape[-1] == 1  # (..., H, W, C) pixels
        assert raw[key].numel() == normal[key].numel()
    out = normalize_batch(raw)
    assert set(out) == set(normal)  # the affine keys are consumed
    for key, value in normal.items():
        assert out[key].dtype == value.dtype and torch.equal(out[key], value), key
    # the original dataset keeps normalising: other readers (BNN's calibration pass) see floats
    assert ds[0][images[0]].dtype == torch.float32 if images else True


@pytest.mark.parametrize(("kind", "options"), KINDS, ids=[f"{k}{o or ''}" for k, o in KINDS])
def test_the_engine_loader_in_device_mode_gives_the_per_sample_batches(tiny_sequences, kind, options):
    """Through epoch_loader (shuffled, over two sequences: a batch spans both), fetched a batch at
    a time (one gather per batch where the kind has one), normalised on the device: the same
    batches, in the same order, as the per-sample loader's."""
    image = samples.ImageOptions(size=24)
    ds = samples.training_datasets(kind, tiny_sequences, image=image, **options).train
    assert len(ds.datasets) == 2

    def batches(device_images: bool) -> list[dict]:
        loader = engine_train.epoch_loader(
            ds, 7, shuffle=True, seed=3, epoch=1, workers=0, pin=False, device_images=device_images
        )
        return list(loader)

    normal, raw = batches(False), batches(True)
    resident = engine_train.epoch_loader(
        ds, 7, shuffle=True, seed=3, epoch=1, workers=0, pin=False, device_images=True
    )
    assert isinstance(resident, ResidentLoader) == (kind == "rpr_i")  # inertial: on the device
    assert len(normal) == len(raw) > 2
    first = len(ds.datasets[0])  # a batch holding both sequences' samples is put back in order
    order = torch.randperm(len(ds), generator=torch.Generator().manual_seed(3 * 7919 + 1)).tolist()
    assert any(min(b) < first <= max(b) for b in (order[i : i + 7] for i in range(0, len(order), 7)))
    for want, got in zip(normal, raw, strict=True):
        got = prepare_batch(got, torch.device("cpu"))
        assert set(got) == set(want)
        for key, value in want.items():
            assert got[key].dtype == value.dtype and torch.equal(got[key], value), key


@pytest.mark.parametrize(("kind", "options"), KINDS, ids=[f"{k}{o or ''}" for k, o in KINDS])
def test_a_batch_fetched_at_once_equals_the_per_sample_batch(tiny_sequences, kind, options):
    """The batch path (images and IMU windows each gathered by one index) against the per-sample
    path, on samples at both ends of the range (tuples and windows clamped there)."""
    ds = samples.training_datasets(
        kind, tiny_sequences[:1], image=samples.ImageOptions(size=24), **options
    ).train
    picks = [0, 1, len(ds) // 2, len(ds) - 2, len(ds) - 1, 0]
    want = default_collate([ds[i] for i in picks])
    got = normalize_batch(raw_images(ds).__getitems__(picks))
    assert set(got) == set(want)
    for key, value in want.items():
        assert got[key].dtype == value.dtype and got[key].shape == value.shape, key
        assert torch.equal(got[key], value), key
    if "imu_valid" in want:  # the ends clamp: some windows leave the stream there
        assert not bool(want["imu_valid"].all()) or kind == "fusion"


def test_resident_samples_of_a_subset_and_in_sequence_equal_the_per_sample_path(tiny_sequences):
    from torch.utils.data import ConcatDataset, Subset

    ds = samples.training_datasets("rpr_i", tiny_sequences, gyro_rotation=True).train
    picks = [len(ds) - 1, 0, 3, len(ds.datasets[0]), 5]  # across both sequences, out of order
    sub = Subset(ds, picks)
    want = default_collate([sub[i] for i in range(len(sub))])
    got = next(iter(ResidentLoader(resident(sub, torch.device("cpu")), batch_size=len(sub))))
    assert set(got) == set(want)
    for key, value in want.items():
        assert got[key].dtype == value.dtype and torch.equal(got[key], value), key
    loader = ResidentLoader(resident(ds, torch.device("cpu")), batch_size=9)  # in sequence, short last
    assert len(loader) == -(-len(ds) // 9)
    last = list(loader)[-1]
    tail = default_collate([ds[i] for i in range(9 * (len(loader) - 1), len(ds))])
    assert all(torch.equal(last[k], v) for k, v in tail.items())
    assert resident(ConcatDataset([ds, raw_images(ds)]), torch.device("cpu")) is None  # not all rpr_i samples
    images = samples.training_datasets("rpr_v", tiny_sequences[:1], image=samples.ImageOptions(size=24))
    assert resident(images.train, torch.device("cpu")) is None


def test_image_kinds_fetch_a_whole_batch_with_one_gather(tiny_sequences, monkeypatch):
    from vibench.samples.cache import CachedImages

    reads, gets = [], []
    real_read, real_get = CachedImages.read, CachedImages.__getitem__
    monkeypatch.setattr(
        CachedImages, "read", lambda self, rows: reads.append(len(rows)) or real_read(self, rows)
    )
    monkeypatch.setattr(
        CachedImages, "__getitem__", lambda self, row: gets.append(row) or real_get(self, row)
    )
    image = samples.ImageOptions(size=24)
    for kind, per_sample, options in (
        ("apr", 1, {}),
        ("rpr_v", 2, {}),
        ("rpr_v", 2, {"with_imu": True}),
        ("apr", 3, {"steps": 3}),
        ("fusion", 3, {"steps": 3}),
    ):
        ds = samples.training_datasets(kind, tiny_sequences[:1], image=image, **options).train
        reads.clear(), gets.clear()
        raw_images(ds).__getitems__(list(range(10)))
        assert reads == [10 * per_sample] and not gets, kind  # one gather, no per-sample reads
    ds = samples.training_datasets("apr", tiny_sequences[:1], image=image, corruption="blur:3").train
    reads.clear(), gets.clear()
    raw_images(ds).__getitems__(list(range(10)))
    assert not reads and len(gets) == 10  # a corrupted kind is fetched sample by sample


def test_prepare_batch_normalises_and_lays_out_uint8_images(tiny_sequences):
    ds = samples.training_datasets("apr", tiny_sequences[:1], image=samples.ImageOptions(size=24)).train
    normal = default_collate([ds[i] for i in range(4)])
    raw = default_collate([raw_images(ds)[i] for i in range(4)])
    cpu = torch.device("cpu")
    for fmt in ("contiguous", "channels_last"):
        want, got = prepare_batch(normal, cpu, fmt), prepare_batch(raw, cpu, fmt)
        assert torch.equal(got["image"], want["image"])
        assert got["image"].stride() == want["image"].stride(), fmt
    assert not images_on_device(cpu) and images_on_device(torch.device("meta"))


@pytest.mark.parametrize("method", ["posenet", "imunet"])
def test_a_run_through_device_images_trains_and_predicts_the_same(tiny, monkeypatch, method):
    """The engine's loaders in device mode (forced on the CPU: uint8 images for PoseNet, samples
    resident on the device for IMUNet) give the same run, number for number: the same weights,
    predictions and scores."""

    def run(name: str) -> tuple[dict, str, list]:
        req = RunRequest(
            method=method,
            dataset="tiny",
            epochs=2,
            batch_size=4,
            sets=tiny_sets(method),
            out=tiny / name,
            quiet=True,
        )
        run_dir = engine_train.train(req).run_dir
        weights = torch.load(run_dir / "checkpoints" / "last.pt", weights_only=True)["model"]
        records = json.loads((run_dir / "results.json").read_text())["records"]
        values = [(r["metric"], r["quantity"], r["rmse"], r["median"], r["max"]) for r in records]
        return weights, (run_dir / "predictions" / "s2.tum").read_text(), values

    plain = run("plain")
    calls = []
    monkeypatch.setattr(engine_train, "images_on_device", lambda device: calls.append("train") or True)
    monkeypatch.setattr(engine_predict, "images_on_device", lambda device: calls.append("predict") or True)
    device = run("device")
    assert {"train", "predict"} <= set(calls), "the engine never asked for uint8 images"
    assert plain[0].keys() == device[0].keys()
    assert all(torch.equal(plain[0][k], device[0][k]) for k in plain[0])
    assert plain[1] == device[1]  # predictions, byte for byte
    assert plain[2] == device[2]
