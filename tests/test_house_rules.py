"""The house rules of docs/architecture.md that a grep can check: rooms of one size, layers that
import downwards, no private name crossing rooms, and a library that speaks no CLI."""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Annotated

import pytest
import typer

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "vibench"
#: a room (module) over this many lines holds more than one thing
MAX_LINES = 500
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


def _modules(*folders: Path) -> list[Path]:
    return sorted(p for folder in folders for p in folder.rglob("*.py"))


def _name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _type_only(tree: ast.AST) -> set[int]:
    """ids of the import nodes under ``if TYPE_CHECKING:``: names for annotations, never imported
    when the module runs (the contracts name the types they hand over, e.g. ``Sequence``)."""
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            ids |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return ids


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    """Every module imported anywhere in the file when it runs (lazy imports inside functions
    included; imports for type checking only left out)."""
    found = []
    skip = _type_only(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
            found += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return found


def test_no_room_holds_too_much():
    big = {
        str(p.relative_to(ROOT)): n
        for p in _modules(LIBRARY)
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not big, f"modules over {MAX_LINES} lines (split them by concern): {big}"


def _private_crossings(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    here = _name(path)
    bound: dict[str, str] = {}
    out = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.level == 0
            and node.module.split(".")[0] in ("vibench", "vibench_xattn")
        ):
            for alias in node.names:
                if (
                    alias.name.startswith("_")
                    and not alias.name.startswith("__")
                    and not here.startswith(node.module.rsplit(".", 1)[0] + ".")
                ):
                    out.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.module}.{alias.name}")
                bound[alias.asname or alias.name] = f"{node.module}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("vibench"):
                    bound[alias.asname or alias.name.split(".")[0]] = alias.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in bound:
                out.append(f"{path.relative_to(ROOT)}:{node.lineno}: {base.id}...{node.attr}")
    return out


def test_no_private_name_crosses_rooms():
    """A private name is used in its own package only: what another room needs is public there.
    (Tests may look inside; the library, the benchmarks and the shipped plugins may not.)"""
    crossings = [
        c for p in _modules(LIBRARY, ROOT / "benchmarks", ROOT / "plugins") for c in _private_crossings(p)
    ]
    assert not crossings, "private names used outside their room:\n" + "\n".join(crossings)


def _message_strings(tree: ast.AST) -> list[ast.Constant]:
    """String constants of raised errors and warnings (f-string parts included)."""
    out: list[ast.Constant] = []
    for node in ast.walk(tree):
        roots: list[ast.AST] = []
        if isinstance(node, ast.Raise) and node.exc is not None:
            roots.append(node.exc)
        elif isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name == "warn" or name.endswith("Error"):
                roots.append(node)
        elif isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id.endswith("_HINT") for t in node.targets
        ):
            roots.append(node.value)
        for root in roots:
            out += [c for c in ast.walk(root) if isinstance(c, ast.Constant) and isinstance(c.value, str)]
    return out


def test_library_messages_name_settings_not_flags():
    """Outside cli/, errors and warnings name settings (`lr`, option `amp`), never ``--flags``:
    the CLI renders them as its flags (cli_text)."""
    offenders = []
    for path in _modules(LIBRARY):
        if path.relative_to(LIBRARY).parts[0] == "cli":
            continue
        for const in _message_strings(ast.parse(path.read_text())):
            if FLAG.search(const.value):
                offenders.append(f"{path.relative_to(ROOT)}:{const.lineno}: {const.value[:90]!r}")
    assert not offenders, "flag text in library messages:\n" + "\n".join(offenders)


def test_registered_summaries_speak_no_cli():
    from vibench import registry

    for reg in (registry.methods(), registry.metrics(), registry.datasets()):
        for spec in reg.specs():
            assert not FLAG.search(spec.summary or ""), (spec.name, spec.summary)


