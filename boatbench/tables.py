"""Tables as text, for every writer of tables (``evaluate`` / ``compare`` reports, the
leaderboard's CSV export, the scripts that make the docs' tables): Markdown, LaTeX booktabs and
CSV, each written once here.

A table is a header row and body rows of cells. ``align`` gives one letter per column, ``l``
(text) or ``r`` (numbers), as LaTeX's column spec does.

- Markdown: ``|`` inside a cell is escaped (``\\|``), so a name cannot add a column.
- LaTeX: every cell goes through :func:`tex_escape` unless it is :class:`TeX` (already LaTeX, such
  as ``\\bf 71.2`` or a header with ``$\\uparrow$``).
- CSV: numbers (``int``, ``float``) are written as numbers (``repr`` of a float: no rounding;
  NaN and ``None`` as an empty cell); every text cell goes through :func:`formula_safe`, so no
  cell of any exported table is run by a spreadsheet as a formula.
"""

from __future__ import annotations

import csv
import io
import math
import re


class TeX(str):
    """A cell that is LaTeX already (written as is by :func:`latex`)."""


#: One LaTeX escape per character (so no escape is escaped again); arrows and >= as math.
_TEX_ESCAPES = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#", "$": r"\$",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                "↑": r"$\uparrow$", "↓": r"$\downarrow$", "≥": r"$\geq$", "≤": r"$\leq$"}


def tex_escape(text) -> str:
    """``text`` as LaTeX text: the special characters escaped, arrows and >= / <= as math."""
    return "".join(_TEX_ESCAPES.get(c, c) for c in str(text))


#: First characters that make a spreadsheet read a cell as a formula (OWASP's CSV injection list:
#: = + - @ tab and carriage return, plus line feed and the full-width forms of = + - @ that some
#: spreadsheets also take); spaces before them do not make the cell safe.
FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "\n", "\uff1d", "\uff0b", "\uff0d", "\uff20")
#: A text cell that is only numbers as :func:`csv_text` writes them (``-3.5``, ``-0.5;1.2``): data.
_NUMBERS = re.compile(r"-?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?:;-?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)*")


def formula_safe(cell: str) -> str:
    """A text cell that spreadsheets show as text, never run: a ``'`` before a cell whose first
    character other than a space is one of :data:`FORMULA_START`, unless the cell is only numbers
    (``-3.5``; numbers joined by ``;``)."""
    if cell.lstrip(" ").startswith(FORMULA_START) and not _NUMBERS.fullmatch(cell):
        return "'" + cell
    return cell


def _csv_cell(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int):
        return str(v)
    return formula_safe(str(v))


def csv_text(head, body, *, line_end: str = "\n") -> str:
    """CSV of ``head`` and ``body`` (rows of str, int, float or None), every text cell formula-safe."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\r\n")     # so that a cell holding \r or \n is quoted
    lines = []
    for row in [head, *body]:
        w.writerow([_csv_cell(c) for c in row])
        lines.append(buf.getvalue()[:-2])
        buf.seek(0)
        buf.truncate()
    return "".join(line + line_end for line in lines)


def _markdown_cell(c) -> str:
    return str(c).replace("|", "\\|")


def markdown(head, body, align: str) -> str:
    """A Markdown (GitHub) table; ``align``: ``l`` / ``r`` per column."""
    rule = "|" + "|".join("---:" if a == "r" else "---" for a in align) + "|"
    lines = ["| " + " | ".join(map(_markdown_cell, head)) + " |", rule]
    lines += ["| " + " | ".join(map(_markdown_cell, row)) + " |" for row in body]
    return "\n".join(lines) + "\n"


def _tex_cell(c) -> str:
    return c if isinstance(c, TeX) else tex_escape(c)


def latex(head, body, align: str, *, rule_between_groups: bool = False) -> str:
    """A booktabs ``tabular`` (``\\toprule``, ``\\midrule``, ``\\bottomrule``); ``align``: its column
    spec. ``rule_between_groups``: a ``\\midrule`` where the first cell changes (one group of rows
    per dataset)."""
    lines = [rf"\begin{{tabular}}{{{align}}}", r"\toprule", " & ".join(map(_tex_cell, head)) + r" \\", r"\midrule"]
    prev = None
    for row in body:
        if rule_between_groups and prev is not None and row[0] != prev:
            lines.append(r"\midrule")
        prev = row[0]
        lines.append(" & ".join(map(_tex_cell, row)) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"
