"""docs/plugins.md ("Writing a plugin", where README.md sends plugin authors) stays true: every hook
with its signature, the method contract, the testing helpers and the scaffold are documented, and
its Python examples are valid."""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import pytest

from vibench import hookspecs
from vibench.api import Method, ModelContext

PAGE = Path(__file__).resolve().parents[1] / "docs" / "plugins.md"
HOOKS = [name for name, obj in vars(hookspecs).items() if callable(obj) and hasattr(obj, "vibench_spec")]


def section() -> str:
    text = PAGE.read_text()
    assert text.startswith("# Writing a plugin\n")
    return text


def test_the_hooks_are_found():
    assert set(HOOKS) == {"register_methods", "register_datasets", "register_metrics"}


@pytest.mark.parametrize("hook", HOOKS)
def test_every_hook_is_documented_with_its_signature(hook):
    text = section()
    params = ", ".join(inspect.signature(getattr(hookspecs, hook)).parameters)
    assert f"{hook}({params})" in text
    call = re.search(r"register\([^)]*\)", inspect.getdoc(getattr(hookspecs, hook))).group(0)
    line = next(ln for ln in text.splitlines() if ln.startswith(f"{hook}({params})"))
    assert call in line, f"{hook}: {call} is not on its line of docs/plugins.md"


def plain(func) -> str:
    """A signature as documented: parameter names and defaults, no annotations."""
    parts, star = [], False
    for p in inspect.signature(func).parameters.values():
        if p.kind is p.KEYWORD_ONLY and not star:
            parts.append("*")
            star = True
        parts.append(p.name if p.default is p.empty else f"{p.name}={p.default!r}")
    return f"{func.__name__}({', '.join(parts)})"


@pytest.mark.parametrize("name", sorted(Method.__abstractmethods__))
def test_every_abstract_method_of_the_contract_is_documented(name):
    assert f"`{plain(getattr(Method, name))}" in section(), plain(getattr(Method, name))


@pytest.mark.parametrize(
    "name",
    [
        "training_step",
        "configure_optimizer",
        "postprocess",
        "calibrate",
        "end_epoch",
        "load_weights",
        "output_kind",
    ],
)
def test_the_overridable_methods_are_documented(name):
    assert f"`{name}(" in section()


@pytest.mark.parametrize("attr", ["options", "presets", "search_space"])
def test_the_class_attributes_are_documented(attr):
    assert attr in Method.__annotations__
    assert f"`{attr}`" in section()


def test_tasks_and_inputs_are_documented_as_registration_arguments():
    """They are registered with the method, not declared on its class: the page must say so."""
    for attr in ("tasks", "inputs"):
        assert attr not in Method.__annotations__, f"Method.{attr} is back: document it"
    assert "not class attributes" in section()
    assert "register(name, target, *, summary, tasks, inputs" in section()


def test_the_model_context_fields_are_documented():
    for name in ModelContext.__dataclass_fields__:
        assert f"`{name}`" in section(), name


def test_testing_helpers_and_scaffold_are_documented():
    import vibench.testing as testing

    text = section()
    assert f"`{plain(testing.check_method)}`" in text
    for name in (
        "write_tiny_dataset",
        "write_euroc_sequence",
        "make_venv",
        "pip_install_offline",
        "offline_build_problem",
    ):
        assert f"`{name}(" in text, name
    assert "vibench plugins new" in text and "[--dir DIR]" in text
    assert "setuptools>=70.1" in text and "bdist_wheel" in text


def test_python_examples_parse():
    blocks = re.findall(r"```python\n(.*?)```", section(), re.S)
    assert len(blocks) >= 3
    for block in blocks:
        ast.parse(block)
