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

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)


def chromium(page: Path, tmp_path: Path) -> tuple[Path, str, list[str]]:
    """Open ``page`` in headless Chromium: its screenshot, its DOM after scripts, and the console
    messages it logged."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (.ci/run installs it: apt-get install chromium)")
    shot = tmp_path / "shot.png"
    common = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-logging=stderr",
        "--v=0",
        "--window-size=1200,1600",
    ]
    out = []
    for k, extra in enumerate((["--screenshot=" + str(shot)], ["--dump-dom"])):
        proc = subprocess.run(
            [*common, f"--user-data-dir={tmp_path / f'profile{k}'}", *extra, page.resolve().as_uri()],
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        out.append(proc)
    console = [ln for p in out for ln in p.stderr.splitlines() if ":CONSOLE" in ln]
    return shot, out[1].stdout, console


def test_console_errors_are_seen(tmp_path):
    """The check below can fail: a page with a script error is caught."""
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><p>hello</p><script>console.error('boom'); nope();</script></body></html>")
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
    for anchor in ("tables", "trajectories", "curves", "robustness", "gates", "uncertainty", "runs"):
        assert f'id="{anchor}"' in text, anchor
    assert text.count("<details>") == 3 and text.count("<svg") >= 6
    assert "&quot;method&quot;: &quot;ssf&quot;" in text  # the config, one click away

    shot, dom, console = chromium(out, tmp_path)
    assert console == [], console
    img = assert_non_trivial_png(shot, min_colours=20)
    assert img.shape[:2] == (1600, 1200)
    # the tables' text: methods and the values vibench table shows (3 decimals)
    records = json.loads((runs["imunet"] / "results.json").read_text())["records"]
    ate = next(r for r in records if r["metric"] == "ate")
    for fragment in (
        "bnn",
        "ssf",
        "imunet",
        f"{ate['rmse']:.3f}",
        "ATE translation [m], rmse",
        "Training curves",
        "Fusion gates",
    ):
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


# ----------------------------------------------------------------------------- statistics

SEQUENCES = ("S1", "S2")


def _bench_run(out: Path, task: str, method: str, seed: int, ate: dict[str, float]) -> None:
    """A run folder of a bench (``<method>-<hash>/<dataset>/<split>/<task>/<method>/seed-<n>``)
    as ``vibench bench`` leaves it: config.json and results.json of ATE translation. concat
    starts from posenet's run of its seed, as a fusion method does."""
    run_dir = out / f"{method}-0123456789" / "synthetic" / "default" / task / method / f"seed-{seed}"
    run_dir.mkdir(parents=True)
    config = {
        "method": method,
        "method_source": "vibench",
        "dataset": "synthetic",
        "split": "default",
        "task": task,
        "seed": seed,
        "engine": {"lr": 3e-4, "epochs": 1},
        "options": (
            {"init_visual": f"{out}/posenet-0123456789/synthetic/default/apr/posenet/seed-{seed}"}
            if method == "concat"
            else {}
        ),
        "dataset_fingerprint": "abc",
    }
    (run_dir / "config.json").write_text(json.dumps(config))
    records = [
        {
            "estimate": str(run_dir / "predictions" / f"{seq}.tum"),
            "sequence": seq,
            "label": seq,
            "method": method,
            "dataset": "synthetic",
            "task": task,
            "seed": seed,
            "metric": "ate",
            "quantity": "translation",
            "unit": "m",
            "primary_stat": "rmse",
            "rmse": value,
            "align": "se3",
            "sync": "nearest",
            "max_diff": 0.01,
        }
        for seq, value in ate.items()
    ]
    (run_dir / "results.json").write_text(
        json.dumps({"method": method, "task": task, "seed": seed, "records": records})
    )


#: ATE rmse per seed (0, 1, 2) and sequence: concat halves posenet's error; vinet is imunet's
#: within noise (its gain interval includes 1); flownet is only in seeds 0 and 1.
BENCH = {
    ("apr", "posenet"): {"S1": (1.0, 1.2, 0.8), "S2": (2.0, 2.0, 2.2)},
    ("apr", "concat"): {"S1": (0.5, 0.6, 0.4), "S2": (1.0, 1.0, 1.1)},
    ("rpr", "imunet"): {"S1": (1.0, 1.2, 0.8), "S2": (2.0, 1.8, 2.2)},
    ("rpr", "flownet"): {"S1": (3.0, 3.2), "S2": (4.0, 4.4)},
    ("rpr", "vinet"): {"S1": (1.1, 1.0, 0.9), "S2": (2.1, 1.9, 2.2)},
}


@pytest.fixture
def bench_folder(tmp_path):
    out = tmp_path / "bench"
    for (task, method), values in BENCH.items():
        for seed in range(len(values["S1"])):
            _bench_run(out, task, method, seed, {s: values[s][seed] for s in SEQUENCES})
    (out / "bench.json").write_text(json.dumps({"experiment": "smoke.yaml", "name": "smoke", "runs": []}))
    return out


def _tables_part(text: str) -> str:
    return text[text.index('id="tables"') : text.index('id="runs"')]


