"""Studies of ``vibench tune``: Optuna RDB storage, one run folder per trial, parallel workers.

A study lives in a folder (``<out>/<study>/``): ``study.db`` (the default sqlite storage; any
SQLAlchemy URL may replace it, so several machines can work on one study, Optuna's distributed
model), ``trials/trial-NNNN/`` (each trial a normal run folder of :func:`vibench.engine.train.train`,
its ``config.json`` recorded) and ``best.yaml`` (the best parameters, for ``--set @best.yaml``).

The objective is the validation error the engine selects epochs on (``val_p_median`` for
absolute outputs, ``val_dp_median`` for relative ones) of the trial's best epoch. Trials run
with ``evaluate=False``: the test split is never predicted, scored or even opened. Pruning uses
the per-epoch validation reports of the training loop (its ``progress`` hook).

``--trials N`` is the number of finished trials (complete, pruned or failed) the study should
hold: a re-run continues the study and runs only what is missing. Every worker keeps a heartbeat
in the storage; the running trial of a killed process goes stale after two heartbeats, is
recorded failed and retried once with the same parameters.

Parallel trials: ``--jobs N`` starts N local worker processes (``cores // N`` threads each);
``--executor ray`` makes each missing trial a Ray task of that many CPUs
(:mod:`vibench.tune.ray_trials`). Either way every worker is an Optuna worker on the storage.
"""

from __future__ import annotations

import json
import math
import re
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vibench.engine.session import RunRequest
from vibench.engine.threads import cores, threads_per_job
from vibench.errors import VibenchError
from vibench.tune.space import Param, format_value, shown_value
from vibench.tune.storage import require_optuna, sqlite_url, storage

if TYPE_CHECKING:
    pass

PRUNERS = ("median", "none")
EXECUTORS = ("local", "ray")


def parse_duration(text: str | None) -> float | None:
    """``"90"``, ``"90s"``, ``"30m"``, ``"2h"``, ``"1h30m"`` -> seconds."""
    if text is None:
        return None
    m = re.fullmatch(r"\s*(?:(\d+(?:\.\d+)?)h)?\s*(?:(\d+(?:\.\d+)?)m)?\s*(?:(\d+(?:\.\d+)?)s?)?\s*", text)
    if not m or not any(m.groups()):
        raise VibenchError(f"`timeout={text}`: expected a duration such as 90, 30m, 2h or 1h30m")
    h, mi, s = (float(g) if g else 0.0 for g in m.groups())
    return h * 3600 + mi * 60 + s


@dataclass
class TuneRequest:
    """``run`` is the template of every trial (method, dataset, split, task, preset, seed, fixed
    ``--set`` values, device, data); each trial adds its parameters to ``run.sets``."""

    run: RunRequest
    trials: int
    space_file: str | None = None
    storage: str | None = None
    study: str | None = None
    out: str = "tune"
    jobs: int = 1
    executor: str = "local"
    address: str | None = None  # Ray cluster (--executor ray); None: a local Ray for the call
    pruner: str = "median"
    timeout: float | None = None
    heartbeat: int = 60
    quiet: bool = False


@dataclass
class Plan:
    """A request resolved once: names, folder, storage URL, space, the study's identity."""

    request: TuneRequest
    method: str  # registered name
    task: str
    name: str  # study name
    folder: Path
    storage_url: str
    space: dict[str, Param]
    identity: dict[str, Any]  # what a re-run must match

    def trial_dir(self, number: int) -> Path:
        return self.folder / "trials" / f"trial-{number:04d}"

    @property
    def preset_file(self) -> Path:
        return self.folder / "best.yaml"


def _space_record(space: dict[str, Param]) -> dict[str, Any]:
    return {
        n: {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(p).items() if k != "name"}
        for n, p in space.items()
    }


