"""Tests of vibench.tables (pivot; Markdown, LaTeX, CSV) and the ``vibench table`` command."""

from __future__ import annotations

import io
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from conftest import compile_latex
from vibench.errors import UnknownNameError, VibenchError
from vibench.results import comparison, formats
from vibench.results import records as record_files
from vibench.results import table as tab

UNITS = {"translation": "m", "rotation": "deg", "position": "m", "orientation": "deg"}


def record(method: str, sequence: str, quantity: str, value: float | None, **extra: Any) -> dict[str, Any]:
    """A result record as ``vibench eval --format json`` writes it; ``value``: primary statistic."""
    metric = extra.pop("metric", "ate")
    primary = extra.pop("primary_stat", "median" if metric == "med" else "rmse")
    rec: dict[str, Any] = {
        "estimate": f"runs/{method}/{sequence}.tum",
        "label": sequence,
        "sequence": sequence,
        "method": method,
        "dataset": "euroc",
        "seed": None,
        "metric": metric,
        "quantity": quantity,
        "unit": UNITS[quantity],
        "primary_stat": primary,
        "align": "se3",
        "max_diff": 0.01,
        "sync": "nearest",
        "rmse": None,
        "mean": None,
        "median": None,
        "std": 0.0,
        "min": 0.0,
        "max": 1.0,
    }
    rec[primary] = value
    rec.update(extra)
    return rec


SEEDS_A = (0.10, 0.13, 0.19)  # mean 0.14, sample std sqrt(0.0021)
SEEDS_B = (0.20, 0.22, 0.24)  # mean 0.22, sample std 0.02


@pytest.fixture
def records() -> list[dict[str, Any]]:
    """Methods A, B x sequences MH_02 (3 seeds), MH_04 (1 run) of ATE translation and rotation."""
    recs = []
    for seed, (a, b) in enumerate(zip(SEEDS_A, SEEDS_B, strict=True)):
        recs += [
            record("A", "MH_02", "translation", a, seed=seed),
            record("A", "MH_02", "rotation", 10 * b, seed=seed),
            record("B", "MH_02", "translation", b, seed=seed),
            record("B", "MH_02", "rotation", 10 * a, seed=seed),
        ]
    recs += [
        record("A", "MH_04", "translation", 0.50),
        record("A", "MH_04", "rotation", 1.5),
        record("B", "MH_04", "translation", 0.30),
        record("B", "MH_04", "rotation", 2.5),
    ]
    return recs


# --------------------------------------------------------------------------------------------
# pivot


def test_pivot_mean_and_sample_std_over_seeds(records: list[dict[str, Any]]) -> None:
    table = tab.pivot(records)
    assert table.row_labels == ("A", "B")
    assert table.columns == (
        ("MH_02", "translation"),
        ("MH_02", "rotation"),
        ("MH_04", "translation"),
        ("MH_04", "rotation"),
    )
    cell = table.cell("A", "MH_02", "translation")
    assert cell.n == 3
    assert cell.mean == pytest.approx(0.14)
    assert cell.std == pytest.approx(
        math.sqrt(((0.10 - 0.14) ** 2 + (0.13 - 0.14) ** 2 + (0.19 - 0.14) ** 2) / 2)
    )
    assert table.cell("B", "MH_02", "translation").std == pytest.approx(0.02)
    assert table.cell("B", "MH_02", "rotation").mean == pytest.approx(1.4)
    one = table.cell("B", "MH_04", "translation")
    assert one.n == 1 and one.mean == 0.30 and math.isnan(one.std)
    assert table.units == {"translation": "m", "rotation": "deg"}
    assert table.stats == {"translation": "rmse", "rotation": "rmse"}


