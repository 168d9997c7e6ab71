"""Every metric boatbench reports, declared once: key, family, unit, direction, the sufficient
statistics it is computed from, the function that finalizes it from them, and its empty value.

A metric's value over any set of boxes or videos (one video, a whole split, a bootstrap resample,
a public or private part of a challenge) is formed in three steps, all read from the entries here:

1. **statistics** of each video (:data:`YAW_STATISTICS`, :data:`TRACKING_STATISTICS`): a count or
   sum (``sum``), a sample of values kept for an order statistic (``sample``), or, for TrackEval's
   association and localisation scores, a mean weighted by the matches (``weighted_mean``);
2. **combine**: sums add, samples are pooled (a median over a split is the median of all its
   boxes), weighted means are TrackEval's ``combine_sequences``; a video drawn ``k`` times by a
   resample counts ``k`` times (:mod:`boatbench.scoring.statistics`);
3. **finalize**: the entry's ``finalize`` turns the combined statistics into the value. It is
   written with numpy operations that broadcast, so the same function serves one value and an
   array of resampled values alike; NaN stands for "undefined" and becomes the entry's ``empty``.

``yaw_metrics.finalize``, the fast tracking engine's fields, the bootstrap intervals and paired
comparisons (``intervals.py``), the leaderboard's parts, the results schema (:func:`results_schema`,
``schemas/results.schema.json``), the tables, the leaderboard's columns and ranking and the tables
of ``docs/metrics.md`` (:func:`markdown_table`) all read these entries. Adding a metric is one
entry (and, where it needs one, one statistic).

Units: ``%`` (0-100), ``deg`` (degrees), ``nats`` (nats per radian), ``count`` (integer).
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

#: A yaw estimate is right when its error is at most this (degrees, inclusive): ``acc30``.
RIGHT_DEG = 30.0
#: The finer threshold of ``acc15`` (degrees, inclusive).
FINE_DEG = 15.0
#: Where a yaw prediction turns "steadily" / "flips" (temporal pairs, degrees).
STEADY_TURN_DEG = 30.0
FLIP_TURN_DEG = 90.0
#: HOTA's 19 localisation thresholds (TrackEval's ``np.arange(0.05, 0.99, 0.05)``).
N_ALPHAS = 19


# --- what the statistics are computed from ------------------------------------------------------------

class ScoredBoxes(NamedTuple):
    """The boxes of one video, a subset or a whole split, as the yaw statistics read them.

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
    temporal: dict | None = None


#: Wrong-run length bins (labelled frames, inclusive; None = no upper end): key suffix, lo, hi.
WRONG_RUN_BINS = (("1_2", 1, 2), ("3_4", 3, 4), ("5_9", 5, 9), ("10_19", 10, 19), ("20_plus", 20, None))


