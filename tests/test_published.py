"""The paper's published numbers (``vibench/results/paper/published.yaml``) against the paper's LaTeX source:
every table's rows, in order, with every value, parsed back from the .tex."""

from __future__ import annotations

import pytest
from paper_tex import table_rows

from conftest import SHARED_DATA
from vibench.errors import InputFileError
from vibench.results.paper.published import parse_published, published_tables

TEX = SHARED_DATA.parent / "paper" / "benchmark-paper.tex"


def _expanded(rows: list[tuple[str, list[float | None]]]) -> list[tuple[str, list[float | None]]]:
    """The .tex's ``+ BiLSTM`` rows named as the file names them (after the row above)."""
    out, previous = [], ""
    for label, values in rows:
        if label == "+ BiLSTM":
            label = f"{previous} + BiLSTM"
        else:
            previous = label
        out.append((label, values))
    return out


@pytest.mark.skipif(not TEX.exists(), reason="the paper's source ../shared/paper is not here")
@pytest.mark.parametrize("label", sorted(published_tables()))
def test_the_transcription_matches_the_papers_source(label):
    table = published_tables()[label]
    tex = _expanded(table_rows(TEX, label))
    assert [r.label for r in table.rows] == [lab for lab, _ in tex]
    for row, (_, values) in zip(table.rows, tex, strict=True):
        assert list(row.values) == values, row.label
        assert len(values) == len(table.columns)


def test_the_file_covers_the_papers_result_tables_and_names_methods():
    tables = published_tables()
    assert set(tables) == {
        "table_results1",
        "table_results2",
        "table_results3",
        "table_results4",
        "table_results_mmtm_modules",
        "table_results6",
    }
    from vibench.registry import methods

    known = {s.name for s in methods().specs()}
    for table in tables.values():
        for row in table.rows:
            assert row.literature or row.method in known, (table.label, row.label)
    # spot checks a reader can find in the paper
    assert tables["table_results4"].row("RPR_I: IMUNet").values[8:10] == (0.0212, 0.082)  # V1-01
    assert tables["table_results1"].row("AuxiLearn (convolutional)").options == {"auxnet": "conv"}
    mmtm = tables["table_results_mmtm_modules"]
    assert [r.options["modules"] for r in mmtm.rows] == ["F--", "-F-", "--F", "FF-", "F-F", "-FF", "FFF"]
    assert mmtm.columns[1].metric == "ate" and mmtm.columns[5].predictions == "relative"
    assert sum(r.literature for r in tables["table_results6"].rows) == 22
    # an empty cell and a '-' are both "no value"; bold marks are not part of a number
    assert tables["table_results6"].row("LSD-SLAM: stereo").values[3:6] == (None, 0.066, 0.074)
    assert tables["table_results6"].row("ORB-SLAM (no LC)").values[:2] == (0.03, 0.02)
    assert tables["table_results3"].row("MapNet").values[1] == 10.12  # printed 10.120


def test_each_row_names_its_own_runs_or_why_not_and_the_papers_inconsistencies():
    tables = published_tables()
    t1, t4 = tables["table_results1"], tables["table_results4"]
    # Table 1's IMUNet trains on the apr setting's machine hall, Table 4's on MH and the V rooms
    assert t1.row("RPR_I: IMUNet").split == "machine-hall" and t4.row("RPR_I: IMUNet").split is None
    assert t1.row("RPR_I: IMUNet").values[2] == 0.0276 and t4.row("RPR_I: IMUNet").values[0] == 0.0222
    # the paper's own inconsistencies, as the values show them
    mmtm, fff = t1.row("MMTM (3 modules)"), tables["table_results_mmtm_modules"].row("(F F F)")
    assert (mmtm.values[1], fff.values[3]) == (3.1782, 3.1812) and "3.1782 against 3.1812" in mmtm.notes
    for label in ("(F - F)", "(- F F)"):
        row = tables["table_results_mmtm_modules"].row(label)
        assert row.values[9] == row.values[13] and str(row.values[9]) in row.notes  # MH_04 ATE twice
    # IndustryVI in Table 4: the paper does not say what trained it
    industry = [c for c in t4.columns if c.dataset == "industryvi"]
    assert len(industry) == 4 and not any(c.reproducible for c in industry)
    assert all("does not say" in c.reason for c in industry)
    assert all(c.reproducible for c in t4.columns if c.dataset != "industryvi")
    assert tables["table_results6"].splits == ("default", "default-swapped", "loo-*")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("tables: {}\n", "expected a mapping with a list of tables"),
        (
            "tables:\n  - {label: t, task: apr, dataset: euroc, columns: [{sequence: MH_02, metric: mde, "
            "quantity: translation, unit: m, header: e}], rows: []}\n",
            "tables.t.columns[0].metric: unknown metric 'mde'",
        ),
        (
            "tables:\n  - {label: t, task: apr, dataset: euroc, columns: [{sequence: MH_02, metric: med, "
            "quantity: translation, unit: m, header: e}], "
            "rows: [{label: A, method: posenet, values: [1, 2]}]}\n",
            "tables.t.rows[0].values: expected 1 values (one per column)",
        ),
        (
            "tables:\n  - {label: t, task: apr, dataset: euroc, columns: [{sequence: MH_02, metric: med, "
            "quantity: translation, unit: m, header: e}], rows: [{label: A, values: [1]}]}\n",
            "tables.t.rows[0]: a row names its vibench method or says literature: true",
        ),
        (
            "tables:\n  - {label: t, task: apr, dataset: euroc, columns: [{sequence: MH_02, metric: med, "
            "quantity: position, unit: m, header: e}], "
            "rows: [{label: A, method: posenet, reproducible: false, values: [1]}]}\n",
            "tables.t.rows[0].reason: a row or column that is not reproducible says why",
        ),
    ],
)
def test_a_bad_file_is_refused_naming_the_field(text, message):
    with pytest.raises(InputFileError, match="mine.yaml") as err:
        parse_published(text, "mine.yaml")
    assert message in str(err.value)