def test_report_of_a_bench_folder_shows_intervals_average_and_comparisons(bench_folder, tmp_path):
    from scipy import stats as sps

    out = tmp_path / "bench.html"
    res = run("report", bench_folder, "--out", out)
    assert res.exit_code == 0, res.output
    text = out.read_text(encoding="utf-8")
    assert "14 run(s), 28 result record(s)" in text and text.count("<details>") == 14
    part = _tables_part(text)
    # the 95 % t-interval of a cell's mean: 1.0 +- t(0.975, 2) * 0.2 / sqrt(3)
    half = sps.t.ppf(0.975, 2) * 0.2 / np.sqrt(3)
    assert f'<td class="num worst">1.000 ± 0.200 [{1 - half:.3f}, {1 + half:.3f}]</td>' in part
    assert "95% t-interval of the mean over runs" in part
    # the average over sequences: per seed the mean over S1 and S2, then over seeds
    assert part.count('<th class="avg">average over sequences</th>') == 2  # apr, rpr
    avg = [np.mean([BENCH[("apr", "concat")][s][k] for s in SEQUENCES]) for k in range(3)]
    assert f"{np.mean(avg):.3f} ± {np.std(avg, ddof=1):.3f} [" in part
    # flownet has two seeds where the others have three
    assert "<th>flownet †</th>" in part
    # apr: concat started from posenet's runs, so its seeds pair with them: half the error in
    # every seed, exactly (exact sign-flip p 0.25, the least 3 seeds can give)
    assert "gain vs posenet" in part
    assert (
        '<th>concat</th><td class="num">2.00x [2.00, 2.00]</td><td class="num">0.25</td>'
        '<td class="num">3/3</td><td class="num">3 paired</td><td class="num"></td>'
    ) in part
    # rpr: against imunet (vinet, independent runs, within noise: n.s.) and against flownet
    assert "gain vs imunet" in part and "gain vs flownet" in part
    vinet = re.search(
        r'<th>vinet</th><td class="num ns">([\d.]+)x \[([\d.]+), ([\d.]+)\] n\.s\.'
        r'</td><td class="num ns">([\d.]+)</td><td class="num ns">3/9</td>'
        r'<td class="num ns">3 vs 3</td><td class="num ns">(\d+)</td>',
        part,
    )
    assert vinet, part
    gain, low, high, p_exact, needed = map(float, vinet.groups())
    imunet, vi = BENCH[("rpr", "imunet")], BENCH[("rpr", "vinet")]

    def log_means(values, seeds=3):
        return np.log([np.mean([values[q][k] for q in SEQUENCES]) for k in range(seeds)])

    want = np.exp(log_means(imunet).mean() - log_means(vi).mean())
    assert gain == pytest.approx(want, abs=0.005) and low < 1.0 < high and needed > 3
    assert "not significant at 5% after Holm&#x27;s correction" in part
    # imunet against flownet: Welch on imunet's 3 seeds and flownet's 2
    flownet = BENCH[("rpr", "flownet")]
    want = np.exp(log_means(flownet, 2).mean() - log_means(imunet).mean())
    assert f'<th>imunet</th><td class="num">{want:.2f}x [' in part
    # flownet against imunet: 0.41x, p 0.029 by its own test, not significant after Holm's
    # correction over the two rows of that table
    assert re.search(
        r'<th>flownet</th><td class="num ns">0\.41x \[0\.24, 0\.69\] n\.s\.</td>'
        r'<td class="num ns">0\.10</td><td class="num ns">0/6</td>'
        r'<td class="num ns">2 vs 3</td>',
        part,
    )
    assert part.count("gain vs") == 3

    # --baseline replaces the defaults; a name no record has is a one-line error, nothing written
    res = run("report", bench_folder, "--out", out, "--baseline", "concat")
    assert res.exit_code == 0, res.output
    part = _tables_part(out.read_text(encoding="utf-8"))
    assert "gain vs concat" in part
    assert "gain vs posenet" not in part and "gain vs imunet" not in part
    assert '<th>posenet</th><td class="num">0.50x [0.50, 0.50]</td>' in part  # paired too
    other = tmp_path / "other.html"
    one_line_error(
        run("report", bench_folder, "--out", other, "--baseline", "posent"),
        "no records have method 'posent'",
        "did you mean 'posenet'?",
    )
    assert not other.exists()


def test_report_of_single_runs_has_no_intervals(bench_folder, tmp_path):
    for seed_dir in bench_folder.glob("*/*/*/*/*/seed-[12]"):
        shutil.rmtree(seed_dir)
    out = tmp_path / "one.html"
    assert run("report", bench_folder, "--out", out).exit_code == 0
    part = _tables_part(out.read_text(encoding="utf-8"))
    assert "t-interval" not in part and "average over sequences" not in part and "±" not in part
    assert (
        '<th>posenet</th><td class="num worst">1.000</td><td class="num worst">2.000</td></tr>'
    ) in part  # seed 0 alone
    assert "no paired comparison with posenet: one run per cell (it needs several seeds)" in part
    assert "gain vs" not in part


def test_one_note_per_cause_naming_its_subjects():
    from vibench.plot.page import Page

    page = Page("t")
    for metric in ("ate", "are", "med"):
        page.note("no paired comparison with posenet: one run per cell (it needs several seeds)", metric)
    page.note("the estimate files of the records are not there", "synthetic S1")
    page.note("plain")
    text = page.html()
    assert text.count('class="note"') == 3
    assert "ate, are, med: no paired comparison with posenet: one run per cell" in text
    assert "synthetic S1: the estimate files of the records are not there" in text
    assert "max-width:min(1800px,96vw)" in text  # the page uses a wide screen's width
