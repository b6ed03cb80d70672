"""The generated blocks of benchmarks/README.md: their markers, what each holds, and writing them.

A block is the text between two markers that name it and the command that writes it::

    <!-- inertial tables: generated from benchmarks/results/inertial by `python
    benchmarks/reproduce_paper.py --readme`; do not edit by hand -->
    ...
    <!-- end of the generated inertial tables -->

(one line each). It is generated from the committed records of one experiment,
``benchmarks/results/<experiment>/`` (:mod:`readme_records`): a line naming the records and the
code that made them, the tables -- each exactly what ``vibench table`` prints for the command
shown above it, through the same functions of :mod:`vibench.results` -- and the key numbers of
the section as generated sentences. A block whose records are not committed yet is *pending*:
its begin marker says so and the hand-copied text between the markers stays as it is.

The prose around the blocks is checked by :mod:`readme_prose`.
"""

from __future__ import annotations

import json
import math
import re
import shlex
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import readme_records as rr

README = rr.ROOT / "benchmarks" / "README.md"
COMMAND = "python benchmarks/reproduce_paper.py --readme"


def begin(name: str, records: str, pending: bool = False) -> str:
    """The begin marker of block ``name`` (its pending form while its records are absent)."""
    if pending:
        return (
            f"<!-- {name}: pending: to be generated from benchmarks/results/{records} by `{COMMAND}` "
            "once those records are committed; until then the text below is hand-copied -->"
        )
    return f"<!-- {name}: generated from benchmarks/results/{records} by `{COMMAND}`; do not edit by hand -->"


def end(name: str) -> str:
    return f"<!-- end of the generated {name} -->"


# ----------------------------------------------------------------------------- what a block holds


@dataclass(frozen=True)
class TableCommand:
    """One ``vibench table`` call on a block's records, by the options the command line takes."""

    metric: str = "ate"
    stat: str | None = None
    baseline: str | None = None
    ci: float | None = None
    only: tuple[str, ...] = ()
    decimals: int = 3
    p_values: bool = False

    def args(self) -> list[str]:
        out = [x for item in self.only for x in ("--only", item)] + ["--metric", self.metric]
        if self.stat:
            out += ["--stat", self.stat]
        if self.baseline:
            out += ["--baseline", self.baseline]
        if self.ci is not None:
            out += ["--ci", f"{self.ci:g}"]
        if self.p_values:
            out.append("--p-values")
        if self.decimals != 3:
            out += ["--decimals", str(self.decimals)]
        return out

    def shown(self, records: str) -> str:
        return "vibench table " + " ".join(shlex.quote(a) for a in [records, *self.args()])


class Context:
    """The committed records of one experiment, read once for all the parts of its blocks."""

    def __init__(self, records: str, results_root: Path = rr.RESULTS) -> None:
        self.name = records
        self.dir = Path(results_root) / records
        self.provenance: dict[str, Any] = json.loads((self.dir / rr.PROVENANCE).read_text())
        self._views: dict[TableCommand, Any] = {}
        #: anything a part computes once for several (e.g. a pivot of its own)
        self.cache: dict[Any, Any] = {}

    @property
    def shown_dir(self) -> str:
        """The records folder as the commands in the README name it (from the repository root)."""
        return f"benchmarks/results/{self.name}"

    @cached_property
    def records(self) -> list[dict[str, Any]]:
        from vibench.results import collect_records

        return collect_records([self.dir])

    @cached_property
    def runs(self) -> list[rr.SavedRun]:
        return rr.saved_runs(self.dir)

    def view(self, cmd: TableCommand) -> Any:
        """The table ``vibench table`` pivots for ``cmd`` (:func:`vibench.results.views.table`)."""
        from vibench.results import views

        if cmd not in self._views:
            self._views[cmd] = views.table(
                self.records,
                cmd.metric,
                stat=cmd.stat,
                ci=cmd.ci,
                average=cmd.ci is not None or cmd.baseline is not None,
                only=list(cmd.only) or None,
                decimals=cmd.decimals,
            )
        return self._views[cmd]

    def comparison(self, cmd: TableCommand, baseline: str | None = None) -> Any:
        """``cmd``'s comparison with its baseline (or ``baseline``), as ``--baseline`` makes it."""
        from vibench.results import views

        return views.compare(
            self.view(cmd), baseline or str(cmd.baseline), level=cmd.ci, p_values=cmd.p_values
        ).comparison

    def table_text(self, cmd: TableCommand) -> str:
        """What ``vibench table RECORDS ARGS --out FILE.md`` writes: the table, and with a
        baseline its comparison after a blank line."""
        from vibench.results import views

        view = self.view(cmd)
        text = view.render("markdown", None)
        if cmd.baseline is not None:
            comp = views.compare(view, cmd.baseline, level=cmd.ci, p_values=cmd.p_values)
            text += "\n" + comp.render("markdown", min(cmd.decimals, 2))
        return text

    @cached_property
    def names(self) -> set[str]:
        """The methods of the records, and ``method@variant`` for each variant."""
        out = {str(r.get("method")) for r in self.records}
        return out | {f"{r.get('method')}@{r['variant']}" for r in self.records if r.get("variant")}

    def intro(self) -> str:
        prov = self.provenance
        code = ", ".join(map(rr.code_text, prov["code_commits"]))
        return (
            f"From {prov['runs']} runs' records in `{self.shown_dir}/` (experiment "
            f"`{prov['experiment']}`, code {code})."
        )


