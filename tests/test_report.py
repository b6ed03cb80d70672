"""`vibench report`: one self-contained HTML page, checked in a real headless Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("torch")

pytest.register_assert_rewrite("plot_fixtures")
from plot_fixtures import assert_non_trivial_png, one_line_error, run  # noqa: E402

pytest_plugins = ("plot_fixtures",)  # the tiny runs and example folder, trained once per session

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists()
                                        else None)


def chromium(page: Path, tmp_path: Path) -> tuple[Path, str, list[str]]:
    """Open ``page`` in headless Chromium: its screenshot, its DOM after scripts, and the console
    messages it logged."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (.ci/run installs it: apt-get install chromium)")
    shot = tmp_path / "shot.png"
    common = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
              "--no-first-run", "--disable-background-networking", "--disable-component-update",
              "--disable-sync", "--enable-logging=stderr", "--v=0", "--window-size=1200,1600"]
    out = []
    for k, extra in enumerate((["--screenshot=" + str(shot)], ["--dump-dom"])):
        proc = subprocess.run([*common, f"--user-data-dir={tmp_path / f'profile{k}'}", *extra,
                               page.resolve().as_uri()], capture_output=True, text=True,
                              timeout=180)
        assert proc.returncode == 0, proc.stderr[-2000:]
        out.append(proc)
    console = [ln for p in out for ln in p.stderr.splitlines() if ":CONSOLE" in ln]
    return shot, out[1].stdout, console


def test_console_errors_are_seen(tmp_path):
    """The check below can fail: a page with a script error is caught."""
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><p>hello</p><script>console.error('boom'); nope();</script>"
                   "</body></html>")
    _, dom, console = chromium(bad, tmp_path)
    assert "hello" in dom
    assert any("boom" in ln for ln in console) and any("nope" in ln for ln in console)


def test_report_of_a_runs_tree_in_chromium(runs, tmp_path):
    root = runs["bnn"].parents[4]
    out = tmp_path / "report.html"
    res = run("report", root, "--out", out)
    assert res.exit_code == 0, res.output
    text = out.read_text(encoding="utf-8")
    # self-contained: nothing to fetch, no scripts
    assert "<script" not in text and "<link" not in text and "<img" not in text
    assert not re.search(r'(src|href)="(https?:)?//', text)
    for anchor in ("tables", "trajectories", "curves", "robustness", "gates", "uncertainty",
                   "runs"):
        assert f'id="{anchor}"' in text, anchor
    assert text.count("<details>") == 3 and text.count("<svg") >= 6
    assert '&quot;method&quot;: &quot;ssf&quot;' in text  # the config, one click away

    shot, dom, console = chromium(out, tmp_path)
    assert console == [], console
    img = assert_non_trivial_png(shot, min_colours=20)
    assert img.shape[:2] == (1600, 1200)
    # the tables' text: methods and the values vibench table shows (3 decimals)
    records = json.loads((runs["imunet"] / "results.json").read_text())["records"]
    ate = next(r for r in records if r["metric"] == "ate")
    for fragment in ("bnn", "ssf", "imunet", f"{ate['rmse']:.3f}", "ATE translation [m], rmse",
                     "Training curves", "Fusion gates"):
        assert fragment in dom, fragment
    assert dom.count("<svg") == text.count("<svg")  # every figure parsed as SVG


def test_report_of_a_records_folder(example, tmp_path):
    out = tmp_path / "example.html"
    res = run("report", example, "--out", out, "-m", "ate")
    assert res.exit_code == 0, res.output
    text = out.read_text(encoding="utf-8")
    assert 'id="tables"' in text and 'id="trajectories"' in text and 'id="boxes"' in text
    assert 'id="curves"' not in text and 'id="runs"' not in text  # no runs there
    assert "MED" not in text  # only the metric asked for
    records = json.loads((example / "results.json").read_text())
    ate = [r for r in records if r["metric"] == "ate"]
    methods = sorted({r["method"] for r in ate})
    # mean ± std over the three seeds, as vibench table writes it
    first = [r["rmse"] for r in ate if r["method"] == methods[0] and r["sequence"] == ate[0]["sequence"]]
    assert f"{np.mean(first):.3f} ± {np.std(first, ddof=1):.3f}" in text
    assert text.count("<figure>") == 2 + 1  # one trajectory figure per sequence, one box plot


def test_report_notes_what_it_cannot_draw(example, tmp_path):
    folder = tmp_path / "moved"
    folder.mkdir()
    records = json.loads((example / "results.json").read_text())
    for r in records:
        r["estimate"] = str(tmp_path / "gone" / Path(r["estimate"]).name)
    (folder / "results.json").write_text(json.dumps(records))
    out = tmp_path / "r.html"
    assert run("report", folder, "--out", out).exit_code == 0
    text = out.read_text(encoding="utf-8")
    assert "the estimate files of the records are not there" in text
    assert "<table>" in text


def test_report_bad_input(tmp_path):
    out = tmp_path / "r.html"
    one_line_error(run("report", tmp_path / "nowhere", "--out", out), "nowhere", "no such folder")
    empty = tmp_path / "empty"
    empty.mkdir()
    one_line_error(run("report", empty, "--out", out), "no runs", "no result records")
    (empty / "results.json").write_text("[{")
    one_line_error(run("report", empty, "--out", out), "results.json:1", "not valid JSON")
    one_line_error(run("report", empty / "results.json", "--out", out), "not a folder")
    assert not out.exists() and not list(tmp_path.glob(".r.html*"))
