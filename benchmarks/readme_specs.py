"""Which blocks of benchmarks/README.md are generated, from which committed records, with which
``vibench table`` options (each section's "Command" shows the same), and how each section's
prose is checked (:mod:`readme_blocks`).

:data:`PENDING` names the blocks whose records are not committed yet: their hand-copied text
stays in the README between pending markers. ``tests/test_benchmark_tables.py`` holds it to
exactly the blocks whose ``benchmarks/results/<experiment>/`` is absent, so committing records
without regenerating (or regenerating without committing them) fails; when records arrive,
remove their blocks from it, run ``python benchmarks/reproduce_paper.py --readme``, and rewrite
the section's "What it means" until its numbers pass the prose check.
"""

from __future__ import annotations

import readme_parts as parts
import readme_reproduction as repro
from readme_blocks import Block, TableCommand, gains, vibench_table
from readme_parts import VAL_DP, VAL_DQ, Row
from readme_prose import Prose

REPRO = "## `reproduce_paper.py`"
INERTIAL = "## `experiments/inertial.yaml`"
PHYSICS = "## The physics start"
ABLATION = "## `experiments/inertial-ablation.yaml`"
FUSION = "## `experiments/inertial-fusion.yaml`"
PAPER = "## `experiments/synthetic-paper.yaml`"
BNN = "## `bench_bnn.py`"
STATS = "## `bench_stats.py`"
#: what else names a method in the prose (the method names themselves match, case and hyphens
#: aside: "PoseNet", "mean pose", "concatenation")
ALIASES = {
    "APR-RPR+PGO": "apr-rpr-pgo",
    "gyroscope": "gyro-integration",
    "bias-calibrated": "gyro-calibrated",
    "calibrated reference": "gyro-calibrated",
}

REL = {"metric": "rel", "stat": "median", "ci": 95.0}

# -- experiments/inertial.yaml
INERTIAL_VS_RAW = TableCommand(**REL, baseline="gyro-integration")
INERTIAL_VS_CAL = TableCommand(**REL, baseline="gyro-calibrated")
INERTIAL_ATE = TableCommand(metric="ate", ci=95.0, baseline="constant-velocity")

# -- the physics start (experiments/physics-start.yaml)
PHYSICS_VS_START = TableCommand(**REL, baseline="gyro-calibrated", decimals=5)
CHOICE = tuple(
    Row(label, "imunet-residual", variant, seeds=(0, 1))
    for label, variant in (("1", "lr-mult-1"), ("0.1", "lr-mult-0.1"), ("0.01 (default)", ""))
) + (Row("the start (epoch 0)", "imunet-residual", seeds=(0, 1), epoch=0),)

# -- experiments/inertial-ablation.yaml
ABLATION_VS_RAW = TableCommand(**REL, baseline="gyro-integration")
ABLATION_ROWS = tuple(
    Row(label, "imunet", variant)
    for label, variant in (
        ("imunet@quick (6 epochs, window 200)", "quick"),
        ("imunet@epochs-x4 (24 epochs)", "epochs-x4"),
        ("imunet@window-50", "window-50"),
        ("imunet@window-50-epochs-x4", "window-50-epochs-x4"),
    )
) + (Row("gyro-integration (raw)", "gyro-integration"), Row("gyro-calibrated", "gyro-calibrated"))

# -- experiments/inertial-fusion.yaml
FUSION_VS_IMUNET = TableCommand(**REL, baseline="imunet")
FUSION_VS_RESIDUAL = TableCommand(**REL, baseline="imunet-residual")
FUSION_ATE = TableCommand(metric="ate", ci=95.0, baseline="constant-velocity")

# -- experiments/synthetic-paper.yaml: one bench, three parts told apart by --only
PLACEMENTS = "variant=-,F--,-F-,--F,FF-,F-F,-FF,FFF"
PLACEMENTS_VS_POSENET = TableCommand(
    metric="med", stat="median", ci=95.0, baseline="posenet", only=("task=apr,corruption=-", PLACEMENTS)
)
CV_VS_CV = TableCommand(
    metric="ate", ci=95.0, baseline="constant-velocity", only=("task=rpr,corruption=-,variant=-",)
)

