"""The paper's published numbers (``vibench/published.yaml``) against the paper's LaTeX source:
every table's rows, in order, with every value, parsed back from the .tex."""

from __future__ import annotations

import pytest
from paper_tex import table_rows

from conftest import SHARED_DATA
from vibench.errors import InputFileError
from vibench.results.published import parse_published, published_tables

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
    ],
)
def test_a_bad_file_is_refused_naming_the_field(text, message):
    with pytest.raises(InputFileError, match="mine.yaml") as err:
        parse_published(text, "mine.yaml")
    assert message in str(err.value)
