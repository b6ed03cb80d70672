"""vibench: a benchmark toolkit for deep visual-inertial pose regression.

``import vibench`` stays cheap (no numpy, no torch): the Python API below is made of lazy
attributes, each imported on first use. docs/python-api.md shows each with an example.

Trajectories
    ``read_trajectory(path, fmt="auto")`` -> :class:`~vibench.trajectory.Trajectory` (TUM, EuRoC
    csv, KITTI, PennCOSYVIO, ``BAG:/TOPIC``); ``write_trajectory(path, traj)`` (TUM, atomic);
    ``Trajectory.to_evo()`` / ``Trajectory.from_evo(...)``; ``inspect_trajectories(paths)``.
Scoring
    ``evaluate(estimates, ground_truth, metrics=("ate",), align=None, ...)`` ->
    :class:`~vibench.evaluation.scoring.Scores` (``.records``, ``.to_frame()``, ``.to_evo()``,
    ``.save(...)``), the records ``vibench eval`` writes.
Results
    ``load_records(paths)`` -> DataFrame; ``table(data, metric=...)`` and ``compare(data,
    baseline=...)``, as ``vibench table`` renders them.
Training
    ``train(method, dataset, task=..., preset=..., seed=..., out=...)`` ->
    :class:`~vibench.engine.handle.Run` (``.predict()``, ``.evaluate()``, ``.metrics()``);
    ``open_run(path)``.
Plugins
    ``hookimpl``, the marker of the registration hooks.
"""

from __future__ import annotations

from typing import Any

from vibench.hookspecs import hookimpl

__version__ = "0.3.0"

#: name -> "module:attribute", imported on first use.
_LAZY = {
    "Trajectory": "vibench.trajectory.core:Trajectory",
    "read_trajectory": "vibench.trajectory.readers:read_trajectory",
    "write_trajectory": "vibench.trajectory.writer:write_tum",
    "inspect_trajectories": "vibench.trajectory.info:inspect_files",
    "evaluate": "vibench.evaluation.scoring:score",
    "Scores": "vibench.evaluation.scoring:Scores",
    "load_records": "vibench.results.views:load_records",
    "table": "vibench.results.views:table",
    "compare": "vibench.results.views:compare",
    "train": "vibench.engine.handle:train",
    "open_run": "vibench.engine.handle:Run.open",
    "Run": "vibench.engine.handle:Run",
    "VibenchError": "vibench.errors:VibenchError",
    "InputFileError": "vibench.errors:InputFileError",
}

__all__ = ["__version__", "hookimpl", *_LAZY]


def __getattr__(name: str) -> Any:
    target = _LAZY.get(name)
    if target is None:
        raise AttributeError(f"module 'vibench' has no attribute {name!r}")
    import importlib

    module, _, attr = target.partition(":")
    value: Any = importlib.import_module(module)
    for part in attr.split("."):
        value = getattr(value, part)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