def test_pivot_cell_texts(records: list[dict[str, Any]]) -> None:
    table = tab.pivot(records)
    assert formats.cell_text(table.cell("A", "MH_02", "translation"), "mean-std", 3) == "0.140 ± 0.046"
    assert formats.cell_text(table.cell("B", "MH_04", "translation"), "mean-std", 3) == "0.300"
    assert formats.cell_text(table.cell("A", "MH_02", "translation"), "rpg", 2) == "0.14, 0.13 (0.10, 0.19)"
    assert formats.cell_text(table.cell("A", "MH_02", "translation"), "median", 3) == "0.130"
    assert formats.cell_text(comparison.Cell(()), "mean-std", 3) == "-"


def test_pivot_quantity_stat_and_primary_stat() -> None:
    recs = [
        record("A", "S1", "position", 0.9, metric="med", rmse=2.0),
        record("A", "S1", "orientation", 3.1, metric="med", rmse=4.0),
        record("A", "S1", "translation", 7.0),  # another metric: ignored
    ]
    table = tab.pivot(recs, metric="med")
    assert table.stats == {"position": "median", "orientation": "median"}
    assert table.cell("A", "S1", "orientation").values == (3.1,)
    table = tab.pivot(recs, metric="med", stat="rmse", quantity="orientation")
    assert table.columns == (("S1", "orientation"),)
    assert table.cell("A", "S1", "orientation").values == (4.0,)


def test_pivot_other_fields_and_missing_values(records: list[dict[str, Any]]) -> None:
    records.append(record("C", "MH_02", "translation", None))  # a failed run: null statistic
    table = tab.pivot(records, rows="sequence", cols="method", quantity="translation")
    assert table.row_labels == ("MH_02", "MH_04")
    assert table.col_labels == ("A", "B", "C")
    assert table.cell("MH_02", "C", "translation").n == 0
    assert table.cell("MH_04", "A", "translation").values == (0.5,)


def test_pivot_errors(records: list[dict[str, Any]]) -> None:
    with pytest.raises(
        UnknownNameError, match=r"metric 'atee'; did you mean 'ate'\? \(metrics present: ate\)"
    ):
        tab.pivot(records, metric="atee")
    with pytest.raises(UnknownNameError, match="quantity 'rot'; did you mean 'rotation'"):
        tab.pivot(records, quantity="rot")
    with pytest.raises(UnknownNameError, match="field 'mehtod'; did you mean 'method'"):
        tab.pivot(records, rows="mehtod")
    with pytest.raises(UnknownNameError, match="aggregate 'rgp'; did you mean 'rpg'"):
        tab.pivot(records, aggregate="rgp")
    with pytest.raises(UnknownNameError, match="statistic 'rsme'; did you mean 'rmse'"):
        tab.pivot(records, stat="rsme")
    with pytest.raises(VibenchError, match="quantities are sub-columns"):
        tab.pivot(records, cols="quantity")
    with pytest.raises(VibenchError, match="no result records"):
        tab.pivot([])


def test_pivot_refuses_to_mix_protocols_in_one_cell(records: list[dict[str, Any]]) -> None:
    records.append(record("A", "MH_04", "translation", 0.4, align="posyaw"))
    with pytest.raises(VibenchError, match="mixes align 'se3' and 'posyaw'"):
        tab.pivot(records)
    table = tab.pivot(records, rows="align", quantity="translation")
    assert table.cell("posyaw", "MH_04", "translation").values == (0.4,)


# --------------------------------------------------------------------------------------------
# marks


def test_marks_best_worst_ties_and_direction() -> None:
    recs = [record(m, "S", "translation", v) for m, v in (("A", 0.2), ("B", 0.1), ("C", 0.1), ("D", 0.3))]
    table = tab.pivot(recs)
    assert formats.marks(table, "S", "translation", 3) == ({"B", "C"}, {"D"})
    assert formats.marks(table, "S", "translation", 3, higher_is_better=True) == ({"D"}, {"B", "C"})
    # ties are decided on the displayed values
    near = tab.pivot(
        [
            record("A", "S", "translation", 0.1001),
            record("B", "S", "translation", 0.1004),
            record("C", "S", "translation", 0.2),
        ]
    )
    assert formats.marks(near, "S", "translation", 3)[0] == {"A", "B"}
    assert formats.marks(near, "S", "translation", 4)[0] == {"A"}


