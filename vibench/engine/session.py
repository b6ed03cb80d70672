"""Everything a run needs, resolved once: method, dataset, split, configuration, samples."""

from __future__ import annotations

import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vibench import __version__
from vibench.api import TASKS, DatasetLoader, Method, ModelContext, SampleSpec
from vibench.data.registry import SHIPPED_REGISTRY
from vibench.engine import config as cfgmod
from vibench.engine.factory import create_method, method_class, method_task
from vibench.engine.runs.code import code_record
from vibench.engine.runs.folder import RunDir, fingerprint, git_commit, plugin_versions
from vibench.errors import VibenchError, field_text
from vibench.registry import Spec

if TYPE_CHECKING:
    import torch

    from vibench.data.registry import Split
    from vibench.samples import ImageOptions, NormStats
    from vibench.trajectory.sequence import Sequence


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
    #: where epoch rows go besides metrics.csv (:mod:`vibench.engine.loggers`: csv, tensorboard);
    #: not part of the configuration (config.json, its hash, what a resume must match)
    log: list[str] = field(default_factory=list)
    #: a name for the configuration (``vibench bench``: the experiment's variant), recorded in
    #: config.json outside the identity; tables label configurations by it
    variant: str = ""

    @classmethod
    def of(cls, method: str, dataset: str, **settings: Any) -> RunRequest:
        """The one way a request is made (the CLI's train and tune, the bench, the Python API):
        settings by name, paths as paths or strings, ``None`` for "not given"; an unknown name is
        a one-line error listing the known ones."""
        import dataclasses

        known = {f.name for f in dataclasses.fields(cls)} - {"method", "dataset"}
        unknown = sorted(set(settings) - known)
        if unknown:
            from vibench.errors import UnknownNameError

            raise UnknownNameError("training setting", unknown[0], sorted(known))
        values = {k: v for k, v in settings.items() if v is not None}
        for key in ("data_root", "datasets_file"):
            if key in values:
                values[key] = str(values[key])
        if "out" in values:
            values["out"] = Path(values["out"])
        for key in ("sets", "log"):
            if key in values:
                values[key] = [values[key]] if isinstance(values[key], str) else list(values[key])
        if "seed" in values:
            values["seed"] = int(values["seed"])
        return cls(method=method, dataset=dataset, **values)


def pick_device(name: str) -> torch.device:
    import torch

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name not in ("cpu", "cuda") and not name.startswith("cuda:"):
        from vibench.errors import UnknownNameError

        raise UnknownNameError("device", name, ("auto", "cpu", "cuda"))
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise VibenchError("`device=cuda`: no CUDA device is available (use cpu or auto)")
    return torch.device(name)


def check_inputs(method_name: str, inputs: tuple[str, ...], sequence: Sequence) -> None:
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

    spec: Spec
    method: Method[Any]
    loader: DatasetLoader
    split: Split
    engine: dict[str, Any]
    options: dict[str, Any]
    run: RunDir
    request: RunRequest
    sample_spec: SampleSpec
    _opened: dict[str, Sequence] = field(default_factory=dict, repr=False)

    @property
    def task(self) -> str:
        return self.method.task

    def sequences(self, part: str) -> list[Sequence]:
        names = {"train": self.split.train, "test": self.split.test, "val": self.split.val}[part]
        for n in names:
            if n not in self._opened:
                self._opened[n] = self.loader.sequence(n)
        return [self._opened[n] for n in names]

    def check_data(self, test: bool = True) -> None:
        """Open every sequence of the split (train, val and, unless ``test`` is False, test) and
        read what the method uses, so an unreadable file anywhere is reported before any
        training. Tuning passes ``test=False``: it never opens the test split."""
        for part in ("train", "val", "test") if test else ("train", "val"):
            for seq in self.sequences(part):
                seq.groundtruth  # noqa: B018 (reads and checks the file)
                check_inputs(self.spec.name, self.inputs, seq)

    @property
    def inputs(self) -> tuple[str, ...]:
        """The modalities the method reads ("camera", "imu"), as its plugin registered them."""
        return tuple(self.spec.extra.get("inputs", ()))

    @property
    def datasets_file(self) -> str | None:
        """The user datasets.yaml that defined the dataset (None: the shipped registry)."""
        origin = getattr(self.loader.config, "origin", "")
        if not origin or origin == SHIPPED_REGISTRY:
            return None
        return str(Path(origin).resolve())

    def image_options(self) -> ImageOptions:
        from vibench.samples import ImageOptions

        return ImageOptions(size=int(self.engine["image_size"]))

    def config_record(self, stats: NormStats | None) -> dict[str, Any]:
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
            "datasets_file": self.datasets_file,
            "split": self.split.name,
            "task": self.task,
            "seed": self.request.seed,
            "preset": self.request.preset,
            "paper_setup": cfgmod.paper_setup(type(self.method), self.task),
            "variant": self.request.variant or None,
            "train_sequences": list(self.split.train),
            "val_sequences": list(self.split.val),
            "val_fraction": self.engine["val_fraction"] if not self.split.val else None,
            "test_sequences": list(self.split.test),
            "samples": {"kind": self.sample_spec.kind, "options": self.sample_spec.options},
            "engine": self.engine,
            "options": self.options,
            "stats": stats.to_dict() if stats is not None else None,
            "versions": {
                "vibench": __version__,
                "torch": torch.__version__,
                "python": platform.python_version(),
                "plugins": plugin_versions(),
            },
            "git_commit": git_commit(),
            # the code that made the run, beside (never inside) its configuration hash
            "code": code_record(self.spec, type(self.method)),
            "dataset_fingerprint": fingerprint(files),
        }

    def model_context(self, stats: NormStats, channels: int) -> ModelContext:
        size = int(self.engine["image_size"])
        return ModelContext(
            self.task,
            channels,
            (size, size),
            stats,
            {**self.engine, **self.options, "seed": self.request.seed},
        )