def temporal_counts(err, scored, video, track, step, order=None) -> dict:
    """The temporal counts of labelled boxes (all arrays (N,), any order, several videos allowed).

    ``err``: yaw error (deg); ``scored``: whether the box is scored; ``video`` / ``track``: its
    ground-truth video and track; ``step``: its position among its track's labelled boxes
    (0, 1, 2, ... in frame order). A scored box is *wrong* when ``err > RIGHT_DEG``. Two boxes are
    consecutive when they are of one track and their steps differ by 1 (consecutive labelled
    frames: unlabelled frames between them do not separate them). A *wrong run* is a maximal
    chain of consecutive wrong boxes (a box that is not scored ends it). Per track, over its scored
    boxes: *mostly right* = more than half right, *mostly wrong* = more than half wrong.

    Returns ``wrong_pairs`` (consecutive scored pairs whose first box is wrong),
    ``wrong_wrong_pairs`` (and whose second is wrong too), ``wrong_in_runs_<bin>`` (wrong boxes in
    runs of that length, :data:`WRONG_RUN_BINS`), ``in_always_wrong_tracks`` /
    ``in_mostly_wrong_tracks`` (scored boxes of tracks wrong on every / on more than half of their
    scored boxes) and ``ceiling_right`` (right boxes if every box of a mostly right track were right).
    ``order``: the boxes sorted by (video, track, step), where the caller knows it already.
    """
    err = np.asarray(err, dtype=np.float64)
    scored = np.asarray(scored, dtype=bool)
    if order is None:
        order = np.lexsort((np.asarray(step), np.asarray(track), np.asarray(video)))
    v, t, k = np.asarray(video)[order], np.asarray(track)[order], np.asarray(step)[order]
    sc = scored[order]
    wrong = sc & (err[order] > RIGHT_DEG)
    linked = (v[1:] == v[:-1]) & (t[1:] == t[:-1]) & (k[1:] == k[:-1] + 1)
    both = linked & sc[1:] & sc[:-1]
    out = {"wrong_pairs": _count(both & wrong[:-1]), "wrong_wrong_pairs": _count(both & wrong[:-1] & wrong[1:])}
    # runs: a wrong box starts one unless it continues a wrong predecessor
    continues = np.r_[False, linked & wrong[:-1] & wrong[1:]]
    run_of = np.cumsum(wrong & ~continues)[wrong] - 1
    lengths = np.bincount(run_of) if run_of.size else np.zeros(0, np.int64)
    box_run_length = lengths[run_of] if run_of.size else lengths
    for suffix, lo, hi in WRONG_RUN_BINS:
        out[f"wrong_in_runs_{suffix}"] = _count((box_run_length >= lo) & (True if hi is None else box_run_length <= hi))
    # tracks
    new_track = np.r_[True, (v[1:] != v[:-1]) | (t[1:] != t[:-1])] if order.size else np.zeros(0, bool)
    track_of = np.cumsum(new_track) - 1
    n_tracks = int(track_of[-1]) + 1 if order.size else 0
    n_scored = np.bincount(track_of, weights=sc, minlength=n_tracks)
    n_wrong = np.bincount(track_of, weights=wrong, minlength=n_tracks)
    has = n_scored > 0
    out["in_always_wrong_tracks"] = int(np.sum(n_scored[has & (n_wrong == n_scored)]))
    out["in_mostly_wrong_tracks"] = int(np.sum(n_scored[has & (2 * n_wrong > n_scored)]))
    mostly_right = 2 * (n_scored - n_wrong) > n_scored
    out["ceiling_right"] = int(np.sum(np.where(mostly_right, n_scored, n_scored - n_wrong)))
    return out


def _temporal(name):
    def of(b):
        if b.temporal is None:
            raise KeyError(name)           # a stored record without tracks: no such statistic
        return b.temporal[name]
    return of


class TrackEvalDicts(NamedTuple):
    """One sequence's (or the combined) TrackEval-style result dicts: HOTA, CLEAR, Identity (the
    fast engine's hold the statistics only; TrackEval's also its own final fields)."""

    hota: dict
    clear: dict
    identity: dict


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


class Sample:
    """The combined ``sample`` statistic of one set of boxes: its values, unordered."""

    def __init__(self, values):
        self.values = np.asarray(values, dtype=np.float64).reshape(-1)

    def median(self):
        """Median of the values (``np.median``); NaN for none."""
        return median_of(self.values) if self.values.size else np.nan


def _count(mask) -> int:
    return int(np.count_nonzero(mask))


def _covered(b: ScoredBoxes, level: float) -> int:
    return 0 if b.hpd_above is None else _count(~np.isnan(b.hpd_above) & (b.hpd_above < level))


def _sample(values):
    return np.zeros(0) if values is None else values


# --- the declarations ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Statistic:
    """A sufficient statistic of one video: how it is computed and how videos combine.

    ``kind``: ``sum`` (videos add), ``sample`` (values pooled for an order statistic) or
    ``weighted_mean`` (TrackEval: ``sum_v value_v * weight_v / max(floor, sum_v weight_v)``, with
    ``weight`` the name of the weighting statistic; ``floor_numerator`` also floors the numerator,
    as TrackEval's LocA). ``of``: :class:`ScoredBoxes` (yaw) or :class:`TrackEvalDicts` (tracking)
    -> the video's value (a number, a (19,) array over HOTA's alphas, or the sample's values)."""

    name: str
    kind: str
    of: Callable
    description: str
    weight: str = ""
    floor: float = 1.0
    floor_numerator: bool = False


def _ys(name, of, description, kind="sum"):
    return Statistic(name, kind, of, description)


