"""Experiment files: the grid of a benchmark, in YAML (read with ``yaml.safe_load``).

::

    name: smoke                    # optional; default: the file's stem
    include: [other.yaml]          # optional: experiment files whose grids join this one (each
                                   # with its own settings; a file may hold only includes)
    preset: quick                  # optional; default: per dataset (quick for synthetic, else paper)
    seeds: [0, 1, 2]               # a list, or a count (3 -> 0, 1, 2); default [0]
    tasks: [apr, rpr]              # or all (default): each method runs the tasks it supports
    datasets:                      # name: [splits] | all;  or a list of names;  or all
      synthetic: [default]         # split names may be patterns: euroc: ["loo-*"]
    set: {epochs: 2}               # --set values of every run (engine keys or shared options)
    corruptions: [blur:3]          # also predict and score the test split corrupted like this
                                   # (methods that read images; results.corrupt-<name>.json)
    record_gates: true             # predict with the fusion gates recorded (clean, corrupted)
    log: [tensorboard]             # loggers of every run besides metrics.csv (vibench train --log)
    device: auto                   # auto | cpu | cuda
    methods:                       # a list of names, all, or name -> settings
      mean-pose: {}
      posenet: {set: {samples_per_epoch: 64}}
      concat:
        tasks: [rpr]
        preset: quick
        set: {epochs: 1}
        start_from: {visual: flownet, imu: imunet}    # or none
      mmtm:                        # variants: several configurations of one method, each its
        tasks: [apr]               # own rows (mmtm@F--, mmtm@FFF); a variant's settings add to
        variants:                  # (set) or replace (tasks, preset, start_from) the method's
          F--: {set: {modules: F--}}
          FFF: {}

``start_from`` names the runs a fusion method starts from (``init_visual``/``init_imu``, the
paper's pretrained single-modality networks): by default PoseNet (apr) or FlowNet (rpr) for the
visual branch and IMUNet for the IMU branch, of the same dataset, split and seed. Those baselines
must be methods of the experiment; ``start_from: none`` trains from scratch. A baseline with
variants is named with its variant (``start_from: {imu: imunet@long}``).

``variants`` (name -> settings, the keys above but ``variants``) runs one method in several
configurations side by side: each variant is an entry ``method@variant`` of the plan (``--only
method=mmtm`` selects all of them, ``method=mmtm@F--`` one), in a run folder of its own; tables
label the configurations by the options in which they differ.

Every error names the file and the field (``experiments/x.yaml: methods.concat.set: ...``).
"""

from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError, VibenchError
from vibench.tasks import TASKS

TOP_KEYS = (
    "include",
    "name",
    "description",
    "preset",
    "seeds",
    "tasks",
    "datasets",
    "set",
    "corruptions",
    "record_gates",
    "log",
    "device",
    "methods",
)
METHOD_KEYS = ("tasks", "preset", "set", "start_from", "variants")
VARIANT_KEYS = ("tasks", "preset", "set", "start_from")
#: a variant's name: letters, digits and ``-_.+`` (it goes into keys and folder names)
VARIANT_NAME = re.compile(r"^(?!\.\.?$)[A-Za-z0-9_.+-]+$")
BRANCHES = {"visual": "init_visual", "imu": "init_imu"}
#: The run a branch starts from by default, per task of the fusion run.
DEFAULT_START = {
    ("visual", "apr"): ("posenet", "apr"),
    ("visual", "rpr"): ("flownet", "rpr"),
    ("imu", "apr"): ("imunet", "rpr"),
    ("imu", "rpr"): ("imunet", "rpr"),
}


@dataclass(frozen=True)
class MethodEntry:
    name: str
    tasks: tuple[str, ...] | None = None  # None: the experiment's tasks
    preset: str | None = None
    sets: tuple[str, ...] = ()
    #: branch -> baseline entry key; None: the defaults; {} (start_from: none): none
    start_from: dict[str, str] | None = None
    variant: str = ""  # the variant's name ("" for a method without variants)

    @property
    def key(self) -> str:
        """The entry's name in the plan: ``method`` or ``method@variant``."""
        return f"{self.name}@{self.variant}" if self.variant else self.name