def plan(req: TuneRequest) -> Plan:
    """Check everything that does not need Optuna or data: method, task, space, --set values."""
    from vibench.engine import config as cfgmod
    from vibench.engine.factory import method_class, method_task
    from vibench.tune.space import method_space, read_space_file

    if req.trials < 1:
        raise VibenchError(f"`trials={req.trials}`: expected at least 1")
    if req.jobs < 1:
        raise VibenchError(f"`jobs={req.jobs}`: expected at least 1")
    if req.pruner not in PRUNERS:
        from vibench.errors import UnknownNameError

        raise UnknownNameError("pruner", req.pruner, PRUNERS)
    if req.executor not in EXECUTORS:
        from vibench.errors import UnknownNameError

        raise UnknownNameError("executor", req.executor, EXECUTORS)
    if req.address and req.executor != "ray":
        raise VibenchError("`address` needs `executor=ray`")
    if req.executor == "ray":
        from vibench.bench.executors import require_ray

        require_ray()  # the install hint before anything is written
    if req.heartbeat < 1:
        raise VibenchError(f"`heartbeat={req.heartbeat}`: expected at least 1 second")
    run = req.run
    from vibench.engine.loggers import require

    require(run.log)  # every trial logs the same: an unknown logger or a missing package fails now
    spec, cls = method_class(run.method)
    task = method_task(spec, run.task)
    space = read_space_file(req.space_file, cls) if req.space_file else method_space(cls, spec.name)
    if not space:
        raise VibenchError(
            f"method '{spec.name}' declares no search space; give one in a `space` "
            "file (vibench methods NAME lists its options)"
        )
    preset = run.preset or cfgmod.default_preset(run.dataset)
    cfgmod.resolve(cls, preset=preset, sets=run.sets, task=task, cli={})  # bad --set fails now
    fixed = sorted({s.partition("=")[0].strip() for s in run.sets if not s.startswith("@")} & set(space))
    if fixed:
        named = ", ".join(f"option `{k}`" for k in fixed)
        raise VibenchError(
            f"{named}: fixes a searched parameter; drop it from "
            "the fixed options or from the search space (`space`)"
        )
    name = req.study or f"{spec.name.replace(':', '_')}-{run.dataset}-{task}"
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name):
        raise VibenchError(f"`study={name}`: use letters, digits, '.', '_' and '-'")
    folder = Path(req.out) / name
    identity = {
        "method": spec.name,
        "dataset": run.dataset,
        "split": run.split,
        "task": task,
        "preset": preset,
        "seed": run.seed,
        "sets": list(run.sets),
        "space": _space_record(space),
    }
    return Plan(req, spec.name, task, name, folder, req.storage or sqlite_url(folder), space, identity)


def pruner(name: str) -> Any:
    optuna = require_optuna()
    return optuna.pruners.MedianPruner() if name == "median" else optuna.pruners.NopPruner()


def open_study(p: Plan, *, create: bool, sampler_seed: int = 0) -> Any:
    """The plan's study (created on the first run); a re-run must ask for the same study."""
    optuna = require_optuna()
    if p.storage_url == sqlite_url(p.folder):
        p.folder.mkdir(parents=True, exist_ok=True)
    store = storage(p.storage_url, p.request.heartbeat)
    sampler = optuna.samplers.TPESampler(seed=sampler_seed)
    if create:
        study = optuna.create_study(
            storage=store,
            study_name=p.name,
            direction="minimize",
            sampler=sampler,
            pruner=pruner(p.request.pruner),
            load_if_exists=True,
        )
    else:
        study = optuna.load_study(
            storage=store, study_name=p.name, sampler=sampler, pruner=pruner(p.request.pruner)
        )
    old = study.user_attrs.get("vibench")
    if old is None:
        study.set_user_attr("vibench", p.identity)
    else:
        for key, value in p.identity.items():
            if json.dumps(old.get(key), sort_keys=True) != json.dumps(value, sort_keys=True):
                raise VibenchError(
                    f"study '{p.name}' in {p.storage_url} was started with {key} "
                    f"{json.dumps(old.get(key))}, this run asks for {json.dumps(value)}; "
                    "name another `study` for a new study"
                )
    return study


def finished_states() -> tuple[Any, ...]:
    optuna = require_optuna()
    s = optuna.trial.TrialState
    return (s.COMPLETE, s.PRUNED, s.FAIL)