#: The yaw statistics, per video (or any set of boxes).
YAW_STATISTICS: dict[str, Statistic] = {s.name: s for s in [
    _ys("n", lambda b: int(b.err.size), "scored boxes"),
    _ys("n_labelled", lambda b: int(b.n_labelled), "labelled ground-truth boxes"),
    _ys("n_missing", lambda b: int(b.n_missing), "labelled boxes without a (matched) prediction"),
    _ys("right", lambda b: _count(b.err <= RIGHT_DEG), f"scored boxes with err <= {RIGHT_DEG:g}"),
    _ys("right_fine", lambda b: _count(b.err <= FINE_DEG), f"scored boxes with err <= {FINE_DEG:g}"),
    _ys("err_sum", lambda b: float(np.sum(b.err)), "sum of err over the scored boxes"),
    _ys("err", lambda b: b.err, "err of the scored boxes", "sample"),
    _ys("similarity_sum", lambda b: float(b.similarity.sum()), "sum of (1 + cos err) / 2 over the predicted labelled boxes"),
    _ys("loglik_sum", lambda b: 0.0 if b.loglik is None else float(np.sum(b.loglik)),
        "sum of the log-likelihoods of the scored boxes"),
    _ys("covered50", lambda b: _covered(b, 0.5), "scored boxes whose true bin is in the 50 % set"),
    _ys("covered90", lambda b: _covered(b, 0.9), "scored boxes whose true bin is in the 90 % set"),
    _ys("steady_pairs", lambda b: _count(b.pair_steady), "temporal pairs whose truth turns steadily"),
    _ys("flips", lambda b: _count(b.pair_flip[b.pair_steady]), "steady pairs whose prediction flips"),
    _ys("pairs", lambda b: int(b.pair_jit.size), "temporal pairs"),
    _ys("pair_jit", lambda b: b.pair_jit, "per-pair jitter", "sample"),
    _ys("so3_n", lambda b: 0 if b.so3_err is None else int(b.so3_err.size), "scored boxes with full rotation"),
    _ys("so3_right", lambda b: 0 if b.so3_err is None else _count(b.so3_err <= RIGHT_DEG),
        f"of them, geo <= {RIGHT_DEG:g}"),
    _ys("so3_right_fine", lambda b: 0 if b.so3_err is None else _count(b.so3_err <= FINE_DEG),
        f"of them, geo <= {FINE_DEG:g}"),
    _ys("so3_err", lambda b: _sample(b.so3_err), "geodesic errors", "sample"),
    _ys("heading_err", lambda b: _sample(b.heading_err), "absolute-heading errors", "sample"),
    _ys("wrong_pairs", _temporal("wrong_pairs"), "consecutive scored pairs whose first box is wrong"),
    _ys("wrong_wrong_pairs", _temporal("wrong_wrong_pairs"), "of them, pairs whose second box is wrong too"),
    *(_ys(f"wrong_in_runs_{sfx}", _temporal(f"wrong_in_runs_{sfx}"), f"wrong boxes in wrong runs of {lo}"
          f"{'' if hi == lo else ('+' if hi is None else f'-{hi}')} labelled frames") for sfx, lo, hi in WRONG_RUN_BINS),
    _ys("in_always_wrong_tracks", _temporal("in_always_wrong_tracks"), "scored boxes of tracks wrong on every box"),
    _ys("in_mostly_wrong_tracks", _temporal("in_mostly_wrong_tracks"), "scored boxes of tracks wrong on most boxes"),
    _ys("ceiling_right", _temporal("ceiling_right"), "right boxes if mostly right tracks were right throughout"),
]}


def _hota_stat(part_key, kind="sum", **kw):
    return Statistic(part_key, kind, lambda r: np.broadcast_to(np.asarray(r.hota[part_key], dtype=np.float64),
                                                                (N_ALPHAS,)),
                     f"TrackEval's per-alpha {part_key}", **kw)


def _flat_stat(part, key):
    return Statistic(key, "sum", lambda r: getattr(r, part)[key], f"TrackEval's {key}")


