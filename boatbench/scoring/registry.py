"""Every metric boatbench reports, declared once: key, family, unit, direction, combination, empty
value, and the function that computes it from the pooled statistics.

``yaw_metrics.finalize`` and the tracking engines' fields call the entries' ``compute``; the results
schema (:func:`results_schema`, shipped as ``schemas/results.schema.json``), the tables, the
leaderboard's columns and ranking and the tables of ``docs/metrics.md`` (:func:`markdown_table`)
are generated from the entries. Adding a metric is one entry.

Units: ``%`` (0-100), ``deg`` (degrees), ``nats`` (nats per radian), ``count`` (integer).
``combine`` says how a metric over several videos is formed; it is never an average of per-video
values: ``pooled`` = recomputed from the pooled per-box statistics, ``sum`` = summed counts,
``trackeval`` = TrackEval's ``combine_sequences``.
``empty`` is the value when there is nothing to score (``None`` is written as JSON ``null``).
``when`` says when a yaw metric is reported: ``always``, ``probs`` (the submission carries
``yaw_probs``), ``so3`` (the ground truth has full viewpoints) or ``heading`` (the ground truth has
world headings and the frames a camera heading).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from boatbench.records import TASKS

#: Where a yaw prediction turns "steadily" / "flips" (temporal pairs, degrees).
STEADY_TURN_DEG = 30.0
FLIP_TURN_DEG = 90.0


# --- what the metrics are computed from -------------------------------------------------------------

class PooledYaw(NamedTuple):
    """The pooled statistics a yaw metric is computed from (one video, a subset or a whole split).

    ``err``: yaw error (deg) of each scored box; ``n_labelled``: labelled ground-truth boxes;
    ``n_missing``: those without a (matched) prediction; ``similarity``: ``(1 + cos err) / 2`` per
    labelled box, 0 where unpredicted; ``loglik`` / ``hpd_above``: per scored box (``None`` without
    distributions); ``pair_steady`` / ``pair_flip`` / ``pair_jit``: per temporal pair; ``so3_err``:
    geodesic error (deg) of the scored boxes where full rotation applies (``None`` where it does not);
    ``heading_err``: absolute-heading error (deg) of the scored boxes whose ground truth has a world
    heading and whose frame a camera heading (``None`` where none has).
    """

    err: np.ndarray
    n_labelled: int
    n_missing: int
    similarity: np.ndarray
    loglik: np.ndarray | None
    hpd_above: np.ndarray | None
    pair_steady: np.ndarray
    pair_flip: np.ndarray
    pair_jit: np.ndarray
    so3_err: np.ndarray | None
    heading_err: np.ndarray | None = None


class TrackEvalDicts(NamedTuple):
    """One sequence's (or the combined) TrackEval result dicts: HOTA, CLEAR, Identity."""

    hota: dict
    clear: dict
    identity: dict


def accuracy_at(err, threshold_deg: float):
    """Percentage of errors ``<= threshold_deg`` (inclusive); ``None`` for no boxes."""
    err = np.asarray(err, dtype=np.float64)
    return None if err.size == 0 else float(100.0 * np.count_nonzero(err <= threshold_deg) / err.size)


def median_of(values: np.ndarray) -> float:
    """``np.median`` of a non-empty 1-d float64 array, the same value with one partition instead
    of two: the upper middle order statistic, and for an even count the largest value left of it
    (``np.median`` takes the mean ``(lo + hi) / 2`` of the same two values). NaN anywhere:
    ``np.median`` itself."""
    n = values.size
    if np.isnan(values).any():
        return float(np.median(values))
    m = n // 2
    part = np.partition(values, m)
    hi = part[m]
    return float(hi) if n % 2 else float((part[:m].max() + hi) / 2.0)


def median_error(err):
    """Median of the errors (deg); ``None`` for no boxes."""
    err = np.asarray(err, dtype=np.float64).reshape(-1)
    return None if err.size == 0 else median_of(err)


def mean_error(err):
    """Mean of the errors (deg); ``None`` for no boxes."""
    err = np.asarray(err, dtype=np.float64)
    return None if err.size == 0 else float(np.mean(err))


