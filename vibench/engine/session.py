"""Everything a run needs, resolved once: method, dataset, split, configuration, samples."""

from __future__ import annotations

import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench import __version__
from vibench.api import Method, ModelContext, SampleSpec
from vibench.engine import config as cfgmod
from vibench.engine.rundir import RunDir, fingerprint, git_commit, plugin_versions
from vibench.errors import VibenchError


@dataclass
class RunRequest:
    method: str
    dataset: str
    split: str | None = None
    task: str | None = None
    preset: str | None = None
    seed: int = 0
    device: str = "auto"
    out: Path = Path("runs")
    sets: list[str] = field(default_factory=list)
    epochs: int | None = None
    batch_size: int | None = None
    lr: float | None = None
    resume: bool = False
    evaluate: bool = True
    quiet: bool = False
    data_root: str | None = None
    datasets_file: str | None = None


def load_method(name: str) -> tuple[Any, type[Method]]:
    from vibench import registry

    spec = registry.methods().get(name)
    cls = spec.load()
    if not (isinstance(cls, type) and issubclass(cls, Method)):
        raise VibenchError(f"method '{spec.name}' from plugin '{spec.source}' is not a "
                           f"vibench.api.Method subclass ({spec.target})")
    return spec, cls


def method_task(spec: Any, cls: type[Method], task: str | None) -> str:
    """``task``, or the method's default (its first), checked against the tasks it supports."""
    tasks = tuple(spec.extra.get("tasks") or cls.tasks)
    task = task or tasks[0]
    if task not in tasks:
        raise VibenchError(f"method '{spec.name}' does not support task '{task}' "
                           f"(it supports: {', '.join(tasks)})")
    return task


def pick_device(name: str) -> Any:
    import torch

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name not in ("cpu", "cuda") and not name.startswith("cuda:"):
        from vibench.errors import UnknownNameError

        raise UnknownNameError("device", name, ("auto", "cpu", "cuda"))
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise VibenchError("--device cuda: no CUDA device is available (use --device cpu or auto)")
    return torch.device(name)


def check_inputs(method_name: str, inputs: tuple[str, ...], sequence: Any) -> None:
    need = {"camera": sequence.has_camera, "imu": sequence.has_imu}
    for modality in inputs:
        if modality in need and not need[modality]:
            what = "camera images" if modality == "camera" else "IMU data"
            raise VibenchError(
                f"method '{method_name}' needs {what} (inputs: {', '.join(inputs)}), but sequence "
                f"'{sequence.name}' of dataset '{sequence.dataset}' has none"
            )


@dataclass
class Session:
    """A resolved run: what ``train`` and ``predict`` operate on."""

    spec: Any
    method: Method
    loader: Any
    split: Any
    engine: dict[str, Any]
    options: dict[str, Any]
    run: RunDir
    request: RunRequest
    sample_spec: SampleSpec

    @property
    def task(self) -> str:
        return self.method.task

    def sequences(self, part: str) -> list[Any]:
        names = {"train": self.split.train, "test": self.split.test, "val": self.split.val}[part]
        return [self.loader.sequence(n) for n in names]

    def image_options(self) -> Any:
        from vibench.data.samples import ImageOptions

        return ImageOptions(size=int(self.engine["image_size"]))

    def config_record(self, stats: Any) -> dict[str, Any]:
        import torch

        files = []
        for name in (*self.split.train, *self.split.val, *self.split.test):
            gt = self.loader.groundtruth_file(name)
            files.append(Path(gt))
        return {
            "method": self.spec.name,
            "method_source": self.spec.source,
            "dataset": self.loader.config.name,
            "data_root": str(self.loader.config.root),
            "split": self.split.name,
            "task": self.task,
            "seed": self.request.seed,
            "preset": self.request.preset,
            "train_sequences": list(self.split.train),
            "val_sequences": list(self.split.val),
            "val_fraction": self.engine["val_fraction"] if not self.split.val else None,
            "test_sequences": list(self.split.test),
            "samples": {"kind": self.sample_spec.kind, "options": self.sample_spec.options},
            "engine": self.engine,
            "options": self.options,
            "stats": stats.to_dict() if stats is not None else None,
            "versions": {"vibench": __version__, "torch": torch.__version__,
                         "python": platform.python_version(), "plugins": plugin_versions()},
            "git_commit": git_commit(),
            "dataset_fingerprint": fingerprint(files),
        }

    def model_context(self, stats: Any, channels: int) -> ModelContext:
        size = int(self.engine["image_size"])
        return ModelContext(self.task, channels, (size, size), stats,
                            {**self.engine, **self.options})


def open_session(req: RunRequest) -> Session:
    from vibench.data.loaders import open_dataset

    spec, cls = load_method(req.method)
    task = method_task(spec, cls, req.task)
    loader = open_dataset(req.dataset, data_root=req.data_root, user_file=req.datasets_file)
    split = loader.config.split(task, req.split)
    preset = req.preset or cfgmod.default_preset(loader.config.name)
    req.preset = preset
    engine, options = cfgmod.resolve(
        cls, preset=preset, sets=req.sets, task=task,
        cli={"epochs": req.epochs, "batch_size": req.batch_size, "lr": req.lr})
    method = cls(task, options)
    run = RunDir.for_run(req.out, loader.config.name, split.name, task, spec.name, req.seed)
    return Session(spec, method, loader, split, engine, options, run, req, method.sample_spec())


def session_from_run(run_path: Path, *, device: str = "auto") -> tuple[Session, dict[str, Any]]:
    """Rebuild the session of an existing run directory from its ``config.json``."""
    from vibench.data.loaders import open_dataset

    run = RunDir(Path(run_path))
    cfg = run.read_config()
    try:
        spec, cls = load_method(f"{cfg['method_source']}:{cfg['method']}")
        loader = open_dataset(cfg["dataset"], data_root=cfg.get("data_root"))
        split = loader.config.split(cfg["task"], cfg["split"])
        method = cls(cfg["task"], dict(cfg["options"]))
    except KeyError as exc:
        from vibench.errors import InputFileError

        raise InputFileError(run.config_file, f"lacks the field {exc}") from None
    req = RunRequest(method=cfg["method"], dataset=cfg["dataset"], split=cfg["split"],
                     task=cfg["task"], preset=cfg.get("preset"), seed=int(cfg.get("seed", 0)),
                     device=device, out=run.path)
    session = Session(spec, method, loader, split, dict(cfg["engine"]), dict(cfg["options"]), run,
                      req, method.sample_spec())
    return session, cfg
