"""Paired comparisons as text: plain table, JSON, CSV, Markdown and LaTeX.

Input is :func:`boatbench.scoring.intervals.compare_submissions`' dict. Differences are ``b - a``
in the metric's unit (percentage points for ``%``), rounded for display like the metric itself
(:func:`boatbench.scoring.report.fmt_value`); p-values to 3 decimals, ``< 0.001`` below that and
``< floor`` at the resolution of the resamples (``p_floor``). ``sig`` is ``yes`` when the
p-value adjusted for multiplicity (``p_adjusted``, the report's ``correction``) is below 0.05.
The JSON is the dict unrounded, keys sorted.
"""

from __future__ import annotations

import math

from boatbench import tables
from boatbench.scoring.registry import METRICS
from boatbench.scoring.report import fmt_value, results_json

FORMATS = ("table", "json", "csv", "markdown", "latex")
ALPHA = 0.05
_HEAD = ["a", "b", "metric", "b - a", "95% CI", "p", "p adj", "sig"]


def _round_up(x: float) -> str:
    """``x`` rounded up to one significant digit (``9.999e-05`` -> ``0.0001``)."""
    digits = -int(math.floor(math.log10(x)))
    return f"{math.ceil(x * 10 ** digits) / 10 ** digits:.{max(0, digits)}f}"


def format_p(p, floor=None) -> str:
    """A p-value for display: ``< floor`` at the resolution of the resamples, ``< 0.001`` below
    0.001, else 3 decimals; ``-`` for none."""
    if p is None:
        return "-"
    if floor is not None and p <= floor:
        return f"< {_round_up(max(floor, 1e-300))}" if floor >= 0.001 else "< 0.001"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def format_p_phrase(p, floor=None) -> str:
    """The same for prose: ``p = 0.012``, or ``p < 0.001`` at or below the floor."""
    text = format_p(p, floor)
    return f"p {text}" if text.startswith("<") else f"p = {text}"


def _sig(p) -> str:
    return "-" if p is None else ("yes" if p < ALPHA else "no")


def _cells(c: dict) -> list[str]:
    m = METRICS.get(c["metric"])
    iv = c.get("interval")
    diff = c.get("difference")
    return [str(c["a"]), str(c["b"]), c["metric"] + (f" [{m.unit}]" if m and m.unit != "count" else ""),
            "-" if diff is None else ("+" if diff > 0 else "") + fmt_value(m, diff),
            "-" if not iv else f"[{fmt_value(m, iv[0])}, {fmt_value(m, iv[1])}]",
            format_p(c.get("p_value"), c.get("p_floor")), format_p(c.get("p_adjusted"), c.get("p_floor")),
            _sig(c.get("p_adjusted", c.get("p_value")))]


def format_comparisons(report: dict, fmt: str = "table") -> str:
    """The comparisons in ``fmt`` (one of :data:`FORMATS`)."""
    rows = report.get("comparisons") or []
    if fmt == "json":
        return results_json(report)
    if fmt == "csv":
        body = []
        for c in rows:
            iv = c.get("interval") or [None, None]
            body.append([str(c["a"]), str(c["b"]), c["metric"]]
                        + [None if v is None else float(v) for v in (c.get("difference"), iv[0], iv[1], c.get("p_value"),
                                                                     c.get("p_adjusted"))])
        return tables.csv_text(["a", "b", "metric", "difference", "ci_lo", "ci_hi", "p_value", "p_adjusted"], body)
    body = [_cells(c) for c in rows]
    s = report.get("settings") or {}
    note = (f"b - a on the same videos; 95% paired bootstrap interval over videos ({s.get('resamples')} resamples, "
            f"seed {s.get('seed')}); p: two-sided, the inversion of that bootstrap (p < 0.05 exactly when the "
            f"interval excludes 0); p adj: corrected for {len(rows)} comparisons ({report.get('correction', 'none')}); "
            f"sig: p adj < {ALPHA}")
    if fmt == "markdown":
        return tables.markdown(_HEAD, body, "lllrrrrr") + "\n" + note + "\n"
    if fmt == "latex":
        return tables.latex(_HEAD, body, "lllrrrrl")
    if fmt != "table":
        raise ValueError(f"unknown format {fmt!r}")
    title = f"{report.get('dataset')} {report.get('split')} task={report.get('task')}"
    widths = [max(len(r[i]) for r in [_HEAD] + body) for i in range(len(_HEAD))]
    lines = [title, "  ".join(h.ljust(w) if i < 3 else h.rjust(w) for i, (h, w) in enumerate(zip(_HEAD, widths)))]
    for r in body:
        lines.append("  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
    return "\n".join(lines + [note]) + "\n"