def count_finished(study: Any) -> int:
    return len(study.get_trials(deepcopy=False, states=finished_states()))


class TrialProgress:
    """The training loop's progress hook: each epoch's validation error goes to Optuna, which
    may prune the trial (``optuna.TrialPruned`` leaves the run folder with the epochs done)."""

    def __init__(self, trial: Any) -> None:
        self.trial = trial

    def start_epoch(self, epoch: int, epochs: int, batches: int) -> None:
        pass

    def batch(self, done: int, loss: float, rate: float) -> None:
        pass

    def end_epoch(self, row: dict[str, Any], key: str) -> None:
        value = row.get(key)
        if value is None or not math.isfinite(float(value)):
            return
        self.trial.report(float(value), int(row["epoch"]))
        if self.trial.should_prune():
            import optuna

            raise optuna.TrialPruned(f"pruned after epoch {row['epoch']} ({key} {value:.4g})")


def trial_request(p: Plan, number: int, params: dict[str, Any]) -> RunRequest:
    """The run of trial ``number``: the template, its parameters as ``--set`` values, its own
    folder, and no evaluation (the test split is never opened)."""
    run = p.request.run
    return replace(
        run,
        method=p.method,
        task=p.task,
        preset=p.identity["preset"],
        out=p.trial_dir(number),
        evaluate=False,
        quiet=True,
        resume=False,
        sets=[*run.sets, *(f"{k}={format_value(v)}" for k, v in params.items())],
    )


def objective(p: Plan) -> Any:
    import torch

    from vibench.engine.train import train

    def run_trial(trial: Any) -> float:
        import optuna

        params = {name: param.suggest(trial) for name, param in p.space.items()}
        run = trial_request(p, trial.number, params)
        trial.set_user_attr("trial_dir", str(run.out))
        trial.set_user_attr("threads", torch.get_num_threads())
        try:
            result = train(run, progress=TrialProgress(trial))
        except optuna.TrialPruned:
            raise
        except Exception as exc:
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}")
            raise
        trial.set_user_attr("run_dir", str(result.run_dir))
        if result.interrupted:
            raise KeyboardInterrupt
        if result.best_error is None:
            raise VibenchError(f"{result.run_dir}: no epoch has a finite validation error")
        trial.set_user_attr("best_epoch", result.best_epoch)
        return float(result.best_error)

    return run_trial


def _say(p: Plan, text: str) -> None:
    if not p.request.quiet:
        print(text, file=sys.stderr, flush=True)


def trial_line(t: Any) -> str:
    params = ", ".join(f"{k}={shown_value(v)}" for k, v in t.params.items())
    state = t.state.name.lower()
    if state == "complete":
        what = f"{t.value:.6g} (epoch {t.user_attrs.get('best_epoch')})"
    elif state == "fail":
        what = "failed: " + str(t.user_attrs.get("error") or "killed or stale (no heartbeat)")
    else:
        what = state
    return f"trial {t.number}: {what}; {params}"


def run_worker(p: Plan, worker: int, threads: int | None, share: int) -> list[int]:
    """One process's ``share`` of the missing trials; it also stops once the study holds
    ``--trials`` finished ones (other machines may work on the same storage). Returns the
    numbers of the trials it finished."""
    optuna = require_optuna()
    import torch

    if threads is not None:
        torch.set_num_threads(threads)
    study = open_study(p, create=True)
    done = count_finished(study)
    # a different sampler stream per worker and per re-run, so no one repeats earlier samples
    study.sampler = optuna.samplers.TPESampler(seed=p.request.run.seed * 1_000_003 + done * 101 + worker)
    if share <= 0 or done >= p.request.trials:
        return []
    cb = optuna.study.MaxTrialsCallback(p.request.trials, states=finished_states())
    numbers: list[int] = []

    def report(study: Any, trial: Any) -> None:
        numbers.append(trial.number)
        _say(p, trial_line(trial))

    study.optimize(
        objective(p), n_trials=share, timeout=p.request.timeout, catch=(Exception,), callbacks=[cb, report]
    )
    return numbers