@dataclass(frozen=True)
class Experiment:
    path: Path
    name: str
    methods: tuple[MethodEntry, ...]
    datasets: dict[str, tuple[str, ...] | None]  # None: every split
    tasks: tuple[str, ...] = TASKS
    seeds: tuple[int, ...] = (0,)
    preset: str | None = None
    sets: tuple[str, ...] = ()
    corruptions: tuple[str, ...] = ()
    record_gates: bool = False
    log: tuple[str, ...] = ()  # loggers besides metrics.csv (vibench.engine.loggers)
    device: str = "auto"
    description: str = ""
    all_methods: bool = False
    includes: tuple[Experiment, ...] = ()  # the files named by ``include``, loaded

    def parts(self) -> list[Experiment]:
        """The experiments whose grids make up this one: itself (where it names methods) and,
        in order, the parts of every file it includes."""
        own = [self] if self.methods else []
        return own + [p for inc in self.includes for p in inc.parts()]

    def all_datasets(self) -> list[str]:
        """The datasets of every part, each once."""
        return list(dict.fromkeys(d for p in self.parts() for d in p.datasets))

    def error(self, where: str, message: str) -> InputFileError:
        return InputFileError(self.path, f"{where}: {message}")


def _err(path: Path, where: str, message: str) -> InputFileError:
    return InputFileError(path, f"{where}: {message}" if where else message)


def _check_keys(path: Path, where: str, mapping: dict[str, Any], known: tuple[str, ...]) -> None:
    import difflib

    for key in mapping:
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise _err(
                path,
                f"{where}{'.' if where else ''}{key}",
                f"unknown field{hint} (known: {', '.join(known)})",
            )


