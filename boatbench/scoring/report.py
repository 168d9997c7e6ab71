"""Results as text: plain table, JSON, CSV, Markdown and LaTeX (booktabs, like the paper's tables).

Numbers are rounded for display only (ratios and angles to 1 decimal, log-likelihoods to 3,
counts as integers); the JSON is the results object unrounded, keys sorted, so the same inputs
give byte-identical JSON. Metric order, units and arrows come from :mod:`boatbench.scoring.registry`.
"""

from __future__ import annotations

import json

from boatbench import tables
from boatbench.scoring.registry import HEADLINE, METRICS_BY_FAMILY, TEMPORAL_COLUMNS, Metric
from boatbench.tables import TeX, tex_escape

FORMATS = ("table", "json", "csv", "markdown", "latex")


def results_json(result) -> str:
    """Canonical JSON text (sorted keys, 2-space indent, no NaN) with a final newline."""
    return json.dumps(result, sort_keys=True, indent=2, ensure_ascii=False, allow_nan=False) + "\n"


def fmt_value(m: Metric | None, v) -> str:
    if v is None:
        return "-"
    if m is not None and m.unit == "count":
        return str(int(v))
    if m is not None and m.unit == "nats":
        return f"{v:.3f}"
    return f"{v:.1f}"


def _columns(result: dict) -> list[tuple[str, Metric]]:
    """(family, Metric) for every metric present in the result, in registry order."""
    cols = []
    metrics = result.get("metrics") or {}
    for fam in ("tracking", "yaw"):
        vals = metrics.get(fam)
        if not vals:
            continue
        for key, m in METRICS_BY_FAMILY[fam].items():
            if key in vals:
                cols.append((fam, m))
    return cols


#: Row label of the 95 % intervals (``evaluate --ci``) in the table, Markdown and CSV outputs.
CI_ROW = "95% CI"


def _interval(result: dict, fam: str, key: str):
    """``[lo, hi]`` of ``metrics.<fam>.<key>`` when the result carries intervals, else ``None``."""
    return ((result.get("intervals") or {}).get(fam) or {}).get(key)


def fmt_interval(m: Metric | None, iv) -> str:
    """``lo–hi`` rounded like the value; ``-`` for no interval."""
    return "-" if not iv else f"{fmt_value(m, iv[0])}–{fmt_value(m, iv[1])}"


def _ci_cells(result: dict, cols) -> list[str] | None:
    if not result.get("intervals"):
        return None
    return [fmt_interval(m, _interval(result, f, m.key)) for f, m in cols]


def _rows(result: dict, per_video: bool) -> list[tuple[str, dict]]:
    rows = [("all", result.get("metrics") or {})]
    if per_video:
        rows += [(name, result["per_video"][name]) for name in sorted(result.get("per_video") or {})]
    return rows


def _header(fam: str, m: Metric, *, unicode: bool = True) -> str:
    unit = {"%": "%", "deg": "°" if unicode else "deg", "nats": "nats", "count": ""}[m.unit]
    name = m.key if fam == "yaw" or m.key not in METRICS_BY_FAMILY["yaw"] else f"{fam}.{m.key}"
    return f"{name}{m.arrow if unicode else ''}" + (f" [{unit}]" if unit else "")


