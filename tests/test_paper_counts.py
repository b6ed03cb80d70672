"""Every method's total parameter count in the ``paper`` preset, beside the paper's appendix value;
docs/parameter-counts.md lists both and explains each difference (it is not hidden by testing only
differences between variants)."""

from __future__ import annotations

from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from vibench.engine.config import resolve  # noqa: E402
from vibench.nn.backbones import count_parameters  # noqa: E402
from vibench.registry import methods  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "parameter-counts.md"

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


CTX = type("Ctx", (), {"stats": None, "image_channels": 3, "config": {}})()


def paper_preset_count(name: str, task: str, sets: tuple[str, ...]) -> int:
    cls = methods().get(name).load()
    _, options = resolve(cls, preset="paper", cli={}, sets=list(sets), task=task)
    method = cls(task, options)
    model = method.build(CTX)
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
    assert row in DOC.read_text(), f"docs/parameter-counts.md lacks the row {row}"


#: the fusion methods and their tasks
FUSION = [
    (name, task)
    for name in ("concat", "concat-bilstm", "ssf", "ssf-bilstm", "mmtm", "bnn")
    for task in ("apr", "rpr")
] + [("apr-rpr-pgo", "apr"), ("auxilearn", "apr")]


@pytest.mark.parametrize("name,task", FUSION)
def test_the_paper_preset_is_the_papers_network_and_optimisation(name, task):
    """Plain fused heads, nothing frozen, Adam at the paper's constant 1e-4 (batch 50, 1000
    epochs, 224x224); ``quick`` is the documented CPU-budget variant."""
    cls = methods().get(name).load()
    engine, paper = resolve(cls, preset="paper", cli={}, sets=[], task=task)
    assert not paper["residual"] and not paper["freeze_visual"]
    assert paper["head_lr_mult"] == 1.0  # one rate for the whole network
    assert (engine["lr"], engine["batch_size"], engine["epochs"], engine["image_size"]) == (
        1e-4,
        50,
        1000,
        224,
    )
    assert engine["lr_schedule"] == "constant" and engine["warmup"] == 0.0
    _, quick = resolve(cls, preset="quick", cli={}, sets=[], task=task)
    assert quick["residual"] and quick["freeze_visual"] == (task == "apr")
    method = cls(task, paper)
    optimizer = method.configure_optimizer(method.build(CTX), engine["lr"])
    assert isinstance(optimizer.primary if hasattr(optimizer, "primary") else optimizer, torch.optim.Adam)