def open_session(req: RunRequest) -> Session:
    from vibench.data.loaders import config_of, open_dataset

    task = method_task(method_class(req.method)[0], req.task)  # an unknown task fails before data
    loader = open_dataset(req.dataset, data_root=req.data_root, user_file=req.datasets_file)
    split = config_of(loader).split(task, req.split)
    preset = req.preset or cfgmod.default_preset(loader.config.name)
    req.preset = preset
    made = create_method(
        req.method,
        task,
        preset=preset,
        sets=req.sets,
        overrides={"epochs": req.epochs, "batch_size": req.batch_size, "lr": req.lr},
    )
    spec, method, engine, options = made.spec, made.method, made.engine, made.options
    run = RunDir.for_run(req.out, loader.config.name, split.name, task, spec.name, req.seed)
    return Session(spec, method, loader, split, engine, options, run, req, method.sample_spec())


#: config.json fields ``predict`` needs, with their JSON types.
_RUN_FIELDS: dict[str, tuple[type, ...]] = {
    "method": (str,),
    "method_source": (str,),
    "dataset": (str,),
    "split": (str,),
    "task": (str,),
    "seed": (int,),
    "engine": (dict,),
    "options": (dict,),
    "stats": (dict,),
    "data_root": (str, type(None)),
    "datasets_file": (str, type(None)),
    "preset": (str, type(None)),
}
_OPTIONAL_RUN_FIELDS = ("data_root", "datasets_file", "preset")


def check_run_config(cfg: dict[str, Any], path: Path) -> None:
    """One clear error for a config.json that lacks a field or holds one of the wrong type."""
    from vibench.errors import InputFileError

    for key, kinds in _RUN_FIELDS.items():
        if key not in cfg:
            if key in _OPTIONAL_RUN_FIELDS:
                continue
            raise InputFileError(path, f"lacks the field '{key}' (not a complete vibench run configuration)")
        value = cfg[key]
        if not isinstance(value, kinds) or isinstance(value, bool):
            names = " or ".join(
                "null"
                if k is type(None)
                else {"str": "text", "dict": "an object", "int": "a whole number"}[k.__name__]
                for k in kinds
            )
            raise InputFileError(path, f"field '{key}' must be {names}, got {json_kind(value)}")
    if cfg["task"] not in TASKS:
        raise InputFileError(path, f"field 'task' must be one of {', '.join(TASKS)}, got {cfg['task']!r}")
    try:
        cfgmod.check_engine({**cfgmod.ENGINE_DEFAULTS, **cfg["engine"]})
    except VibenchError as exc:
        raise InputFileError(path, f"field 'engine': {field_text(str(exc))}") from None


def json_kind(value: Any) -> str:
    if value is None:
        return "null"
    return {
        bool: "true/false",
        str: "text",
        dict: "an object",
        list: "a list",
        int: "a number",
        float: "a number",
    }.get(type(value), type(value).__name__) + (
        f" {value!r}" if isinstance(value, (int, float, str)) and not isinstance(value, bool) else ""
    )


def session_from_run(run_path: Path, *, device: str = "auto") -> tuple[Session, dict[str, Any]]:
    """Rebuild the session of an existing run directory from its ``config.json``."""
    from vibench.data.loaders import config_of, open_dataset
    from vibench.errors import InputFileError

    run = RunDir(Path(run_path))
    cfg = run.read_config()
    check_run_config(cfg, run.config_file)
    name = f"{cfg['method_source']}:{cfg['method']}"
    method_class(name)  # an unknown method is not a bad 'options' field
    try:
        made = create_method(name, cfg["task"], options=dict(cfg["options"]))
    except VibenchError as exc:
        raise InputFileError(run.config_file, f"field 'options': {field_text(str(exc))}") from None
    spec, method = made.spec, made.method
    loader = open_dataset(cfg["dataset"], data_root=cfg.get("data_root"), user_file=cfg.get("datasets_file"))
    split = config_of(loader).split(cfg["task"], cfg["split"])
    req = RunRequest(
        method=cfg["method"],
        dataset=cfg["dataset"],
        split=cfg["split"],
        task=cfg["task"],
        preset=cfg.get("preset"),
        seed=int(cfg["seed"]),
        device=device,
        out=run.path,
        datasets_file=cfg.get("datasets_file"),
    )
    engine = {**cfgmod.ENGINE_DEFAULTS, **cfg["engine"]}
    session = Session(
        spec, method, loader, split, engine, dict(cfg["options"]), run, req, method.sample_spec()
    )
    return session, cfg