def _coverage(p: PooledYaw, level: float):
    covered = ~np.isnan(p.hpd_above) & (p.hpd_above < level)
    return None if covered.size == 0 else float(100.0 * covered.mean())


def _flip_rate(p: PooledYaw):
    steady = int(np.count_nonzero(p.pair_steady))
    return float(100.0 * np.count_nonzero(p.pair_flip[p.pair_steady]) / steady) if steady else None


# --- the declaration --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Metric:
    key: str
    family: str              # "yaw" | "tracking"
    unit: str                # "%" | "deg" | "nats" | "count"
    higher_is_better: bool | None   # None: neither (a count of boxes, a calibration coverage)
    combine: str             # "pooled" | "sum" | "trackeval"
    empty: float | int | None
    description: str         # the formula, as docs/metrics.md shows it
    label: str = ""          # short column header for tables ("Acc", "ME", ...)
    compute: Callable = None  # PooledYaw (family yaw) | TrackEvalDicts (family tracking) -> value
    when: str = "always"     # yaw: "always" | "probs" | "so3" | "heading"
    direction_note: str = ""  # docs column "dir" where neither direction is better ("ideal 50")

    @property
    def arrow(self) -> str:
        return "" if self.higher_is_better is None else ("↑" if self.higher_is_better else "↓")


def _yaw(key, unit, hib, combine, empty, label, compute, description, when="always", note=""):
    return Metric(key, "yaw", unit, hib, combine, empty, description, label, compute, when, note)


_YAW = [
    _yaw("acc30", "%", True, "pooled", None, "Acc", lambda p: accuracy_at(p.err, 30.0),
         "`100 * #(err <= 30) / n` (inclusive, as in Implicit-PDF)"),
    _yaw("acc15", "%", True, "pooled", None, "Acc15", lambda p: accuracy_at(p.err, 15.0),
         "`100 * #(err <= 15) / n`"),
    _yaw("median_error", "deg", False, "pooled", None, "ME", lambda p: median_error(p.err),
         "median of `err` over the scored boxes"),
    _yaw("mean_error", "deg", False, "pooled", None, "MeanE", lambda p: mean_error(p.err),
         "mean of `err`"),
    _yaw("n", "count", None, "sum", 0, "N", lambda p: int(p.err.size),
         "scored boxes (task yaw: all labelled boxes, missing included; task tracking: labelled boxes "
         "matched to a prediction with a yaw)"),
    _yaw("n_missing", "count", False, "sum", 0, "Missing", lambda p: int(p.n_missing),
         "labelled boxes without a (matched) prediction"),
    _yaw("yaw_aos", "%", True, "pooled", None, "AOS",
         lambda p: None if p.n_labelled == 0 else float(100.0 * p.similarity.sum() / p.n_labelled),
         "`100 * sum_{predicted labelled boxes} (1 + cos err) / 2 / N_labelled`; boxes without a (matched) "
         "prediction contribute 0; `N_labelled` = all labelled ground-truth boxes"),
    _yaw("loglik", "nats", True, "pooled", None, "LL",
         lambda p: None if p.loglik.size == 0 else float(np.mean(p.loglik)),
         "mean over scored boxes of `log(max(p_bin, 1e-9) * B / (2 pi))`, `p_bin` = the probability of the "
         "bin holding the true yaw, `B = yaw_bins`; uniform = `-log(2 pi) = -1.8379`; a box without a "
         "distribution scores the floor `log(1e-9 * B / 2pi)` (-18.28 for B = 72)", when="probs"),
    _yaw("coverage50", "%", None, "pooled", None, "Cov50", lambda p: _coverage(p, 0.5),
         "share of scored boxes whose true bin lies in the 50 % highest-density set", when="probs",
         note="(ideal 50)"),
    _yaw("coverage90", "%", None, "pooled", None, "Cov90", lambda p: _coverage(p, 0.9),
         "same for the 90 % set", when="probs", note="(ideal 90)"),
    _yaw("flip_rate", "%", False, "pooled", None, "Flip", _flip_rate,
         f"over pairs whose truth turns `err(gt_t, gt_t+1) < {STEADY_TURN_DEG:g}`: "
         f"`100 * #(err(pred_t, pred_t+1) > {FLIP_TURN_DEG:g}) / #pairs`"),
    _yaw("jitter", "deg", False, "pooled", None, "Jitter",
         lambda p: median_of(np.asarray(p.pair_jit, dtype=np.float64).reshape(-1)) if p.pair_jit.size else None,
         "median over all pairs of `err(pred_t+1 - pred_t, gt_t+1 - gt_t)`"),
    _yaw("n_pairs", "count", None, "sum", 0, "Pairs", lambda p: int(p.pair_jit.size),
         "pairs used by `flip_rate`/`jitter`"),
    _yaw("so3_acc30", "%", True, "pooled", None, "Acc(SO3)", lambda p: accuracy_at(p.so3_err, 30.0),
         "PASCAL3D+: `100 * #(geo <= 30) / n` with the geodesic error below", when="so3"),
    _yaw("so3_acc15", "%", True, "pooled", None, "Acc15(SO3)", lambda p: accuracy_at(p.so3_err, 15.0),
         "same at 15", when="so3"),
    _yaw("so3_median_error", "deg", False, "pooled", None, "ME(SO3)", lambda p: median_error(p.so3_err),
         "median geodesic error", when="so3"),
    _yaw("heading_median_error", "deg", False, "pooled", None, "ME(hdg)", lambda p: median_error(p.heading_err),
         "median over the scored boxes with a labelled world `heading` and a camera heading of "
         "`err((camera_heading + 180 + yaw) mod 360, heading)` (the absolute-heading error)", when="heading"),
]