#: The tracking statistics, per sequence (TrackEval's names; its ``combine_sequences`` is their combine).
TRACKING_STATISTICS: dict[str, Statistic] = {s.name: s for s in [
    _hota_stat("HOTA_TP"), _hota_stat("HOTA_FN"), _hota_stat("HOTA_FP"),
    *(_hota_stat(k, "weighted_mean", weight="HOTA_TP") for k in ("AssA", "AssRe", "AssPr")),
    _hota_stat("LocA", "weighted_mean", weight="HOTA_TP", floor=1e-10, floor_numerator=True),
    *(_flat_stat("clear", k) for k in ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MOTP_sum", "MT", "PT", "ML", "Frag")),
    *(_flat_stat("identity", k) for k in ("IDTP", "IDFN", "IDFP")),
]}

STATISTICS = {"yaw": YAW_STATISTICS, "tracking": TRACKING_STATISTICS}


def statistics_of(family: str, data, needed=None) -> dict:
    """A video's (or any box set's) statistics ``name -> value`` (``needed``: only these names)."""
    table = STATISTICS[family]
    return {name: table[name].of(data) for name in (table if needed is None else needed)}


def available_statistics(family: str, data, needed=None) -> dict:
    """:func:`statistics_of`, leaving out what ``data`` cannot give (a stored record without tracks)."""
    table = STATISTICS[family]
    out = {}
    for name in (table if needed is None else needed):
        try:
            out[name] = table[name].of(data)
        except KeyError:
            continue
    return out


def combine(family: str, parts: list) -> dict:
    """The statistics of several videos combined, in their order (sums in order, samples pooled,
    weighted means as TrackEval's ``combine_sequences``), exactly as for one value."""
    out = {}
    for name, st in STATISTICS[family].items():
        if not all(name in p for p in parts):
            continue
        if st.kind == "sum":
            out[name] = sum(p[name] for p in parts)
        elif st.kind == "sample":
            out[name] = Sample(np.concatenate([np.asarray(getattr(p[name], "values", p[name])) for p in parts])
                               if parts else np.zeros(0))
    for name, st in STATISTICS[family].items():
        if st.kind == "weighted_mean" and all(name in p for p in parts):
            num = sum(p[name] * p[st.weight] for p in parts)
            if st.floor_numerator:
                num = np.maximum(st.floor, num)
            out[name] = np.broadcast_to(np.asarray(num / np.maximum(st.floor, out[st.weight]), dtype=float),
                                        np.shape(out[st.weight])).copy()
    return out


# --- finalize helpers (broadcast over resamples) ---------------------------------------------------------

def share(num, den, scale: float = 100.0):
    """``scale * num / den`` (in that order), NaN where ``den`` is 0; numbers or arrays."""
    num, den = np.asarray(num, dtype=np.float64), np.asarray(den, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, scale * num / np.where(den > 0, den, 1.0), np.nan)


def mean_of(num, den):
    """``num / den``, NaN where ``den`` is 0."""
    return share(num, den, 1.0)


def percent_of_share(num, den):
    """``100 * (num / den)`` (a mean of indicators, then percent), NaN where ``den`` is 0."""
    return 100.0 * mean_of(num, den)


def over(num, den):
    """TrackEval's ratio ``num / max(1, den)``."""
    return num / np.maximum(1.0, den)


def alpha_mean(per_alpha):
    """Percent, the mean over HOTA's 19 alphas (the last axis)."""
    return 100.0 * np.mean(per_alpha, axis=-1)


@dataclass(frozen=True)
class Metric:
    key: str
    family: str              # "yaw" | "tracking"
    unit: str                # "%" | "deg" | "nats" | "count"
    higher_is_better: bool | None   # None: neither (a count of boxes, a calibration coverage)
    needs: tuple             # the statistics finalize reads (names in STATISTICS[family])
    finalize: Callable       # combined statistics -> value (NaN: undefined), broadcasting over resamples
    empty: float | int | None
    description: str         # the formula, as docs/metrics.md shows it
    label: str = ""          # short column header for tables ("Acc", "ME", ...)
    when: str = "always"     # yaw: "always" | "probs" | "so3" | "heading"
    direction_note: str = ""  # docs column "dir" where neither direction is better ("ideal 50")
    per_alpha: Callable | None = None    # HOTA family: combined statistics -> (..., 19) fractions
    trackeval: tuple = ()    # tracking: (part, key) of TrackEval's own final field (the reference)
    #: tracking: the value TrackEval gives ONE sequence without ground-truth boxes (its
    #: ``eval_sequence`` returns before computing final fields); None: the finalized value
    sequence_without_gt: float | None = None

    @property
    def arrow(self) -> str:
        return "" if self.higher_is_better is None else ("↑" if self.higher_is_better else "↓")

    def value(self, stats: dict):
        """The reported value from one set's combined statistics: a Python number, or ``empty``."""
        v = self.finalize(stats)
        if self.unit == "count":
            return int(v)
        v = float(v)
        return v if np.isfinite(v) else self.empty


def _yaw(key, unit, hib, needs, finalize, label, description, when="always", note="", empty=None):
    return Metric(key, "yaw", unit, hib, tuple(needs), finalize, empty, description, label, when, note)


def _count_metric(key, stat, hib, label, description):
    return _yaw(key, "count", hib, (stat,), lambda s: s[stat], label, description, empty=0)


_YAW = [
    _yaw("acc30", "%", True, ("right", "n"), lambda s: share(s["right"], s["n"]), "Acc",
         f"`100 * #(err <= {RIGHT_DEG:g}) / n` (inclusive, as in Implicit-PDF)"),
    _yaw("acc15", "%", True, ("right_fine", "n"), lambda s: share(s["right_fine"], s["n"]), "Acc15",
         f"`100 * #(err <= {FINE_DEG:g}) / n`"),
    _yaw("median_error", "deg", False, ("err",), lambda s: s["err"].median(), "ME",
         "median of `err` over the scored boxes"),
    _yaw("mean_error", "deg", False, ("err_sum", "n"), lambda s: mean_of(s["err_sum"], s["n"]), "MeanE",
         "mean of `err`"),
    _count_metric("n", "n", None, "N", "scored boxes (task yaw: all labelled boxes, missing included; task "
                  "tracking: labelled boxes matched to a prediction with a yaw)"),
    _count_metric("n_missing", "n_missing", False, "Missing", "labelled boxes without a (matched) prediction"),
    _yaw("yaw_aos", "%", True, ("similarity_sum", "n_labelled"), lambda s: share(s["similarity_sum"], s["n_labelled"]),
         "AOS", "`100 * sum_{predicted labelled boxes} (1 + cos err) / 2 / N_labelled`; boxes without a (matched) "
         "prediction contribute 0; `N_labelled` = all labelled ground-truth boxes"),
    _yaw("loglik", "nats", True, ("loglik_sum", "n"), lambda s: mean_of(s["loglik_sum"], s["n"]), "LL",
         "mean over scored boxes of `log(max(p_bin, 1e-9) * B / (2 pi))`, `p_bin` = the probability of the "
         "bin holding the true yaw, `B = yaw_bins`; uniform = `-log(2 pi) = -1.8379`; a box without a "
         "distribution scores the floor `log(1e-9 * B / 2pi)` (-18.28 for B = 72)", when="probs"),
    _yaw("coverage50", "%", None, ("covered50", "n"), lambda s: percent_of_share(s["covered50"], s["n"]), "Cov50",
         "share of scored boxes whose true bin lies in the 50 % highest-density set", when="probs",
         note="(ideal 50)"),
    _yaw("coverage90", "%", None, ("covered90", "n"), lambda s: percent_of_share(s["covered90"], s["n"]), "Cov90",
         "same for the 90 % set", when="probs", note="(ideal 90)"),
    _yaw("flip_rate", "%", False, ("flips", "steady_pairs"), lambda s: share(s["flips"], s["steady_pairs"]), "Flip",
         f"over pairs whose truth turns `err(gt_t, gt_t+1) < {STEADY_TURN_DEG:g}`: "
         f"`100 * #(err(pred_t, pred_t+1) > {FLIP_TURN_DEG:g}) / #pairs`"),
    _yaw("jitter", "deg", False, ("pair_jit",), lambda s: s["pair_jit"].median(), "Jitter",
         "median over all pairs of `err(pred_t+1 - pred_t, gt_t+1 - gt_t)`"),
    _count_metric("n_pairs", "pairs", None, "Pairs", "pairs used by `flip_rate`/`jitter`"),
    _yaw("so3_acc30", "%", True, ("so3_right", "so3_n"), lambda s: share(s["so3_right"], s["so3_n"]), "Acc(SO3)",
         f"PASCAL3D+: `100 * #(geo <= {RIGHT_DEG:g}) / n` with the geodesic error below", when="so3"),
    _yaw("so3_acc15", "%", True, ("so3_right_fine", "so3_n"), lambda s: share(s["so3_right_fine"], s["so3_n"]),
         "Acc15(SO3)", f"same at {FINE_DEG:g}", when="so3"),
    _yaw("so3_median_error", "deg", False, ("so3_err",), lambda s: s["so3_err"].median(), "ME(SO3)",
         "median geodesic error", when="so3"),
    _yaw("heading_median_error", "deg", False, ("heading_err",), lambda s: s["heading_err"].median(), "ME(hdg)",
         "median over the scored boxes with a labelled world `heading` and a camera heading of "
         "`err((camera_heading + 180 + yaw) mod 360, heading)` (the absolute-heading error)", when="heading"),
    _yaw("persistence", "%", False, ("wrong_wrong_pairs", "wrong_pairs"),
         lambda s: share(s["wrong_wrong_pairs"], s["wrong_pairs"]), "Persist",
         f"P(wrong at t+1 | wrong at t): over pairs of consecutive labelled boxes of a track, both scored, the "
         f"first wrong (`err > {RIGHT_DEG:g}`): `100 * #(second wrong) / #pairs`"),
    *(_yaw(f"wrong_in_runs_{sfx}", "%", None, (f"wrong_in_runs_{sfx}", "n", "right"),
           lambda s, sfx=sfx: share(s[f"wrong_in_runs_{sfx}"], s["n"] - s["right"]), f"Run{sfx.replace('_', '-')}",
           f"share of the wrong boxes that lie in wrong runs of {lo}{'+' if hi is None else f'-{hi}'} consecutive "
           f"labelled frames (the histogram of wrong-run lengths)")
      for sfx, lo, hi in WRONG_RUN_BINS),
    _yaw("always_wrong_tracks", "%", False, ("in_always_wrong_tracks", "n"),
         lambda s: share(s["in_always_wrong_tracks"], s["n"]), "AllWrong",
         "share of the scored boxes that belong to tracks wrong on every scored box"),
    _yaw("mostly_wrong_tracks", "%", False, ("in_mostly_wrong_tracks", "n"),
         lambda s: share(s["in_mostly_wrong_tracks"], s["n"]), "MostWrong",
         "share of the scored boxes that belong to tracks wrong on more than half of their scored boxes"),
    _yaw("consensus_ceiling", "%", True, ("ceiling_right", "n"), lambda s: share(s["ceiling_right"], s["n"]),
         "Ceiling", f"the `acc30` if in every track whose scored boxes are mostly right (more than half "
         f"`err <= {RIGHT_DEG:g}`) every box were right, the other tracks as they are: "
         "`100 * (sum_{mostly right tracks} n_track + sum_{other tracks} right_track) / n`"),
]

#: HOTA-family fields: TrackEval's per-alpha arrays, reported as the mean over the 19 alphas.
HOTA_FIELDS = ("HOTA", "DetA", "AssA", "LocA", "DetRe", "DetPr", "AssRe", "AssPr")


def _det_re(s):
    return s["HOTA_TP"] / np.maximum(1, s["HOTA_TP"] + s["HOTA_FN"])


def _det_pr(s):
    return s["HOTA_TP"] / np.maximum(1, s["HOTA_TP"] + s["HOTA_FP"])


def _det_a(s):
    return s["HOTA_TP"] / np.maximum(1, s["HOTA_TP"] + s["HOTA_FN"] + s["HOTA_FP"])


_PER_ALPHA = {
    "HOTA": (("HOTA_TP", "HOTA_FN", "HOTA_FP", "AssA"), lambda s: np.sqrt(_det_a(s) * s["AssA"]),
             "higher order tracking accuracy `sqrt(DetA * AssA)` per alpha"),
    "DetA": (("HOTA_TP", "HOTA_FN", "HOTA_FP"), _det_a, "detection accuracy `TP / (TP + FN + FP)`"),
    "AssA": (("AssA",), lambda s: s["AssA"], "association accuracy"),
    "LocA": (("LocA",), lambda s: s["LocA"], "localisation accuracy"),
    "DetRe": (("HOTA_TP", "HOTA_FN"), _det_re, "detection recall `TP / (TP + FN)`"),
    "DetPr": (("HOTA_TP", "HOTA_FP"), _det_pr, "detection precision `TP / (TP + FP)`"),
    "AssRe": (("AssRe",), lambda s: s["AssRe"], "association recall"),
    "AssPr": (("AssPr",), lambda s: s["AssPr"], "association precision"),
}


def _trk(key, unit, hib, needs, finalize, description, trackeval, label="", per_alpha=None, without_gt=None):
    # TrackEval's value with nothing to score (its denominators are max(1e-10, ...)): 0, LocA 100
    empty = (100.0 if key == "LocA" else 0.0) if unit == "%" else 0
    return Metric(key, "tracking", unit, hib, tuple(needs), finalize, empty, description, label or key,
                  per_alpha=per_alpha, trackeval=trackeval, sequence_without_gt=without_gt)


def _hota_metric(key):
    needs, per_alpha, words = _PER_ALPHA[key]
    return _trk(key, "%", True, needs, lambda s: alpha_mean(per_alpha(s)),
                f"HOTA family: {words}, mean over the 19 localisation thresholds 0.05 ... 0.95",
                ("hota", key), per_alpha=per_alpha)


def _trk_count(key, stat, hib, description, label=""):
    return _trk(key, "count", hib, (stat,), lambda s: s[stat], description, ("clear", stat), label)


def _trk_ratio(key, part, needs, finalize, description, without_gt=None):
    return _trk(key, "%", True, needs, lambda s: 100.0 * finalize(s), description, (part, {
        "Recall": "CLR_Re", "Precision": "CLR_Pr"}.get(key, key)), without_gt=without_gt)


_TRACKING = [_hota_metric(k) for k in _PER_ALPHA] + [
    _trk_ratio("MOTA", "clear", ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW"),
               lambda s: over(s["CLR_TP"] - s["CLR_FP"] - s["IDSW"], s["CLR_TP"] + s["CLR_FN"]),
               "`1 - (FN + FP + IDSW) / #gt` (can be negative; one video without ground truth: 0, as TrackEval)",
               without_gt=0.0),
    _trk_ratio("MOTP", "clear", ("MOTP_sum", "CLR_TP"), lambda s: over(s["MOTP_sum"], s["CLR_TP"]),
               "mean IoU of the CLEAR matches"),
    _trk_ratio("IDF1", "identity", ("IDTP", "IDFN", "IDFP"),
               lambda s: over(s["IDTP"], s["IDTP"] + 0.5 * s["IDFP"] + 0.5 * s["IDFN"]),
               "identity F1 `IDTP / (IDTP + (IDFP + IDFN) / 2)`"),
    _trk_ratio("IDR", "identity", ("IDTP", "IDFN"), lambda s: over(s["IDTP"], s["IDTP"] + s["IDFN"]),
               "identity recall `IDTP / (IDTP + IDFN)`"),
    _trk_ratio("IDP", "identity", ("IDTP", "IDFP"), lambda s: over(s["IDTP"], s["IDTP"] + s["IDFP"]),
               "identity precision `IDTP / (IDTP + IDFP)`"),
    _trk_count("IDSW", "IDSW", False, "identity switches", "IDs"),
    _trk_count("Frag", "Frag", False, "fragmentations"),
    _trk_count("MT", "MT", True, "mostly tracked trajectories (>= 80 %)"),
    _trk_count("PT", "PT", None, "partially tracked trajectories"),
    _trk_count("ML", "ML", False, "mostly lost trajectories (< 20 %)"),
    _trk_count("FP", "CLR_FP", False, "false positives (CLEAR)"),
    _trk_count("FN", "CLR_FN", False, "false negatives (CLEAR)"),
    _trk_ratio("Recall", "clear", ("CLR_TP", "CLR_FN"), lambda s: over(s["CLR_TP"], s["CLR_TP"] + s["CLR_FN"]),
               "CLEAR detection recall"),
    _trk_ratio("Precision", "clear", ("CLR_TP", "CLR_FP"), lambda s: over(s["CLR_TP"], s["CLR_TP"] + s["CLR_FP"]),
               "CLEAR detection precision"),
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


#: The temporal diagnostics shown beside the headline columns of the paper-like (LaTeX) tables.
TEMPORAL_COLUMNS: list[tuple[str, str]] = [("yaw", "persistence"), ("yaw", "consensus_ceiling")]


def metric(family: str, key: str) -> Metric:
    """The :class:`Metric` for ``metrics.<family>.<key>``."""
    return METRICS_BY_FAMILY[family][key]


def yaw_metrics_that_apply(*, has_probs: bool, has_so3: bool, has_heading: bool = False) -> list[Metric]:
    """The yaw entries reported for a set with (or without) distributions, full rotations, headings."""
    applies = {"always": True, "probs": has_probs, "so3": has_so3, "heading": has_heading}
    return [m for m in _YAW if applies[m.when]]


def finalize_yaw(boxes: ScoredBoxes, *, has_probs: bool, has_so3: bool, has_heading: bool = False) -> dict:
    """``metrics.yaw`` of one set of boxes: every entry that applies, its empty value where undefined."""
    entries = yaw_metrics_that_apply(has_probs=has_probs, has_so3=has_so3, has_heading=has_heading)
    stats = available_statistics("yaw", boxes, {n for m in entries for n in m.needs})
    for name, st in YAW_STATISTICS.items():
        if st.kind == "sample" and name in stats:
            stats[name] = Sample(stats[name])
    return {m.key: m.value(stats) if all(n in stats for n in m.needs) else m.empty for m in entries}


def finalize_tracking(stats: dict, *, one_sequence: bool = False) -> dict:
    """``metrics.tracking`` from combined (or, ``one_sequence``, one sequence's) tracking
    statistics, in :data:`TRACKING_FIELDS` order."""
    without_gt = one_sequence and stats["CLR_TP"] + stats["CLR_FN"] == 0
    return {m.key: m.sequence_without_gt if without_gt and m.sequence_without_gt is not None else m.value(stats)
            for m in _TRACKING}


def tracking_alpha_values(stats: dict) -> dict:
    """The HOTA family's per-alpha fractions ``key -> (19,)`` from tracking statistics."""
    return {m.key: np.broadcast_to(np.asarray(m.per_alpha(stats), dtype=float), (N_ALPHAS,))
            for m in _TRACKING if m.per_alpha is not None}


def trackeval_fields(dicts: TrackEvalDicts) -> dict:
    """``metrics.tracking`` read from TrackEval's own final fields (the reference engine's values):
    HOTA-family arrays as the percent mean over the alphas, ratios in percent, counts as ``int``."""
    out = {}
    for m in _TRACKING:
        part, key = m.trackeval
        v = getattr(dicts, part)[key]
        out[m.key] = (int(v) if m.unit == "count" else
                      100.0 * float(np.mean(v)) if part == "hota" else 100.0 * float(v))
    return out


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
                "description": "yaw metrics per box size (small/medium/large), distance (near/mid/far), "
                               "motion (moving/stationary), camera pitch (low/mid/steep), camera altitude "
                               "(low/mid/high), bearing band of the true yaw (bow/side/stern), track length "
                               "(short/medium/long) and hull (symmetric/asymmetric)",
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
    """The table of ``docs/metrics.md`` for ``family`` (key, unit, direction, formula, the
    statistics it is finalized from, empty value)."""
    lines = ["| key | unit | dir | formula | statistics | empty |", "|---|---|---|---|---|---|"]
    for m in METRICS_BY_FAMILY[family].values():
        empty = "null" if m.empty is None else json.dumps(m.empty)
        stats = ", ".join(m.needs)
        lines.append(f"| `{m.key}` | {m.unit} | {m.arrow or m.direction_note} | {m.description} | {stats} | {empty} |")
    return "\n".join(lines) + "\n"


def docs_block(family: str) -> str:
    """The generated table of ``family`` as it stands in ``docs/metrics.md``, between its markers."""
    return (f"<!-- {family} metrics: generated from boatbench/scoring/registry.py "
            f"(python scripts/make_contract.py), do not edit -->\n{markdown_table(family)}"
            f"<!-- end of {family} metrics -->\n")
