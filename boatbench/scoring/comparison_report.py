"""Paired comparisons as text: plain table, JSON, CSV, Markdown and LaTeX.

Input is :func:`boatbench.scoring.intervals.compare_submissions`' dict. Differences are ``b - a``
in the metric's unit (percentage points for ``%``), rounded for display like the metric itself
(:func:`boatbench.scoring.report.fmt_value`); p-values to 4 decimals. ``sig`` is ``yes`` when
``p < 0.05``. The JSON is the dict unrounded, keys sorted.
"""

from __future__ import annotations

from boatbench import tables
from boatbench.scoring.registry import METRICS
from boatbench.scoring.report import fmt_value, results_json

FORMATS = ("table", "json", "csv", "markdown", "latex")
ALPHA = 0.05
_HEAD = ["a", "b", "metric", "b - a", "95% CI", "p", "sig"]


def _p(p) -> str:
    return "-" if p is None else ("<0.0001" if p < 1e-4 else f"{p:.4f}")


def _sig(p) -> str:
    return "-" if p is None else ("yes" if p < ALPHA else "no")


def _cells(c: dict) -> list[str]:
    m = METRICS.get(c["metric"])
    iv = c.get("interval")
    diff = c.get("difference")
    return [str(c["a"]), str(c["b"]), c["metric"] + (f" [{m.unit}]" if m and m.unit != "count" else ""),
            "-" if diff is None else ("+" if diff > 0 else "") + fmt_value(m, diff),
            "-" if not iv else f"[{fmt_value(m, iv[0])}, {fmt_value(m, iv[1])}]", _p(c.get("p_value")),
            _sig(c.get("p_value"))]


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
                        + [None if v is None else float(v) for v in (c.get("difference"), iv[0], iv[1], c.get("p_value"))])
        return tables.csv_text(["a", "b", "metric", "difference", "ci_lo", "ci_hi", "p_value"], body)
    body = [_cells(c) for c in rows]
    s = report.get("settings") or {}
    note = (f"b - a on the same videos; 95% paired bootstrap interval over videos ({s.get('resamples')} resamples, "
            f"seed {s.get('seed')}); p: two-sided paired permutation test (within-video swap); sig: p < {ALPHA}")
    if fmt == "markdown":
        return tables.markdown(_HEAD, body, "lllrrrr") + "\n" + note + "\n"
    if fmt == "latex":
        return tables.latex(_HEAD, body, "lllrrrl")
    if fmt != "table":
        raise ValueError(f"unknown format {fmt!r}")
    title = f"{report.get('dataset')} {report.get('split')} task={report.get('task')}"
    widths = [max(len(r[i]) for r in [_HEAD] + body) for i in range(len(_HEAD))]
    lines = [title, "  ".join(h.ljust(w) if i < 3 else h.rjust(w) for i, (h, w) in enumerate(zip(_HEAD, widths)))]
    for r in body:
        lines.append("  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
    return "\n".join(lines + [note]) + "\n"
