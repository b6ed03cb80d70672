"""Terminal output (issue #14): numbers never wrap, logs carry no blank or padded lines, COLUMNS is
honoured, validation and prediction show progress, help reads as words."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from conftest import TINY_SETS
from vibench.cli import app
from vibench.evaluation import report
from vibench.terminal import console as vc

runner = CliRunner()

NUMBERS = ["2.814", "0.05213", "1.234e-05", "0.6227", "1971", "4.306", "-0.0009999", "600"]


def _records(n: int = 3) -> list[dict]:
    stats = dict(
        zip(
            ("rmse", "mean", "median", "std", "min", "max"),
            (2.814, 0.05213, 1.234e-05, 0.6227, 1971.0, 4.306),
            strict=False,
        )
    )
    return [
        {
            "label": f"runs/synthetic/default/apr/posenet/seed-{k}/predictions/a-rather-long-sequence-name",
            "metric": "ate",
            "quantity": "translation" if k % 2 else "orientation",
            "unit": "m",
            "align": "se3",
            "pairs": 600,
            "count": 600,
            "primary_stat": "rmse",
            **stats,
            "min": -0.0009999 if k == 1 else 1971.0,
            "max_diff": 0.01,
            "sync": "nearest",
        }
        for k in range(n)
    ]


def _render(width: int, records: list[dict]) -> str:
    from rich.console import Console

    buf = io.StringIO()
    out = Console(file=buf, width=width, highlight=False, soft_wrap=True)
    report.print_rich(records, out)
    return buf.getvalue()


@pytest.mark.parametrize("width", [40, 60, 80, 100, 120, 160, 240])
def test_result_numbers_never_wrap_and_tables_fit(width):
    text = _render(width, _records())
    cells = [c for line in text.splitlines() for c in re.split(r"[\s│┃]+", line) if c]
    hidden_line = next((ln for ln in text.splitlines() if ln.startswith("not shown at")), "")
    hidden = set(re.findall(r"\b(mean|median|std|min|max)\b", hidden_line))
    assert "rmse" not in hidden_line  # the primary statistic is never left out
    assert "2.814" in cells  # rmse, the primary statistic, whole on one line
    shown = {"mean": "0.05213", "median": "1.234e-05", "std": "0.6227", "max": "4.306"}
    for stat, number in shown.items():
        # each statistic is shown whole for every record, or named once as not shown
        assert (cells.count(number) == 3) != (stat in hidden), (stat, text)
    if width >= 60:  # from here on the table fits the terminal in one block
        assert max(len(line) for line in text.splitlines()) <= width, text
        assert len([ln for ln in text.splitlines() if "estimate" in ln and "metric" in ln]) == 1, text
    if width >= 160:
        assert not hidden


def test_wide_tables_continue_in_blocks_that_repeat_the_keys():
    text = _render(50, _records(2))
    headers = [line for line in text.splitlines() if line.lstrip().startswith("estimate")]
    assert len(headers) >= 2  # what cannot fit continues below, each block names its rows again
    assert all("metric" in h and "quantity" in h for h in headers)
    one = _render(200, _records(2))
    assert len([ln for ln in one.splitlines() if "estimate" in ln]) == 1


def test_paths_are_shortened_from_the_left_and_the_primary_statistic_leads():
    text = _render(80, _records(1))
    rows = [ln for ln in text.splitlines() if "…" in ln]
    assert rows and rows[0].startswith("…") and rows[0].split()[0].endswith("long-sequence-name"), text
    header = next(ln for ln in text.splitlines() if ln.startswith("estimate"))
    assert header.split()[5:7] == ["pairs", "rmse*"], header


def test_column_blocks_keep_keys_and_order():
    cols = [vc.Column("k", key=True), *(vc.Column(f"c{i}", numeric=True) for i in range(6))]
    rows = [["key", *("123456789",) * 6]]
    blocks = vc.column_blocks(cols, rows, 40)
    assert all(b[0] == 0 for b in blocks)
    assert [i for b in blocks for i in b[1:]] == [1, 2, 3, 4, 5, 6]
    assert vc.column_blocks(cols, rows, 400) == [[0, 1, 2, 3, 4, 5, 6]]


def test_trimmed_lines_drop_padding_but_keep_text():
    buf = io.StringIO()
    stream = vc._TrimmedLines(buf)
    stream.write("a   \nb ")
    stream.write(" c  ")
    stream.write("\n  d\n")
    assert buf.getvalue() == "a\nb  c\n  d\n"


def test_columns_is_honoured_and_logs_default_wide(monkeypatch, capsys):
    monkeypatch.delenv("TERMINAL_WIDTH", raising=False)
    monkeypatch.setenv("COLUMNS", "90")
    assert vc.console().width == 90
    monkeypatch.setenv("TERMINAL_WIDTH", "70")
    assert vc.console(stderr=True).width == 70
    monkeypatch.delenv("TERMINAL_WIDTH")
    monkeypatch.delenv("COLUMNS")
    assert vc.console().width == vc.LOG_WIDTH


def test_progress_in_logs_prints_lines_without_blanks_or_padding(capsys):
    progress = vc.EpochProgress(False, "posenet")
    for epoch in (1, 2):
        progress.start_epoch(epoch, 2, 3)
        for b in range(3):
            progress.batch(b + 1, 0.5, 100.0)
        for b in range(2):
            vc.report_step(progress, "validation", b + 1, 2)
        progress.end_epoch(
            {
                "epoch": epoch,
                "train_loss": 0.5,
                "val_p_median": 0.25,
                "best": epoch == 1,
                "samples_per_s": 100.0,
                "data_wait_share": 0.1,
                "seconds": 1.0,
                **({"train_seconds": 0.25, "val_seconds": 0.75} if epoch == 2 else {}),
            },
            "val_p_median",
        )
    for b in range(4):
        vc.report_step(progress, "predict s2", b + 1, 4)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert lines[0] == (
        "posenet epoch 1: loss 0.5, val_p_median 0.25 *, 100 samples/s, data wait 10.0 %, 1.0 s"
    )
    assert lines[1].startswith("posenet epoch 2: loss 0.5, val_p_median 0.25, ")
    assert lines[1].endswith("data wait 10.0 %, train 0.2 s + validation 0.8 s")  # apart, not summed
    assert re.fullmatch(r"posenet predict s2: 4 batches, \d+\.\d s", lines[2])
    assert len(lines) == 3 and err.endswith("\n") and "\x1b" not in err


def test_progress_on_a_terminal_shows_a_bar_and_clears_it():
    from rich.console import Console

    buf = io.StringIO()
    out = Console(file=buf, force_terminal=True, width=80)
    progress = vc.StepProgress(out=out)
    for b in range(5):
        progress.step("validation", b + 1, 5)
    text = buf.getvalue()
    assert "validation" in text and "5/5" in text
    assert progress._bar is None  # finished stages close their bar
    quiet = vc.StepProgress(quiet=True, out=Console(file=io.StringIO(), force_terminal=True))
    quiet.step("validation", 1, 1)
    assert quiet.out.file.getvalue() == ""


def test_report_step_ignores_objects_without_step():
    vc.report_step(None, "validation", 1, 1)
    vc.report_step(object(), "validation", 1, 1)
    seen = []

    class Recorder:
        def step(self, stage, done, total):
            seen.append((stage, done, total))

    vc.report_step(Recorder(), "predict s1", 2, 3)
    assert seen == [("predict s1", 2, 3)]


@pytest.mark.slow
def test_train_and_predict_logs_show_progress_and_read_clean(tiny, monkeypatch):
    monkeypatch.delenv("TERMINAL_WIDTH", raising=False)
    monkeypatch.setenv("COLUMNS", "80")
    res = runner.invoke(
        app,
        [
            "train",
            "-m",
            "posenet",
            "-d",
            "tiny",
            "--epochs",
            "2",
            "--out",
            str(tiny / "runs"),
            "--batch-size",
            "4",
            *sum((["--set", s] for s in TINY_SETS), []),
        ],
    )
    assert res.exit_code == 0, res.output
    lines = res.stderr.splitlines()
    assert [ln.split(":")[0] for ln in lines if ln.startswith("posenet epoch")] == [
        "posenet epoch 1",
        "posenet epoch 2",
    ]
    assert any(re.fullmatch(r"posenet predict s2: \d+ batches, \d+\.\d s", ln) for ln in lines), lines
    assert all(ln.strip() and ln == ln.rstrip() for ln in lines), lines  # no blank or padded lines
    out = res.stdout.splitlines()
    assert out and max(len(ln) for ln in out) <= 80 and all(ln == ln.rstrip() for ln in out)
    run = tiny / "runs" / "tiny" / "default" / "apr" / "posenet" / "seed-0"
    records = json.loads((run / "results.json").read_text())["records"]
    shown = {c.rstrip("*") for ln in out for c in ln.split()}
    head, rows = report.flat_table(records, report.TERMINAL_DIGITS)
    first = len(head) - len(report.STAT_COLUMNS)  # the statistics start with the primary ones
    for row in rows:  # every record's primary score is printed whole, as print_rich formats it
        assert row[first].rstrip("*") in shown, (row, out)
    res = runner.invoke(app, ["predict", str(run), "--no-score"])
    assert res.exit_code == 0, res.output
    assert re.fullmatch(r"predict s2: \d+ batches, \d+\.\d s", res.stderr.splitlines()[0])
    assert res.stderr.splitlines()[-1] == f"wrote 1 predictions to {run / 'predictions'}"


def test_rich_progress_bars_leave_nothing_in_logs(tmp_path, pair_files):
    # `vibench eval` (20 files or more) and `vibench data synth` drive rich's Progress themselves;
    # off a terminal it draws nothing, and its parting empty line is dropped
    ref, est = pair_files
    for k in range(20):
        (tmp_path / "many").mkdir(exist_ok=True)
        (tmp_path / "many" / f"e{k:02d}.txt").write_text(est.read_text())
    res = runner.invoke(app, ["eval", str(tmp_path / "many"), "--gt", str(ref), "-m", "ate"])
    assert res.exit_code == 0, res.output
    assert res.stderr == "", repr(res.stderr)
    res = runner.invoke(
        app, ["data", "synth", "--out", str(tmp_path / "synthetic"), "--size", "16x16", "--duration", "1"]
    )
    assert res.exit_code == 0, res.output
    assert res.stderr == "", repr(res.stderr)
    buf = io.StringIO()
    out = vc.console()
    out.file = vc._TrimmedLines(buf)
    out.print("kept")
    out.print()
    out.print("", "")
    assert buf.getvalue() == "kept\n\n"  # a print with objects still prints, even empty ones


def _commands(group, prefix=()):
    import typer.main

    click_group = typer.main.get_command(group) if isinstance(group, typer.Typer) else group
    ctx = click_group.make_context("vibench", [], resilient_parsing=True)
    for name in click_group.list_commands(ctx):
        cmd = click_group.get_command(ctx, name)
        yield (*prefix, name), cmd
        if hasattr(cmd, "list_commands"):
            yield from _commands(cmd, (*prefix, name))


HELP_COMMANDS = [" ".join(path) for path, _ in _commands(app)]


@pytest.mark.parametrize("command", HELP_COMMANDS)
def test_help_metavars_read_as_words(command):
    res = runner.invoke(app, [*command.split(), "--help"], env={"COLUMNS": "100"})
    assert res.exit_code == 0, res.output
    text = res.stdout
    assert not re.search(r"<(str|int|float|bool|path|file|dir|list\[\w+\])>", text), text
    usage = text.splitlines()[0]
    assert "{" not in usage and "}" not in usage, usage
    assert re.fullmatch(
        r"Usage: vibench [a-z ]+ \[OPTIONS\]( \[?[A-Z_]+\]?(\.\.\.)?)*( COMMAND \[ARGS\]\.\.\.)?", usage
    ), usage


def test_help_words_by_kind():
    assert "Usage: vibench eval [OPTIONS] PATH..." in runner.invoke(app, ["eval", "--help"]).stdout
    train = runner.invoke(app, ["train", "--help"], env={"COLUMNS": "120"}).stdout
    for expected in (
        "-m, --method NAME",
        "--epochs N",
        "--lr NUMBER",
        "--out PATH",
        "--set KEY=VALUE",
        "--resume  ",
    ):
        assert expected in train, expected
    table = runner.invoke(app, ["table", "--help"], env={"COLUMNS": "120"}).stdout
    assert "Usage: vibench table [OPTIONS] RESULTS..." in table
    assert "-o, --out FILE" in table and "--rows FIELD" in table
    assert "Usage: vibench predict [OPTIONS] RUN_DIR" in runner.invoke(app, ["predict", "--help"]).stdout
    assert "Missing argument 'PATH'" in runner.invoke(app, ["eval"]).output


def test_metric_letter_is_the_same_in_eval_and_table(tmp_path, pair_files):
    for command in ("eval", "table"):
        text = runner.invoke(app, [command, "--help"], env={"COLUMNS": "120"}).stdout
        assert re.search(r"-m, --metric NAME", text), (command, text)
    ref, est = pair_files
    res = runner.invoke(app, ["eval", str(est), "--gt", str(ref), "-m", "rpe", "--format", "json"])
    assert res.exit_code == 0, res.output
    (tmp_path / "r.json").write_text(res.stdout)
    a = runner.invoke(app, ["table", str(tmp_path / "r.json"), "-m", "rpe", "-o", str(tmp_path / "t.md")])
    assert a.exit_code == 0, a.output
    b = runner.invoke(app, ["table", str(tmp_path / "r.json"), "--metric", "rpe"])
    assert (tmp_path / "t.md").read_text() == b.stdout and b.stdout.startswith("RPE translation")


def _help_texts():
    import typer

    root = typer.main.get_command(app)
    yield ["--help"]
    for name, cmd in root.commands.items():
        if getattr(cmd, "commands", None):
            yield [name, "--help"]


def test_help_summaries_are_whole_at_80_columns():
    for args in _help_texts():
        res = runner.invoke(app, args, env={"TERMINAL_WIDTH": "80", "COLUMNS": "80"}, terminal_width=80)
        assert res.exit_code == 0, res.output
        commands = res.stdout.split("Commands:", 1)[1]
        assert "..." not in commands, (args, commands)  # click's cut at 45 characters
        assert max(len(ln) for ln in res.stdout.splitlines()) <= 80, res.stdout


def test_eval_at_80_columns_matches_its_snapshot():
    """The V1_02 estimate scored as evo does, printed at 80 columns: one block, the primary
    statistic first and marked, the scale, evo's pair counts. tests/snapshots/ holds the text."""
    from conftest import shared

    est, gt = shared("euroc/V1_02_medium/V102.txt"), shared("euroc/V1_02_medium/V102_groundtruth.csv")
    res = runner.invoke(
        app,
        ["eval", str(est), "--gt", str(gt), "-m", "ate", "-m", "rpe", "-m", "med", "-as"],
        env={"TERMINAL_WIDTH": "80"},
    )
    assert res.exit_code == 0, res.output
    snapshot = Path(__file__).parent / "snapshots" / "eval-v102-80.txt"
    assert res.stdout == snapshot.read_text(), res.stdout
    lines = res.stdout.splitlines()
    assert max(len(ln) for ln in lines) <= 80
    assert len([ln for ln in lines if ln.startswith("estimate")]) == 1  # not split


