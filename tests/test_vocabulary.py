"""One option vocabulary (issue #32): every command's options are read, and a name with a second
meaning -- another value word, another long name behind a letter, a shared name nobody wrote
down, an old spelling without its replacement -- fails here (vibench/cli/vocabulary.py, shown in
docs/terminal.md)."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import typer
from typer.testing import CliRunner

from vibench.cli import app
from vibench.cli._help import word
from vibench.cli.vocabulary import DEPRECATED, SHORT, TERMS, markdown

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _options():
    """(command, option) for every option of every command and group, the root included."""
    root = typer.main.get_command(app)

    def walk(cmd, path):
        for param in cmd.params:
            if type(param).__name__.endswith("Option"):
                yield " ".join(path) or "vibench", param
        if hasattr(cmd, "commands"):
            ctx = type(root).context_class(cmd)
            for name in cmd.list_commands(ctx):
                yield from walk(cmd.get_command(ctx, name), [*path, name])

    yield from walk(root, [])


def _names(param):
    longs = [
        o for o in (*param.opts, *param.secondary_opts) if o.startswith("--") and not o.startswith("--no-")
    ]
    shorts = [o for o in param.opts if not o.startswith("--")]
    return longs, shorts


def test_every_shared_name_and_letter_has_one_written_meaning():
    uses: dict[str, list[tuple[str, str]]] = defaultdict(list)
    for command, param in _options():
        longs, shorts = _names(param)
        if param.hidden:
            assert longs and all(name in DEPRECATED for name in longs), (
                f"`vibench {command}`: hidden option {longs or shorts} is not an old spelling of DEPRECATED"
            )
            continue
        value = "flag" if param.is_flag else word(param)
        for name in longs:
            uses[name].append((command, value))
        for letter in shorts:
            meaning = longs[0] if longs else letter
            assert letter in SHORT and meaning in SHORT[letter], (
                f"`vibench {command}`: {letter} stands for {meaning}, the vocabulary has {SHORT.get(letter)}"
            )
    for name, where in uses.items():
        commands = sorted({c for c, _ in where})
        if len(commands) > 1:
            assert name in TERMS, f"{name} is taken by {commands} and has no written meaning in TERMS"
        if name in TERMS:
            wrong = [(c, v) for c, v in where if v not in TERMS[name].values]
            assert not wrong, f"{name} means {TERMS[name].values} but shows another value in {wrong}"
    assert not set(TERMS) - set(uses), f"written down but taken by no command: {set(TERMS) - set(uses)}"


def _fails(fragment):
    try:
        test_every_shared_name_and_letter_has_one_written_meaning()
    except AssertionError as exc:
        return fragment in str(exc)
    return False


def test_the_vocabulary_test_catches_a_second_meaning(monkeypatch):
    """The check above fails on the cases it is for (SHORT and TERMS are the module's dicts)."""
    from vibench.cli.vocabulary import Term

    with monkeypatch.context() as m:
        m.setitem(SHORT, "-s", ("--sequence",))  # a letter with an unwritten meaning
        assert _fails("-s stands for --correct-scale")
    with monkeypatch.context() as m:
        m.setitem(TERMS, "--split", Term("x", ("PART",)))  # a value word that changed
        assert _fails("--split means ('PART',)")
    with monkeypatch.context() as m:
        m.delitem(TERMS, "--gt")  # a shared name nobody wrote down
        assert _fails("--gt is taken by")
    with monkeypatch.context() as m:
        m.delitem(DEPRECATED, "--json")  # an old spelling without its replacement
        assert _fails("is not an old spelling")


def test_docs_terminal_holds_the_vocabulary():
    text = (ROOT / "docs" / "terminal.md").read_text()
    assert markdown() in text, "docs/terminal.md: paste vibench.cli.vocabulary.markdown() under 'Vocabulary'"


def test_old_spellings_still_work_with_one_deprecation_line():
    res = runner.invoke(app, ["metrics", "--json"])
    assert res.exit_code == 0
    assert json.loads(res.stdout)[0]["name"]
    lines = res.stderr.strip().splitlines()
    assert lines == ["vibench: warning: --json is deprecated and goes in the next release; use --format json"]
    new = runner.invoke(app, ["metrics", "-f", "json"])
    assert new.stdout == res.stdout and not new.stderr
    res = runner.invoke(
        app, ["data", "fetch", "euroc", "--sequences", "V1_01", "--dry-run", "--root", "/nonexistent-x"]
    )
    assert "--sequences is deprecated" in res.stderr and "V1_01" in res.stdout, res.output
