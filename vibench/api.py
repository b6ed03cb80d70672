"""The contracts plugin authors implement, and the types they receive.

Metrics
-------
A metric is a :class:`Metric` subclass registered through ``register_metrics``. vibench reads the
files, associates estimate and reference, aligns the estimate with ``default_align`` (or the user's
``--align``), and calls :meth:`Metric.compute` with the aligned pair. The metric returns one
:class:`MetricValue` per quantity it reports (e.g. ``translation``); vibench computes the
statistics, writes records, evo result zips and tables.

Later releases add ``Method`` (training methods) and ``DatasetLoader`` contracts here; see the
CHANGELOG's "Plugin API" section.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

if TYPE_CHECKING:  # keep `import vibench.api` free of numpy for the CLI start-up
    import numpy as np

    from vibench.evaluation.align import Alignment
    from vibench.trajectory import Association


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
    def ref(self) -> Any:
        return self.association.ref

    @property
    def est(self) -> Any:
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


class DatasetLoader(ABC):
    """Reads one dataset (an entry of ``datasets.yaml``) from disk.

    Registered through ``register_datasets``; the entry's ``loader:`` names it. ``config`` is a
    :class:`vibench.data.config.DatasetConfig` (root, sequences, rates, splits, recipe).
    """

    def __init__(self, config: Any) -> None:
        self.config = config

    @abstractmethod
    def sequence(self, name: str) -> Any:
        """The lazily loaded :class:`vibench.data.sequence.Sequence` ``name``."""

    @abstractmethod
    def groundtruth_file(self, name: str) -> Any:
        """Path of the ground-truth trajectory file of sequence ``name`` (for ``vibench eval``)."""

    def is_present(self, name: str) -> bool:
        """Whether sequence ``name`` is on disk."""
        from pathlib import Path

        return Path(self.groundtruth_file(name)).exists()

    def prepare(self, progress: Any = None) -> None:
        """Make the data available, or raise a clear error saying how (synthetic data generates)."""
        from vibench.data.loaders import require_present

        require_present(self)