def format_table(result: dict, per_video: bool = False) -> str:
    """Plain text: one column per metric, one row for the set (and per video on request)."""
    cols = _columns(result)
    head = ["video"] + [_header(f, m) for f, m in cols]
    body = [[name] + [fmt_value(m, (vals.get(f) or {}).get(m.key)) for f, m in cols]
            for name, vals in _rows(result, per_video)]
    ci = _ci_cells(result, cols)
    if ci is not None:
        body.insert(1, [CI_ROW] + ci)
    title = (f"{result.get('dataset')} {result.get('split')} task={result.get('task')} "
             f"method={(result.get('method') or {}).get('name', '-')}")
    lines = [title]
    if len(cols) > 8:   # a long list reads better vertically
        for name, vals in _rows(result, per_video):
            lines.append(f"[{name}]")
            for f, m in cols:
                cell = f"  {f + '.' + m.key:<24} {fmt_value(m, (vals.get(f) or {}).get(m.key)):>10}  {m.unit}"
                if name == "all" and ci is not None and _interval(result, f, m.key):
                    cell = f"{cell:<40} {CI_ROW} {fmt_interval(m, _interval(result, f, m.key))}"
                lines.append(cell.rstrip())
    else:
        widths = [max(len(r[i]) for r in [head] + body) for i in range(len(head))]
        lines.append("  ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(head, widths))))
        for r in body:
            lines.append("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))))
    for w in result.get("warnings") or []:
        lines.append(f"warning: {w}")
    return "\n".join(lines) + "\n"


def format_csv(result: dict, per_video: bool = False) -> str:
    """CSV: ``video`` then one column per ``family.metric``; values unrounded. With intervals
    (``evaluate --ci``) a row ``95% CI`` follows ``all``, its cells ``lo;hi``. Text cells are
    formula-safe (:func:`boatbench.tables.formula_safe`)."""
    cols = _columns(result)
    head = ["dataset", "split", "task", "method", "video"] + [f"{f}.{m.key}" for f, m in cols]
    meta = [result.get("dataset"), result.get("split"), result.get("task"), (result.get("method") or {}).get("name", "")]
    body = []
    for name, vals in _rows(result, per_video):
        body.append(meta + [name] + [(vals.get(f) or {}).get(m.key) for f, m in cols])
        if name == "all" and result.get("intervals"):
            ivs = [_interval(result, f, m.key) for f, m in cols]
            body.append(meta + [CI_ROW] + ["" if not iv else f"{iv[0]!r};{iv[1]!r}" for iv in ivs])
    return tables.csv_text(head, body)


def format_markdown(result: dict, per_video: bool = False) -> str:
    cols = _columns(result)
    head = ["video"] + [_header(f, m) for f, m in cols]
    body = []
    ci = _ci_cells(result, cols)
    for name, vals in _rows(result, per_video):
        body.append([name] + [fmt_value(m, (vals.get(f) or {}).get(m.key)) for f, m in cols])
        if name == "all" and ci is not None:
            body.append([CI_ROW] + ci)
    return tables.markdown(head, body, "l" + "r" * len(cols))


def format_latex(results: list[dict] | dict, per_video: bool = False) -> str:
    """A booktabs table like the paper's: ``Method & Dataset & Acc$\\uparrow$ & ME$\\downarrow$``.

    Several results make several rows; the best value per column is bold. Columns are the task's
    headline metrics (:data:`boatbench.scoring.registry.HEADLINE`), then the temporal diagnostics
    (:data:`~boatbench.scoring.registry.TEMPORAL_COLUMNS`) where present. A result with intervals
    (``evaluate --ci``) shows each as ``{\\scriptsize [lo, hi]}`` after the value.
    """
    results = [results] if isinstance(results, dict) else list(results)
    task = results[0].get("task", "yaw") if results else "yaw"
    cols = [(f, METRICS_BY_FAMILY[f][k]) for f, k in HEADLINE[task] + TEMPORAL_COLUMNS
            if any(k in ((r.get("metrics") or {}).get(f) or {}) for r in results)]
    rows = []
    for r in results:
        if per_video:
            for name in sorted(r.get("per_video") or {}):
                rows.append(((r.get("method") or {}).get("name", "-"), name, r["per_video"][name], None))
        else:
            rows.append(((r.get("method") or {}).get("name", "-"), _dataset_label(r.get("dataset")), r.get("metrics") or {},
                         r.get("intervals")))
    best = {}
    for f, m in cols:
        vals = [(v.get(f) or {}).get(m.key) for _, _, v, _ in rows]
        vals = [v for v in vals if v is not None]
        if vals and m.higher_is_better is not None and len(rows) > 1:
            best[(f, m.key)] = max(vals) if m.higher_is_better else min(vals)
    arrow = {True: r"$\uparrow$", False: r"$\downarrow$", None: ""}
    head = ["Method", "Dataset" if not per_video else "Video"] + [
        TeX(tex_escape(m.label) + arrow[m.higher_is_better]) for _, m in cols]
    body = []
    for method, ds, vals, ivs in rows:
        cells = [method, ds]
        for f, m in cols:
            v = (vals.get(f) or {}).get(m.key)
            s = fmt_value(m, v)
            if v is not None and best.get((f, m.key)) == v:
                s = r"\bf " + s
            iv = ((ivs or {}).get(f) or {}).get(m.key)
            if iv:
                s += r" {\scriptsize [" + fmt_value(m, iv[0]) + ", " + fmt_value(m, iv[1]) + "]}"
            cells.append(TeX(s))
        body.append(cells)
    return tables.latex(head, body, "ll" + "r" * len(cols))


_DATASET_LABELS = {"seadronessee3d": "SeaDronesSee3D", "boarient": "BOArienT", "pascal3d": "PASCAL3D+",
                   "synth-uav": "Synth-UAV", "synth-usv": "Synth-USV"}


def _dataset_label(ds) -> str:
    return _DATASET_LABELS.get(ds, str(ds))


def format_results(result, fmt: str = "table", per_video: bool = False) -> str:
    """One result (dict) or several (list) in ``fmt`` (one of :data:`FORMATS`)."""
    many = isinstance(result, list)
    if fmt == "json":
        return results_json(result)
    if fmt == "latex":
        return format_latex(result, per_video)
    items = result if many else [result]
    f = {"table": format_table, "csv": format_csv, "markdown": format_markdown}[fmt]
    parts = [f(r, per_video) for r in items]
    if fmt == "csv" and len(parts) > 1:   # one header
        parts = [parts[0]] + [p.split("\n", 1)[1] for p in parts[1:]]
        return "".join(parts)
    return "\n".join(parts)
