"""`vibench plot tune`: a study's optimisation history and parameter importances, drawn from a
real Optuna study (sqlite, the user attributes and parameter names `vibench tune` writes) with
complete, pruned and failed trials; the figure's data are checked against the trials."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("torch")  # plan() loads the method, as `vibench tune` does
optuna = pytest.importorskip("optuna")

pytest.register_assert_rewrite("plot_fixtures")
from plot_fixtures import assert_non_trivial_png, one_line_error, pixels, run  # noqa: E402

PARAMS = ("gamma", "alpha", "beta")
#: trial number -> (state, value or intermediate values, params)
TRIALS = [
    ("complete", 0.95, (1.0, 1.0, 1.0)),
    ("complete", 0.93, (2.0, 0.5, 1.0)),
    ("pruned", {1: 1.4, 2: 1.1}, (0.2, 8.0, 0.3)),
    ("complete", 0.97, (0.5, 3.0, 4.0)),
    ("complete", 0.91, (1.25, 0.704, 1.96)),
    ("pruned", {1: 1.3}, (9.0, 0.1, 0.1)),
    ("complete", 0.92, (1.5, 0.8, 2.5)),
    ("fail", None, (0.15, 0.11, 4.6)),
    ("pruned", {}, (3.0, 3.0, 3.0)),  # pruned before its first report
]


def identity(tmp_path):
    """The study attribute `vibench tune` records (its own plan of apr-rpr-pgo's loss weights)."""
    from vibench.engine.session import RunRequest
    from vibench.tune.study import TuneRequest, plan

    space = tmp_path / "space.yaml"
    space.write_text("".join(f"{p}: {{low: 0.1, high: 10.0, log: true}}\n" for p in PARAMS))
    p = plan(
        TuneRequest(
            run=RunRequest(method="apr-rpr-pgo", dataset="synthetic"),
            trials=9,
            space_file=str(space),
            study="loss-weights",
            out=str(tmp_path / "tune"),
        )
    )
    assert list(p.space) == list(PARAMS)
    return p.name, p.folder, p.identity


def make_study(tmp_path, trials=TRIALS, direction="minimize"):
    """A study folder `tune/loss-weights/study.db` holding ``trials``, as `vibench tune` lays it out."""
    name, folder, ident = identity(tmp_path)
    folder.mkdir(parents=True)
    study = optuna.create_study(
        study_name=name, storage=f"sqlite:///{folder / 'study.db'}", direction=direction
    )
    study.set_user_attr("vibench", ident)
    dists = {p: optuna.distributions.FloatDistribution(0.1, 10.0, log=True) for p in PARAMS}
    state = optuna.trial.TrialState
    for number, (kind, value, params) in enumerate(trials):
        attrs = {"trial_dir": str(folder / "trials" / f"trial-{number:04d}"), "threads": 1}
        if kind == "fail":
            attrs["error"] = "RuntimeError: diverged"
        study.add_trial(
            optuna.trial.create_trial(
                state={"complete": state.COMPLETE, "pruned": state.PRUNED, "fail": state.FAIL}[kind],
                value=value if kind == "complete" else None,
                intermediate_values=value if kind == "pruned" else {1: value} if value else None,
                params=dict(zip(PARAMS, params, strict=False)),
                distributions=dists,
                user_attrs=attrs,
            )
        )
    return folder


def by_label(ax, label):
    return [a for a in ax.lines if a.get_label() == label] + [
        a for a in ax.collections if a.get_label() == label
    ]


def test_history_and_importances_are_the_studys(tmp_path):
    from vibench.plot import style as st
    from vibench.plot import tuning
    from vibench.tune.report import load

    folder = make_study(tmp_path)
    study, _ = load(str(folder))
    study.enqueue_trial(dict(zip(PARAMS, TRIALS[7][2], strict=False)))  # a retry waiting for a worker
    out = tmp_path / "tune.png"
    res = run("plot", "tune", folder, "--out", out)
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(out)
    assert "note: 1 running or waiting trial(s) of 'loss-weights' not drawn" in res.stderr

    h = tuning.history(study)
    complete = [(n, v) for n, (k, v, _) in enumerate(TRIALS) if k == "complete"]
    assert h.complete == complete
    assert h.pruned == [(2, 1.1), (5, 1.3), (8, None)]  # the last report of each
    assert h.failed == [7] and h.unfinished == 1
    assert h.best == (4, 0.91, dict(zip(PARAMS, TRIALS[4][2], strict=False)))
    assert (h.objective, h.unit, h.minimise) == ("val_p_median", "m", True)  # apr: absolute

    with st.rc("default"):
        fig = tuning.tune_figure(h)
    hist_ax, imp_ax = fig.axes
    (points,) = by_label(hist_ax, "complete")
    np.testing.assert_allclose(points.get_offsets(), complete)
    # the running best: the cumulative minimum of the complete trials, held to the last trial
    (best,) = by_label(hist_ax, "best so far")
    running = np.minimum.accumulate([v for _, v in complete])
    np.testing.assert_allclose(best.get_ydata(), [*running, running[-1]])
    np.testing.assert_array_equal(best.get_xdata(), [0, 1, 3, 4, 6, 8])
    assert best.get_drawstyle() == "steps-post"
    (pruned,) = by_label(hist_ax, "pruned")
    np.testing.assert_allclose(pruned.get_offsets(), [(2, 1.1), (5, 1.3)])
    (unreported,) = by_label(hist_ax, "pruned (no report)")
    np.testing.assert_array_equal(unreported.get_xdata(), [8])
    (failed,) = by_label(hist_ax, "failed")
    np.testing.assert_array_equal(failed.get_xdata(), [7])
    assert failed.get_marker() == "|"
    (star,) = by_label(hist_ax, "best trial")
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (4, 0.91)
    (note,) = hist_ax.texts
    assert note.get_text().replace("\n", " ") == (
        "best: trial 4, 0.91 m; gamma = 1.25, alpha = 0.704, beta = 1.96"
    )
    assert note.xy == (4, 0.91)  # the arrow points at the best trial
    assert "val_p_median" in hist_ax.get_title() and "minimised" in hist_ax.get_title()
    assert hist_ax.get_ylabel() == "val_p_median [m]"

    # the box of parameters lies above every point it could hide
    fig.draw_without_rendering()
    box = note.get_bbox_patch().get_window_extent()
    drawn = np.vstack([points.get_offsets(), pruned.get_offsets()])
    assert hist_ax.transData.transform(drawn)[:, 1].max() < box.y0

    # importances: optuna.importance's, one bar each, the most important at the top
    expected = optuna.importance.get_param_importances(study)
    bars = imp_ax.patches
    names = [t.get_text() for t in imp_ax.get_yticklabels()]
    assert sorted(names) == sorted(PARAMS) and len(bars) == 3
    widths = {n: b.get_width() for n, b in zip(names, bars, strict=False)}
    assert widths == pytest.approx(dict(expected))
    assert names[-1] == max(expected, key=expected.get)
    assert sum(widths.values()) == pytest.approx(1.0)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == [
        "complete (5)",
        "best so far",
        "pruned (3; last report)",
        "failed (1; on the axis)",
        "best trial",
    ]
    st.plt.close(fig)


def test_formats_paper_style_and_the_study_found_by_name(tmp_path):
    folder = make_study(tmp_path)
    for name in ("t.svg", "t.pdf"):
        res = run("plot", "tune", folder, "--out", tmp_path / name)
        assert res.exit_code == 0, res.output
    assert b"<svg" in (tmp_path / "t.svg").read_bytes()[:400]
    assert (tmp_path / "t.pdf").read_bytes().startswith(b"%PDF")
    # a name under --studies, and a name in --storage (the study kept elsewhere)
    res = run(
        "plot",
        "tune",
        folder.name,
        "--studies",
        folder.parent,
        "--style",
        "paper",
        "--dpi",
        "100",
        "--out",
        tmp_path / "p.png",
    )
    assert res.exit_code == 0, res.output
    assert pixels(tmp_path / "p.png").shape[1] == 340  # one LaTeX column: 3.4 in
    res = run(
        "plot",
        "tune",
        folder.name,
        "--storage",
        f"sqlite:///{folder / 'study.db'}",
        "--out",
        tmp_path / "s.png",
    )
    assert res.exit_code == 0, res.output
    assert_non_trivial_png(tmp_path / "s.png")


def test_importances_need_two_complete_trials(tmp_path):
    from vibench.plot import style as st
    from vibench.plot import tuning
    from vibench.tune.report import load

    folder = make_study(tmp_path, [TRIALS[0], TRIALS[2], TRIALS[7]])
    assert run("plot", "tune", folder, "--out", tmp_path / "one.png").exit_code == 0
    h = tuning.history(load(str(folder))[0])
    assert h.importances == {} and h.best[0] == 0
    with st.rc("default"):
        fig = tuning.tune_figure(h)
    hist_ax, imp_ax = fig.axes
    assert not imp_ax.patches and not imp_ax.axison
    assert [t.get_text() for t in imp_ax.texts] == [
        "parameter importances: needs at least 2 complete trials (1 so far)"
    ]
    (best,) = by_label(hist_ax, "best so far")
    np.testing.assert_allclose(best.get_ydata(), [0.95, 0.95])  # held to the failed trial 2
    st.plt.close(fig)


def test_a_study_with_only_failed_trials_still_draws(tmp_path):
    from vibench.plot import style as st
    from vibench.plot import tuning
    from vibench.tune.report import load

    folder = make_study(tmp_path, [TRIALS[7], TRIALS[7]])
    assert run("plot", "tune", folder, "--out", tmp_path / "f.png").exit_code == 0
    h = tuning.history(load(str(folder))[0])
    assert h.best is None and h.failed == [0, 1]
    with st.rc("default"):
        fig = tuning.tune_figure(h)
    assert [t.get_text() for t in fig.axes[0].texts] == ["no complete or reported trials yet"]
    st.plt.close(fig)


@pytest.mark.parametrize("direction", ["minimize", "maximize"])
def test_a_wide_spread_gets_a_log_axis_and_the_direction_is_the_studys(tmp_path, direction):
    from vibench.plot import style as st
    from vibench.plot import tuning
    from vibench.tune.report import load

    values = [3.0, 0.5, 50.0, 0.2, 8.0]  # a diverged trial: 250x the best
    folder = make_study(tmp_path, [("complete", v, TRIALS[0][2]) for v in values], direction=direction)
    h = tuning.history(load(str(folder))[0])
    with st.rc("paper"):
        fig = tuning.tune_figure(h, "paper")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    (best,) = by_label(ax, "best so far")
    acc = np.minimum.accumulate if direction == "minimize" else np.maximum.accumulate
    np.testing.assert_allclose(best.get_ydata()[:-1], acc(values))
    assert h.best[:2] == ((3, 0.2) if direction == "minimize" else (2, 50.0))
    assert ("minimised" if direction == "minimize" else "maximised") in ax.get_title()
    fig.draw_without_rendering()
    box = ax.texts[0].get_bbox_patch().get_window_extent()
    (points,) = by_label(ax, "complete")
    assert ax.transData.transform(points.get_offsets())[:, 1].max() < box.y0
    st.plt.close(fig)


def test_bad_suffix_fails_before_the_study_is_read(tmp_path):
    one_line_error(run("plot", "tune", tmp_path / "nostudy", "--out", tmp_path / "t.jpg"), ".jpg")
    assert not (tmp_path / "t.jpg").exists()
