"""`vibench plot`: every sub-command end to end on tiny synthetic runs, with the figures' content
checked (lines, boxes, points, the numbers they show) and bad input refused in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("torch")

from conftest import perturb, shared, smooth_trajectory, write  # noqa: E402

pytest.register_assert_rewrite("plot_fixtures")
from plot_fixtures import assert_non_trivial_png, one_line_error, pixels, run  # noqa: E402

pytest_plugins = ("plot_fixtures",)  # the tiny runs and example folder, shared with test_report


# ----------------------------------------------------------------------------- traj


@pytest.fixture
def shifted(tmp_path):
    """A ground truth and two estimates in another frame (rotated, shifted), one noisier."""
    ref = smooth_trajectory(n=300)
    gt = write(tmp_path, "gt.txt", ref)
    a = write(
        tmp_path, "a.tum", perturb(ref, seed=1, pos_noise=0.02), {"method": "posenet", "sequence": "seq"}
    )
    b = write(tmp_path, "b.tum", perturb(ref, seed=2, pos_noise=0.2), {"method": "imunet", "sequence": "seq"})
    return gt, a, b


def test_traj_draws_the_estimates_aligned_as_eval_aligns_them(shifted, tmp_path):
    from vibench.plot import style as st
    from vibench.plot import trajectories as tr

    gt, a, b = shifted
    out = tmp_path / "traj.png"
    res = run("plot", "traj", a, b, "--gt", gt, "--out", out)
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(out)

    for align, close in (("se3", True), ("none", False)):
        items = tr.score([a, b], gt, "ate", align=align)
        with st.rc("default"):
            fig = tr.trajectory_figure(items, "xy")
        ax = fig.axes[0]
        # ground truth + two estimates; start and end markers of each of the three
        assert [ln.get_label() for ln in ax.lines] == ["ground truth", "posenet", "imunet"]
        assert len(ax.collections) == 6
        gt_xy = np.column_stack(ax.lines[0].get_data())
        est_xy = np.column_stack(ax.lines[1].get_data())
        # the plotted distance is the ATE vibench eval reports for the same alignment
        ev = json.loads(run("eval", a, "--gt", gt, "--align", align, "--format", "json").stdout)
        ate = np.sqrt(np.mean(np.sum((est_xy - gt_xy) ** 2, axis=1)))
        assert ate <= ev[0]["rmse"] + 1e-9
        assert (ev[0]["rmse"] < 0.1) == close
        assert (ate < 0.1) == close
        st.plt.close(fig)


def test_traj_planes_formats_dpi_and_paper_style(shifted, tmp_path):
    gt, a, b = shifted
    for name in ("t.svg", "t.pdf"):
        assert run("plot", "traj", a, "--gt", gt, "--out", tmp_path / name).exit_code == 0
    assert b"<svg" in (tmp_path / "t.svg").read_bytes()[:400]
    assert (tmp_path / "t.pdf").read_bytes().startswith(b"%PDF")
    assert (
        run(
            "plot", "traj", a, "--gt", gt, "--plane", "3d", "--out", tmp_path / "3d.png", "--dpi", "50"
        ).exit_code
        == 0
    )
    assert (
        run(
            "plot", "traj", a, "--gt", gt, "--plane", "xz", "--out", tmp_path / "xz.png", "--dpi", "100"
        ).exit_code
        == 0
    )
    assert pixels(tmp_path / "xz.png").shape[1] == 2 * pixels(tmp_path / "3d.png").shape[1]
    assert (
        run(
            "plot", "traj", a, "--gt", gt, "--style", "paper", "--dpi", "100", "--out", tmp_path / "p.png"
        ).exit_code
        == 0
    )
    assert pixels(tmp_path / "p.png").shape[1] == 340  # one LaTeX column: 3.4 in


def test_traj_of_runs_finds_ground_truth_through_headers(runs, tmp_path):
    out = tmp_path / "runs.png"
    res = run("plot", "traj", runs["bnn"], runs["imunet"], "--out", out, "--sync", "interpolate")
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(out)


def test_traj_bad_input(shifted, tmp_path):
    gt, a, _ = shifted
    out = tmp_path / "x.png"
    one_line_error(
        run("plot", "traj", tmp_path / "missing.tum", "--gt", gt, "--out", out), "missing.tum", "no such file"
    )
    one_line_error(
        run("plot", "traj", a, "--gt", gt, "--out", tmp_path / "x.jpg"), "figure file suffix", ".jpg"
    )
    one_line_error(run("plot", "traj", a, "--gt", gt, "--plane", "xw", "--out", out), "plane")
    one_line_error(run("plot", "traj", a, "--gt", gt, "--style", "poster", "--out", out), "style")
    one_line_error(run("plot", "traj", a, "--gt", gt, "--align", "affine", "--out", out), "alignment")
    bad = tmp_path / "bad.tum"
    bad.write_text("1 2 3\n")
    one_line_error(run("plot", "traj", bad, "--gt", gt, "--out", out), "bad.tum")
    assert not list(tmp_path.glob("x.*")) and not list(tmp_path.glob(".x*"))


# ----------------------------------------------------------------------------- error


def test_error_over_time_shows_the_metric_errors(shifted, tmp_path):
    from vibench.plot import style as st
    from vibench.plot import trajectories as tr

    gt, a, b = shifted
    out = tmp_path / "err.png"
    assert run("plot", "error", a, b, "--gt", gt, "-m", "med", "--out", out).exit_code == 0
    assert_non_trivial_png(out)
    items = tr.score([a, b], gt, "med")
    with st.rc("default"):
        fig = tr.error_figure(items)
    axes = [ax for ax in fig.axes if ax.lines]
    assert [ax.get_ylabel() for ax in axes] == ["med position [m]", "med orientation [deg]"]
    ev = json.loads(run("eval", a, b, "--gt", gt, "-m", "med", "--format", "json").stdout)
    for ax, quantity in zip(axes, ("position", "orientation"), strict=False):
        assert len(ax.lines) == 2
        for line, rec in zip(ax.lines, [r for r in ev if r["quantity"] == quantity], strict=False):
            y = line.get_ydata()
            assert len(y) == rec["count"]
            assert np.median(y) == pytest.approx(rec["median"])
    st.plt.close(fig)


def test_error_along_the_path_coloured_by_the_error(shifted, tmp_path):
    from matplotlib.collections import LineCollection

    from vibench.plot import style as st
    from vibench.plot import trajectories as tr

    gt, a, b = shifted
    out = tmp_path / "along.png"
    assert run("plot", "error", a, b, "--gt", gt, "--along", "--out", out).exit_code == 0
    assert_non_trivial_png(out, min_colours=30)  # the colour map
    items = tr.score([a, b], gt, "ate")
    with st.rc("default"):
        fig = tr.error_figure(items, along=True)
    segs = [c for ax in fig.axes[:2] for c in ax.collections if isinstance(c, LineCollection)]
    assert len(segs) == 2 and len(fig.axes) == 3  # two panels and the colour bar
    ev = json.loads(run("eval", b, "--gt", gt, "--format", "json").stdout)[0]
    assert segs[1].get_array().max() <= ev["max"] + 1e-12
    assert segs[1].get_array().max() > 0.5 * ev["max"]
    st.plt.close(fig)


def test_error_along_in_another_plane(tmp_path):
    """KITTI drives in x-z: drawn in x-y its path collapses to a line, in x-z it is the track."""
    from matplotlib.collections import LineCollection

    from vibench.plot import style as st
    from vibench.plot import trajectories as tr

    gt = shared("kitti/KITTI_00_gt.txt")
    est = shared("kitti/KITTI_00_ORB.txt")
    out = tmp_path / "along.png"
    assert run("plot", "error", est, "--gt", gt, "--along", "--plane", "xz", "--out", out).exit_code == 0
    items = tr.score([est], gt, "ate")
    spans = {}
    for plane in ("xy", "xz"):
        with st.rc("default"):
            fig = tr.error_figure(items, along=True, plane=plane)
        (lc,) = [c for c in fig.axes[0].collections if isinstance(c, LineCollection)]
        points = np.concatenate([seg for seg in lc.get_segments()])
        spans[plane] = np.ptp(points, axis=0)
        assert fig.axes[0].get_ylabel() == f"{plane[1]} [m]"
        st.plt.close(fig)
    assert spans["xz"][1] > 400 and spans["xy"][1] < 30  # KITTI 00: 496 m in z, 26 m in y
    one_line_error(
        run("plot", "error", est, "--gt", gt, "--along", "--plane", "3d", "--out", tmp_path / "e.png"),
        "3d",
    )


def test_error_bad_metric(shifted, tmp_path):
    gt, a, _ = shifted
    one_line_error(
        run("plot", "error", a, "--gt", gt, "-m", "atee", "--out", tmp_path / "e.png"),
        "atee",
        "did you mean 'ate'",
    )


# ----------------------------------------------------------------------------- box


def test_box_per_method_over_seeds_and_sequences(example, tmp_path):
    from vibench.plot import results
    from vibench.plot import style as st

    out = tmp_path / "box.png"
    res = run("plot", "box", example / "results.json", "-m", "ate", "--out", out)
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(out)
    records = results.load([example])
    with st.rc("default"):
        fig = results.box_figure(records, "ate")
    ax = fig.axes[0]
    boxes = [p for p in ax.patches]
    assert len(boxes) == 3  # one per method
    points = [c for c in ax.collections if len(c.get_offsets())]
    assert [len(c.get_offsets()) for c in points] == [6, 6, 6]  # 3 seeds x 2 sequences
    ate = [r["rmse"] for r in records if r["metric"] == "ate"]
    shown = np.concatenate([c.get_offsets()[:, 1] for c in points])
    assert sorted(shown) == pytest.approx(sorted(ate))
    st.plt.close(fig)
    with st.rc("default"):
        fig = results.box_figure(records, "med", by="sequence")
    assert [len(ax.patches) for ax in fig.axes] == [6, 6]  # two quantities, 3 methods x 2 seqs
    st.plt.close(fig)


def test_box_bad_input(example, tmp_path):
    one_line_error(
        run("plot", "box", example / "results.json", "-m", "rpe", "--out", tmp_path / "b.png"), "rpe", "ate"
    )
    one_line_error(run("plot", "box", tmp_path / "none.json", "--out", tmp_path / "b.png"), "none.json")
    one_line_error(
        run("plot", "box", example / "results.json", "--by", "colour", "--out", tmp_path / "b.png"), "colour"
    )


# ----------------------------------------------------------------------------- curves


def test_curves_overlay_runs_and_mark_the_best_epoch(runs, tmp_path):
    from vibench.plot import style as st
    from vibench.plot import training
    from vibench.plot.inputs import best_epoch, open_run, read_metrics

    out = tmp_path / "curves.png"
    res = run("plot", "curves", runs["bnn"], runs["imunet"], "--out", out)
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(out)
    rs = [open_run(runs["bnn"]), open_run(runs["imunet"])]
    with st.rc("default"):
        fig = training.curves_figure(rs)
    loss_ax, err_ax = fig.axes[:2]
    stars = [ln for ln in loss_ax.lines if ln.get_marker() == "*"]
    assert len(stars) == 2
    assert len([ln for ln in loss_ax.lines if ln.get_marker() != "*"]) == 4  # train + val each
    for r, star in zip(rs, stars, strict=False):
        m = read_metrics(r)
        best = best_epoch(m)
        assert star.get_xdata()[0] == best
        assert star.get_ydata()[0] == pytest.approx(m["val_loss"][list(m["epoch"]).index(best)])
    assert len([ln for ln in err_ax.lines if ln.get_marker() != "*"]) == 2
    st.plt.close(fig)
    # a folder of runs: all of them
    assert run("plot", "curves", runs["bnn"].parents[3], "--out", tmp_path / "all.png").exit_code == 0


def test_curves_bad_input(tmp_path):
    one_line_error(
        run("plot", "curves", tmp_path / "nope", "--out", tmp_path / "c.png"), "nope", "no such file"
    )
    run_dir = tmp_path / "r"
    run_dir.mkdir()
    (run_dir / "config.json").write_text("{}")
    one_line_error(run("plot", "curves", run_dir, "--out", tmp_path / "c.png"), "metrics.csv")
    (run_dir / "metrics.csv").write_text("epoch,train_loss\n1,abc\n")
    one_line_error(run("plot", "curves", run_dir, "--out", tmp_path / "c.png"), "metrics.csv:2", "train_loss")


# ----------------------------------------------------------------------------- uncertainty


def test_uncertainty_of_a_bnn_run(runs, tmp_path):
    from vibench.plot import style as st
    from vibench.plot import uncertainty
    from vibench.plot.inputs import open_run, read_variance

    out = tmp_path / "unc.png"
    res = run("plot", "uncertainty", runs["bnn"], "--out", out)
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(out)
    r = open_run(runs["bnn"])
    (series,) = uncertainty.sigma_series(r)
    _, var = read_variance(runs["bnn"] / "predictions" / "s2.variance.txt")
    assert len(series.sigma) == len(var) == 80
    assert series.sigma == pytest.approx(np.sqrt(var.sum(axis=1)))
    med = json.loads((runs["bnn"] / "results.json").read_text())["records"]
    med = next(x for x in med if x["metric"] == "med" and x["quantity"] == "position")
    assert np.median(series.error) == pytest.approx(med["median"])
    with st.rc("default"):
        fig = uncertainty.uncertainty_figure(r)
    scatter = [c for ax in fig.axes for c in ax.collections if c.get_offsets().shape[0] == 80]
    assert scatter and fig.axes[2].get_title().startswith("r = ")
    st.plt.close(fig)


def test_uncertainty_needs_a_bnn_run(runs, tmp_path):
    one_line_error(run("plot", "uncertainty", runs["ssf"], "--out", tmp_path / "u.png"), "not a bnn run")
    one_line_error(
        run("plot", "uncertainty", tmp_path, "--out", tmp_path / "u.png"), "not a vibench run folder"
    )
    assert not (tmp_path / "u.png").exists()


# ----------------------------------------------------------------------------- gates


def test_gates_clean_against_each_severity(runs, tmp_path):
    from vibench.plot import gates
    from vibench.plot import style as st
    from vibench.plot.inputs import open_run, run_gates

    out = tmp_path / "gates.png"
    res = run("plot", "gates", runs["ssf"], "--out", out)
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(out)
    summary = gates.gate_summary(run_gates(open_run(runs["ssf"])))
    assert list(summary) == [("ssf", "blur")]
    series = summary[("ssf", "blur")]
    assert set(series) == {"visual", "inertial"}
    assert [s for s, _, _ in series["visual"]] == [0.0, 2.0, 4.0]
    with np.load(runs["ssf"] / "predictions" / "corrupt-blur-4" / "s2.gates.npz") as data:
        mask = data["gate_ssf"]
    half = mask.shape[1] // 2
    assert series["visual"][2][1] == pytest.approx(mask[:, :half].mean())
    assert series["inertial"][2][1] == pytest.approx(mask[:, half:].mean())
    with st.rc("default"):
        fig = gates.gates_figure(open_run(runs["ssf"]), "blur")
    assert len(fig.axes[0].lines) == 2 and len(fig.axes[0].lines[0].get_xdata()) == 3
    st.plt.close(fig)


def test_gates_bad_input(runs, tmp_path):
    one_line_error(
        run("plot", "gates", runs["imunet"], "--out", tmp_path / "g.png"),
        "no gates recorded",
        "`record_gates`",
    )
    one_line_error(
        run("plot", "gates", runs["ssf"], "--corrupt", "blurr", "--out", tmp_path / "g.png"),
        "blurr",
        "did you mean 'blur'",
    )


# ----------------------------------------------------------------------------- robustness


def test_robustness_from_run_folders(runs, tmp_path):
    from vibench.plot import results
    from vibench.plot import style as st

    out = tmp_path / "rob.png"
    res = run("plot", "robustness", runs["ssf"], runs["bnn"], "--out", out)
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(out)
    records = results.records_of([runs["ssf"], runs["bnn"]], "ate")
    assert {r["corruption"] for r in records} == {None, "blur:2", "blur:4"}
    with st.rc("default"):
        fig = results.robustness_figure(records, "ate")
    ax = fig.axes[0]
    assert ax.get_title() == "blur"
    lines = {c.get_label(): c.lines[0] for c in ax.containers}  # one errorbar per method
    assert {m: tuple(ln.get_xdata()) for m, ln in lines.items()} == {
        "ssf": (0.0, 2.0, 4.0),
        "bnn": (0.0, 4.0),
    }
    clean = next(r["rmse"] for r in records if r["method"] == "ssf" and r["corruption"] is None)
    assert lines["ssf"].get_ydata()[0] == pytest.approx(clean)
    st.plt.close(fig)


def test_robustness_from_eval_records(runs, tmp_path):
    folder = runs["ssf"] / "predictions" / "corrupt-blur-2"
    recs = tmp_path / "blur.json"
    assert (
        run(
            "eval",
            folder,
            runs["ssf"] / "predictions" / "s2.tum",
            "-m",
            "ate",
            "--sync",
            "interpolate",
            "--out",
            recs,
            "--format",
            "json",
        ).exit_code
        == 0
    )
    assert run("plot", "robustness", recs, "--out", tmp_path / "r.png").exit_code == 0
    assert_non_trivial_png(tmp_path / "r.png")


def test_robustness_without_corruptions(example, tmp_path):
    one_line_error(
        run("plot", "robustness", example / "results.json", "--out", tmp_path / "r.png"),
        "no ate records of corrupted predictions",
        "vibench predict's",
    )
    assert not (tmp_path / "r.png").exists()


# ----------------------------------------------------------------------------- colours


def test_method_colours_are_stable_and_distinct():
    from vibench.plot import style as st

    assert st.method_style("posenet") == st.method_style("posenet (blur:3)")
    known = {st.method_style(m) for m in st.KNOWN_METHODS}
    assert len(known) == len(st.KNOWN_METHODS)  # 16 methods: no two look the same
    assert st.method_style("my-plugin") == st.method_style("my-plugin")
    styles = st.distinct_styles(["ssf/seed-0", "ssf/seed-1", "bnn/seed-0"])
    assert styles["ssf/seed-0"].color == styles["ssf/seed-1"].color
    assert styles["ssf/seed-0"] != styles["ssf/seed-1"]
    # two plugin names hashed to one colour still differ within a figure
    by_colour = {}
    for k in range(200):
        by_colour.setdefault(st.method_style(f"plugin-{k}"), []).append(f"plugin-{k}")
    a, b = next(v for v in by_colour.values() if len(v) > 1)[:2]
    assert st.method_style(a) == st.method_style(b)
    styles = st.distinct_styles([a, b])
    assert styles[a].color != styles[b].color


def _lab(hex_colour: str) -> np.ndarray:
    """sRGB -> CIE L*a*b* (D65), to measure how far apart two colours look."""
    from matplotlib.colors import to_rgb

    c = np.array(to_rgb(hex_colour))
    c = np.where(c > 0.04045, ((c + 0.055) / 1.055) ** 2.4, c / 12.92)
    xyz = (
        np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
        @ c
        / np.array([0.95047, 1.0, 1.08883])
    )
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def test_twenty_colours_as_far_apart_as_the_muted_schemes_own():
    from vibench.plot import style as st

    def closest(colours):
        return min(np.linalg.norm(_lab(a) - _lab(b)) for i, a in enumerate(colours) for b in colours[i + 1 :])

    assert len(set(st.PALETTE)) == len(st.PALETTE) == 20
    assert closest(st.PALETTE) == pytest.approx(closest(st.PALETTE[:9]))  # Tol's muted: 22.8
    assert closest(st.PALETTE[:9]) > 22
    assert all(np.linalg.norm(_lab(c) - _lab(st.GT_COLOUR)) > 40 for c in st.PALETTE)


def test_fifteen_methods_get_fifteen_colours_and_baselines_keep_theirs():
    from vibench.plot import style as st

    # the README's box plot: 11 built-in methods; posenet and ssf shared olive with 9 colours
    readme = [
        "apr-rpr-pgo",
        "auxilearn",
        "bnn",
        "concat",
        "concat-bilstm",
        "mapnet",
        "mapnet-pgo",
        "mmtm",
        "posenet",
        "ssf",
        "ssf-bilstm",
    ]
    for names in (
        readme + [f"plugin-{k}" for k in range(4)],  # 15 with four plugins
        [f"plugin-{k}" for k in range(15)],  # 15 names no one registered
        list(st.KNOWN_METHODS[:15]),
    ):
        styles = st.distinct_styles(names)
        assert len({styles[n].color for n in names}) == 15, names
        assert all(styles[n].linestyle == "-" for n in names)
        for n in names:
            if n in st.KNOWN_METHODS:  # a baseline looks the same in every figure
                assert styles[n] == st.method_style(n)
    assert st.distinct_styles(readme)["posenet"].color == st.PALETTE[0]
    assert st.distinct_styles(readme)["ssf"].color == st.PALETTE[4]
    # a plugin name listed before posenet does not take posenet's colour
    clash = next(
        f"p{k}" for k in range(500) if st.method_style(f"p{k}").color == st.method_style("p0").color and k
    )
    styles = st.distinct_styles(["p0", clash, "posenet"])
    assert styles["posenet"].color == st.PALETTE[0]
    assert len({s.color for s in styles.values()}) == 3
    # past twenty methods colours repeat, with other dashes
    many = st.distinct_styles([f"plugin-{k}" for k in range(24)])
    assert len({(s.color, s.linestyle) for s in many.values()}) == 24
    assert len({s.color for s in many.values()}) == 20


@pytest.mark.parametrize("argv", [["plot"], ["plot", "tune"]])
def test_help_does_not_import_matplotlib(argv):
    import subprocess
    import sys

    code = (
        f"import sys; from vibench.cli import app; sys.argv=['vibench',*{argv!r},'--help'];\n"
        "try:\n    app()\nexcept SystemExit:\n    pass\n"
        "assert not {'matplotlib', 'torch', 'optuna'} & set(sys.modules), 'heavy'"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "--out" in proc.stdout if argv[-1] == "tune" else "tune" in proc.stdout


def test_gates_of_mmtm_modules_from_written_files(tmp_path):
    """MMTM gates are one modality each (``mmtm1_visual``, ``mmtm1_imu``): one row per module;
    the severity comes from the ``# corruption:`` header of the folder's predictions."""
    from vibench.plot import gates
    from vibench.plot import style as st
    from vibench.plot.inputs import open_run, run_gates
    from vibench.trajectory import Trajectory, write_tum

    run_dir = tmp_path / "mmtm" / "seed-0"
    (run_dir / "predictions").mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"method": "mmtm", "seed": 0, "task": "apr"}))
    rng = np.random.default_rng(0)
    traj = smooth_trajectory(n=20)
    levels = {None: 1.0, "occlusion:2": 0.8, "occlusion:5": 0.5}
    for corruption, visual in levels.items():
        folder = run_dir / "predictions"
        if corruption:
            folder = folder / ("corrupt-" + corruption.replace(":", "-"))
            folder.mkdir()
        write_tum(
            folder / "s.tum",
            Trajectory(traj.t, traj.xyz, traj.q),
            {"method": "mmtm", **({"corruption": corruption} if corruption else {})},
        )
        np.savez(
            folder / "s.gates.npz",
            t_ns=np.arange(20),
            gate_mmtm1_visual=visual + 0.01 * rng.standard_normal((20, 64)),
            gate_mmtm1_imu=np.full((20, 32), 2 - visual),
            gate_mmtm3_visual=np.full((20, 16), visual),
            gate_mmtm3_imu=np.ones((20, 8)),
        )
    summary = gates.gate_summary(run_gates(open_run(run_dir)))
    assert list(summary) == [("mmtm1", "occlusion"), ("mmtm3", "occlusion")]
    imu = summary[("mmtm1", "occlusion")]["inertial"]
    assert [(s, round(m, 6)) for s, m, _ in imu] == [(0.0, 1.0), (2.0, 1.2), (5.0, 1.5)]
    out = tmp_path / "g.png"
    assert run("plot", "gates", run_dir, "--out", out).exit_code == 0
    assert_non_trivial_png(out)
    with st.rc("default"):
        fig = gates.gates_figure(open_run(run_dir))
    assert [ax.get_title() for ax in fig.axes] == ["mmtm1: occlusion", "mmtm3: occlusion"]
    st.plt.close(fig)


def test_hints_name_options_the_command_has(tmp_path):
    """The duplicate-stamp warning of plot traj names `--duplicates`, and plot traj has it."""
    est = shared("euroc/V1_02_medium/V102.txt")
    gt = shared("euroc/V1_02_medium/V102_groundtruth.csv")
    res = run("plot", "traj", est, "--gt", gt, "--out", tmp_path / "t.png")
    assert res.exit_code == 0, res.output
    assert "--duplicates first keeps the first of each" in res.stderr
    res = run("plot", "traj", est, "--gt", gt, "--out", tmp_path / "t.png", "--duplicates", "first")
    assert res.exit_code == 0 and "dropped 4 pose(s)" in res.stderr
