"""What the synthetic generator makes: :class:`SynthRecipe` and its per-sequence
:class:`SequenceSpec`, the default recipe of the ``synthetic`` dataset, and parsing from the
``recipe:`` mapping of a ``datasets.yaml`` entry.

Recipe fields (also the ``recipe:`` keys in ``datasets.yaml``; every one is optional):

``seed``                 scene and route seed, shared by every sequence (int, 0)
``sequences``            name -> pass seed (int) or mapping of :class:`SequenceSpec` fields;
                         names are the folders written under the dataset root
``duration_s``           length of each sequence, s (None: 60 s; with a trajectory, its span)
``width``, ``height``    image size in pixels (64 x 64)
``color``                ``gray`` or ``rgb`` (``gray``)
``hfov_deg``             horizontal field of view of the pinhole camera (80)
``camera_rate_hz``       frame rate (20)
``imu_rate_hz``          IMU rate (200)
``groundtruth_rate_hz``  ground-truth rate (200)
``preset``               ``mav`` (EuRoC-like flight) or ``handheld`` (walking) (``mav``)
``pace``                 ``slow`` or ``fast``, for ``handheld`` (``slow``)
``deviation``            scale of the per-pass deviations from the shared route (1.0)
``room``                 hall size ``[x, y, z]`` in metres ([10, 8, 4])
``n_boxes``              number of box obstacles (5)
``exposure``             per-frame exposure gain drift (False)
``blur``                 motion blur: average of ``blur_samples`` renders over ``exposure_time_s``
                         (False, 5, 0.02)
``image_noise``          Gaussian read noise, grey levels (1.0)
``vignette``             brightness fall-off towards the corners, 0..1 (0.2)
``imu_noise``            ADIS16448 noise and biases; False: a perfect IMU, no noise, no bias (True)
``gyro_bias``            the IMU's device bias, shared by every sequence: a length in rad/s (its
                         direction drawn from ``seed``) or a vector ``[x, y, z]`` (0.0786, the
                         magnitude of EuRoC's ADIS16448 bias, V1_02: (-0.0022, 0.0208, 0.0758))
``accel_bias``           the same for the accelerometer, m/s^2 (0.1407; V1_02: (-0.0141, 0.1046,
                         0.0930)). Each sequence adds a turn-on offset (std 2e-3 rad/s and 2e-2
                         m/s^2 per axis) and then the bias random walk (:mod:`.imu`); the ground
                         truth's bias columns hold the bias inside every IMU sample
``trajectory``           drive every sequence by this trajectory file (EuRoC csv, TUM, KITTI or
                         PennCOSYVIO, read by :func:`vibench.trajectory.read_trajectory`) instead
                         of the route; the hall is sized around it (None)
``trajectory_smoothing`` ``lam`` of a smoothing spline through the file's poses (None: exact)
``back_and_forth``       drive each sequence back and forth along its trajectory (turning at its
                         ends over 1 s) for its whole ``duration_s``, which may then exceed the
                         file's span; a sequence's ``start_s`` says where on that clock it starts
                         (False)
``T_BC``                 camera-to-body extrinsic, 4x4 (None: forward-looking, 5 cm ahead)

A :class:`SequenceSpec` may override ``duration_s``, ``pace``, ``deviation``, ``exposure``,
``blur`` and ``trajectory`` for one sequence, and give its ``start_s`` (seconds along the
back-and-forth clock, 0).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from vibench.data.registry import expand_path
from vibench.data.synth.imu import EUROC_ACCEL_BIAS, EUROC_GYRO_BIAS
from vibench.errors import UnknownNameError, VibenchError

DEFAULT_DURATION_S = 60.0
DEFAULT_SPLITS = {
    "train": ["train_0", "train_1", "train_2", "train_3"],
    "test": ["test_0", "test_1"],
}


@dataclass(frozen=True)
class SequenceSpec:
    """One pass: its seed, and optional overrides of the recipe's settings."""

    seed: int
    duration_s: float | None = None
    pace: str | None = None
    deviation: float | None = None
    exposure: bool | None = None
    blur: bool | None = None
    trajectory: str | None = None
    start_s: float | None = None

    def __post_init__(self) -> None:
        _coerce_numbers(self)

    @classmethod
    def parse(cls, name: str, value: Any) -> SequenceSpec:
        if isinstance(value, SequenceSpec):
            return value
        if isinstance(value, bool) or not isinstance(value, (int, dict)):
            raise VibenchError(
                f"synthetic recipe: sequence '{name}' must be a seed (int) or a "
                f"mapping of {', '.join(f.name for f in dataclasses.fields(cls))}"
            )
        if isinstance(value, int):
            return cls(seed=value)
        _check_keys(value, cls, f"sequence '{name}'")
        if "seed" not in value:
            raise VibenchError(f"synthetic recipe: sequence '{name}' needs a 'seed'")
        return cls(**value)

    def overrides(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if k != "seed" and v is not None}


