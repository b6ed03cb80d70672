"""Image corruptions: determinism, growth with severity, shapes, and the NAME[:SEVERITY] parser."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from vibench.errors import UnknownNameError, VibenchError
from vibench.samples import corruptions as C

RANDOM = ("salt_pepper", "noise_blur", "patch", "other_image")


def texture(h: int = 48, w: int = 64, c: int | None = None, seed: int = 0) -> np.ndarray:
    """A smooth pattern with fine detail, values well inside 1..254."""
    y, x = np.mgrid[0:h, 0:w]
    base = 128 + 60 * np.sin(x / 3.0) * np.cos(y / 4.0)
    base = base + np.random.default_rng(seed).integers(-20, 21, (h, w))
    img = np.clip(base, 1, 254).astype(np.uint8)
    return img if c is None else np.repeat(img[:, :, None], c, axis=2)


POOL = [texture(seed=s) for s in range(6)]


def apply(name: str, image: np.ndarray, severity, seed: int = 0, key: int = 2) -> np.ndarray:
    return C.Corruption(name, severity, seed)(image, key=key, pool=POOL)


@pytest.mark.parametrize("name", sorted(C.CORRUPTIONS))
def test_deterministic_by_seed_and_input_untouched(name):
    image = POOL[2].copy()
    a = apply(name, image, 3)
    b = apply(name, image, 3)
    assert a.dtype == np.uint8 and a.shape == image.shape
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(image, POOL[2])
    assert not np.array_equal(a, image)


@pytest.mark.parametrize("name", RANDOM)
def test_seed_and_key_change_the_random_draw(name):
    image = POOL[2]
    by_seed = {apply(name, image, 3, seed=s).tobytes() for s in range(4)}
    by_key = {C.Corruption(name, 3, 0)(image, key=k, pool=POOL).tobytes() for k in range(4)}
    assert len(by_seed) > 1 and len(by_key) > 1


@pytest.mark.parametrize("name", sorted(C.CORRUPTIONS))
def test_change_grows_with_severity(name):
    image = POOL[2]
    change = [np.abs(apply(name, image, s).astype(float) - image).mean() for s in range(1, 6)]
    assert all(b > a for a, b in pairwise(change)), change
    np.testing.assert_array_equal(apply(name, image, 0.0), image)  # strength 0: unchanged
    assert np.abs(apply(name, image, 0.5).astype(float) - image).mean() > 0


def test_severity_levels_and_floats():
    assert [C.severity_level(s) for s in range(1, 6)] == [0.2, 0.4, 0.6, 0.8, 1.0]
    assert C.severity_level(0.35) == 0.35 and C.severity_level(1.0) == 1.0
    np.testing.assert_array_equal(C.blur(POOL[0], 3), C.blur(POOL[0], 0.6))
    for bad in (0, 6, -1, 1.5, -0.1, float("nan"), True, "3"):
        with pytest.raises(VibenchError, match="severity"):
            C.severity_level(bad)


def test_specific_effects():
    image = POOL[1]
    full = apply("occlusion", image, 5)
    assert (full == 0).all()
    sp = apply("salt_pepper", image, 5)
    changed = sp != image
    assert 0.2 < changed.mean() < 0.3 and set(np.unique(sp[changed])) <= {0, 255}
    weak = apply("salt_pepper", image, 1)
    assert ((weak != image) <= changed).all()  # nested levels for one seed
    hole = apply("patch", image, 5) == 0
    assert 0.45 < hole.mean() <= 0.55 and not (image == 0).any()
    rows, cols = np.flatnonzero(hole.any(1)), np.flatnonzero(hole.any(0))
    assert hole[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1].all()  # one rectangle
    other = apply("other_image", image, 5, key=1)
    assert any(np.array_equal(other, p) for j, p in enumerate(POOL) if j != 1)
    assert not np.array_equal(other, POOL[1])
    blurred = apply("blur", image, 5).astype(float)
    edges = np.abs(np.diff(image.astype(float), axis=1)).mean()
    assert np.abs(np.diff(blurred, axis=1)).mean() < 0.3 * edges


def test_other_image_never_draws_itself():
    for key in range(len(POOL)):
        for seed in range(10):
            out = apply("other_image", POOL[key], 1.0, seed=seed, key=key)
            assert not np.array_equal(out, POOL[key])
    with pytest.raises(VibenchError, match="needs the sequence's images"):
        C.other_image(POOL[0], 3)


@pytest.mark.parametrize("shape", [(48, 64), (48, 64, 1), (48, 64, 3)])
@pytest.mark.parametrize("name", sorted(C.CORRUPTIONS))
def test_shapes_are_kept(name, shape):
    image = texture(c=None if len(shape) == 2 else shape[2])
    pool = [np.roll(image, s, axis=1) for s in range(3)]
    out = C.Corruption(name, 4, 1)(image, key=0, pool=pool)
    assert out.shape == shape and out.dtype == np.uint8


def test_non_uint8_images_are_refused():
    with pytest.raises(VibenchError, match="uint8"):
        C.blur(POOL[0].astype(np.float32), 3)


def test_parse_names_and_severities():
    assert C.parse_corruption("blur") == C.Corruption("blur", 3)
    assert C.parse_corruption("blur:5") == C.Corruption("blur", 5)
    assert C.parse_corruption(" Salt-Pepper : 0.25 ", seed=4) == C.Corruption("salt_pepper", 0.25, 4)
    assert C.parse_corruption("blur:1.0").level == 1.0 and C.parse_corruption("blur:1").level == 0.2
    for spec in ("blur:3", "patch:0.5", "blur:2+occlusion:0.3"):
        assert C.parse_corruption(spec).spec == spec


def test_chains_apply_left_to_right():
    chain = C.parse_corruption("blur:3+salt_pepper:2", seed=7)
    assert isinstance(chain, C.CorruptionChain)
    blurred = C.Corruption("blur", 3, 7)(POOL[0], key=5, part=0)
    want = C.Corruption("salt_pepper", 2, 7)(blurred, key=5, part=1)
    np.testing.assert_array_equal(chain(POOL[0], key=5), want)


def test_unknown_names_suggest_the_closest():
    with pytest.raises(UnknownNameError) as err:
        C.parse_corruption("blurr:3")
    assert "did you mean 'blur'" in str(err.value) and "other_image" in str(err.value)
    with pytest.raises(UnknownNameError, match="did you mean 'occlusion'"):
        C.parse_corruption("oclusion")
    with pytest.raises(UnknownNameError):
        C.Corruption("fog", 3)


@pytest.mark.parametrize(
    "spec,message",
    [
        ("blur:7", "level must be 1-5"),
        ("blur:0", "level must be 1-5"),
        ("blur:1.5", r"float in \[0, 1\]"),
        ("blur:-0.2", r"float in \[0, 1\]"),
        ("blur:abc", "severity 'abc' is not"),
        ("blur:", "empty severity"),
        (":3", "missing name"),
        ("", "expected NAME"),
        ("blur:3+", "expected NAME"),
    ],
)
def test_bad_strings_error_clearly(spec, message):
    with pytest.raises(VibenchError, match=message) as err:
        C.parse_corruption(spec)
    assert "\n" not in str(err.value)
