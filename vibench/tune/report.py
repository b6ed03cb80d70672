"""``vibench tune show``: a study's best trials, parameter importances and history."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from vibench.errors import VibenchError
from vibench.tune.storage import require_optuna, sqlite_url, storage
from vibench.tune.study import best_trial


def load(
    study: str, *, storage_url: str | None = None, out: str = "tune", heartbeat: int = 60
) -> tuple[Any, str]:
    """The study named by a folder (holding ``study.db``) or by its name (under ``out``, or in
    ``storage_url``). Returns (study, storage URL)."""
    optuna = require_optuna()
    folder = Path(study) if Path(study).is_dir() else Path(out) / study
    name = folder.name
    if storage_url is None:
        if not (folder / "study.db").is_file():
            raise VibenchError(
                f"no study at {folder} (no study.db there); pass the study folder, "
                "or the `storage` URL of a study kept elsewhere"
            )
        storage_url = sqlite_url(folder)
    try:
        return optuna.load_study(study_name=name, storage=storage(storage_url, heartbeat)), storage_url
    except KeyError:
        names = [s.study_name for s in optuna.get_all_study_summaries(storage_url)]
        raise VibenchError(
            f"no study named '{name}' in {storage_url} (studies there: {', '.join(names) or 'none'})"
        ) from None


def importances(study: Any) -> tuple[dict[str, float], str | None]:
    """optuna.importance's default evaluator; (``{}``, why) where it cannot say."""
    optuna = require_optuna()
    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if len(done) < 2:
        return {}, f"needs at least 2 complete trials ({len(done)} so far)"
    try:
        return dict(optuna.importance.get_param_importances(study)), None
    except (ValueError, RuntimeError) as exc:
        return {}, str(exc).splitlines()[0]


def summary(study: Any, top: int = 5) -> dict[str, Any]:
    """Everything ``tune show`` prints, as plain data (``--json``)."""
    trials = study.get_trials(deepcopy=False)
    history, best_so_far = [], math.inf
    for t in trials:
        value = t.value if t.state.name == "COMPLETE" else None
        if value is not None:
            best_so_far = min(best_so_far, value)
        seconds = (
            (t.datetime_complete - t.datetime_start).total_seconds()
            if t.datetime_complete and t.datetime_start
            else None
        )
        last_epoch = max(t.intermediate_values) if t.intermediate_values else None
        history.append(
            {
                "trial": t.number,
                "state": t.state.name.lower(),
                "value": value,
                "best_so_far": None if math.isinf(best_so_far) else best_so_far,
                "epochs": last_epoch,
                "seconds": seconds,
                "params": dict(t.params),
                "run_dir": t.user_attrs.get("run_dir") or t.user_attrs.get("trial_dir"),
                "error": t.user_attrs.get("error"),
            }
        )
    complete = sorted((h for h in history if h["value"] is not None), key=lambda h: h["value"])
    counts: dict[str, int] = {}
    for h in history:
        counts[h["state"]] = counts.get(h["state"], 0) + 1
    imp, why = importances(study)
    best = best_trial(study)
    return {
        "study": study.study_name,
        "identity": study.user_attrs.get("vibench", {}),
        "counts": counts,
        "best": None if best is None else best.number,
        "best_trials": complete[:top],
        "importances": imp,
        "importances_note": why,
        "history": history,
    }


def print_summary(data: dict[str, Any], out: Any) -> None:
    from rich.table import Table

    from vibench.tune.space import shown_value

    ident = data["identity"]
    states = ", ".join(f"{n} {s}" for s, n in sorted(data["counts"].items())) or "no trials"
    out.print(
        f"study {data['study']}: {ident.get('method')} on {ident.get('dataset')} "
        f"({ident.get('task')}), {states}; objective: validation error of the best epoch"
    )
    params = list(ident.get("space", {}))
    tab = Table(title="best trials", title_justify="left")
    for col in ["trial", "value", "epochs", *params, "run"]:
        tab.add_column(col, overflow="fold")
    for h in data["best_trials"]:
        tab.add_row(
            str(h["trial"]),
            f"{h['value']:.6g}",
            str(h["epochs"]),
            *(shown_value(h["params"][p]) if p in h["params"] else "" for p in params),
            str(h["run_dir"] or ""),
        )
    out.print(tab if data["best_trials"] else "no complete trials yet")
    if data["importances"]:
        imp = Table(title="parameter importances (optuna.importance)", title_justify="left")
        imp.add_column("parameter")
        imp.add_column("importance")
        for name, value in data["importances"].items():
            imp.add_row(name, f"{value:.3f}")
        out.print(imp)
    else:
        out.print(f"parameter importances: {data['importances_note']}")
    hist = Table(title="history", title_justify="left")
    for col in ("trial", "state", "value", "best so far", "epochs", "seconds"):
        hist.add_column(col)
    for h in data["history"]:
        hist.add_row(
            str(h["trial"]),
            h["state"] + (f" ({h['error']})" if h["error"] else ""),
            "" if h["value"] is None else f"{h['value']:.6g}",
            "" if h["best_so_far"] is None else f"{h['best_so_far']:.6g}",
            "" if h["epochs"] is None else str(h["epochs"]),
            "" if h["seconds"] is None else f"{h['seconds']:.1f}",
        )
    out.print(hist)
