"""A run knows the code that made it: ``config.json``'s ``code`` (vibench's version and commit with
a dirty flag, the method's distribution and version, a hash of each source module), shown by
``bench status``; a bench after a change to a plugin method's source refuses to reuse its runs,
naming the difference, or reuses them on purpose (said in the output, status and table), or
trains them again."""

from __future__ import annotations

import importlib
import json
import subprocess
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("torch")

from typer.testing import CliRunner  # noqa: E402

from conftest import SMALL_SYNTHETIC  # noqa: E402
from vibench import plugins  # noqa: E402
from vibench.bench import state  # noqa: E402
from vibench.cli import app  # noqa: E402
from vibench.engine.runs import code as code_identity  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DIST, HOOKS, IMPL = "vibench-stalecheck", "vibench_stalecheck", "vibench_stalecheck_impl"

GRID = """
name: code
seeds: [0]
datasets: {synthetic: [default]}
set: {image_size: 16, eval_batch_size: 64}
methods:
  plug-mean: {}
"""

HOOK_MODULE = f"""
from vibench import hookimpl

@hookimpl
def register_methods(register):
    register("plug-mean", "{IMPL}:PlugMean", summary="a plugin's mean pose", tasks=("apr",),
             inputs=("camera",))
"""


def impl_source(edition: int) -> str:
    return textwrap.dedent(
        f'''
        from vibench.methods.references import MeanPose


        class PlugMean(MeanPose):
            """The plugin author's own model, edition {edition}."""
        '''
    )


@pytest.fixture
def plugin_bench(tmp_path, monkeypatch):
    """A plugin distribution on the path of this process and of the bench's children, and a
    small synthetic dataset."""
    site = tmp_path / "site"
    site.mkdir()
    (site / f"{HOOKS}.py").write_text(textwrap.dedent(HOOK_MODULE))
    (site / f"{IMPL}.py").write_text(impl_source(1))
    info = site / "vibench_stalecheck-1.0.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {DIST}\nVersion: 1.0.0\n")
    (info / "entry_points.txt").write_text(f"[vibench]\n{HOOKS} = {HOOKS}\n")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("PYTHONPATH", f"{site}:{ROOT}")  # the children import the same code
    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", DIST)
    user = tmp_path / "datasets.yaml"
    user.write_text(SMALL_SYNTHETIC.format(root=tmp_path / "synthetic"))
    monkeypatch.setenv("VIBENCH_DATASETS", str(user))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    importlib.invalidate_caches()
    plugins.reset()
    code_identity.forget()
    (tmp_path / "exp.yaml").write_text(GRID)
    return tmp_path, site


def bench(*args: str):
    return CliRunner().invoke(app, ["bench", *args])


