"""The one table writer (boatbench.tables): Markdown, LaTeX booktabs with one escaper, CSV with one
formula guard, as used by evaluate, compare, the leaderboard export and the scripts."""

from __future__ import annotations

import csv
import io

import pytest

from boatbench import tables
from boatbench.scoring.comparison_report import format_comparisons
from boatbench.scoring.report import format_results

#: Cells a spreadsheet would run (OWASP's CSV injection payloads and the variants the guard adds).
FORMULAS = ['=HYPERLINK("http://evil.example/?x="&A1,"click")', "=cmd|' /C calc'!A0", "+1+2", "-2+3",
            "@SUM(A1:A9)", "\tTAB", "\rCR", "\nLF", " =1+1", "  @x", "\uff1d1+1", "\uff0b1", "\uff0d1", "\uff20SUM(A1)",
            "-", "-inf"]
#: Cells that are data: numbers as the writer writes them, and text that starts harmlessly.
DATA = ["-3.5", "0.25", "-1e-05", "-0.5;1.2", "12", "boat = 3", "a+b", "SUM(A1)", ""]


@pytest.mark.parametrize("cell", FORMULAS)
def test_formula_cells_are_written_as_text(cell):
    assert tables.formula_safe(cell) == "'" + cell
    for line_end in ("\n", "\r\n"):
        rows = list(csv.reader(io.StringIO(tables.csv_text(["x", "y"], [[cell, 1]], line_end=line_end), newline="")))
        assert rows == [["x", "y"], ["'" + cell, "1"]]


@pytest.mark.parametrize("cell", DATA)
def test_data_cells_are_kept(cell):
    assert tables.formula_safe(cell) == cell


def test_csv_numbers_stay_numbers_and_empty_cells():
    text = tables.csv_text(["name", "value", "n", "flag"], [["=x", -0.1, -3, True], [None, float("nan"), 0, False]])
    assert text == "name,value,n,flag\n'=x,-0.1,-3,1\n,,0,0\n"
    assert tables.csv_text(["a"], [["b"]], line_end="\r\n") == "a\r\nb\r\n"


def test_markdown_escapes_pipes_and_aligns():
    out = tables.markdown(["video", "acc"], [["a|b", "1.0"]], "lr")
    assert out == "| video | acc |\n|---|---:|\n| a\\|b | 1.0 |\n"


def test_one_tex_escaper():
    assert tables.tex_escape(r"a_b & 50% #1 $x$ {y} ~^ \ ↑↓≥") == (
        r"a\_b \& 50\% \#1 \$x\$ \{y\} \textasciitilde{}\textasciicircum{} \textbackslash{} "
        r"$\uparrow$$\downarrow$$\geq$")
    out = tables.latex(["Method", tables.TeX(r"Acc$\uparrow$")], [["m_1", tables.TeX(r"\bf 1.0")], ["m_2", "2"]],
                       "lr", rule_between_groups=True)
    assert out.splitlines() == [r"\begin{tabular}{lr}", r"\toprule", r"Method & Acc$\uparrow$ \\", r"\midrule",
                                r"m\_1 & \bf 1.0 \\", r"\midrule", r"m\_2 & 2 \\", r"\bottomrule", r"\end{tabular}"]


def _result(method: str) -> dict:
    return {"dataset": "synth-uav", "split": "val", "task": "yaw", "method": {"name": method},
            "metrics": {"yaw": {"acc30": 71.25, "median_error": 14.5, "n": 10}},
            "intervals": {"yaw": {"acc30": [-0.5, 80.0]}}}


def test_evaluate_outputs_use_the_one_writer():
    """A hostile method name stays text in CSV, cannot break Markdown, is escaped in LaTeX."""
    rows = list(csv.reader(io.StringIO(format_results(_result('=HYPERLINK("x")|_&'), "csv"))))
    assert rows[1][3] == "'=HYPERLINK(\"x\")|_&" and rows[1][5] == "71.25"
    assert rows[2][4] == "95% CI" and rows[2][5] == "-0.5;80.0"         # numbers, not a formula
    md = format_results(_result("a|b"), "markdown")
    assert md.splitlines()[1] == "|---|---:|---:|---:|"
    tex = format_results([_result("m_1&"), _result("m2")], "latex")
    assert r"m\_1\& & Synth-UAV" in tex and r"\toprule" in tex and r"\bf 71.2" not in tex.splitlines()[0]


def test_compare_outputs_use_the_one_writer():
    report = {"dataset": "d", "split": "val", "task": "yaw", "settings": {"resamples": 10, "seed": 0},
              "comparisons": [{"a": "@a", "b": "-b", "metric": "acc30", "difference": -1.5, "interval": [-2.0, -1.0],
                               "p_value": 0.01}]}
    rows = list(csv.reader(io.StringIO(format_comparisons(report, "csv"))))
    # p_adjusted (compare's multiplicity correction) is empty where the report carries none
    assert rows[0][-1] == "p_adjusted" and rows[1] == ["'@a", "'-b", "acc30", "-1.5", "-2.0", "-1.0", "0.01", ""]
    assert "\\bottomrule" in format_comparisons(report, "latex")
    assert format_comparisons(report, "markdown").splitlines()[1] == "|---|---|---|---:|---:|---:|---:|---:|"