def test_no_marks_with_one_row_or_all_equal() -> None:
    single = tab.pivot([record("A", "S", "translation", 0.2), record("B", "T", "translation", 0.1)])
    assert formats.marks(single, "S", "translation", 3) == (set(), set())
    equal = tab.pivot([record("A", "S", "translation", 0.2), record("B", "S", "translation", 0.2)])
    assert formats.marks(equal, "S", "translation", 3) == (set(), set())
    assert "**" not in formats.to_markdown(single).split("\n", 2)[2]
    assert "\\textbf" not in formats.to_latex(equal)


# --------------------------------------------------------------------------------------------
# Markdown


def test_markdown_marks_and_layout(records: list[dict[str, Any]]) -> None:
    text = formats.to_markdown(tab.pivot(records))
    lines = text.splitlines()
    assert (
        "ATE, rmse; mean ± sample std over 1-3 runs; alignment se3; association nearest, max_diff 0.01 s."
        in lines[0]
    )
    assert lines[2] == (
        "| method | MH_02 translation [m] | MH_02 rotation [deg] "
        "| MH_04 translation [m] | MH_04 rotation [deg] |"
    )
    assert lines[3] == "|:---|---:|---:|---:|---:|"
    assert lines[4] == "| A | **0.140 ± 0.046** | _2.200 ± 0.200_ | _0.500_ | **1.500** |"
    assert lines[5] == "| B | _0.220 ± 0.020_ | **1.400 ± 0.458** | **0.300** | _2.500_ |"


def test_markdown_single_quantity_header_and_escaping() -> None:
    recs = [record("a|b", "S_1", "translation", 0.2), record("c", "S_1", "translation", 0.1)]
    text = formats.to_markdown(tab.pivot(recs), caption="My table", decimals=2)
    assert text.startswith("My table. ATE translation [m], rmse; alignment se3;")
    assert "| method | S_1 |" in text
    assert "| a\\|b | _0.20_ |" in text
    assert "| c | **0.10** |" in text


def test_markdown_needs_no_tabulate(records: list[dict[str, Any]], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "tabulate", None)  # `import tabulate` now raises ImportError
    with pytest.raises(ImportError):
        import tabulate  # noqa: F401
    assert "| A | **0.140 ± 0.046** |" in formats.render(tab.pivot(records), "markdown")


# --------------------------------------------------------------------------------------------
# LaTeX


def test_latex_booktabs_marks_escapes_and_caption(records: list[dict[str, Any]]) -> None:
    records += [record("X_1 & 50% #2", "MH_02", "translation", 0.9)]
    text = formats.to_latex(tab.pivot(records), caption="EuRoC", label="tab:euroc")
    assert text.startswith("%") and "\\usepackage[normalem]{ulem}" in text.splitlines()[0]
    for rule in ("\\toprule", "\\midrule", "\\bottomrule", "\\begin{tabular}{lrrrr}"):
        assert rule in text
    assert (
        "\\caption{EuRoC. ATE, rmse; mean $\\pm$ sample std over 1-3 runs; alignment se3; "
        "association nearest, max\\_diff 0.01 s." in text
    )
    assert "\\label{tab:euroc}" in text
    assert " & \\multicolumn{2}{c}{MH\\_02} & \\multicolumn{2}{c}{MH\\_04} \\\\" in text
    assert "method & translation [m] & rotation [deg] & translation [m] & rotation [deg] \\\\" in text
    assert (
        "A & \\textbf{0.140 $\\pm$ 0.046} & \\dotuline{2.200 $\\pm$ 0.200} & \\dotuline{0.500} & "
        "\\textbf{1.500} \\\\" in text
    )
    # one run where the others have three: the row is marked, and the caption says why
    assert "X\\_1 \\& 50\\% \\#2 $^\\dagger$ & \\dotuline{0.900} & - & - & - \\\\" in text
    assert "$^\\dagger$: fewer runs than the other methods in some cell." in text


