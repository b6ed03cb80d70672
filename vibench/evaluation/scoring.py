"""Scoring as one call, for the command line and for Python alike: :func:`score` takes files,
folders or :class:`~vibench.trajectory.Trajectory` objects and gives :class:`Scores` -- the
records ``vibench eval`` prints and writes, as a list, a pandas DataFrame, a table, or the files
of ``--out``, ``--save-results`` and ``--save-trajectories``.

``vibench eval`` is this function plus its flags: one path, not two.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from vibench.errors import VibenchError
from vibench.evaluation.evaluate import EvalResult, EvalSettings, Evaluator, evaluate_files, expand_estimates
from vibench.trajectory import Trajectory, associate

#: The names :func:`score` takes as settings (those of :class:`EvalSettings`, ``options`` aside).
SETTING_NAMES = tuple(f.name for f in fields(EvalSettings) if f.name not in ("metrics", "options"))


@dataclass
class Scores:
    """What :func:`score` found: one record per (estimate, metric, quantity), with the
    association and alignment behind each (``results``)."""

    results: list[EvalResult]
    settings: EvalSettings
    warnings: list[str] = field(default_factory=list)

    @property
    def records(self) -> list[dict[str, Any]]:
        """The records, as ``vibench eval --format json`` prints them."""
        return [r.record for r in self.results]

    def __len__(self) -> int:
        return len(self.results)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.records)

    def __getitem__(self, index: int) -> dict[str, Any]:
        return self.records[index]

    def to_frame(self) -> Any:
        """The records as a pandas DataFrame (one row each, the record's fields as columns)."""
        from vibench.results.views import records_frame

        return records_frame(self.records)

    def table(self, fmt: str = "markdown") -> str:
        """The flat table of ``vibench eval --format`` (markdown, latex, csv or json)."""
        from vibench.evaluation import report

        return report.render(self.records, fmt)

    def detail(self) -> list[str]:
        """The association and alignment of each estimate in words (``vibench eval -v``)."""
        from vibench.evaluation.detail import detail_lines

        return detail_lines(self.results)

    def to_evo(self) -> list[Any]:
        """Each record as evo's ``evo.core.result.Result`` (what ``evo_res`` reads)."""
        from vibench.evaluation.evo_results import to_evo_result

        return [to_evo_result(r) for r in self.results]

    def save(
        self,
        out: str | Path | None = None,
        *,
        results_dir: str | Path | None = None,
        trajectories_dir: str | Path | None = None,
    ) -> list[str]:
        """Write the records to ``out`` (format from its suffix: .json, .csv, .md, .tex), evo
        result zips to ``results_dir`` and evo-friendly trajectory copies to
        ``trajectories_dir``; each file atomically. Returns one line per thing written."""
        from vibench.evaluation import report
        from vibench.files.atomic import write_text_atomic

        out_fmt = None
        if out is not None:
            try:
                out_fmt = report.format_from_suffix(str(out))
            except VibenchError as exc:
                raise VibenchError(f"`out` {out}: {exc}") from None
        written: list[str] = []
        try:
            if results_dir is not None:
                from vibench.evaluation.evo_results import save_all

                zips = save_all(Path(results_dir), self.results)
                written.append(f"wrote {len(zips)} evo result zip(s) to {results_dir}")
            if trajectories_dir is not None:
                from vibench.evaluation.evo_trajectories import save_trajectories

                tums = save_trajectories(Path(trajectories_dir), self.results, self.settings)
                written.append(
                    f"wrote {len(tums)} estimate(s) and their ground truth for evo_traj to {trajectories_dir}"
                )
            if out is not None and out_fmt is not None:
                write_text_atomic(Path(out), report.render(self.records, out_fmt))
                written.append(f"wrote {len(self.records)} record(s) to {out}")
        except OSError as exc:
            where = exc.filename or out or results_dir or trajectories_dir
            raise VibenchError(f"{where}: cannot write ({exc.strerror or exc})") from None
        return written

    def __repr__(self) -> str:
        estimates = len({r["estimate"] for r in self.records})
        metrics = ", ".join(dict.fromkeys(r["metric"] for r in self.records))
        head = f"<Scores: {len(self)} record(s) of {estimates} estimate(s); {metrics or 'no metric'}>"
        return head + ("\n" + self.table() if self.records else "")

    def _repr_markdown_(self) -> str:
        return self.table()


def _check_names(values: dict[str, Any]) -> None:
    from vibench.api import MetricOptions

    unknown = sorted(set(values) - set(SETTING_NAMES) - set(fields_of(MetricOptions)))
    if unknown:
        from vibench.errors import UnknownNameError

        raise UnknownNameError("setting", unknown[0], (*SETTING_NAMES, *fields_of(MetricOptions)))


def _settings(metrics: str | Sequence[str], options: Any, values: dict[str, Any]) -> EvalSettings:
    from vibench.api import MetricOptions

    metric_opts = {k: values.pop(k) for k in list(values) if k in fields_of(MetricOptions)}
    if options is None:
        options = MetricOptions(**metric_opts)
    names = [metrics] if isinstance(metrics, str) else list(metrics)
    return EvalSettings(metrics=names, options=options, **values)


def fields_of(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


def score(
    estimates: str | Path | Trajectory | Iterable[str | Path | Trajectory],
    ground_truth: str | Path | Trajectory | None = None,
    *,
    metrics: str | Sequence[str] = ("ate",),
    options: Any = None,
    progress: Callable[[int, int, Path], None] | None = None,
    **settings: Any,
) -> Scores:
    """Score estimates against ground truth with evo's numbers.

    ``estimates``: a file, a folder of them (searched as ``vibench eval`` searches), a
    :class:`Trajectory`, or a list of these. ``ground_truth``: a file, a folder matched by
    sequence name, a :class:`Trajectory`, or None (headers name it). ``metrics``: names of
    ``vibench metrics``. Other settings are :class:`EvalSettings`' (``align``, ``max_diff``,
    ``sync``, ``duplicates``, ...) and :class:`~vibench.api.MetricOptions`' (``delta``,
    ``delta_unit``, ``all_pairs``, ...). Raises a :class:`~vibench.errors.VibenchError` naming
    the first bad input; warnings (duplicate stamps, degenerate alignments) are collected in
    ``Scores.warnings`` and shown as Python warnings."""
    _check_names(settings)
    items = [estimates] if isinstance(estimates, (str, Path, Trajectory)) else list(estimates)
    in_memory = [e for e in items if isinstance(e, Trajectory)]
    if in_memory and len(in_memory) != len(items):
        raise VibenchError("`estimates`: give files and folders, or Trajectory objects, not both")
    files: list[Path] = []
    gt = ground_truth if ground_truth is None or isinstance(ground_truth, (str, Path)) else None
    if not in_memory:
        if ground_truth is not None and gt is None:
            raise VibenchError("`ground_truth`: a file or folder goes with estimate files and folders")
        files = expand_estimates([Path(p) for p in items if not isinstance(p, Trajectory)], gt)
    values = dict(settings)
    # one file asked for is one file failed (as evo refuses it); a batch goes on with NaN
    # records and a warning per degenerate file
    values.setdefault("on_degenerate", "error" if len(files or in_memory) == 1 else "nan")
    cfg = _settings(metrics, options, values)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if in_memory:
            results = _score_trajectories(in_memory, ground_truth, cfg)
        else:
            results = evaluate_files(files, gt, cfg, progress)
    for w in caught:  # shown again for the caller (the CLI shows them as one line each)
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return Scores(results, cfg, [str(w.message) for w in caught])


def _score_trajectories(
    estimates: list[Trajectory], ground_truth: Any, cfg: EvalSettings
) -> list[EvalResult]:
    if not isinstance(ground_truth, Trajectory):
        raise VibenchError("`ground_truth`: Trajectory estimates are scored against a Trajectory")
    evaluator = Evaluator(cfg)
    out: list[EvalResult] = []
    for k, est in enumerate(estimates):
        assoc = associate(ground_truth, est, max_diff=cfg.max_diff, t_offset=cfg.t_offset, sync=cfg.sync)
        est_path = Path(est.path or f"estimate-{k}")
        out.extend(evaluator.evaluate_association(assoc, est_path, Path(ground_truth.path or "reference")))
    return out
