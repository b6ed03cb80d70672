"""Where a study lives: Optuna's RDB storage (sqlite in the study folder by default, or a database
server's URL), with a retry of trials whose worker died and, for sqlite, an exclusive claim of a
trial so that two workers never train the same one."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from vibench.errors import VibenchError

if TYPE_CHECKING:
    from optuna.storages import RDBStorage

INSTALL_HINT = 'vibench tune needs Optuna: pip install "vibench[tune]" (or: pip install optuna)'


def require_optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise VibenchError(INSTALL_HINT) from None
    import warnings

    optuna.logging.set_verbosity(optuna.logging.ERROR)  # vibench prints one line per trial
    # heartbeats and stale-trial retries are "experimental" in Optuna since 2.8; used as documented
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def sqlite_url(folder: Path) -> str:
    return f"sqlite:///{(folder / 'study.db').resolve()}"


def storage(url: str, heartbeat: int) -> Any:
    optuna = require_optuna()
    from optuna.storages import RDBStorage

    try:  # Optuna >= 4.9
        from optuna.storages import RetryHeartbeatStaleTrialCallback

        # the keyword differs between Optuna versions: passed on as **retry
        retry: dict[str, Any] = {
            "heartbeat_stale_trial_callback": RetryHeartbeatStaleTrialCallback(max_retry=1)
        }
    except ImportError:
        from optuna.storages import RetryFailedTrialCallback

        retry = {"failed_trial_callback": RetryFailedTrialCallback(max_retry=1)}
    kwargs: dict[str, Any] = {}
    cls = RDBStorage
    if url.startswith("sqlite"):
        kwargs["connect_args"] = {"timeout": 60}  # parallel workers wait for the file lock
        cls = sqlite_storage_class()
    try:
        return cls(
            url, engine_kwargs=kwargs, heartbeat_interval=heartbeat, grace_period=2 * heartbeat, **retry
        )
    except (optuna.exceptions.OptunaError, ImportError, ValueError) as exc:
        raise VibenchError(f"`storage={url}`: cannot open ({str(exc).splitlines()[0]})") from None
    except Exception as exc:  # SQLAlchemy's errors: bad URL, missing driver, no server
        raise VibenchError(
            f"`storage={url}`: cannot open ({type(exc).__name__}: {str(exc).splitlines()[0]})"
        ) from None


def sqlite_storage_class() -> type[RDBStorage]:
    """An RDB storage whose claim of a trial (``set_trial_state_values`` to RUNNING) holds an
    exclusive lock on a file beside the sqlite database: sqlite ignores ``SELECT ... FOR
    UPDATE``, so two workers starting at once could both claim the same enqueued (WAITING)
    trial -- one then trained into a run folder the other held (seen with two Ray tasks).
    Under the lock the second worker sees RUNNING and Optuna moves it to another trial."""
    import fcntl

    from optuna.storages import RDBStorage
    from optuna.trial import TrialState

    class LockedSqliteStorage(RDBStorage):
        def __init__(self, url: str, **kw: Any) -> None:
            super().__init__(url, **kw)
            path = url[len("sqlite:///") :] if url.startswith("sqlite:///") else ""
            self._claim_lock = f"{path}.claim.lock" if path and path != ":memory:" else None

        def set_trial_state_values(self, trial_id: int, state: Any, values: Any = None) -> bool:
            if state != TrialState.RUNNING or self._claim_lock is None:
                return super().set_trial_state_values(trial_id, state, values)
            with open(self._claim_lock, "a") as handle:
                fcntl.flock(handle, fcntl.LOCK_EX)
                try:
                    if self.get_trial(trial_id).state != TrialState.WAITING:
                        return False
                    return super().set_trial_state_values(trial_id, state, values)
                finally:
                    fcntl.flock(handle, fcntl.LOCK_UN)

    return LockedSqliteStorage