#: HOTA-family fields: TrackEval's per-alpha arrays, reported as the mean over the 19 alphas.
HOTA_FIELDS = ("HOTA", "DetA", "AssA", "LocA", "DetRe", "DetPr", "AssRe", "AssPr")


def _hota(key):
    return lambda r: 100.0 * float(np.mean(r.hota[key]))


def _ratio(part, key):
    return lambda r: 100.0 * float(getattr(r, part)[key])


def _count(part, key):
    return lambda r: int(getattr(r, part)[key])


def _trk(key, unit, hib, compute, description, label=""):
    # TrackEval's value with nothing to score (its denominators are max(1e-10, ...)): 0, LocA 100
    empty = (100.0 if key == "LocA" else 0.0) if unit == "%" else 0
    return Metric(key, "tracking", unit, hib, "trackeval", empty, description, label or key, compute)


_HOTA_WORDS = {"HOTA": "higher order tracking accuracy", "DetA": "detection accuracy",
               "AssA": "association accuracy", "LocA": "localisation accuracy", "DetRe": "detection recall",
               "DetPr": "detection precision", "AssRe": "association recall", "AssPr": "association precision"}

_TRACKING = [_trk(k, "%", True, _hota(k), f"HOTA family: {w}, mean over the 19 localisation thresholds "
                  "0.05 ... 0.95") for k, w in _HOTA_WORDS.items()] + [
    _trk("MOTA", "%", True, _ratio("clear", "MOTA"), "`1 - (FN + FP + IDSW) / #gt` (can be negative)"),
    _trk("MOTP", "%", True, _ratio("clear", "MOTP"), "mean IoU of the CLEAR matches"),
    _trk("IDF1", "%", True, _ratio("identity", "IDF1"), "identity F1"),
    _trk("IDR", "%", True, _ratio("identity", "IDR"), "identity recall"),
    _trk("IDP", "%", True, _ratio("identity", "IDP"), "identity precision"),
    _trk("IDSW", "count", False, _count("clear", "IDSW"), "identity switches", "IDs"),
    _trk("Frag", "count", False, _count("clear", "Frag"), "fragmentations"),
    _trk("MT", "count", True, _count("clear", "MT"), "mostly tracked trajectories (>= 80 %)"),
    _trk("PT", "count", None, _count("clear", "PT"), "partially tracked trajectories"),
    _trk("ML", "count", False, _count("clear", "ML"), "mostly lost trajectories (< 20 %)"),
    _trk("FP", "count", False, _count("clear", "CLR_FP"), "false positives (CLEAR)"),
    _trk("FN", "count", False, _count("clear", "CLR_FN"), "false negatives (CLEAR)"),
    _trk("Recall", "%", True, _ratio("clear", "CLR_Re"), "CLEAR detection recall"),
    _trk("Precision", "%", True, _ratio("clear", "CLR_Pr"), "CLEAR detection precision"),
]