def test_latex_single_quantity_has_metric_and_unit_header(records: list[dict[str, Any]]) -> None:
    text = formats.to_latex(tab.pivot(records, quantity="rotation"))
    assert " & \\multicolumn{2}{c}{ATE rotation [deg]} \\\\" in text
    assert "method & MH\\_02 & MH\\_04 \\\\" in text


def test_latex_escape() -> None:
    assert comparison.latex_escape("a_b&c%d#e$f{g}~^\\") == (
        "a\\_b\\&c\\%d\\#e\\$f\\{g\\}\\textasciitilde{}\\textasciicircum{}\\textbackslash{}"
    )


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex is not installed")
def test_latex_compiles(records: list[dict[str, Any]], tmp_path: Path) -> None:
    records += [record("X_1 & 50% #2 ~^", "MH_02", "translation", 0.9)]
    body = formats.to_latex(tab.pivot(records, aggregate="rpg"), caption="Odd {caption} \\ 5%", label="t")
    body += formats.to_latex(tab.pivot(records))
    compile_latex(body, tmp_path)


# --------------------------------------------------------------------------------------------
# CSV


def test_csv_round_trip_aggregated(records: list[dict[str, Any]]) -> None:
    import pandas as pd

    frame = pd.read_csv(io.StringIO(formats.to_csv(tab.pivot(records))), index_col=0)
    assert frame.index.name == "method"
    assert list(frame.index) == ["A", "B"]
    assert list(frame.columns[:3]) == [
        "MH_02/translation/mean",
        "MH_02/translation/std",
        "MH_02/translation/n",
    ]
    assert frame.loc["A", "MH_02/translation/mean"] == pytest.approx(0.14, abs=1e-15)
    assert frame.loc["A", "MH_02/translation/std"] == pytest.approx(math.sqrt(0.0021), abs=1e-15)
    assert frame.loc["A", "MH_02/translation/n"] == 3
    assert frame.loc["B", "MH_04/rotation/mean"] == 2.5
    assert math.isnan(frame.loc["B", "MH_04/rotation/std"])


def test_csv_plain_values_and_rpg_fields(records: list[dict[str, Any]]) -> None:
    import pandas as pd

    single = [r for r in records if r["sequence"] == "MH_04"]
    frame = pd.read_csv(io.StringIO(formats.to_csv(tab.pivot(single))), index_col=0)
    assert list(frame.columns) == ["MH_04/translation", "MH_04/rotation"]
    assert frame.loc["B", "MH_04/translation"] == 0.30
    rpg = pd.read_csv(io.StringIO(formats.to_csv(tab.pivot(records, aggregate="rpg"))), index_col=0)
    assert [c.rsplit("/", 1)[1] for c in rpg.columns[:5]] == ["mean", "median", "min", "max", "n"]
    assert rpg.loc["A", "MH_02/translation/median"] == 0.13


def test_render_and_format_for() -> None:
    assert formats.format_for("out/t.TEX") == "latex"
    assert formats.format_for("t.md") == "markdown"
    assert formats.format_for("t.csv") == "csv"
    with pytest.raises(VibenchError, match=r"name the format \(`fmt`\)"):
        formats.format_for("t.txt")
    table = tab.pivot([record("A", "S", "translation", 0.1)])
    with pytest.raises(UnknownNameError, match="did you mean 'latex'"):
        formats.render(table, "ltx")


def test_tables_module_is_light() -> None:
    code = (
        "import sys, vibench.results, vibench.results.table, vibench.results.formats, "
        "vibench.results.comparison; "
        "print(sorted({'numpy', 'pandas', 'scipy', 'torch'} & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --------------------------------------------------------------------------------------------
# collecting records from files and folders


def test_collect_records_from_folders(records: list[dict[str, Any]], tmp_path: Path) -> None:
    run = tmp_path / "runs" / "euroc" / "A" / "seed-0"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"lr": 1e-3}))  # not records: skipped
    (run / "results.json").write_text(json.dumps(records[:4]))
    (tmp_path / "runs" / "eval.json").write_text(json.dumps({"records": records}))  # overlaps: deduplicated
    (tmp_path / "runs" / ".hidden").mkdir()
    (tmp_path / "runs" / ".hidden" / "x.json").write_text("not json")
    got = record_files.collect_records([tmp_path / "runs"])
    assert len(got) == len(records)
    with pytest.raises(VibenchError, match="no such file or folder"):
        record_files.collect_records([tmp_path / "missing.json"])
    with pytest.raises(VibenchError, match="expected a list of result records"):
        record_files.collect_records([run / "config.json"])  # named explicitly: must be records


