"""Expansion: an experiment -> runs with their dependencies, each named by its configuration.

A run is one (method, task, dataset, split, seed). Its configuration is resolved exactly as
``vibench train`` resolves it (:func:`vibench.engine.session.open_session`: defaults, preset,
method presets, ``--set``), and the hash of its identity (:mod:`vibench.identity`) names
its folder::

    OUT/<method>-<hash>/<dataset>/<split>/<task>/<method>/seed-<n>/

so a changed setting makes a new folder and never mixes with the old runs, and the seeds of one
configuration sit side by side. A fusion run that starts from baselines (``start_from``) depends
on those runs of the same dataset, split and seed; their folders are its ``init_visual`` /
``init_imu`` options, so a changed baseline changes the fusion run's hash too.

Runs come out in an order where every run follows the runs it depends on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench.bench.experiment import BRANCHES, DEFAULT_START, Experiment, MethodEntry
from vibench.errors import InputFileError, VibenchError

ONLY_KEYS = ("method", "task", "dataset", "split", "seed")


@dataclass
class Run:
    method: str
    task: str
    dataset: str
    split: str
    seed: int
    preset: str
    sets: tuple[str, ...]
    corruptions: tuple[str, ...]
    device: str
    config_hash: str
    out: Path  # the --out of the run: OUT/<method>-<hash>
    path: Path  # the run folder
    engine: dict[str, Any]
    options: dict[str, Any]
    deps: tuple[str, ...] = ()  # keys of the runs this one starts from
    samples: dict[str, Any] = field(default_factory=dict)  # the sample spec: kind, options
    data_present: bool = True
    estimate_s: float | None = None
    variant: str = ""  # the experiment's variant of the method ("" for none)
    record_gates: bool = False  # predict (clean and corrupted) with the fusion gates recorded
    log: tuple[str, ...] = ()  # loggers besides metrics.csv (not part of the configuration)

    @property
    def entry(self) -> str:
        """The experiment's entry this run is of: ``method`` or ``method@variant``."""
        return f"{self.method}@{self.variant}" if self.variant else self.method

    @property
    def key(self) -> str:
        return f"{self.dataset}/{self.split}/{self.task}/{self.entry}/seed-{self.seed}"

    @property
    def epochs(self) -> int:
        return int(self.engine.get("epochs", 0))

    @property
    def label(self) -> str:
        return f"{self.entry} {self.task} {self.dataset}/{self.split} seed {self.seed}"

    def as_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "method": self.method,
            "variant": self.variant,
            "record_gates": self.record_gates,
            "log": list(self.log),
            "task": self.task,
            "dataset": self.dataset,
            "split": self.split,
            "seed": self.seed,
            "preset": self.preset,
            "sets": list(self.sets),
            "corruptions": list(self.corruptions),
            "device": self.device,
            "config_hash": self.config_hash,
            "out": str(self.out),
            "path": str(self.path),
            "epochs": self.epochs,
            "deps": list(self.deps),
            "estimate_s": self.estimate_s,
        }


def parse_only(items: list[str] | None) -> dict[str, set[str]]:
    """``--only`` in the grammar of :func:`vibench.results.records.parse_only` (the same as
    ``vibench table``'s), its fields those of a run (:data:`ONLY_KEYS`)."""
    from vibench.results.records import parse_only as parse

    out = parse(items)
    for key in out:
        if key not in ONLY_KEYS:
            from vibench.errors import UnknownNameError

            raise UnknownNameError("`only` field", key, ONLY_KEYS)
    return out


def _matches(run: Run, only: dict[str, set[str]]) -> bool:
    """``method=`` matches a method's every variant, or one by ``method@variant``."""
    return all(
        bool({run.method, run.entry} & values) if k == "method" else str(getattr(run, k)) in values
        for k, values in only.items()
    )


def _where(entry: MethodEntry) -> str:
    """The experiment file's field of an entry: ``methods.NAME`` or ``methods.NAME.variants.V``."""
    return f"methods.{entry.name}" + (f".variants.{entry.variant}" if entry.variant else "")


def _safe(name: str) -> str:
    return name.replace(":", "_").replace("/", "_")