Part = Callable[[Context], str]
Finding = Callable[[Context], list[str]]


@dataclass(frozen=True)
class VibenchTable:
    """A part: the ``vibench table`` command (on the block's records), then what it prints."""

    cmd: TableCommand

    def __call__(self, ctx: Context) -> str:
        return f"`{self.cmd.shown(ctx.shown_dir)}`:\n\n{ctx.table_text(self.cmd)}"


def vibench_table(cmd: TableCommand) -> Part:
    return VibenchTable(cmd)


@dataclass(frozen=True)
class Block:
    """One generated block: its name, its records' experiment, the section (its ``## ``
    heading's start) it sits in, and its parts and key sentences; or ``build``, a function
    that writes the whole block itself (the reproduction's tables)."""

    name: str
    records: str
    section: str
    parts: tuple[Part, ...] = ()
    findings: tuple[Finding, ...] = ()
    build: Callable[[Context], str] | None = None

    def present(self, results_root: Path = rr.RESULTS) -> bool:
        return (Path(results_root) / self.records / rr.PROVENANCE).exists()


FINDINGS_HEAD = "Key numbers, generated from the same records (the prose below draws on them):"


def generate(block: Block, results_root: Path = rr.RESULTS, ctx: Context | None = None) -> str:
    """The block's text, markers included, from its committed records."""
    ctx = ctx or Context(block.records, results_root)
    if block.build is not None:
        inner = block.build(ctx)
    else:
        texts = [ctx.intro()] + [p(ctx).rstrip("\n") for p in block.parts]
        bullets = [f"- {s}" for f in block.findings for s in f(ctx)]
        if bullets:
            texts.append(FINDINGS_HEAD + "\n\n" + "\n".join(bullets))
        inner = "\n\n".join(texts)
    return f"{begin(block.name, block.records)}\n\n{inner.strip()}\n{end(block.name)}\n"


# ----------------------------------------------------------------------------- the README


class BlockMissing(Exception):
    """The README lacks a block's markers, or holds them more than once."""


def region(text: str, block: Block) -> tuple[int, int, bool]:
    """(start, stop, pending) of ``block`` in ``text``: from its begin marker to the line
    after its end marker; pending when the begin marker is the pending form."""
    found = [
        (text.find(begin(block.name, block.records, p)), p)
        for p in (False, True)
        if text.count(begin(block.name, block.records, p))
    ]
    stop = text.find(end(block.name))
    if len(found) != 1 or text.count(begin(block.name, block.records, found[0][1])) != 1:
        raise BlockMissing(f"benchmarks/README.md: block '{block.name}' needs one begin marker")
    if text.count(end(block.name)) != 1 or stop < found[0][0]:
        raise BlockMissing(f"benchmarks/README.md: block '{block.name}' needs one end marker after its begin")
    return found[0][0], stop + len(end(block.name)) + 1, found[0][1]


