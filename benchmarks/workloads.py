"""The Python-API workloads, each run in its own child process by ``bench_eval.py``.

    python benchmarks/workloads.py {vibench,evo} REF EST [--ref-format tum|euroc]

Both do the same work -- read both files, associate (nearest stamp within 0.01 s), SE(3)-align
the estimate, then translation APE (``ate``) and rotation-angle APE in degrees (``are``) with
their statistics -- and print one JSON object: per-stage seconds (imports reported separately),
the number of matched pairs and both RMSEs.
"""

from __future__ import annotations

import argparse
import json
import time
from contextlib import contextmanager

MAX_DIFF = 0.01
COMPUTE_STAGES = ("read", "associate", "align", "ate", "are")


class Stages:
    """Wall time per named stage."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str):
        start = time.perf_counter()
        yield
        self.seconds[name] = time.perf_counter() - start


def run_vibench(ref_path: str, est_path: str, ref_format: str, stage: Stages) -> dict:
    with stage("import"):
        from dataclasses import replace

        from vibench.api import AlignedPair, MetricOptions
        from vibench.evaluation.align import estimate
        from vibench.evaluation.metrics import ARE, ATE
        from vibench.evaluation.summary import statistics
        from vibench.trajectory import associate, read_trajectory
    with stage("read"):
        ref = read_trajectory(ref_path, ref_format)
        est = read_trajectory(est_path, "tum")
    with stage("associate"):
        assoc = associate(ref, est, max_diff=MAX_DIFF)
    with stage("align"):
        alignment = estimate(assoc, "se3")
        pair = AlignedPair(replace(assoc, est=alignment.apply(assoc.est)), alignment)
    options = MetricOptions()
    with stage("ate"):
        ate = statistics(ATE().compute(pair, options)[0].errors)
    with stage("are"):
        are = statistics(ARE().compute(pair, options)[0].errors)
    return {"pairs": assoc.pairs, "ate_rmse": ate["rmse"], "are_rmse": are["rmse"]}


def run_evo(ref_path: str, est_path: str, ref_format: str, stage: Stages) -> dict:
    with stage("import"):
        from evo.core import metrics, sync
        from evo.tools import file_interface
    read_ref = (
        file_interface.read_euroc_csv_trajectory
        if ref_format == "euroc"
        else file_interface.read_tum_trajectory_file
    )
    with stage("read"):
        ref = read_ref(ref_path)
        est = file_interface.read_tum_trajectory_file(est_path)
    with stage("associate"):
        ref, est = sync.associate_trajectories(ref, est, max_diff=MAX_DIFF)
    with stage("align"):
        est.align(ref, correct_scale=False)
    with stage("ate"):
        ape_t = metrics.APE(metrics.PoseRelation.translation_part)
        ape_t.process_data((ref, est))
        ate = ape_t.get_all_statistics()
    with stage("are"):
        ape_r = metrics.APE(metrics.PoseRelation.rotation_angle_deg)
        ape_r.process_data((ref, est))
        are = ape_r.get_all_statistics()
    return {"pairs": est.num_poses, "ate_rmse": ate["rmse"], "are_rmse": are["rmse"]}


RUNNERS = {"vibench": run_vibench, "evo": run_evo}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("tool", choices=sorted(RUNNERS))
    parser.add_argument("ref")
    parser.add_argument("est")
    parser.add_argument("--ref-format", choices=("tum", "euroc"), default="tum")
    args = parser.parse_args()
    stage = Stages()
    result = RUNNERS[args.tool](args.ref, args.est, args.ref_format, stage)
    result["stages"] = stage.seconds
    result["compute_s"] = sum(stage.seconds[name] for name in COMPUTE_STAGES)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