BLOCKS: tuple[Block, ...] = (
    Block("reproduction tables", "synthetic", REPRO, build=repro.tables),
    Block("reproduction key numbers", "synthetic", REPRO, build=repro.key_numbers),
    Block(
        "inertial tables",
        "inertial",
        INERTIAL,
        parts=tuple(vibench_table(c) for c in (INERTIAL_VS_RAW, INERTIAL_VS_CAL, INERTIAL_ATE)),
        findings=(
            gains(INERTIAL_VS_RAW, "orientation", "Δe_med,q"),
            gains(INERTIAL_VS_CAL, "orientation", "Δe_med,q", ("imunet-residual", "imunet")),
            gains(INERTIAL_VS_RAW, "position", "Δe_med,p", ("imunet-residual",), baseline="imunet"),
            gains(INERTIAL_VS_RAW, "orientation", "Δe_med,q", ("imunet-residual",), baseline="imunet"),
            gains(INERTIAL_ATE, "translation", "ATE"),
        ),
    ),
    Block(
        "physics-start tables",
        "physics-start",
        PHYSICS,
        parts=(
            parts.validation("`correction_lr_mult`", CHOICE, (VAL_DQ, VAL_DP)),
            parts.physics_start(),
            vibench_table(PHYSICS_VS_START),
        ),
        findings=(
            parts.physics_start_outcomes(),
            gains(PHYSICS_VS_START, "orientation", "Δe_med,q"),
            gains(PHYSICS_VS_START, "position", "Δe_med,p", baseline="constant-velocity"),
        ),
    ),
    Block(
        "inertial-ablation tables",
        "inertial-ablation",
        ABLATION,
        parts=(parts.validation("method", ABLATION_ROWS, (VAL_DP, VAL_DQ)), vibench_table(ABLATION_VS_RAW)),
        findings=(
            gains(ABLATION_VS_RAW, "orientation", "Δe_med,q"),
            gains(ABLATION_VS_RAW, "orientation", "Δe_med,q", ("imunet",), baseline="gyro-calibrated"),
            gains(ABLATION_VS_RAW, "position", "Δe_med,p", ("imunet",), baseline="imunet@quick"),
        ),
    ),
    Block(
        "inertial-fusion tables",
        "inertial-fusion",
        FUSION,
        parts=tuple(vibench_table(c) for c in (FUSION_VS_IMUNET, FUSION_VS_RESIDUAL, FUSION_ATE)),
        findings=(
            gains(FUSION_VS_IMUNET, "orientation", "Δe_med,q", ("concat",), baseline="concat@paper-branch"),
            gains(FUSION_VS_IMUNET, "position", "Δe_med,p", ("concat",), baseline="concat@paper-branch"),
            gains(FUSION_VS_RESIDUAL, "position", "Δe_med,p", ("concat@gyro",)),
            gains(FUSION_VS_RESIDUAL, "orientation", "Δe_med,q", ("concat@gyro",)),
            gains(FUSION_VS_IMUNET, "orientation", "Δe_med,q"),
            gains(FUSION_ATE, "translation", "ATE"),
        ),
    ),
    Block(
        "placements tables",
        "synthetic-paper",
        PAPER,
        parts=(parts.placements, vibench_table(PLACEMENTS_VS_POSENET)),
        findings=(
            gains(PLACEMENTS_VS_POSENET, "position", "MMTM placements, e_med,p", ("mmtm",)),
            gains(PLACEMENTS_VS_POSENET, "orientation", "MMTM placements, e_med,q", ("mmtm",)),
        ),
    ),
    Block(
        "cross-validation table",
        "synthetic-paper",
        PAPER,
        parts=(vibench_table(CV_VS_CV),),
        findings=(gains(CV_VS_CV, "translation", "ATE over the two folds"),),
    ),
    Block(
        "gates table",
        "synthetic-paper",
        PAPER,
        parts=(parts.gate_counts(),),
        findings=(parts.gate_shares(),),
    ),
)

#: the blocks whose records are not committed yet (their text in the README is hand-copied)
PENDING = (
    "inertial tables",
    "physics-start tables",
    "inertial-ablation tables",
    "inertial-fusion tables",
    "placements tables",
    "cross-validation table",
    "gates table",
)

#: the prose checks, one per section with generated blocks
PROSE: tuple[Prose, ...] = (
    Prose(
        REPRO,
        ("reproduction tables", "reproduction key numbers"),
        aliases=ALIASES,
        quotes=(
            ("seed 0 of a 3-seed grid of the same preset", BNN),
            ("Spearman ρ 0.45 apr, 0.46 rpr", BNN),
            ("from 1.4 m² clean to 6.5 m² at level 5", BNN),
            ("(peak at level 2)", BNN),
            ("(< 1 % from clean to blur 5)", BNN),
            ("within ±10 % of clean", BNN),
            ("seed 0 of that 3-seed grid", BNN),
            ("at 3 seeds it calls 17-51 % of no-change grids significant", STATS),
        ),
    ),
    Prose(INERTIAL, ("inertial tables",)),
    Prose(PHYSICS, ("physics-start tables",)),
    Prose(ABLATION, ("inertial-ablation tables",)),
    Prose(FUSION, ("inertial-fusion tables",)),
    Prose(PAPER, ("placements tables", "cross-validation table", "gates table")),
)


def block(name: str) -> Block:
    return next(b for b in BLOCKS if b.name == name)