#: All metrics, keyed ``family -> key -> Metric`` (``metrics.<family>.<key>`` in results).
METRICS_BY_FAMILY: dict[str, dict[str, Metric]] = {
    "yaw": {m.key: m for m in _YAW},
    "tracking": {m.key: m for m in _TRACKING},
}

#: Flat view ``key -> Metric`` (keys are unique across families).
METRICS: dict[str, Metric] = {**METRICS_BY_FAMILY["yaw"], **METRICS_BY_FAMILY["tracking"]}

#: Fields of ``metrics.tracking``, in TrackEval's definitions and this order.
TRACKING_FIELDS = tuple(METRICS_BY_FAMILY["tracking"])
TRACKING_RATIO_FIELDS = tuple(m.key for m in _TRACKING if m.unit == "%")
TRACKING_COUNT_FIELDS = tuple(m.key for m in _TRACKING if m.unit == "count")

#: Leaderboard ranking per task: (metric key, "desc" | "asc"), first decides, then ties.
RANKING: dict[str, list[tuple[str, str]]] = {
    "yaw": [("acc30", "desc"), ("median_error", "asc")],
    "tracking": [("HOTA", "desc"), ("MOTA", "desc")],
}

#: The family RANKING's keys belong to, per task.
RANKING_FAMILY = {task: task for task in TASKS}

#: Columns of the compact (paper-like) tables per task: (family, key).
HEADLINE: dict[str, list[tuple[str, str]]] = {
    "yaw": [("yaw", "acc30"), ("yaw", "median_error")],
    "tracking": [("tracking", "HOTA"), ("tracking", "MOTA"), ("tracking", "IDSW"), ("tracking", "Frag"),
                 ("yaw", "acc30"), ("yaw", "median_error")],
}


def metric(family: str, key: str) -> Metric:
    """The :class:`Metric` for ``metrics.<family>.<key>``."""
    return METRICS_BY_FAMILY[family][key]


def compute_yaw(pooled: PooledYaw, *, has_probs: bool, has_so3: bool, has_heading: bool = False) -> dict:
    """``metrics.yaw`` from pooled statistics: every entry that applies, its empty value where undefined."""
    applies = {"always": True, "probs": has_probs, "so3": has_so3, "heading": has_heading}
    out = {}
    for m in _YAW:
        if applies[m.when]:
            v = m.compute(pooled)
            out[m.key] = m.empty if v is None else v
    return out


def compute_tracking(dicts: TrackEvalDicts) -> dict:
    """``metrics.tracking`` from TrackEval-style result dicts, in :data:`TRACKING_FIELDS` order."""
    return {m.key: m.compute(dicts) for m in _TRACKING}


# --- what is generated from the entries ---------------------------------------------------------------

_UNIT_DEFS = {
    "%": ("percent", {"type": ["number", "null"], "maximum": 100.0000001}),
    "deg": ("degrees", {"type": ["number", "null"], "minimum": 0, "maximum": 180}),
    "nats": ("nats", {"type": ["number", "null"]}),
    "count": ("count", {"type": "integer", "minimum": 0}),
}


def _family_schema(family: str, *, closed: bool) -> dict:
    ms = METRICS_BY_FAMILY[family].values()
    out = {"type": "object",
           "required": [m.key for m in ms if m.when == "always"],
           "properties": {m.key: {"$ref": f"#/$defs/{_UNIT_DEFS[m.unit][0]}"} for m in ms}}
    if closed:
        out["additionalProperties"] = False
    return out