class Planner:
    """Resolves runs once each (memoised by key, and by folder: two entries of the same
    configuration -- variants, or parts of an experiment -- are one run), dependencies first.
    The parts of one experiment share ``planned`` (every run by its key) and ``by_path``; each
    part memoises its own keys (``runs``), so a part never takes another part's run of the same
    key for its own: the same key with another configuration is an error."""

    def __init__(
        self,
        experiment: Experiment,
        out: Path,
        *,
        device: str | None = None,
        planned: dict[str, Run] | None = None,
        by_path: dict[Path, Run] | None = None,
    ) -> None:
        from vibench import registry

        self.exp = experiment
        self.out = Path(out).resolve()
        self.device = device or experiment.device
        self.entries = {e.key: e for e in experiment.methods}
        self.specs = {e.name: registry.methods().get(e.name) for e in experiment.methods}
        self.runs: dict[str, Run] = {}
        self.planned: dict[str, Run] = {} if planned is None else planned
        self.by_path: dict[Path, Run] = {} if by_path is None else by_path
        self._resolving: set[str] = set()

    # -- what to run
    def tasks_of(self, entry: MethodEntry) -> tuple[str, ...]:
        supported = tuple(self.specs[entry.name].extra.get("tasks") or ())
        wanted = entry.tasks or self.exp.tasks
        return tuple(t for t in wanted if t in supported)

    def splits_of(self, dataset: str, task: str) -> tuple[str, ...]:
        from vibench.data.registry import get_dataset

        cfg = get_dataset(dataset)
        defined = tuple(cfg.splits.get(task, {}))
        chosen = self.exp.datasets[dataset]
        return defined if chosen is None else tuple(s for s in chosen if s in defined)

    def start_from(self, entry: MethodEntry, task: str) -> dict[str, tuple[str, str]]:
        """branch -> (baseline method, its task) of a run of ``entry`` for ``task``."""
        options = getattr(self.specs[entry.name].load(), "options", {})
        out = {}
        for branch, option in BRANCHES.items():
            if option not in options:
                if entry.start_from and branch in entry.start_from:
                    raise self.exp.error(
                        f"{_where(entry)}.start_from.{branch}",
                        f"method '{entry.name}' has no {option} option",
                    )
                continue
            if entry.start_from is None:
                base, base_task = DEFAULT_START[(branch, task)]
            elif branch in entry.start_from:
                base = entry.start_from[branch]
                default_base, base_task = DEFAULT_START[(branch, task)]
                supported = (
                    tuple(self.specs[self.entries[base].name].extra.get("tasks") or ())
                    if base in self.entries
                    else ()
                )
                if supported and base_task not in supported:
                    base_task = supported[0]
            else:
                continue
            if base == entry.key:
                raise self.exp.error(
                    f"{_where(entry)}.start_from.{branch}", "a method cannot start from itself"
                )
            if base not in self.entries:
                where = f"{_where(entry)}" + (".start_from" if entry.start_from else "")
                hint = ""
                variants = [k for k in self.entries if k.startswith(f"{base}@")]
                if variants:
                    hint = f" (it has variants: name one, e.g. '{variants[0]}')"
                raise self.exp.error(
                    where,
                    f"'{entry.key}' ({task}) starts its {branch} branch "
                    f"from '{base}' ({option}), which is not a method of "
                    f"this experiment{hint}; add it, or set start_from: none",
                )
            out[branch] = (base, base_task)
        return out

    # -- resolution
    def resolve(self, method: str, task: str, dataset: str, split: str, seed: int) -> Run:
        key = f"{dataset}/{split}/{task}/{method}/seed-{seed}"
        if key in self.runs:
            return self.runs[key]
        if key in self._resolving:
            raise self.exp.error(f"{_where(self.entries[method])}.start_from", "the baselines form a cycle")
        self._resolving.add(key)
        entry = self.entries[method]
        deps, init_sets = [], []
        for branch, (base, base_task) in self.start_from(entry, task).items():
            base_entry = self.entries[base]
            if base_task not in self.tasks_of(MethodEntry(base_entry.name, (base_task,))):
                raise self.exp.error(
                    f"{_where(entry)}.start_from.{branch}", f"'{base}' does not run task {base_task}"
                )
            if split not in self.splits_of_all(dataset, base_task):
                raise self.exp.error(
                    f"{_where(entry)}.start_from.{branch}",
                    f"dataset '{dataset}' has no {base_task} split '{split}' for the baseline '{base}'",
                )
            dep = self.resolve(base, base_task, dataset, split, seed)
            deps.append(dep.key)
            init_sets.append(f"{BRANCHES[branch]}={dep.path}")
        sets = (*self.exp.sets, *entry.sets, *init_sets)
        run = self._make(entry, task, dataset, split, seed, entry.preset or self.exp.preset, sets)
        run.deps = tuple(deps)
        self._resolving.discard(key)
        known = self.by_path.get(run.path)  # the same configuration: the same run
        if known is not None:  # planned again (a variant, another part): it does what both ask
            known.corruptions = tuple(dict.fromkeys((*known.corruptions, *run.corruptions)))
            known.record_gates = known.record_gates or run.record_gates
            known.log = tuple(dict.fromkeys((*known.log, *run.log)))
            run = known
        else:
            other = self.planned.get(run.key)
            if other is not None:
                raise self.exp.error(
                    _where(entry),
                    f"{run.label} is also planned by another part with another configuration "
                    f"({other.config_hash}, not {run.config_hash}); make one of them a variant",
                )
            self.by_path[run.path] = self.planned[run.key] = run
        self.runs[key] = run
        return run

    def splits_of_all(self, dataset: str, task: str) -> tuple[str, ...]:
        from vibench.data.registry import get_dataset

        return tuple(get_dataset(dataset).splits.get(task, {}))

    def _make(
        self,
        entry: MethodEntry,
        task: str,
        dataset: str,
        split: str,
        seed: int,
        preset: str | None,
        sets: tuple[str, ...],
    ) -> Run:
        from vibench.engine.runs.folder import RunDir
        from vibench.engine.session import RunRequest, open_session
        from vibench.identity import config_hash

        method = entry.name
        req = RunRequest.of(
            method,
            dataset,
            split=split,
            task=task,
            preset=preset,
            seed=seed,
            device=self.device,
            out=self.out,
            sets=sets,
        )
        try:
            session = open_session(req)
        except InputFileError:
            raise
        except VibenchError as exc:
            raise self.exp.error(_where(entry), f"{task} on {dataset}/{split}: {exc}") from None
        config = session.config_record(None)
        digest = config_hash(config)
        out = self.out / f"{_safe(method)}-{digest}"
        path = RunDir.for_run(
            out, session.loader.config.name, session.split.name, task, session.spec.name, seed
        ).path
        present = all(
            session.loader.is_present(s)
            for s in (*session.split.train, *session.split.val, *session.split.test)
        )
        # corruptions are of images: methods that read none have nothing to corrupt
        reads_images = "camera" in session.inputs
        return Run(
            method=method,
            task=task,
            dataset=dataset,
            split=split,
            seed=seed,
            preset=str(req.preset),
            sets=tuple(sets),
            corruptions=self.exp.corruptions if reads_images else (),
            device=self.device,
            config_hash=digest,
            out=out,
            path=path,
            engine=dict(session.engine),
            options=dict(session.options),
            samples={"kind": session.sample_spec.kind, "options": dict(session.sample_spec.options)},
            data_present=present,
            variant=entry.variant,
            record_gates=self.exp.record_gates and reads_images,
            log=self.exp.log,
        )


