"""The synthetic visual-inertial dataset: a rendered textured hall, a camera flown or carried
along a shared route, a simulated IMU, and exact ground truth -- written in the EuRoC ASL layout
that :mod:`vibench.data.euroc` reads.

Public datasets cannot be downloaded here, so this generator is vibench's embedded default. Its
output is made for the networks vibench benchmarks to learn something real from:

- **absolute pose** (PoseNet-style): every sequence is another *pass* along one route through one
  hall, with its own seeded deviations, so test passes revisit the space the training passes saw
  (methods.md section 11: with independent random trajectories APR stays at the mean baseline);
  walls carry distinctive large-scale content, with repetitive and texture-poor regions as in
  real scenes (:mod:`.textures`);
- **relative pose from images** (FlowNet-style): per-pixel ray casting gives exact geometry and
  parallax; optional exposure drift and motion blur (:mod:`.render`);
- **relative pose from IMU** (IMUNet-style): specific force and angular rate from analytic
  derivatives of the motion, with ADIS16448 noise and bias random walks (:mod:`.imu`,
  :mod:`.motion`); noise-free integration reproduces the ground truth to millimetres.

Use::

    from vibench.data.synth import default_recipe, generate
    generate(Path("data/synthetic"), default_recipe(), progress=lambda done, total: ...)

or drive the camera by a recorded trajectory::

    recipe = SynthRecipe(sequences={"walk": 1}, trajectory="gt.tum", preset="handheld")

The recipe fields (the ``recipe:`` keys of a ``datasets.yaml`` entry) are documented in
:mod:`vibench.data.synth.recipe`.

Modules: :mod:`.scene` (hall geometry, texture atlas), :mod:`.textures` (procedural textures),
:mod:`.render` (pinhole ray casting, photometric effects), :mod:`.motion` (routes, presets,
trajectory splines), :mod:`.back_and_forth` (a sequence longer than its trajectory file),
:mod:`.imu` (IMU model, strapdown integration), :mod:`.recipe` (recipes),
:mod:`.writer` (EuRoC files, atomic per-sequence writing).
"""

from vibench.data.synth.imu import GRAVITY, ImuNoise, ImuSamples, integrate
from vibench.data.synth.motion import (
    PRESETS,
    LinearMotion,
    MotionState,
    Route,
    RouteMotion,
    TrajectoryMotion,
    make_route,
    preset_for,
)
from vibench.data.synth.recipe import (
    DEFAULT_SPLITS,
    SequenceSpec,
    SynthRecipe,
    default_recipe,
    recipe_from_config,
)
from vibench.data.synth.render import Camera, Renderer
from vibench.data.synth.scene import Atlas, Box, Scene, build_scene
from vibench.data.synth.writer import World, build_world, generate, stale_sequences

__all__ = [
    "DEFAULT_SPLITS",
    "GRAVITY",
    "PRESETS",
    "Atlas",
    "Box",
    "Camera",
    "ImuNoise",
    "ImuSamples",
    "LinearMotion",
    "MotionState",
    "Renderer",
    "Route",
    "RouteMotion",
    "Scene",
    "SequenceSpec",
    "SynthRecipe",
    "TrajectoryMotion",
    "World",
    "build_scene",
    "build_world",
    "default_recipe",
    "generate",
    "integrate",
    "make_route",
    "preset_for",
    "recipe_from_config",
    "stale_sequences",
]