@dataclass(frozen=True)
class SynthRecipe:
    """Everything that determines the generated files (same recipe -> byte-identical files)."""

    seed: int = 0
    sequences: dict[str, SequenceSpec] = field(default_factory=dict)
    duration_s: float | None = None
    width: int = 64
    height: int = 64
    color: str = "gray"
    hfov_deg: float = 80.0
    camera_rate_hz: float = 20.0
    imu_rate_hz: float = 200.0
    groundtruth_rate_hz: float = 200.0
    preset: str = "mav"
    pace: str = "slow"
    deviation: float = 1.0
    room: tuple[float, float, float] = (10.0, 8.0, 4.0)
    n_boxes: int = 5
    exposure: bool = False
    blur: bool = False
    blur_samples: int = 5
    exposure_time_s: float = 0.02
    image_noise: float = 1.0
    vignette: float = 0.2
    imu_noise: bool = True
    gyro_bias: float | tuple[float, float, float] = EUROC_GYRO_BIAS
    accel_bias: float | tuple[float, float, float] = EUROC_ACCEL_BIAS
    trajectory: str | None = None
    trajectory_smoothing: float | None = None
    back_and_forth: bool = False
    T_BC: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        _coerce_numbers(self)
        seqs = {str(k): SequenceSpec.parse(str(k), v) for k, v in dict(self.sequences).items()}
        object.__setattr__(self, "sequences", seqs)
        object.__setattr__(self, "room", tuple(float(x) for x in self.room))
        for key in ("gyro_bias", "accel_bias"):
            object.__setattr__(self, key, _bias_value(key, getattr(self, key)))
        if self.T_BC is not None:
            rows = tuple(tuple(float(x) for x in row) for row in self.T_BC)
            if len(rows) != 4 or any(len(r) != 4 for r in rows):
                raise VibenchError("synthetic recipe: T_BC must be a 4x4 matrix")
            object.__setattr__(self, "T_BC", rows)
        self.validate()

    def validate(self) -> None:
        if self.color not in ("gray", "rgb"):
            raise UnknownNameError("synthetic image color", self.color, ("gray", "rgb"))
        if self.preset not in ("mav", "handheld"):
            raise UnknownNameError("synthetic motion preset", self.preset, ("mav", "handheld"))
        for name, spec in self.sequences.items():
            pace = spec.pace or self.pace
            if pace not in ("slow", "fast"):
                raise UnknownNameError(f"pace of synthetic sequence '{name}'", pace, ("slow", "fast"))
        checks = [
            (self.width >= 8 and self.height >= 8, "width and height must be at least 8 pixels"),
            (10.0 <= self.hfov_deg <= 150.0, "hfov_deg must be in [10, 150]"),
            (
                self.camera_rate_hz > 0 and self.imu_rate_hz > 0 and self.groundtruth_rate_hz > 0,
                "rates must be positive",
            ),
            (self.duration_s is None or self.duration_s > 0, "duration_s must be positive"),
            (
                all((q.start_s or 0.0) >= 0 for q in self.sequences.values()),
                "a sequence's start_s must not be negative",
            ),
            (
                self.back_and_forth or all(q.start_s is None for q in self.sequences.values()),
                "start_s needs back_and_forth: true (it places a sequence on the back-and-forth clock)",
            ),
            (all(x >= 3.0 for x in self.room), "room sides must be at least 3 m"),
            (self.blur_samples >= 2, "blur_samples must be at least 2"),
            (0.0 <= self.vignette < 1.0, "vignette must be in [0, 1)"),
            (
                self.image_noise >= 0 and self.exposure_time_s > 0 and self.deviation >= 0,
                "image_noise, exposure_time_s and deviation must not be negative",
            ),
        ]
        for ok, message in checks:
            if not ok:
                raise VibenchError(f"synthetic recipe: {message}")

    # ------------------------------------------------------------------ per-sequence settings

    def setting(self, name: str, key: str) -> Any:
        """The value of ``key`` for sequence ``name`` (its override, else the recipe's)."""
        value = getattr(self.sequences[name], key, None)
        return getattr(self, key) if value is None else value

    def duration(self, name: str, trajectory_span: float | None = None) -> float:
        d = self.setting(name, "duration_s")
        if trajectory_span is not None:
            return trajectory_span if d is None else min(float(d), trajectory_span)
        return DEFAULT_DURATION_S if d is None else float(d)

    def trajectory_of(self, name: str) -> str | None:
        return self.setting(name, "trajectory")

    # ------------------------------------------------------------------ mappings

    @classmethod
    def from_mapping(cls, mapping: dict[str, Any]) -> SynthRecipe:
        """From a ``datasets.yaml`` ``recipe:`` mapping (unknown keys are errors)."""
        _check_keys(mapping, cls, "recipe")
        values = dict(mapping)
        if "room" in values:
            values["room"] = tuple(values["room"])
        return cls(**values)

    def to_mapping(self) -> dict[str, Any]:
        """Plain data (JSON/YAML-safe); ``from_mapping(to_mapping())`` is the same recipe."""
        out = dataclasses.asdict(self)
        out["sequences"] = {
            k: ({"seed": v.seed, **v.overrides()} if v.overrides() else v.seed)
            for k, v in self.sequences.items()
        }
        out["room"] = list(self.room)
        for key in ("gyro_bias", "accel_bias"):
            if isinstance(out[key], tuple):
                out[key] = list(out[key])
        if self.T_BC is not None:
            out["T_BC"] = [list(r) for r in self.T_BC]
        return out

    def replace(self, **changes: Any) -> SynthRecipe:
        """A copy with some fields changed (e.g. CLI overrides)."""
        return dataclasses.replace(self, **changes)