def results_schema() -> dict:
    """The JSON Schema of the results object (``schemas/results.schema.json``), from the entries."""
    families = {"type": "object", "properties": {f: {"$ref": f"#/$defs/{f}"} for f in METRICS_BY_FAMILY},
                "additionalProperties": False}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://boatbench.readthedocs.io/schemas/results.schema.json",
        "title": "boatbench results",
        "description": "What `boatbench evaluate --format json` prints (docs/evaluation.md, The results "
                       "object). Ratios are percentages (0-100), angles degrees, log-likelihoods nats per "
                       "radian, counts integers; null = undefined (nothing to score). Generated from "
                       "boatbench.scoring.registry; every metric is described in docs/metrics.md.",
        "type": "object",
        "required": ["boatbench", "dataset", "split", "task", "gt_sha256", "submission_sha256", "metrics",
                     "per_video", "warnings"],
        "properties": {
            "boatbench": {"type": "string", "description": "version of boatbench that scored"},
            "dataset": {"type": "string"},
            "split": {"type": "string"},
            "task": {"enum": list(TASKS)},
            "method": {"type": "object"},
            "protocol": {"enum": ["MOT15", "MOT16", "MOT17", "MOT20"],
                         "description": "MOTChallenge benchmark protocol (evaluate --benchmark); absent: boatbench's rule"},
            "engine": {"enum": ["fast", "trackeval"], "description": "tracking-metric engine (task tracking)"},
            "gt_sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"},
            "submission_sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"},
            "metrics": {"$ref": "#/$defs/families"},
            "per_video": {"type": "object", "additionalProperties": {"$ref": "#/$defs/families"}},
            "breakdowns": {
                "type": "object",
                "description": "yaw metrics per box size (small/medium/large), distance (near/mid/far) and "
                               "motion (moving/stationary)",
                "additionalProperties": {"type": "object", "additionalProperties": {"$ref": "#/$defs/yaw"}},
            },
            "warnings": {"type": "array", "items": {"type": "string"}},
            "intervals": {
                "type": "object",
                "description": "evaluate --ci: 95% percentile bootstrap intervals over videos, [lo, hi] in the "
                               "units of metrics (null: undefined); docs/metrics.md, 'Intervals and paired tests'",
                "properties": {"yaw": {"$ref": "#/$defs/intervalset"}, "tracking": {"$ref": "#/$defs/intervalset"}},
                "additionalProperties": False,
            },
            "interval_settings": {
                "type": "object",
                "required": ["method", "resamples", "seed", "level"],
                "properties": {
                    "method": {"type": "string"},
                    "resamples": {"type": "integer", "minimum": 1},
                    "seed": {"type": "integer"},
                    "level": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1},
                },
            },
        },
        "$defs": {
            **{name: schema for name, schema in _UNIT_DEFS.values()},
            "intervalset": {
                "type": "object",
                "additionalProperties": {"oneOf": [
                    {"type": "null"},
                    {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
                ]},
            },
            "families": families,
            "yaw": _family_schema("yaw", closed=True),
            "tracking": _family_schema("tracking", closed=False),
        },
    }


def markdown_table(family: str) -> str:
    """The table of ``docs/metrics.md`` for ``family`` (key, unit, direction, formula, empty value)."""
    lines = ["| key | unit | dir | formula | empty |", "|---|---|---|---|---|"]
    for m in METRICS_BY_FAMILY[family].values():
        empty = "null" if m.empty is None else json.dumps(m.empty)
        lines.append(f"| `{m.key}` | {m.unit} | {m.arrow or m.direction_note} | {m.description} | {empty} |")
    return "\n".join(lines) + "\n"


def docs_block(family: str) -> str:
    """The generated table of ``family`` as it stands in ``docs/metrics.md``, between its markers."""
    return (f"<!-- {family} metrics: generated from boatbench/scoring/registry.py "
            f"(python scripts/make_contract.py), do not edit -->\n{markdown_table(family)}"
            f"<!-- end of {family} metrics -->\n")
