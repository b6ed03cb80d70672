"""The contracts plugin authors implement, and the types they receive.

Plugins register through the hooks of :mod:`vibench.hookspecs` (``register_methods``,
``register_datasets``, ``register_metrics``); what they register implements one of these:

- :class:`Method` -- a training method: its model, loss and outputs for a task (``apr``, ``rpr``;
  :data:`TASKS`); the engine owns the loops. Built by :func:`vibench.engine.factory.create_method`.
- :class:`DatasetLoader` -- a dataset layout: sequences (images, IMU, ground truth) from the
  folder its datasets.yaml entry names, and whether they are on disk.
- :class:`Metric` -- a trajectory metric. vibench reads the files, associates estimate and
  reference, aligns the estimate with ``default_align`` (or the user's alignment), and calls
  :meth:`Metric.compute` with the aligned pair; it returns one :class:`MetricValue` per quantity
  (e.g. ``translation``), and vibench computes the statistics, records, evo result zips and tables.

This module imports no loader, engine or command-line module, and keeps numpy and torch out of its
import (they are imported where a method needs them).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Generic, Protocol, TypeAlias, TypeVar

if TYPE_CHECKING:  # types only: `import vibench.api` stays free of numpy, torch and the loaders
    import numpy as np
    import torch

    from vibench.trajectory import Association, Trajectory
    from vibench.trajectory.alignment import Alignment
    from vibench.trajectory.sequence import Sequence

from vibench.tasks import TASKS as TASKS  # the tasks (apr, rpr), plain data below the rooms


@dataclass
class MetricOptions:
    """Options of relative metrics, as given on the command line (``vibench eval --delta ...``)."""

    delta: float | None = None  # None: the metric's own default
    delta_unit: str = "frames"  # "frames" | "m"
    all_pairs: bool = False
    pairs_from_reference: bool = False
    delta_tol: float = 0.1  # relative tolerance of metre deltas (evo --delta_tol)


@dataclass
class MetricValue:
    """Per-sample errors of one quantity; vibench turns them into statistics."""

    quantity: str  # "translation", "rotation", "position", "orientation", ...
    unit: str  # "m", "deg", "%", "deg/100m"
    errors: np.ndarray
    timestamps: np.ndarray | None = None  # estimate stamps of the samples, for evo result zips
    extra: dict[str, Any] = field(default_factory=dict)  # written into the record


@dataclass
class AlignedPair:
    """What a metric receives: associated trajectories, the estimate already aligned."""

    association: Association
    alignment: Alignment

    @property
    def ref(self) -> Trajectory:
        return self.association.ref

    @property
    def est(self) -> Trajectory:
        return self.association.est


class Metric(ABC):
    """Base class of metrics. Subclasses set the class attributes and implement :meth:`compute`."""

    #: Alignment used unless the user passes ``--align`` (one of vibench.evaluation.align.ALIGN_MODES).
    default_align: ClassVar[str] = "se3"
    #: Statistic tables show by default ("rmse", "mean", "median", ...).
    primary_stat: ClassVar[str] = "rmse"
    #: Whether the metric uses MetricOptions.delta (relative metrics).
    relative: ClassVar[bool] = False

    @abstractmethod
    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        """Per-sample errors for each quantity of the metric."""


#: A progress callback: ``progress(done, total)``.
Progress: TypeAlias = Callable[[int, int], None]


class DatasetEntry(Protocol):
    """What a loader reads of its ``datasets.yaml`` entry. vibench passes a
    :class:`vibench.data.registry.DatasetConfig` (which also holds splits and the download); the
    contract names only the fields a loader needs, so it imports nothing of the data room."""

    name: str
    loader: str
    root: Path  # the dataset's folder on disk
    sequences: dict[str, str]  # vibench name -> folder below root
    rates: dict[str, float]  # sensor -> Hz, as the entry states them
    recipe: dict[str, Any]  # generator settings (synthetic datasets)
    options: dict[str, Any]  # the loader's own options
    source: str  # where the data comes from, for messages

    def folder(self, sequence: str) -> Path:
        """The folder of ``sequence``; an unknown name is a clear error."""
        ...


class TrainingStats(Protocol):
    """Normalisation statistics of the training split, as a method reads them (vibench passes a
    :class:`vibench.samples.NormStats`): image mean/std per channel on the ``[0, 1]`` scale, gyro
    (rad/s), accel (m/s^2) and position (m) mean/std per axis; ``()`` where not computed."""

    @property
    def image_mean(self) -> tuple[float, ...]: ...
    @property
    def image_std(self) -> tuple[float, ...]: ...
    @property
    def gyro_mean(self) -> tuple[float, ...]: ...
    @property
    def gyro_std(self) -> tuple[float, ...]: ...
    @property
    def accel_mean(self) -> tuple[float, ...]: ...
    @property
    def accel_std(self) -> tuple[float, ...]: ...
    @property
    def position_mean(self) -> tuple[float, ...]: ...
    @property
    def position_std(self) -> tuple[float, ...]: ...
    def normalize_position(self, p: np.ndarray) -> np.ndarray: ...
    def denormalize_position(self, p: np.ndarray) -> np.ndarray: ...


class DatasetLoader(ABC):
    """Reads one dataset (an entry of ``datasets.yaml``) from disk.

    Registered through ``register_datasets``; the entry's ``loader:`` names it. ``config`` is a
    :class:`DatasetEntry` (vibench passes a :class:`vibench.data.registry.DatasetConfig`).
    """

    def __init__(self, config: DatasetEntry) -> None:
        self.config = config

    @abstractmethod
    def sequence(self, name: str) -> Sequence:
        """The lazily loaded :class:`vibench.trajectory.sequence.Sequence` ``name``."""

    @abstractmethod
    def groundtruth_file(self, name: str) -> Path:
        """Path of the ground-truth trajectory file of sequence ``name`` (for ``vibench eval``)."""

    def is_present(self, name: str) -> bool:
        """Whether sequence ``name`` is on disk."""
        return Path(self.groundtruth_file(name)).exists()

    def prepare(self, progress: Progress | None = None) -> None:
        """Make the data available, or raise a clear error saying how (synthetic data generates)."""
        self.require_present()

    def require_present(self) -> None:
        """Raise :class:`~vibench.errors.DatasetMissingError` unless every sequence of the config is
        on disk; the message says where vibench looked and how to point it elsewhere."""
        from vibench.errors import DatasetMissingError

        cfg = self.config
        missing = [s for s in cfg.sequences if not self.is_present(s)]
        if not missing:
            return
        if not cfg.root.exists():
            where = f"its root {cfg.root} does not exist"
        else:
            where = (
                f"{len(missing)} of {len(cfg.sequences)} sequences are missing under {cfg.root} "
                f"(e.g. {missing[0]} -> {self.groundtruth_file(missing[0])})"
            )
        how = (
            f"Fetch it with `vibench data fetch {cfg.name}` (verified, resumable), put it there"
            if getattr(cfg, "download", None) is not None
            else "Put it there"
        )
        raise DatasetMissingError(
            f"dataset '{cfg.name}' is not on disk: {where}. {how}, or set VIBENCH_DATA "
            f"(vibench looks in $VIBENCH_DATA/{cfg.name}) or give another data root. "
            f"Source: {cfg.source or 'see README'}. The 'synthetic' dataset needs no download."
        )


# ----------------------------------------------------------------------------- training methods


@dataclass(frozen=True)
class SampleSpec:
    """Which training samples a method consumes (see :mod:`vibench.samples`).

    ``kind`` is ``"apr"`` (one image or a tuple), ``"rpr_v"`` (image pairs), ``"rpr_i"`` (IMU
    windows) or ``"fusion"`` (frame tuples with IMU windows); ``options`` go to the sample dataset
    (``steps``, ``gap``, ``with_imu``, ``window``).
    """

    kind: str
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class ModelContext:
    """What a method knows when it builds its model."""

    task: str
    image_channels: int  # channels of one image as the samples deliver it (1 gray, 3 rgb)
    image_size: tuple[int, int]  # (width, height)
    stats: TrainingStats  # of the training split (a vibench.samples.NormStats)
    config: dict[str, Any]  # the resolved run configuration (engine keys and method options)


#: A batch as the engine hands it to a method: the sample dataset's fields, collated to tensors
#: (``images``, ``gyro``, ``accel``, ``p``, ``q``, ``dp``, ``dq``, ``t_ns``, ``index``, ...).
Batch: TypeAlias = "dict[str, torch.Tensor]"

#: The model type a method builds (a ``torch.nn.Module``); ``Method[MyModel]`` types its hooks.
ModelT = TypeVar("ModelT", bound="torch.nn.Module")


class OptimizerLike(Protocol):
    """What the engine uses of a method's optimiser (``configure_optimizer``): a
    ``torch.optim.Optimizer``, or an object with the same members (AuxiLearn's pair)."""

    @property
    def param_groups(self) -> list[dict[str, Any]]: ...

    def zero_grad(self, set_to_none: bool = True) -> None: ...

    def step(self) -> Any: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any], /) -> None: ...