def test_a_plugin_methods_changed_source_makes_its_finished_run_stale(plugin_bench):
    tmp, site = plugin_bench
    exp, out = tmp / "exp.yaml", tmp / "out"
    res = bench(str(exp), "--out", str(out), "--plain")
    assert res.exit_code == 0, res.output
    (run,) = [p.parent for p in out.rglob("results.json")]
    code = json.loads((run / "config.json").read_text())["code"]
    assert code["method"]["distribution"] == DIST and code["method"]["version"] == "1.0.0"
    assert code["method"]["module"] == IMPL and len(code["method"]["source_hash"]) == 16
    assert IMPL in code["modules"] and "vibench.engine.train" in code["modules"]
    assert not any(m.startswith(("vibench.cli", "vibench.bench")) for m in code["modules"])
    assert set(code["vibench"]) == {"version", "commit", "dirty"}
    assert state.code_differences(run) == []
    status = bench("status", str(out)).stdout
    assert f"{DIST} 1.0.0 #{code['method']['source_hash'][:8]}" in status
    assert "code: 1 done" in status

    # the same code: reused, nothing trained
    assert "0 run now, 1 already done" in bench(str(exp), "--out", str(out), "--plain").stderr

    # the plugin author edits the model between two bench calls: the bench refuses the old run
    (site / f"{IMPL}.py").write_text(impl_source(2))
    code_identity.forget()
    res = bench(str(exp), "--out", str(out), "--plain")
    assert res.exit_code == 1
    assert "1 finished run(s) were made by other code than now" in res.stderr
    assert f"synthetic/default/apr/plug-mean/seed-0 ({IMPL} changed)" in res.stderr
    assert "--accept-stale" in res.stderr and "--rerun-stale" in res.stderr
    assert "code: 1 stale" in bench("status", str(out)).stdout

    # reused on purpose: said in the output, in bench status and in the table
    res = bench(str(exp), "--out", str(out), "--plain", "--accept-stale")
    assert res.exit_code == 0, res.output
    assert (
        "stale, reused (--accept-stale): synthetic/default/apr/plug-mean/seed-0: "
        f"made by other code ({IMPL} changed)" in res.stderr
    )
    status = bench("status", str(out)).stdout
    assert "code: 1 done" in status and "stale, reused (--accept-stale)" in status
    table = CliRunner().invoke(app, ["table", str(out), "--metric", "ate"])
    assert table.exit_code == 0, table.output
    assert "| plug-mean (stale code) |" in table.stdout and "reused with --accept-stale" in table.stdout
    # accepted once, it stays accepted while the difference is the same
    assert "0 run now, 1 already done" in bench(str(exp), "--out", str(out), "--plain").stderr

    # trained again: the old files kept aside, the new run made by the code of now
    res = bench(str(exp), "--out", str(out), "--plain", "--rerun-stale")
    assert res.exit_code == 0, res.output
    assert "1 run now, 0 already done" in res.stderr and "trained again (--rerun-stale)" in res.stderr
    assert (run / ".stale-1" / "results.json").exists() and (run / "results.json").exists()
    assert state.code_differences(run) == [] and state.stale_accepted(run) is None
    assert "(stale code)" not in CliRunner().invoke(app, ["table", str(out), "--metric", "ate"]).stdout
    assert "0 run now, 1 already done" in bench(str(exp), "--out", str(out), "--plain").stderr


def test_a_run_without_a_code_record_is_stale(plugin_bench, tmp_path):
    assert code_identity.differences(None) == ["code not recorded (a run from before vibench recorded it)"]
    assert code_identity.differences({"vibench": {"version": "0.0.1"}, "method": {}, "modules": {}}) == [
        f"vibench 0.0.1 -> {__import__('vibench').__version__}"
    ]
    gone = {
        "vibench": {"version": __import__("vibench").__version__},
        "method": {},
        "modules": {"nowhere.x": "0"},
    }
    assert code_identity.differences(gone) == ["nowhere.x is gone"]


def test_git_state_says_dirty_for_changed_and_untracked_files(tmp_path):
    pkg = tmp_path / "repo" / "pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (tmp_path / "repo" / "README").write_text("x")

    def git(*args: str) -> None:
        subprocess.run(["git", *args], cwd=tmp_path / "repo", check=True, capture_output=True)

    assert code_identity.git_state(pkg) == (None, None)  # not a checkout
    git("init", "-q")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x")
    commit, dirty = code_identity.git_state(pkg)
    assert commit and len(commit) == 40 and dirty is False
    (tmp_path / "repo" / "README").write_text("changed outside the package")
    assert code_identity.git_state(pkg)[1] is False  # only the package's files count
    (pkg / "new_module.py").write_text("x = 1\n")  # untracked code runs too
    assert code_identity.git_state(pkg) == (commit, True)
    assert code_identity.commit_text(commit, True) == commit + "-dirty"


def test_the_record_leaves_out_only_modules_that_do_not_decide_numbers():
    """A change to how records are rendered or data fetched must not make finished runs stale; a
    change to samples, models or evaluation must."""
    import importlib

    from vibench.engine.runs import code

    for name in (
        "vibench.data.fetch.download",
        "vibench.results.table",
        "vibench.results.stats",
        "vibench.samples.datasets",
        "vibench.results.record",
        "vibench.evaluation.evaluate",
        "vibench.terminal.untrusted",
        "vibench.engine.runs.code",
    ):
        importlib.import_module(name)
    recorded = code.loaded_modules(("vibench",))
    for left_out in (
        "vibench.data.fetch.download",
        "vibench.results.table",
        "vibench.results.stats",
        "vibench.engine.runs.code",
        "vibench.terminal.untrusted",
    ):
        assert left_out not in recorded, left_out
    for kept in (
        "vibench.samples.datasets",
        "vibench.results.record",
        "vibench.evaluation.evaluate",
        "vibench.nn.model",
        "vibench.engine.train",
    ):
        importlib.import_module(kept)
        assert kept in code.loaded_modules(("vibench",)), kept
