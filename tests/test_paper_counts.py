"""Every method's total parameter count in the ``paper`` preset, beside the paper's appendix value;
docs/architecture.md lists both and explains each difference (it is not hidden by testing only
differences between variants)."""

from __future__ import annotations

from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from vibench.engine.config import resolve  # noqa: E402
from vibench.nn.backbones import count_parameters  # noqa: E402
from vibench.registry import methods  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"

#: (method, task, --set) -> (vibench in the paper preset, the paper's table_no_of_params value)
COUNTS = {
    ("posenet", "apr", ()): (7_713_447, 7_713_447),
    ("imunet", "rpr", ()): (1_161_735, 961_031),
    ("flownet", "rpr", ()): (16_729_863, 16_715_520),
    ("mapnet", "apr", ()): (7_713_447, 7_713_447),
    ("mapnet-pgo", "apr", ()): (8_764_078, 7_713_447),
    ("apr-rpr-pgo", "apr", ()): (9_948_334, 7_304_238),
    ("concat", "apr", ()): (9_157_806, 6_726_830),
    ("concat", "rpr", ()): (18_023_943, 15_654_727),
    ("concat-bilstm", "apr", ()): (9_948_334, 7_304_238),
    ("concat-bilstm", "rpr", ()): (18_684_295, 16_315_079),
    ("ssf", "apr", ()): (9_223_598, 6_792_622),
    ("ssf", "rpr", ()): (18_040_455, 15_671_239),
    ("ssf-bilstm", "apr", ()): (10_014_126, 7_320_750),
    ("ssf-bilstm", "rpr", ()): (18_700_807, 16_331_591),
    ("mmtm", "apr", ("modules=FFF",)): (13_959_406, 11_315_310),
    ("mmtm", "rpr", ("modules=FFF",)): (21_506_567, 19_137_351),
    ("auxilearn", "apr", ()): (10_014_145, 7_320_769),
    ("bnn", "apr", ()): (10_014_897, 7_320_750),
    ("bnn", "rpr", ()): (18_701_578, 16_322_453),
}


def paper_preset_count(name: str, task: str, sets: tuple[str, ...]) -> int:
    cls = methods().get(name).load()
    _, options = resolve(cls, preset="paper", cli={}, sets=list(sets), task=task)
    method = cls(task, options)
    ctx = type("Ctx", (), {"stats": None, "image_channels": 3, "config": {}})()
    model = method.build(ctx)
    total = count_parameters(getattr(model, "net", model))
    if hasattr(model, "auxnet"):
        total += count_parameters(model.auxnet)
    return total


@pytest.mark.parametrize("key", list(COUNTS), ids=lambda k: f"{k[0]}-{k[1]}")
def test_paper_preset_count_beside_the_papers(key):
    name, task, sets = key
    ours, paper = COUNTS[key]
    assert paper_preset_count(name, task, sets) == ours
    label = f"{name} (FFF)" if name == "mmtm" else name
    row = f"| {label} | {task} | {ours:,} | {paper:,} | {ours - paper:,} |"
    assert row in DOC.read_text(), f"docs/architecture.md lacks the row {row}"


def test_the_paper_preset_has_no_residual_heads_and_nothing_frozen():
    cls = methods().get("concat").load()
    _, quick = resolve(cls, preset="quick", cli={}, sets=[], task="apr")
    _, paper = resolve(cls, preset="paper", cli={}, sets=[], task="apr")
    assert quick["residual"] and quick["freeze_visual"]
    assert not paper["residual"] and not paper["freeze_visual"]