def ray_trial(p: Plan, index: int, threads: int, deadline: float | None) -> dict[str, Any]:
    """The body of one ``--executor ray`` task: one trial (none once the ``--timeout`` deadline
    has passed or the study is full). Returns ``{"trials": [numbers]}`` or ``{"error": line}``."""
    import time

    if deadline is not None and time.time() >= deadline:
        return {"trials": []}
    try:
        return {"trials": run_worker(p, index, threads, 1)}
    except VibenchError as exc:
        return {"error": str(exc)}


def _on_ray(p: Plan, missing: int) -> None:
    """``missing`` trials as Ray tasks; this process prints each trial's line as its task ends."""
    from vibench.tune.ray_trials import run_on_ray

    study = open_study(p, create=False)

    def report(numbers: list[int]) -> None:
        trials = study.get_trials(deepcopy=False)
        for number in numbers:
            _say(p, trial_line(trials[number]))

    run_on_ray(p, missing, threads_per_job(p.request.jobs), cores(), ray_trial, report)


def _child(p: Plan, worker: int, threads: int, share: int) -> None:
    try:
        run_worker(p, worker, threads, share)
    except VibenchError as exc:
        print(f"error: worker {worker}: {exc}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        sys.exit(130)


@dataclass
class TuneResult:
    plan: Plan
    finished: int
    best: Any  # FrozenTrial or None
    preset_file: Path | None


def tune(req: TuneRequest) -> TuneResult:
    p = plan(req)
    optuna = require_optuna()
    study = open_study(p, create=True)  # checks the identity once, before any worker starts
    running = {t.number for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))}
    optuna.storages.fail_stale_trials(study)  # a killed process's running trial: failed, retried
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.FAIL,)):
        if t.number in running:
            _say(p, trial_line(t) + " (retried with its parameters)")
    done = count_finished(study)
    _say(p, f"study '{p.name}': {done} of {req.trials} trials finished; storage {p.storage_url}")
    missing = max(0, req.trials - done)
    shares = [missing // req.jobs + (i < missing % req.jobs) for i in range(req.jobs)]
    if req.executor == "ray":
        if missing:
            _on_ray(p, missing)
    elif req.jobs == 1:
        run_worker(p, 0, None, shares[0])
    elif missing:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        threads = threads_per_job(req.jobs)
        procs = [
            ctx.Process(target=_child, args=(p, i, threads, share), daemon=False)
            for i, share in enumerate(shares)
            if share
        ]
        for proc in procs:
            proc.start()
        for proc in procs:
            proc.join()
        bad = [i for i, proc in enumerate(procs) if proc.exitcode not in (0, None)]
        if any(procs[i].exitcode == 130 for i in bad):
            raise KeyboardInterrupt
        if bad:
            raise VibenchError(f"tuning workers {', '.join(map(str, bad))} failed (see above)")
    study = open_study(p, create=False)
    return TuneResult(p, count_finished(study), best_trial(study), write_best(p, study))


def best_trial(study: Any) -> Any:
    optuna = require_optuna()
    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    return min(done, key=lambda t: t.value) if done else None


def write_best(p: Plan, study: Any) -> Path | None:
    """``best.yaml`` beside the study: the best trial's parameters, usable as ``--set @FILE``."""
    from vibench.tune.preset import write_preset

    best = best_trial(study)
    if best is None:
        return None
    ident = p.identity
    comments = [
        f"vibench tune: study '{p.name}', best of {count_finished(study)} trials: trial "
        f"{best.number}, validation error {best.value:.6g} (epoch {best.user_attrs.get('best_epoch')})",
        f"method {ident['method']}, dataset {ident['dataset']}, task {ident['task']}, "
        f"preset {ident['preset']}, seed {ident['seed']}",
        "tuned with --set " + (" ".join(ident["sets"]) if ident["sets"] else "(none)"),
        f"use: vibench train -m {ident['method']} -d {ident['dataset']} --set @{p.preset_file}",
    ]
    p.folder.mkdir(parents=True, exist_ok=True)
    write_preset(p.preset_file, dict(best.params), comments)
    return p.preset_file
