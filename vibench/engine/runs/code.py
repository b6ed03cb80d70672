"""The code that made a run, recorded beside its configuration (``config.json``'s ``code``).

A run's configuration hash (:mod:`vibench.identity`) says *what* was run; this module
says *with which code*: vibench's version and git commit with a dirty flag, the method's plugin
distribution and version, and a hash of every source module of vibench and of the method's
package the run had imported when it started training (``modules``: module name -> hash of its
file). ``source_hash`` is one hash over the method's own modules (its plugin package; for a
built-in method, :mod:`vibench.methods` and :mod:`vibench.nn`), the short name of the method's
code where no version says it.

:func:`differences` compares a recorded ``code`` with the code importable now, module by module,
and names each difference (``vibench_xattn.model changed``, ``vibench-xattn 0.1.0 -> 0.2.0``);
the bench reuses a finished run only when there is none (see :mod:`vibench.bench.state`). The
commit alone is not a difference: the files decide. Modules that do not decide a run's numbers
(the command line, the bench's own driver, plots, tuning, terminal output) are left out.

Plain Python (hashlib, importlib, git through subprocess): the bench's parent process checks
runs with it without importing torch.
"""

from __future__ import annotations

import hashlib
import importlib.util
import subprocess
import sys
from functools import cache
from pathlib import Path
from typing import Any

#: vibench modules that do not decide a run's numbers: never recorded, never a difference --
#: the command line and the bench's driver, plots, tuning, terminal output, downloads (a fetched
#: file is checked by its checksum, not by the code that fetched it), what renders and compares
#: finished runs' records (tables, formats, labels, statistics), and this record itself
NOT_NUMBERS = (
    "vibench.cli",
    "vibench.bench",
    "vibench.plot",
    "vibench.tune",
    "vibench.terminal",
    "vibench.scaffold",
    "vibench.quickstart",
    "vibench.testing",
    "vibench.data.fetch",
    "vibench.results.table",
    "vibench.results.formats",
    "vibench.results.labels",
    "vibench.results.comparison",
    "vibench.results.views",
    "vibench.results.stats",
    "vibench.results.calibration",
    "vibench.results.paper",
    "vibench.engine.runs.code",
)
#: built-in methods' own code (their ``source_hash``)
BUILTIN_METHOD_CODE = ("vibench.methods", "vibench.nn")
PACKAGE_DIR = Path(__file__).resolve().parents[1]


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_state(package: Path = PACKAGE_DIR) -> tuple[str | None, bool | None]:
    """(commit, dirty) of the git checkout ``package`` (vibench's folder) is in: dirty when its
    files differ from that commit -- changed, staged or untracked (not ignored) files under the
    package. (None, None) outside a git checkout, or where the package is not tracked in it."""
    commit = _git(["rev-parse", "HEAD"], package)
    if commit is None or _git(["ls-files", "--error-unmatch", "__init__.py"], package) is None:
        return None, None
    status = _git(["status", "--porcelain", "--untracked-files=normal", "--", "."], package)
    return commit.strip(), (None if status is None else bool(status.strip()))


def commit_text(commit: str | None, dirty: bool | None) -> str | None:
    """``<sha>`` or ``<sha>-dirty`` (config.json's ``git_commit``); None without a commit."""
    if commit is None:
        return None
    return commit + ("-dirty" if dirty else "")