def regenerated(text: str, blocks: tuple[Block, ...], results_root: Path = rr.RESULTS) -> str:
    """``text`` (the README) with every block whose records are present generated anew, and
    every other block's begin marker in its pending form (its text kept)."""
    contexts: dict[str, Context] = {}
    for block in blocks:
        start, stop, pending = region(text, block)
        if block.present(results_root):
            ctx = contexts.setdefault(block.records, Context(block.records, results_root))
            new = generate(block, results_root, ctx)
        else:
            old = text[start:stop]
            new = (
                begin(block.name, block.records, True) + old[len(begin(block.name, block.records, pending)) :]
            )
        text = text[:start] + new + text[stop:]
    return text


def stale_blocks(text: str, blocks: tuple[Block, ...], results_root: Path = rr.RESULTS) -> list[str]:
    """The blocks whose text in ``text`` is not what their records give (or not pending as
    their absent records say)."""
    new = regenerated(text, blocks, results_root)
    out = []
    for block in blocks:
        a, b = region(text, block)[:2], region(new, block)[:2]
        if text[a[0] : a[1]] != new[b[0] : b[1]]:
            out.append(block.name)
    return out


def section_text(text: str, heading: str) -> str:
    """The section of ``text`` whose ``## `` heading starts with ``heading``, to the next."""
    starts = [m.start() for m in re.finditer(r"(?m)^## ", text)]
    mine = [s for s in starts if text.startswith(heading, s)]
    if len(mine) != 1:
        raise BlockMissing(f"benchmarks/README.md: no one section whose heading starts '{heading}'")
    later = [s for s in starts if s > mine[0]]
    return text[mine[0] : later[0] if later else len(text)]


# ----------------------------------------------------------------------------- sentence helpers


def gain_phrase(result: Any, p: bool = True) -> str:
    """``1.13x [1.01, 1.27] n.s. (p 0.035, Holm 0.18, 5/5 wins, 10 seeds needed)``; ``n/a §``
    for a row without a number (as the table's cell)."""
    from vibench.results import comparison

    if not (result.seeds and result.baseline_seeds and math.isfinite(result.gain)):
        return "n/a §"
    text = comparison.gain_text(result, 2)
    extra = []
    if p and math.isfinite(result.p):
        holm = "" if math.isnan(result.p_adjusted) else f", Holm {comparison.p_text(result.p_adjusted)}"
        extra.append(f"p {comparison.p_text(result.p)}{holm}")
    if result.trials:
        extra.append(f"{result.wins}/{result.trials} wins")
    needed = comparison.needed_text(result)
    if needed:
        extra.append(f"{needed} seeds needed")
    return text + (f" ({', '.join(extra)})" if extra else "")


def gains_sentence(title: str, comp: Any, quantity: str, methods: tuple[str, ...] | None = None) -> str:
    """Every method of ``comp`` (or those named, by method or label) against its baseline on
    ``quantity``, best gain first: ``TITLE against B (Holm over k rows): m1 ...; m2 ....``"""
    from vibench.results.comparison import method_name

    rows = [
        (m, comp.results[(m, quantity)])
        for m in comp.methods
        if (m, quantity) in comp.results and (methods is None or method_name(m) in methods or m in methods)
    ]
    rows.sort(key=lambda mr: -mr[1].gain if math.isfinite(mr[1].gain) else math.inf)
    k = sum(
        math.isfinite(comp.results[(m, quantity)].p) for m in comp.methods if (m, quantity) in comp.results
    )
    listed = "; ".join(f"{m} {gain_phrase(r)}" for m, r in rows) or "no rows"
    return f"{title} against {comp.baseline} (Holm over {k} rows): {listed}."


def gains(
    cmd: TableCommand,
    quantity: str,
    title: str,
    methods: tuple[str, ...] | None = None,
    baseline: str | None = None,
) -> Finding:
    """A key sentence: :func:`gains_sentence` of ``cmd``'s table against its baseline (or
    ``baseline``)."""

    def finding(ctx: Context) -> list[str]:
        return [gains_sentence(title, ctx.comparison(cmd, baseline), quantity, methods)]

    return finding


def cell_value(ctx: Context, cmd: TableCommand, method: str, quantity: str) -> str:
    """A method's cell of the average over sequences, as the table prints it."""
    from vibench.results import formats
    from vibench.results.comparison import find_method

    table = ctx.view(cmd).table
    cell = table.cell(find_method(table, method), table.average, quantity)
    return formats.cell_text(cell, table.aggregate, cmd.decimals, table.ci)
