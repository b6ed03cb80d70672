"""The Python API (issue #36): every example of docs/python-api.md runs, in order, in one empty
folder; `import vibench` loads neither numpy nor torch; the CLI's eval and train call the same
functions; what the API returns reads well."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "python-api.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


def test_the_page_has_an_example_for_each_call():
    code = "\n".join(_blocks())
    for name in (
        "read_trajectory",
        "write_trajectory",
        "to_evo",
        "from_evo",
        "inspect_trajectories",
        "evaluate",
        "to_frame",
        "save",
        "load_records",
        "table",
        "compare",
        "train",
        "open_run",
        "predict",
    ):
        assert f"{name}(" in code, f"docs/python-api.md shows no example of {name}"


def test_every_example_of_the_page_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    scope: dict[str, object] = {}
    for k, block in enumerate(_blocks()):
        try:
            exec(compile(block, f"docs/python-api.md block {k + 1}", "exec"), scope)
        except Exception as exc:  # name the block that broke
            raise AssertionError(f"block {k + 1} of docs/python-api.md failed: {exc!r}\n{block}") from exc
    out = capsys.readouterr().out
    assert "<Scores: 54 record(s) of 18 estimate(s); ate, med>" in out  # med: position, orientation
    assert "<Table: ate, 3 method x 2 sequence>" in out
    assert "<Comparison with mono-vo" in out
    assert re.search(r"Run\('runs/.+': imunet on tiny \(rpr\), seed 0, best epoch \d", out), out


def test_import_vibench_loads_neither_numpy_nor_torch():
    code = (
        "import sys, vibench; "
        "heavy = [m for m in ('numpy', 'torch', 'pandas', 'scipy') if m in sys.modules]; "
        "print(heavy); assert not heavy; "
        "vibench.hookimpl; vibench.__version__; "
        "assert 'numpy' not in sys.modules"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert sorted(dir(__import__("vibench"))) == sorted(__import__("vibench").__all__)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        __import__("vibench").nothing  # noqa: B018


def test_the_cli_eval_and_train_are_callers_of_the_api():
    """One path, not two: the commands call the functions this page shows."""
    eval_src = (ROOT / "vibench" / "cli" / "eval.py").read_text()
    train_src = (ROOT / "vibench" / "cli" / "train.py").read_text()
    assert "from vibench.evaluation.scoring import score" in eval_src and "scores.save(" in eval_src
    assert "evaluate_files" not in eval_src and "EvalSettings" not in eval_src
    assert "RunRequest.of(" in train_src
    import vibench
    from vibench.evaluation.scoring import score

    assert vibench.evaluate is score


def test_api_errors_are_the_librarys_typed_errors_in_its_words(tmp_path):
    import vibench

    with pytest.raises(vibench.InputFileError, match="no such file"):
        vibench.read_trajectory(tmp_path / "absent.tum")
    with pytest.raises(vibench.VibenchError, match="unknown setting 'allign'") as err:
        vibench.evaluate(tmp_path, tmp_path, allign="se3")
    assert "--" not in str(err.value)
    with pytest.raises(vibench.VibenchError, match="unknown training setting 'epoch'"):
        vibench.train("imunet", "tiny", epoch=3)