def file_hash(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def _decides_numbers(name: str) -> bool:
    return not any(name == p or name.startswith(p + ".") for p in NOT_NUMBERS)


def _under(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def loaded_modules(packages: tuple[str, ...]) -> dict[str, str]:
    """Module name -> hash of its source file, for the imported modules of ``packages`` (top-level
    package names) that decide numbers."""
    out = {}
    for name, module in list(sys.modules.items()):
        path = getattr(module, "__file__", None)
        if not path or not str(path).endswith(".py") or name.partition(".")[0] not in packages:
            continue
        if _decides_numbers(name):
            try:
                out[name] = file_hash(path)
            except OSError:
                continue
    return dict(sorted(out.items()))


def source_hash(modules: dict[str, str], own: tuple[str, ...]) -> str:
    """One hash of the ``own`` modules' hashes (the method's code)."""
    text = "\n".join(f"{k}:{v}" for k, v in sorted(modules.items()) if _under(k, own))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def code_record(spec: Any, cls: type) -> dict[str, Any]:
    """``config.json``'s ``code`` for method ``spec`` (a registry spec) whose class is ``cls``,
    from the modules imported so far (call it once the model is built)."""
    from vibench import __version__

    package = cls.__module__.partition(".")[0]
    own = BUILTIN_METHOD_CODE if package == "vibench" else (package,)
    modules = loaded_modules(tuple(dict.fromkeys(("vibench", package))))
    commit, dirty = git_state()
    return {
        "vibench": {"version": __version__, "commit": commit, "dirty": dirty},
        "method": {
            "name": spec.name,
            "distribution": spec.source,
            "version": spec.version,
            "module": cls.__module__,
            "source_hash": source_hash(modules, own),
        },
        "modules": modules,
    }


@cache
def _current_file(name: str) -> str | None:
    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError, AttributeError):
        return None
    origin = getattr(found, "origin", None)
    return origin if origin and origin.endswith(".py") else None


@cache
def _current_hash(name: str) -> str | None:
    path = _current_file(name)
    try:
        return file_hash(path) if path else None
    except OSError:
        return None


def forget() -> None:
    """Drop the cached look-ups (the files, and the installed distributions, may have changed
    since)."""
    _current_file.cache_clear()
    _current_hash.cache_clear()
    _current_versions.cache_clear()


@cache
def _current_versions() -> tuple[str, dict[str, str]]:
    from vibench import __version__
    from vibench.plugins import get_plugins, normalize_dist_name

    return __version__, {normalize_dist_name(i.name): i.version for i in get_plugins().infos}


def differences(code: dict[str, Any] | None, *, limit: int = 3) -> list[str]:
    """What differs between the code a run recorded (``config.json``'s ``code``) and the code
    importable now: versions of vibench and of the method's distribution, and each recorded
    module whose file changed or is gone (at most ``limit`` named, then a count). A run that
    recorded none: ``["code not recorded"]``."""
    if not isinstance(code, dict) or not isinstance(code.get("modules"), dict):
        return ["code not recorded (a run from before vibench recorded it)"]
    from vibench.plugins import normalize_dist_name

    version, plugins = _current_versions()
    out = []
    was = (code.get("vibench") or {}).get("version")
    if was != version:
        out.append(f"vibench {was} -> {version}")
    method = code.get("method") or {}
    dist = str(method.get("distribution") or "")
    if dist and dist != "vibench":
        now = plugins.get(normalize_dist_name(dist))
        if now != method.get("version"):
            out.append(f"{dist} {method.get('version')} -> {now or 'not installed'}")
    changed = []
    for name, digest in sorted(code["modules"].items()):
        now_hash = _current_hash(name)
        if now_hash != digest:
            changed.append(f"{name} {'changed' if now_hash else 'is gone'}")
    out += changed[:limit]
    if len(changed) > limit:
        out.append(f"{len(changed) - limit} more module(s) changed")
    return out


def code_text(code: dict[str, Any] | None) -> str:
    """One short line: ``vibench 0.1.0 1b6bf25c3d-dirty; vibench-xattn 0.1.0 #3fa2c0d1``."""
    if not isinstance(code, dict):
        return "not recorded"
    v = code.get("vibench") or {}
    commit = v.get("commit")
    text = f"vibench {v.get('version')}" + (
        f" {commit[:10]}{'-dirty' if v.get('dirty') else ''}" if commit else ""
    )
    m = code.get("method") or {}
    if m.get("distribution") and m.get("distribution") != "vibench":
        text += f"; {m.get('distribution')} {m.get('version')}"
    return text + f" #{str(m.get('source_hash') or '?')[:8]}"