def _coerce_numbers(obj: Any) -> None:
    """Ints where a float is meant (``rate: 20`` in YAML) become floats and vice versa, so equal
    recipes have equal fingerprints; booleans and text are rejected where numbers are meant."""
    for f in dataclasses.fields(obj):
        kind = str(f.type).replace(" | None", "")
        if kind not in ("int", "float"):
            continue
        value = getattr(obj, f.name)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise VibenchError(f"synthetic recipe: {f.name} must be a number, not {value!r}")
        if kind == "int" and float(value) != int(value):
            raise VibenchError(f"synthetic recipe: {f.name} must be a whole number, not {value!r}")
        object.__setattr__(obj, f.name, int(value) if kind == "int" else float(value))


def _bias_value(key: str, value: Any) -> float | tuple[float, float, float]:
    """A bias length (a number >= 0) or a vector of three numbers."""

    def number(x: Any) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)

    if number(value) and value >= 0:
        return float(value)
    if isinstance(value, (list, tuple)) and len(value) == 3 and all(number(x) for x in value):
        return (float(value[0]), float(value[1]), float(value[2]))
    raise VibenchError(f"synthetic recipe: {key} must be a length >= 0 or a vector [x, y, z], not {value!r}")


def _check_keys(mapping: Any, cls: type, what: str) -> None:
    if not isinstance(mapping, dict):
        raise VibenchError(f"synthetic {what} must be a mapping")
    known = [f.name for f in dataclasses.fields(cls)]
    for key in mapping:
        if key not in known:
            raise UnknownNameError(f"key of the synthetic {what}", str(key), known)


def default_recipe(preset: str = "mav", pace: str = "slow") -> SynthRecipe:
    """The ``synthetic`` dataset: four 60 s training passes and two 30 s test passes along one
    route, 64x64 gray at 20 Hz, IMU and ground truth at 200 Hz -- sized for a 2-core CPU
    (6,000 frames, about 10 s to generate)."""
    sequences: dict[str, Any] = {
        name: {"seed": i + 1, "duration_s": 60.0} for i, name in enumerate(DEFAULT_SPLITS["train"])
    }
    sequences.update(
        {name: {"seed": 101 + i, "duration_s": 30.0} for i, name in enumerate(DEFAULT_SPLITS["test"])}
    )
    return SynthRecipe(seed=0, sequences=sequences, preset=preset, pace=pace)


def recipe_from_config(config: Any) -> SynthRecipe:
    """The recipe of a ``datasets.yaml`` entry (:class:`vibench.data.registry.DatasetConfig`).

    An empty ``recipe:`` means :func:`default_recipe`. Without ``sequences`` in the recipe, the
    entry's sequence folders are generated: the default recipe's specs for its names, otherwise
    seeds 1, 2, ... in order. ``rates`` fill in unset camera / IMU / ground-truth rates.
    """
    mapping = dict(getattr(config, "recipe", None) or {})
    base = default_recipe(mapping.get("preset", "mav"), mapping.get("pace", "slow"))
    if not mapping.get("sequences"):
        folders = list(dict(getattr(config, "sequences", {}) or {}).values()) or list(base.sequences)
        mapping["sequences"] = {
            f: base.sequences.get(f, SequenceSpec(seed=i + 1)) for i, f in enumerate(folders)
        }
    rates = dict(getattr(config, "rates", None) or {})
    for key, rate in (
        ("camera_rate_hz", "camera"),
        ("imu_rate_hz", "imu"),
        ("groundtruth_rate_hz", "groundtruth"),
    ):
        if key not in mapping and rate in rates:
            mapping[key] = float(rates[rate])
    if isinstance(mapping.get("trajectory"), str):  # ${VIBENCH_DATA}/euroc/...: as roots expand
        mapping["trajectory"] = str(expand_path(mapping["trajectory"]))
    return SynthRecipe.from_mapping(mapping)