def _layers() -> list[tuple[tuple[str, ...], tuple[str, ...], str]]:
    """(rooms, modules they must not import, why): the table of docs/architecture.md's "What may
    import what", so the page and this test hold one set of rules."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    section = text.split("## What may import what", 1)[1].split("\n## ", 1)[0]
    rules = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`vibench"):
            names = [tuple(re.findall(r"`([\w.]+)`", c)) for c in cells[:2]]
            rules.append((names[0], names[1], cells[2]))
    assert len(rules) >= 5, "docs/architecture.md lost its table of import rules"
    return rules


LAYERS = _layers()


@pytest.mark.parametrize(("rooms", "banned", "why"), LAYERS, ids=[w for *_, w in LAYERS])
def test_layers_import_downwards(rooms, banned, why):
    wrong = []
    for path in _modules(LIBRARY):
        here = _name(path)
        if not any(here == r or here.startswith(r + ".") for r in rooms):
            continue
        for line, module in _imports(ast.parse(path.read_text())):
            if any(module == b or module.startswith(b + ".") for b in banned):
                wrong.append(f"{path.relative_to(ROOT)}:{line}: {module}")
    assert not wrong, f"{why}:\n" + "\n".join(sorted(set(wrong)))


def test_the_evaluation_core_loads_without_torch():
    """Importing (and using) the core does not pull torch in, transitively."""
    import subprocess
    import sys

    code = (
        "import sys; import vibench.geometry, vibench.trajectory, vibench.evaluation.evaluate, "
        "vibench.results, vibench.pgo, vibench.results.comparison, vibench.identity; "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _command(
    path: Annotated[str, typer.Argument()],
    lr: float = 1.0,
    sets: Annotated[list[str] | None, typer.Option("--set")] = None,
    duplicates: Annotated[str, typer.Option(help="keep | first | error")] = "keep",
    est_format: Annotated[str, typer.Option("--est-format", "-e")] = "auto",
    gt_format: str = "auto",
    resume: Annotated[bool, typer.Option("--resume/--no-resume")] = False,
) -> None:
    """A command as the CLI modules declare them (typer annotations at module level)."""


def test_the_cli_renders_settings_as_its_flags():
    """The same library error reads in the library's words from Python and in the flags of the
    command that raised it on the command line."""
    from vibench.cli._common import cli_text, command_flags

    flags = command_flags(_command)

    assert flags == {
        "lr": "--lr",
        "sets": "--set",
        "duplicates": "--duplicates",
        "est_format": "--est-format",
        "gt_format": "--gt-format",
        "resume": "--resume",
    }
    message = (
        "`lr` must be > 0; option `amp=true` needs bf16; `duplicates=first` keeps one; "
        "`est_format`/`gt_format`; `path` and `unknown` stay; continue with `resume`"
    )
    assert cli_text(message, flags) == (
        "--lr must be > 0; --set amp=true needs bf16; --duplicates first keeps one; "
        "--est-format/--gt-format; `path` and `unknown` stay; continue with --resume"
    )
    assert cli_text(message, {}) == message  # the library's words


def test_the_record_has_one_typed_owner():
    """Evaluation builds records only through results.record.make_record, whose fields are the
    typed Record's; a misspelt or missing field fails where the record is made."""
    from vibench.results.record import FIELDS, STAT_KEYS, Record, make_record

    stats = dict.fromkeys(STAT_KEYS, 0.0)
    base = dict(estimate="e", reference="r", label="l", sequence="s", method="m", metric="ate")
    rec = make_record(stats, {"note": "x"}, **base, quantity="translation", unit="m")
    assert rec["note"] == "x" and set(FIELDS) >= {k for k in rec if k != "note"} - {"corruption"}
    with pytest.raises(TypeError, match="unknown fields \\['quantiy'\\]"):
        make_record(stats, **base, quantiy="translation", unit="m")  # type: ignore[call-arg]
    with pytest.raises(TypeError, match="missing \\['quantity'\\]"):
        make_record(stats, **base, unit="m")
    assert set(Record.__annotations__) >= set(FIELDS)
    source = (LIBRARY / "evaluation" / "evaluate.py").read_text()
    assert "make_record(" in source and '"estimate": str(' not in source


def _room(module: str) -> str:
    """The room of a module: its package below ``vibench`` (``vibench.data.fetch.plan`` ->
    ``vibench.data``), or the module itself at the package root (``vibench.api``)."""
    return ".".join(module.split(".")[:2])


def _room_graph() -> dict[str, dict[str, str]]:
    """room -> {room it imports: the first ``file:line`` that does}, imports for type checking
    included: a type named under TYPE_CHECKING is still a dependency of the room that names it."""
    graph: dict[str, dict[str, str]] = {}
    for path in _modules(LIBRARY):
        here = _room(_name(path))
        if here == "vibench":  # the package's lazy front door re-exports every room
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [f"vibench.{a.name}" for a in node.names] if node.module == "vibench" else []
                targets = names or [node.module]
            else:
                continue
            for target in targets:
                there = _room(target)
                if target.startswith("vibench.") and there != here:
                    graph.setdefault(here, {}).setdefault(there, f"{path.relative_to(ROOT)}:{node.lineno}")
    return graph


def _circles(graph: dict[str, dict[str, str]]) -> list[list[str]]:
    """One circle through each strongly connected group of rooms (Tarjan), as the edges that close it."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while (w := stack.pop()) != v:
                group.append(w)
            groups.append([v, *group])

    for v in list(graph):
        if v not in index:
            visit(v)
    return [g for g in groups if len(g) > 1]


def test_no_circle_between_rooms_even_for_types():
    """Rooms import in one direction, type-only imports included (docs/architecture.md): the
    contracts (`vibench.api`) name only types of the rooms below them."""
    graph = _room_graph()
    found = [
        ", ".join(f"{a} -> {b} ({graph[a][b]})" for a in g for b in g if b in graph.get(a, {}))
        for g in _circles(graph)
    ]
    assert not found, "rooms that import each other:\n" + "\n".join(found)


def test_the_circle_check_finds_a_circle():
    """The check above is not vacuous: a type-only import of the data room from the contracts
    (as `vibench.api` once had) closes a circle it reports."""
    graph = _room_graph()
    assert "vibench.api" in graph.get("vibench.data", {})  # loaders implement the contract
    graph.setdefault("vibench.api", {})["vibench.data"] = "vibench/api.py:1"
    assert [sorted(g) for g in _circles(graph)] == [["vibench.api", "vibench.data"]]