class Method(ABC, Generic[ModelT]):
    """Base class of training methods, registered through ``register_methods``.

    The method owns its model, its loss and the meaning of its outputs; the engine owns loops,
    devices, mixed precision, checkpoints, logging and best-epoch selection on validation data.

    Its tasks (the first is its default) and inputs ("camera", "imu") are registered with it
    (``register(name, target, summary=..., tasks=..., inputs=...)``), not declared on the class,
    so that the registry lists them without importing it.

    Lifecycle: ``method = cls(task, options)`` (through
    :func:`vibench.engine.factory.create_method`); ``method.sample_spec()``; the engine builds the
    samples and their statistics; ``model = method.build(context)``; then per batch
    ``training_step`` (default: ``loss`` + backward + optimiser step) and, for validation and
    prediction, ``predict``, which returns metric-unit outputs: ``p`` (B, 3) and ``q`` (B, 4, xyzw)
    for absolute methods, ``dp``/``dq`` for relative ones, optionally ``var_p``/``var_dp`` (B, 3)
    variances. ``postprocess`` may refine a whole sequence's predictions (pose graph optimisation).
    """

    #: Method options and their defaults; ``--set key=value`` is checked against them (type from
    #: the default's type).
    options: ClassVar[dict[str, Any]] = {}
    #: Per preset ("quick", "paper") overrides of engine values (``epochs``, ``batch_size``,
    #: ``lr``, ``image_size``, ``samples_per_epoch``) and of options; a key ``"quick:rpr"``
    #: adds overrides for one task.
    presets: ClassVar[dict[str, dict[str, Any]]] = {}
    #: Tunable parameters for ``vibench tune`` (engine keys such as ``lr`` or option names):
    #: ``name -> ("float" | "int", low, high, log)`` for ranges (``log`` True samples the
    #: logarithm, for rates and weights) or ``name -> [choice, ...]`` for categorical values. See
    #: :mod:`vibench.tune.space`; ``vibench methods NAME`` lists a method's space.
    search_space: ClassVar[dict[str, Any]] = {}

    #: Whether the untrained model (after :meth:`fit_start`) *is* a physics reference, e.g. the
    #: integrated gyroscope with a correction that starts at zero. The engine then validates it
    #: before training (epoch 0) and makes it a selection candidate: when no trained epoch beats
    #: it on validation, the start is the run's model and the records say
    #: ``selected: epoch 0 = physics start``. Not for a start from trained weights
    #: (:meth:`initialised`): such a start is validated but never selected.
    physics_start: ClassVar[bool] = False

    #: Gradient-norm clipping of ``training_step`` (> 0), set by the engine from ``grad_clip``.
    grad_clip: float = 0.0
    #: The 0-based epoch being trained, set by the engine before each epoch (for curricula).
    epoch: int = 0

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        self.task = task
        self.opts = {**self.options, **options}
        self.context: ModelContext | None = None

    def initialised(self) -> bool:
        """Whether the model starts from trained weights (default: a ``weights`` option is set;
        methods with other initialisation options override this); the engine then validates it
        before training (epoch 0), so model selection may keep the start."""
        return bool(self.opts.get("weights"))

    def output_kind(self) -> str:
        """``"absolute"`` (world poses per frame) or ``"relative"`` (pose changes per frame pair)."""
        return "absolute" if self.task == "apr" else "relative"

    @abstractmethod
    def sample_spec(self) -> SampleSpec:
        """The samples of :mod:`vibench.samples` this method trains and predicts on."""

    @abstractmethod
    def build(self, context: ModelContext) -> ModelT:
        """Create the ``torch.nn.Module``; keep ``context`` (``self.context = context``)."""

    @abstractmethod
    def loss(self, model: ModelT, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss (a scalar tensor) and values to log."""

    @abstractmethod
    def predict(self, model: ModelT, batch: Batch) -> dict[str, torch.Tensor]:
        """Metric-unit outputs for a batch (see the class docstring)."""

    def training_step(self, model: ModelT, batch: Batch, optimizer: OptimizerLike) -> dict[str, float]:
        """One optimisation step; override for e.g. bi-level updates."""

        optimizer.zero_grad(set_to_none=True)
        loss, logs = self.loss(model, batch)
        self.optimise(model, loss, optimizer)
        return {"loss": float(loss.detach()), **logs}

    def optimise(self, model: ModelT, loss: torch.Tensor, optimizer: OptimizerLike) -> None:
        """Back-propagate ``loss`` (gradients zeroed by the caller), clip by ``grad_clip``, step."""
        import torch

        loss.backward()
        if self.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), self.grad_clip)
        optimizer.step()

    def configure_optimizer(self, model: ModelT, lr: float) -> OptimizerLike:
        return adam(model.parameters(), lr)

    def postprocess(self, outputs: dict[str, np.ndarray], sequence: Sequence | None) -> dict[str, np.ndarray]:
        """Refine the predictions of one whole sequence (numpy arrays); default: unchanged.

        The engine calls it on every test sequence and, so that model selection scores the poses
        that are reported, on every validation sequence (then ``sequence`` is None)."""
        return outputs

    def calibrate(
        self, model: ModelT, outputs: dict[str, torch.Tensor], labels: dict[str, torch.Tensor]
    ) -> dict[str, float]:
        """Fit post-hoc calibration on the validation split (default: nothing, not called).

        A method that overrides it is called at every validation with the ``predict`` outputs of
        the whole validation split (tensors, concatenated) and its labels (``p``, ``q``, ``dp``,
        ``dq``, ``t_ns`` as the batches hold them); it may update the model's buffers, which are
        saved with the epoch's checkpoint, and returns values for that epoch's ``metrics.csv``
        row. Only validation data reaches it, never the test split."""
        return {}

    def end_epoch(
        self, model: ModelT, train: torch.utils.data.Dataset[Any], device: torch.device
    ) -> dict[str, float]:
        """Fit what the epoch's gradient steps do not (default: nothing, not called).

        A method that overrides it is called after every training epoch, before that epoch's
        validation, with the model in eval mode, the training split's dataset ``train`` (the
        samples ``sample_spec`` describes; any subset of it may be batched with a
        ``torch.utils.data.DataLoader``) and the training device. It may update the model's
        parameters and buffers (saved with the epoch's checkpoint); it returns values for that
        epoch's ``metrics.csv`` row. Only training data reaches it."""
        return {}

    def fit_start(
        self, model: ModelT, train: torch.utils.data.Dataset[Any], device: torch.device
    ) -> dict[str, float]:
        """Fit the start on the training split, once, before the first epoch (default: nothing,
        not called).

        A method that overrides it is called before training (not on resume) with the model in
        eval mode, the training split's dataset and the device, e.g. to set a physics start's
        constants (a gyroscope bias fitted by least squares). It returns values for epoch 0's
        ``metrics.csv`` row. Only training data reaches it."""
        return {}

    def load_weights(self, model: ModelT, path: str) -> None:
        """Initialise from a local weights file (``--set weights=PATH``)."""
        from vibench.errors import VibenchError

        raise VibenchError(f"method {type(self).__name__} does not accept a weights file")


#: Device types whose Adam has a fused (one-kernel) implementation in torch >= 2.4.
_FUSED_ADAM_DEVICES = ("cpu", "cuda")


def adam(
    params: Iterable[torch.nn.Parameter] | Iterable[dict[str, Any]], lr: float, **kwargs: Any
) -> torch.optim.Adam:
    """``torch.optim.Adam(params, lr=lr, **kwargs)``, fused where every parameter allows it
    (floating point, on a CPU or CUDA device), else torch's default implementation.

    The fused kernel gives Adam's update to float32 rounding (it sums in another order) and
    trains 1.04-1.11x faster end to end on the baselines here (benchmarks/README.md, "Training
    throughput"); the built-in methods build their optimisers with it, and a plugin's
    ``configure_optimizer`` may too. ``params``: parameters or parameter groups, as for Adam.
    Pass ``fused=False`` to keep torch's default.
    """
    import torch

    groups: list[Any] = [{**g, "params": list(g["params"])} if isinstance(g, dict) else g for g in params]
    if "fused" not in kwargs:
        tensors = [t for g in groups for t in (g["params"] if isinstance(g, dict) else [g])]
        kwargs["fused"] = bool(tensors) and all(
            t.is_floating_point() and t.device.type in _FUSED_ADAM_DEVICES for t in tensors
        )
    if not kwargs["fused"]:
        kwargs.pop("fused")
    return torch.optim.Adam(groups, lr=lr, **kwargs)