def expand(
    experiment: Experiment,
    out: str | Path,
    *,
    only: dict[str, set[str]] | None = None,
    device: str | None = None,
) -> list[Run]:
    """Every run of the experiment (those matching ``only``, with the runs they depend on),
    each after its dependencies."""
    planned: dict[str, Run] = {}
    by_path: dict[Path, Run] = {}
    for part in experiment.parts():
        planner = Planner(part, Path(out), device=device, planned=planned, by_path=by_path)
        for dataset in part.datasets:
            for entry in part.methods:
                for task in planner.tasks_of(entry):
                    for split in planner.splits_of(dataset, task):
                        for seed in part.seeds:
                            planner.resolve(entry.key, task, dataset, split, seed)
    runs = list(planned.values())  # dependencies were resolved (inserted) first
    if not runs:
        raise experiment.error(
            "methods", "the grid is empty: no method runs any task of the datasets and splits named"
        )
    if only:
        keep: dict[str, Run] = {}
        by_key = planned

        def add(run: Run) -> None:
            for dep in run.deps:
                add(by_key[dep])
            keep.setdefault(run.key, run)

        for run in runs:
            if _matches(run, only):
                add(run)
        if not keep:
            raise VibenchError("`only` matches no run of " + str(experiment.path))
        order = {r.key: i for i, r in enumerate(runs)}
        runs = sorted(keep.values(), key=lambda r: order[r.key])
    return runs


def cheap_first(runs: list[Run]) -> list[Run]:
    """The runs in an order where each follows its dependencies and, among the runs that could
    go next, the one estimated cheapest goes first (unknown estimates last, then plan order):
    the references' results come in seconds and failures show early."""
    import heapq

    index = {r.key: i for i, r in enumerate(runs)}
    waiting = {r.key: {d for d in r.deps if d in index} for r in runs}
    users: dict[str, list[str]] = {}
    for r in runs:
        for d in waiting[r.key]:
            users.setdefault(d, []).append(r.key)
    by_key = {r.key: r for r in runs}

    def priority(key: str) -> tuple[float, int]:
        est = by_key[key].estimate_s
        return (est if est is not None else float("inf"), index[key])

    ready = [priority(k) + (k,) for k, deps in waiting.items() if not deps]
    heapq.heapify(ready)
    out = []
    while ready:
        *_, key = heapq.heappop(ready)
        out.append(by_key[key])
        for user in users.get(key, ()):
            waiting[user].discard(key)
            if not waiting[user]:
                heapq.heappush(ready, priority(user) + (user,))
    return out