# --------------------------------------------------------------------------------------------
# command line


@pytest.fixture
def cli() -> Any:
    """A local Typer app holding only ``table`` (plus a dummy command, to keep subcommand mode)."""
    import typer

    from vibench.cli.table import table_command

    app = typer.Typer()
    app.command("table")(table_command)

    @app.command("dummy")
    def dummy() -> None:
        """Placeholder."""

    return app


def _invoke(app: Any, *args: str) -> Any:
    from typer.testing import CliRunner

    return CliRunner().invoke(app, ["table", *args])


@pytest.fixture
def results_file(records: list[dict[str, Any]], tmp_path: Path) -> Path:
    path = tmp_path / "eval.json"
    path.write_text(json.dumps(records))
    return path


def test_cli_markdown_to_stdout(cli: Any, results_file: Path) -> None:
    result = _invoke(cli, str(results_file))
    assert result.exit_code == 0, result.output
    assert "| A | **0.140 ± 0.046** | _2.200 ± 0.200_ | _0.500_ | **1.500** |" in result.stdout


def test_cli_options(cli: Any, results_file: Path) -> None:
    result = _invoke(
        cli,
        str(results_file),
        "--quantity",
        "translation",
        "--aggregate",
        "rpg",
        "--decimals",
        "2",
        "--rows",
        "sequence",
        "--cols",
        "method",
        "--lower-is-better",
    )
    assert result.exit_code == 0, result.output
    # methods are the columns: best and worst are marked along each row (per sequence)
    assert "| MH_02 | **0.14, 0.13 (0.10, 0.19)** | _0.22, 0.22 (0.20, 0.24)_ |" in result.stdout
    assert "| MH_04 | _0.50_ | **0.30** |" in result.stdout
    assert "Bold: best (lowest) per row;" in result.stdout
    result = _invoke(cli, str(results_file), "--quantity", "translation", "--higher-is-better")
    assert "| A | _0.140 ± 0.046_ | **0.500** |" in result.stdout
    result = _invoke(cli, str(results_file), "--stat", "max", "--quantity", "rotation")
    assert "| A | 1.000 ± 0.000 | 1.000 |" in result.stdout  # all equal: no marks


def test_cli_out_file_format_from_suffix(cli: Any, results_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "tables" / "ate.tex"
    result = _invoke(cli, str(results_file), "--out", str(out), "--caption", "EuRoC", "--label", "tab:ate")
    assert result.exit_code == 0, result.output
    text = out.read_text(encoding="utf-8")
    assert "\\toprule" in text and "\\label{tab:ate}" in text and "\\caption{EuRoC." in text
    assert result.stdout == ""
    csv_out = tmp_path / "ate.csv"
    assert _invoke(cli, str(results_file), "-o", str(csv_out)).exit_code == 0
    assert csv_out.read_text().startswith("method,MH_02/translation/mean,")
    forced = tmp_path / "ate.txt"
    assert _invoke(cli, str(results_file), "-o", str(forced), "--format", "markdown").exit_code == 0
    assert forced.read_text().count("\n| ") == 3


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--metric", "atee"], "did you mean 'ate'? (metrics present: ate)"),
        (["--format", "ltx"], "unknown format 'ltx'; did you mean 'latex'?"),
        (["--rows", "mehtod"], "did you mean 'method'?"),
        (["--aggregate", "mean_std"], "did you mean 'mean-std'?"),
        (["--stat", "avg"], "unknown statistic 'avg'"),
        (["--decimals", "-1"], "--decimals must be 0 or more"),
        (["--out", "table.txt"], "name the format (--format)"),
    ],
)
def test_cli_bad_input_is_one_line(cli: Any, results_file: Path, args: list[str], message: str) -> None:
    result = _invoke(cli, str(results_file), *args)
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]
    assert "Traceback" not in result.output