def _names(path: Path, where: str, value: Any, what: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise _err(path, where, f"expected a list of {what} names")
    return tuple(value)


def _sets(path: Path, where: str, value: Any) -> tuple[str, ...]:
    """``{key: value}`` (or a list of ``key=value``) -> ``("key=value", ...)``."""
    if value is None:
        return ()
    if isinstance(value, list):
        if not all(isinstance(v, str) and "=" in v for v in value):
            raise _err(path, where, "expected key: value pairs (or a list of 'key=value')")
        return tuple(value)
    if not isinstance(value, dict):
        raise _err(path, where, "expected key: value pairs")
    out = []
    for key, val in value.items():
        if isinstance(val, (dict, type(None))):
            raise _err(path, f"{where}.{key}", f"expected a number, text, flag or list, not {val!r}")
        if isinstance(val, bool):
            text = "true" if val else "false"
        elif isinstance(val, list):
            text = ",".join(str(v) for v in val)
        else:
            text = str(val)
        out.append(f"{key}={text}")
    return tuple(out)


def _flag(path: Path, where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _err(path, where, f"expected true or false, not {value!r}")
    return value


def _loggers(path: Path, value: Any) -> tuple[str, ...]:
    """``log: tensorboard`` or ``log: [tensorboard, csv]``: checked, and their packages there."""
    from vibench.engine.loggers import TENSORBOARD_HINT, logger_names, summary_writer

    if value is None:
        return ()
    if not isinstance(value, (str, list)):
        raise _err(path, "log", "expected a logger name or a list of them (csv, tensorboard)")
    try:
        names = logger_names(value)
    except VibenchError as exc:
        raise _err(path, "log", str(exc)) from None
    if "tensorboard" in names:
        try:
            summary_writer()
        except VibenchError:
            raise _err(path, "log", f"tensorboard {TENSORBOARD_HINT}") from None
    return names


def _seeds(path: Path, value: Any) -> tuple[int, ...]:
    if value is None:
        return (0,)
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise _err(path, "seeds", "a count must be 1 or more")
        return tuple(range(value))
    if (
        isinstance(value, list)
        and value
        and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)
    ):
        if len(set(value)) != len(value):
            raise _err(path, "seeds", "lists a seed twice")
        return tuple(value)
    raise _err(path, "seeds", "expected a count or a list of seeds (whole numbers >= 0)")


def _tasks(path: Path, where: str, value: Any) -> tuple[str, ...] | None:
    if value is None or value == "all":
        return None
    tasks = _names(path, where, value, "task")
    for t in tasks:
        if t not in TASKS:
            raise _err(path, where, f"unknown task '{t}' (known: {', '.join(TASKS)})")
    return tasks


def _datasets(path: Path, value: Any) -> dict[str, tuple[str, ...] | None]:
    from vibench.data.registry import load_registry

    known = load_registry()
    if value is None:
        raise _err(path, "datasets", "missing (name the datasets, e.g. 'datasets: {synthetic: [default]}')")
    if value == "all":
        return {name: None for name in known}
    if isinstance(value, (str, list)):
        value = {name: "all" for name in _names(path, "datasets", value, "dataset")}
    if not isinstance(value, dict) or not value:
        raise _err(path, "datasets", "expected dataset: [splits] pairs, a list of names, or all")
    out: dict[str, tuple[str, ...] | None] = {}
    for name, splits in value.items():
        where = f"datasets.{name}"
        if name not in known:
            from vibench.errors import UnknownNameError

            raise _err(path, where, str(UnknownNameError("dataset", str(name), known)))
        if splits is None or splits == "all":
            out[name] = None
            continue
        splits = _names(path, where, splits, "split")
        defined = list(dict.fromkeys(s for per_task in known[name].splits.values() for s in per_task))
        chosen: list[str] = []
        for s in splits:
            matched = (
                fnmatch.filter(defined, s) if any(c in s for c in "*?[") else [s] if s in defined else []
            )
            if not matched:
                raise _err(
                    path, where, f"dataset '{name}' has no split '{s}' (it has: {', '.join(sorted(defined))})"
                )
            chosen.extend(m for m in matched if m not in chosen)
        out[name] = tuple(chosen)
    return out


def _start_from(path: Path, where: str, value: Any) -> dict[str, str] | None:
    if value is None:
        return None
    if value == "none" or value is False:
        return {}
    if not isinstance(value, dict):
        raise _err(path, where, "expected {visual: METHOD, imu: METHOD} or none")
    _check_keys(path, where, value, tuple(BRANCHES))
    for branch, name in value.items():
        if not isinstance(name, str) or not name:
            raise _err(path, f"{where}.{branch}", "expected a method name")
    return dict(value)


def _entry(path: Path, where: str, name: str, raw: dict[str, Any], supported: tuple[str, ...]) -> MethodEntry:
    """One entry's settings (a method's, or one of its variants')."""
    tasks = _tasks(path, f"{where}.tasks", raw.get("tasks"))
    for t in tasks or ():
        if supported and t not in supported:
            raise _err(
                path,
                f"{where}.tasks",
                f"method '{name}' does not support task '{t}' (it supports: {', '.join(supported)})",
            )
    preset = raw.get("preset")
    if preset is not None:
        from vibench.engine.config import PRESETS

        if not isinstance(preset, str):
            raise _err(path, f"{where}.preset", "expected a preset name")
        if preset not in PRESETS:
            raise _err(path, f"{where}.preset", f"unknown preset '{preset}' (known: {', '.join(PRESETS)})")
    return MethodEntry(
        name,
        tasks,
        preset,
        _sets(path, f"{where}.set", raw.get("set")),
        _start_from(path, f"{where}.start_from", raw.get("start_from")),
    )


def _method_entries(path: Path, value: Any) -> tuple[tuple[MethodEntry, ...], bool]:
    from vibench import registry

    known = registry.methods()
    if value is None:
        raise _err(path, "methods", "missing (a list of method names, all, or name: settings)")
    if value == "all":
        return tuple(MethodEntry(s.name) for s in known.specs()), True
    if isinstance(value, (str, list)):
        value = {n: {} for n in _names(path, "methods", value, "method")}
    if not isinstance(value, dict) or not value:
        raise _err(path, "methods", "expected a list of method names, all, or name: settings")
    entries = []
    for name, raw in value.items():
        where = f"methods.{name}"
        try:
            spec = known.get(str(name))
        except VibenchError as exc:
            raise _err(path, where, str(exc)) from None
        raw = {} if raw is None else raw
        if not isinstance(raw, dict):
            raise _err(path, where, f"expected settings ({', '.join(METHOD_KEYS)}) or nothing")
        _check_keys(path, where, raw, METHOD_KEYS)
        supported = tuple(spec.extra.get("tasks") or ())
        entry = _entry(path, where, spec.name, raw, supported)
        variants = raw.get("variants")
        if variants is None:
            entries.append(entry)
            continue
        if not isinstance(variants, dict) or not variants:
            raise _err(path, f"{where}.variants", "expected variant: settings pairs (at least one)")
        for vname, vraw in variants.items():
            vwhere = f"{where}.variants.{vname}"
            if not isinstance(vname, str) or not VARIANT_NAME.match(vname):
                raise _err(path, vwhere, "a variant's name takes letters, digits and -_.+ only")
            vraw = {} if vraw is None else vraw
            if not isinstance(vraw, dict):
                raise _err(path, vwhere, f"expected settings ({', '.join(VARIANT_KEYS)}) or nothing")
            _check_keys(path, vwhere, vraw, VARIANT_KEYS)
            own = _entry(path, vwhere, spec.name, vraw, supported)
            entries.append(
                replace(
                    entry,
                    tasks=own.tasks if "tasks" in vraw else entry.tasks,
                    preset=own.preset if "preset" in vraw else entry.preset,
                    sets=(*entry.sets, *own.sets),
                    start_from=own.start_from if "start_from" in vraw else entry.start_from,
                    variant=vname,
                )
            )
    return tuple(entries), False


def load_experiment(path: str | Path, _including: tuple[Path, ...] = ()) -> Experiment:
    """Read and check an experiment file (and the files it includes); errors name the file and
    the field."""
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(path, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"cannot read it ({exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        raise InputFileError(path, f"not valid YAML ({getattr(exc, 'problem', exc)})", line) from None
    if not isinstance(data, dict):
        raise InputFileError(path, f"expected a mapping of experiment fields ({', '.join(TOP_KEYS)})")
    _check_keys(path, "", data, TOP_KEYS)
    from vibench.engine.config import PRESETS

    preset = data.get("preset")
    if preset is not None and preset not in PRESETS:
        raise _err(path, "preset", f"unknown preset '{preset}' (known: {', '.join(PRESETS)})")
    corruptions = data.get("corruptions") or []
    corruptions = _names(path, "corruptions", corruptions, "corruption") if corruptions else ()
    for c in corruptions:
        from vibench.samples.corruptions import parse_corruption

        try:
            parse_corruption(c, seed=0)
        except VibenchError as exc:
            raise _err(path, "corruptions", str(exc)) from None
    device = data.get("device", "auto")
    if device not in ("auto", "cpu", "cuda") and not str(device).startswith("cuda:"):
        raise _err(path, "device", f"unknown device '{device}' (known: auto, cpu, cuda)")
    includes = _includes(path, data.get("include"), _including)
    methods: tuple[MethodEntry, ...] = ()
    all_methods = False
    if includes and "methods" not in data:  # a file of parts only
        datasets: dict[str, tuple[str, ...] | None] = {}
    else:
        methods, all_methods = _method_entries(path, data.get("methods"))
        datasets = _datasets(path, data.get("datasets"))
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise _err(path, "name", "expected a text")
    return Experiment(
        path=path,
        name=name,
        methods=methods,
        datasets=datasets,
        tasks=_tasks(path, "tasks", data.get("tasks")) or TASKS,
        seeds=_seeds(path, data.get("seeds")),
        preset=preset,
        sets=_sets(path, "set", data.get("set")),
        corruptions=corruptions,
        record_gates=_flag(path, "record_gates", data.get("record_gates", False)),
        log=_loggers(path, data.get("log")),
        device=str(device),
        description=str(data.get("description") or ""),
        all_methods=all_methods,
        includes=includes,
    )


def _includes(path: Path, value: Any, including: tuple[Path, ...]) -> tuple[Experiment, ...]:
    """``include: [a.yaml, b.yaml]``: experiment files (relative to this one's folder) whose
    grids join this one's; a run that several parts plan is planned once."""
    if value is None:
        return ()
    names = _names(path, "include", value, "experiment file")
    here = path.resolve()
    out = []
    for name in names:
        target = (path.parent / name).resolve()
        if target == here or target in including:
            raise _err(path, "include", f"'{name}' includes itself (a cycle)")
        if not target.exists():
            raise _err(path, "include", f"no such experiment file '{name}' (looked at {target})")
        out.append(load_experiment(target, (*including, here)))
    return tuple(out)