def test_table_at_80_columns_matches_its_snapshot(tmp_path):
    """`vibench table` of the example at 80 columns: the caption wrapped as Markdown reads it the
    same, the rows whole. tests/snapshots/ holds the text; the file written with --out keeps the
    caption on one line."""
    assert runner.invoke(app, ["example", str(tmp_path / "demo")]).exit_code == 0
    demo = tmp_path / "demo"
    res = runner.invoke(
        app, ["eval", str(demo / "predictions"), "--gt", str(demo / "gt"), "--out", str(demo / "r.json")]
    )
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["table", str(demo / "r.json"), "--metric", "ate"], env={"TERMINAL_WIDTH": "80"})
    assert res.exit_code == 0, res.output
    snapshot = Path(__file__).parent / "snapshots" / "table-example-80.txt"
    assert res.stdout == snapshot.read_text(), res.stdout
    prose = [ln for ln in res.stdout.splitlines() if ln and not ln.startswith("|")]
    assert prose and max(len(ln) for ln in prose) <= 80
    assert (
        runner.invoke(
            app, ["table", str(demo / "r.json"), "--metric", "ate", "--out", str(demo / "t.md")]
        ).exit_code
        == 0
    )
    written = (demo / "t.md").read_text()
    assert " ".join(" ".join(prose).split()) in " ".join(written.split())  # the same words