def test_cli_bad_files_are_one_line(cli: Any, tmp_path: Path) -> None:
    broken = tmp_path / "broken.json"
    broken.write_text("[{")
    empty = tmp_path / "empty"
    empty.mkdir()
    for path, message in (
        (broken, "not valid JSON"),
        (tmp_path / "none.json", "no such file"),
        (empty, "no result files found"),
        (tmp_path, "no result records in " + str(tmp_path) + " (1 JSON file(s) there"),
    ):
        result = _invoke(cli, str(path))
        assert result.exit_code == 1
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], result.output


def test_cli_direction_from_metric_registry(
    cli: Any, results_file: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from types import SimpleNamespace

    import vibench.registry

    spec = SimpleNamespace(extra={"higher_is_better": True})
    fake = SimpleNamespace(get=lambda name: spec)
    monkeypatch.setattr(vibench.registry, "metrics", lambda: fake)
    result = _invoke(cli, str(results_file), "--quantity", "translation")
    assert "| A | _0.140 ± 0.046_ | **0.500** |" in result.stdout
    assert "Bold: best (highest)" in result.stdout
    result = _invoke(cli, str(results_file), "--quantity", "translation", "--lower-is-better")
    assert "| A | **0.140 ± 0.046** | _0.500_ |" in result.stdout


# --------------------------------------------------------------------------------------------
# configurations, statistics, baseline comparison (vibench bench folders)


def _run_folder(root: Path, name: str, seed: int, lr: float, values: dict[str, float]) -> Path:
    """A run folder as ``vibench train`` leaves it: config.json and results.json (ATE)."""
    run = root / name / f"seed-{seed}"
    run.mkdir(parents=True)
    config = {
        "method": "A",
        "method_source": "vibench",
        "dataset": "euroc",
        "split": "default",
        "task": "rpr",
        "seed": seed,
        "engine": {"lr": lr, "epochs": 5},
        "options": {"init_visual": f"/runs/flownet/seed-{seed}"},
        "dataset_fingerprint": "abc",
    }
    (run / "config.json").write_text(json.dumps(config))
    recs = [record("A", seq, "translation", v, seed=seed) for seq, v in values.items()]
    (run / "results.json").write_text(json.dumps({"records": recs}))
    return run


def test_runs_of_different_configurations_are_separate_rows(tmp_path: Path) -> None:
    _run_folder(tmp_path, "a-lr3", 0, 3e-4, {"S1": 0.1, "S2": 0.3})
    _run_folder(tmp_path, "a-lr3", 1, 3e-4, {"S1": 0.2, "S2": 0.5})
    _run_folder(tmp_path, "a-lr2", 0, 1e-2, {"S1": 0.9, "S2": 0.9})
    records = record_files.collect_records([tmp_path])
    assert len({r["config"] for r in records}) == 2  # the seeds' baseline paths do not count
    table = tab.pivot(records)
    assert table.row_labels == ("A (lr=0.01)", "A (lr=0.0003)")
    assert table.cell("A (lr=0.0003)", "S1", "translation").values == (0.1, 0.2)
    assert table.cell("A (lr=0.01)", "S1", "translation").values == (0.9,)
    # one run where the other configuration has two: marked, and the caption says so
    assert table.fewer == {"A (lr=0.01)"}
    text = formats.to_markdown(table)
    assert "| A (lr=0.01) † |" in text and "†: fewer runs than the other methods" in text


def test_configurations_named_by_their_bench_variant_are_labelled_by_it(tmp_path: Path) -> None:
    # vibench bench records an experiment's variant in config.json (outside the identity)
    for name, lr, variant in (("a-lr3", 3e-4, "slow"), ("a-lr2", 1e-2, "fast")):
        for seed in (0, 1):
            cfg = _run_folder(tmp_path, name, seed, lr, {"S1": lr * 100 + seed}) / "config.json"
            cfg.write_text(json.dumps({**json.loads(cfg.read_text()), "variant": variant}))
    records = record_files.collect_records([tmp_path])
    assert {r["variant"] for r in records} == {"slow", "fast"}
    assert len({r["config"] for r in records}) == 2  # the name is not part of the identity
    table = tab.pivot(records)
    assert set(table.row_labels) == {"A@slow", "A@fast"}
    assert table.cell("A@fast", "S1", "translation").values == (1.0, 2.0)
    # one configuration without a name: the labels fall back to the differing values
    cfg = tmp_path / "a-lr2" / "seed-0" / "config.json"
    cfg.write_text(json.dumps({**json.loads(cfg.read_text()), "variant": None}))
    labels = set(tab.pivot(record_files.collect_records([tmp_path])).row_labels)
    assert labels == {"A (lr=0.01)", "A (lr=0.0003)"}


def test_average_over_sequences_per_seed_and_its_interval(tmp_path: Path) -> None:
    _run_folder(tmp_path, "a", 0, 3e-4, {"S1": 0.1, "S2": 0.3})
    _run_folder(tmp_path, "a", 1, 3e-4, {"S1": 0.2, "S2": 0.5})
    _run_folder(tmp_path, "a", 2, 3e-4, {"S1": 0.3})  # S2 missing: seed 2 has no average
    table = tab.pivot(record_files.collect_records([tmp_path]), average=True, ci=95)
    assert table.columns[-1] == ("average over sequences", "translation")
    avg = table.cell("A", "average over sequences", "translation")
    assert avg.values == (pytest.approx(0.2), pytest.approx(0.35)) and avg.seeds == (0, 1)
    # the interval of the average is over its seeds: mean 0.275 +- t(0.975, 1) * sd / sqrt(2)
    low, high = avg.interval(95)
    half = 12.7062047 * (0.15 / math.sqrt(2)) / math.sqrt(2)
    assert (low, high) == (pytest.approx(0.275 - half), pytest.approx(0.275 + half))
    s1 = table.cell("A", "S1", "translation")  # a plain cell: over its three runs, t(0.975, 2)
    assert s1.interval(95) == (
        pytest.approx(0.2 - 4.3026527 * 0.1 / math.sqrt(3)),
        pytest.approx(0.2 + 4.3026527 * 0.1 / math.sqrt(3)),
    )
    text = formats.cell_text(avg, "mean-std", 3, 95)
    assert text == f"0.275 ± 0.106 [{0.275 - half:.3f}, {0.275 + half:.3f}]"
    csv = formats.to_csv(table)
    assert "average over sequences/translation/ci_low" in csv.splitlines()[0]
    assert "95% t-interval of the mean over runs" in formats.describe(table)


def test_transposed_table_marks_the_best_method(records: list[dict[str, Any]]) -> None:
    table = tab.pivot(records, rows="sequence", cols="method", quantity="translation")
    assert table.method_axis == "cols"
    best, worst = formats.table_marks(table, 3)
    assert ("MH_02", "A", "translation") in best and ("MH_02", "B", "translation") in worst
    assert ("MH_04", "B", "translation") in best and ("MH_04", "A", "translation") in worst
    # the same methods as rows: the same cells are best
    rows = tab.pivot(records, quantity="translation")
    best_rows, _ = formats.table_marks(rows, 3)
    assert {(c, r) for r, c, _ in best} == {(r, c) for r, c, _ in best_rows}


def test_only_filters_records(records: list[dict[str, Any]]) -> None:
    kept = record_files.filter_records(records, ["method=B", "sequence=MH_02,MH_04"])
    assert {r["method"] for r in kept} == {"B"} and len(kept) == 8
    with pytest.raises(VibenchError, match="no record matches"):
        record_files.filter_records(records, ["method=C"])
    with pytest.raises(UnknownNameError, match="no records have field 'tsak'"):
        record_files.filter_records(records, ["tsak=apr"])
    with pytest.raises(VibenchError, match="`only` expects FIELD=VALUE"):
        record_files.filter_records(records, ["method"])


def test_configurations_in_different_cells_share_a_row(tmp_path: Path) -> None:
    # two datasets' runs of one method are two configurations, but never in the same cell
    _run_folder(tmp_path, "a-euroc", 0, 3e-4, {"MH_02": 0.1})
    cfg = tmp_path / "a-euroc" / "seed-0" / "config.json"
    other = _run_folder(tmp_path, "a-penn", 0, 3e-4, {"bf": 0.2})
    data = json.loads(cfg.read_text())
    (other / "config.json").write_text(json.dumps({**data, "dataset": "penncosyvio"}))
    table = tab.pivot(record_files.collect_records([tmp_path]))
    assert table.row_labels == ("A",) and table.col_labels == ("MH_02", "bf")


def test_rows_that_report_a_runs_start_are_marked_and_the_preset_is_named():
    from vibench.results.formats import to_latex, to_markdown
    from vibench.results.table import pivot

    def rec(method, seq, rmse, selected):
        return {
            "method": method,
            "sequence": seq,
            "metric": "ate",
            "quantity": "translation",
            "unit": "m",
            "primary_stat": "rmse",
            "rmse": rmse,
            "align": "se3",
            "sync": "nearest",
            "max_diff": 0.01,
            "seed": 0,
            "preset": "quick",
            "selected": selected,
            "best_epoch": 0 if selected.startswith("epoch 0") else 3,
        }

    records = [
        rec("imunet", "a", 1.0, "epoch 3"),
        rec("imunet", "b", 2.0, "epoch 3"),
        rec("bnn", "a", 1.0, "epoch 0 = start"),
        rec("bnn", "b", 2.0, "epoch 0 = start"),
    ]
    table = pivot(records, metric="ate")
    md = to_markdown(table)
    assert "| bnn ‡ |" in md and "| imunet |" in md
    assert "selected epoch 0 = start" in md and "Preset: quick." in md
    assert r"bnn $^\ddagger$" in to_latex(table)
    clean = pivot(records[:2], metric="ate")
    assert "‡" not in to_markdown(clean)


def test_a_row_whose_every_value_is_nan_says_why() -> None:
    """Zero motion's ATE: every run's alignment is degenerate, so every value is NaN. The row is
    not a silent "-": its cells read "n/a §" and the caption (and LaTeX) says why."""
    note = (
        "degenerate alignment: the matched positions are static or collinear (singular values "
        "3.41e-28, 3.52e-30, 6.76e-31); use --align none/origin or more/different poses"
    )
    recs = []
    for seed in (0, 1):
        for seq, v in (("S1", 0.5), ("S2", 0.7)):
            recs.append(record("posenet", seq, "translation", v + seed / 10, seed=seed))
            recs.append(record("zero-motion", seq, "translation", math.nan, seed=seed, note=note))
    recs.append(record("partial", "S1", "translation", 0.4, seed=0))  # absent at S2: plain "-"
    table = tab.pivot(recs, average=True)
    assert table.undefined_reasons == (
        "degenerate alignment: the matched positions are static or collinear; use --align "
        "none/origin or more/different poses",
    )
    md = formats.to_markdown(table)
    row = next(line for line in md.splitlines() if line.startswith("| zero-motion"))
    assert row == "| zero-motion | n/a § | n/a § | n/a § |"  # the average too
    partial = next(line for line in md.splitlines() if line.startswith("| partial"))
    assert "§" not in partial and partial.endswith("| - | - |")
    assert "§ n/a: runs without a number (NaN): degenerate alignment: the matched positions" in md
    assert "singular values" not in md
    latex = formats.to_latex(table)
    assert r"n/a \S{}" in latex and r"\S{} n/a: runs without a number" in latex
    # a table without such a row has no footnote
    assert "§" not in formats.to_markdown(tab.pivot([r for r in recs if r["method"] != "zero-motion"]))
