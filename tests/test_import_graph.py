"""The package's import graph (every import statement, also those inside functions) has no
circles, and nothing outside ``vibench.cli`` imports the command line (docs/architecture.md,
"What may import what")."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "vibench"

#: Modules allowed to import vibench.cli: the ``python -m vibench`` entry point.
CLI_ENTRY_POINTS = {"vibench.__main__"}

#: Circles being broken on another branch of issue #14. The test fails once one is gone, so the
#: entry is removed with the merge that breaks it (engine predict <-> train: gone with runs).
BEING_BROKEN: list[list[str]] = []


def module_files(package: Path = PACKAGE) -> dict[str, Path]:
    out = {}
    for path in sorted(package.rglob("*.py")):
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _type_checking_only(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def imported_modules(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules ``name`` imports at run time (``if TYPE_CHECKING:`` blocks excluded)."""

    def known(dotted: str) -> str | None:
        while dotted and dotted not in modules:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    stack: list[ast.AST] = [ast.parse(path.read_text(), str(path))]
    while stack:
        node = stack.pop()
        if _type_checking_only(node):
            stack.extend(getattr(node, "orelse", []))
            continue
        stack.extend(ast.iter_child_nodes(node))
        if isinstance(node, ast.Import):
            found.update(m for a in node.names if (m := known(a.name)))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:  # `from vibench import registry` imports a module
                target = f"{base}.{alias.name}"
                hit = known(target) if target in modules else known(base)
                if hit:
                    found.add(hit)
    found.discard(name)
    return found


@functools.cache
def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    modules = module_files(package)
    return {name: imported_modules(name, path, modules) for name, path in modules.items()}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    out.append(sorted(component))
    return out


def test_the_graph_finds_lazy_imports_and_circles(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..c import x\n")
    (pkg / "c.py").write_text(
        "import typing\nif typing.TYPE_CHECKING:\n    import pkg.d\ndef g():\n    import pkg.a\n"
    )
    (pkg / "d.py").write_text("from pkg import c\n")
    graph = import_graph(pkg)
    assert graph["pkg.a"] == {"pkg.sub.b"}
    assert graph["pkg.sub.b"] == {"pkg.c"}
    assert graph["pkg.c"] == {"pkg.a"}  # TYPE_CHECKING imports do not run
    assert circles(graph) == [["pkg.a", "pkg.c", "pkg.sub.b"]]


def test_vibench_has_no_import_circles():
    found = circles(import_graph())
    new = [c for c in found if c not in BEING_BROKEN]
    assert new == [], "import circles (break them by moving shared helpers below both): " + "; ".join(
        " <-> ".join(c) for c in new
    )
    gone = [c for c in BEING_BROKEN if c not in found]
    assert gone == [], f"{gone} is broken now: remove it from BEING_BROKEN"


def test_only_the_cli_imports_the_cli():
    offenders = {
        name: sorted(m for m in deps if m == "vibench.cli" or m.startswith("vibench.cli."))
        for name, deps in import_graph().items()
        if not name.startswith("vibench.cli") and name not in CLI_ENTRY_POINTS
    }
    offenders = {k: v for k, v in offenders.items() if v}
    assert offenders == {}, f"modules importing the CLI (use vibench.terminal.console): {offenders}"
