"""The built-in dataset loaders (registered in ``vibench.default_plugins.datasets``).

Presence is part of the loader contract (:meth:`vibench.api.DatasetLoader.require_present`);
``DatasetMissingError`` lives in :mod:`vibench.errors` and is re-exported here.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from vibench.api import DatasetLoader
from vibench.data import euroc
from vibench.errors import DatasetMissingError, VibenchError
from vibench.trajectory.sequence import Sequence

if TYPE_CHECKING:
    from vibench.data.registry import DatasetConfig

__all__ = [
    "DatasetMissingError",
    "EurocLoader",
    "IndustryVILoader",
    "PennCosyvioLoader",
    "SyntheticLoader",
    "TumviLoader",
    "make_loader",
    "open_dataset",
]


class EurocLoader(DatasetLoader):
    """EuRoC MAV in the ASL layout: ``<root>/<folder>/mav0/{cam0,imu0,state_groundtruth_estimate0}``."""

    color = "gray"
    groundtruth = euroc.GROUNDTRUTH  # the folder under mav0 holding the ground-truth csv

    def sequence(self, name: str) -> Sequence:
        folder = self.config.folder(name)
        return euroc.load_sequence(
            self.config.name, name, folder, color=self.color, groundtruth=self.groundtruth
        )

    def groundtruth_file(self, name: str) -> Path:
        folder = self.config.folder(name)
        mav0 = folder / "mav0" if (folder / "mav0").is_dir() else folder
        return euroc.groundtruth_path(mav0 if mav0.exists() else folder / "mav0", self.groundtruth)


class TumviLoader(EurocLoader):
    """TUM-VI in its EuRoC-format export (``dataset-<seq>_512_16/mav0/{cam0,cam1,imu0,mocap0}``):
    16-bit grayscale PNGs (decoded to 8 bits), 20 Hz camera, 200 Hz IMU, and ``mocap0/data.csv``
    (t [ns], p, q w-first: the IMU's pose in the motion-capture frame, 120 Hz) as ground truth --
    the export has no ``state_groundtruth_estimate0``."""

    groundtruth = "mocap0"


class IndustryVILoader(EurocLoader):
    """IndustryVI converted to the EuRoC-ASL layout (RGB camera at 23 Hz, IMU and mocap at 140 Hz).

    Its release format is not described publicly; vibench reads one EuRoC-ASL folder per trajectory:
    ``<root>/<train1|train2|test1|test2>/mav0/cam0`` (RGB PNGs, ``data.csv``, ``sensor.yaml`` with
    intrinsics of the Orbbec camera), ``imu0`` (gyro first, ``rate_hz: 140``) and
    ``state_groundtruth_estimate0/data.csv`` (mocap, 17 or 8 columns, ns, w-first).
    """

    color = "rgb"


class SyntheticLoader(EurocLoader):
    """The generated dataset: EuRoC-ASL layout written by :mod:`vibench.data.synth` on first use."""

    def recipe(self) -> Any:
        from vibench.data import synth

        return synth.recipe_from_config(self.config)

    def is_current(self) -> bool:
        """Every sequence on disk and written by this generator version from this recipe."""
        from vibench.data import synth

        return all(self.is_present(s) for s in self.config.sequences) and not synth.stale_sequences(
            self.config.root, self.recipe()
        )

    def prepare(self, progress: Any = None) -> None:
        """Generate missing sequences, and regenerate those an older generator version (or
        another recipe) wrote."""
        from vibench.data import synth

        if self.is_current():
            return
        recipe = self.recipe()
        if progress is None:
            progress = _synth_progress(self.config.name)
        synth.generate(self.config.root, recipe, progress=progress, regenerate=True)
        self.require_present()

    def sequence(self, name: str) -> Sequence:
        self.config.folder(name)  # unknown names fail before generating anything
        if not self.is_present(name):
            self.prepare()
        return super().sequence(name)


def _synth_progress(name: str) -> Any:
    """A progress callback for generating: a line on stderr, then a bar on terminals."""
    from vibench.terminal.console import Bar, note

    state: dict[str, Bar] = {}

    def progress(done: int, total: int) -> None:
        if "bar" not in state:
            note(f"generating the '{name}' dataset (first use)")
            state["bar"] = Bar("generating", total)
        state["bar"].update(done, total)
        if done >= total:
            state["bar"].close()

    return progress


class PennCosyvioLoader(DatasetLoader):
    """PennCOSYVIO; see :mod:`vibench.data.penncosyvio` for the exact layout vibench expects."""

    def sequence(self, name: str) -> Sequence:
        from vibench.data import penncosyvio

        return penncosyvio.load_sequence(
            self.config.name,
            name,
            self.config.root,
            str(self.config.sequences[name] if name in self.config.sequences else self.config.folder(name)),
        )

    def groundtruth_file(self, name: str) -> Path:
        from vibench.data import penncosyvio

        return penncosyvio.groundtruth_path(self.config.root, self.config.sequences.get(name, name))


def make_loader(config: Any) -> DatasetLoader:
    """Instantiate the loader named by ``config.loader`` through the plugin registry."""
    from vibench import registry

    spec = registry.datasets().get(config.loader)
    cls = spec.load()
    loader = cls(config)
    if not isinstance(loader, DatasetLoader):
        raise VibenchError(
            f"dataset loader '{spec.name}' from plugin '{spec.source}' is not a vibench.api.DatasetLoader"
        )
    return loader


def config_of(loader: DatasetLoader) -> DatasetConfig:
    """The whole registry entry a loader was made from (splits, download): the contract shows a
    loader only its :class:`~vibench.api.DatasetEntry`; vibench always passes a DatasetConfig."""
    return cast("DatasetConfig", loader.config)


def open_dataset(
    name: str, *, data_root: str | Path | None = None, user_file: str | Path | None = None
) -> DatasetLoader:
    from vibench.data.registry import get_dataset

    return make_loader(get_dataset(name, data_root=data_root, user_file=user_file))
