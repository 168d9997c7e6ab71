"""Uncertainty over videos: bootstrap intervals of a score and paired comparisons of two scores.

The unit of resampling is the video (sequence): boxes of one video are not independent, videos
are. A resample draws ``V`` of the split's ``V`` videos with replacement and recomputes every
metric from the *pooled per-video sufficient statistics* (sums and counts; never an average of
per-video ratios), weighting each video by how often it was drawn:

* ratios (``acc30``, ``mean_error``, ``yaw_aos``, ``loglik``, ``coverage*``, ``flip_rate``,
  ``so3_acc*``) = weighted sum of per-video numerators / weighted sum of denominators;
* medians (``median_error``, ``jitter``, ``so3_median_error``) = the exact median of the resampled
  pooled errors (every box of a video drawn ``k`` times counted ``k`` times), found as a weighted
  order statistic over the per-video sorted errors (vectorised bisection), never a median of medians;
* tracking = TrackEval's ``combine_sequences`` on the resampled per-sequence statistics: HOTA's
  ``HOTA_TP/FN/FP`` summed per alpha, ``AssA/AssRe/AssPr/LocA`` weighted by ``HOTA_TP``, then
  DetA, HOTA = sqrt(DetA * AssA) per alpha and the mean over the 19 alphas; CLEAR and Identity
  from their summed counts.

Intervals are percentile intervals (``numpy.quantile``, linear) of the replicates at
``(1 - level) / 2`` and ``(1 + level) / 2``. Resample ``r`` draws the videos
``numpy.random.default_rng(seed).integers(0, V, size=(resamples, V))[r]`` (indices into the
videos in ground-truth order), so a result is reproducible from ``(resamples, seed)``.

Paired comparisons (``b - a`` on the same videos): the interval is the paired bootstrap (the same
resampled videos for both); the p-value is a two-sided paired permutation test that swaps the
two methods' statistics within each video (all ``2^V`` swap patterns when ``2^V <= resamples``,
an exact test; else ``resamples`` random patterns from ``default_rng(seed + 1)`` and
``p = (1 + #{|d*| >= |d|}) / (resamples + 1)``). Counts (``n``, ``IDSW``, ``FP``, ...) get no
interval: they grow with the number of videos and are not rates.

The public functions return plain data; :func:`evaluate_with_intervals` and
:func:`compare_submissions` are the entry points (the CLI and the leaderboard call them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import product

import numpy as np

from boatbench.errors import InputError
from boatbench.scoring.engine.fields import ALPHAS, HOTA_FIELDS
from boatbench.scoring.registry import HEADLINE, METRICS_BY_FAMILY
from boatbench.scoring.yaw_metrics import combine

DEFAULT_RESAMPLES = 10_000
DEFAULT_SEED = 0
DEFAULT_LEVEL = 0.95
#: Largest ``resamples`` accepted (memory: about 16 bytes x resamples x videos).
MAX_RESAMPLES = 100_000
#: Largest pooled values x units of the count table of :func:`weighted_order_statistic` (8 bytes each).
_COUNT_TABLE_CELLS = 8_000_000
#: ``|d*| >= |d|`` in the permutation test is taken with this relative slack (summation order).
_TIE_RTOL = 1e-9

#: Yaw ratio metrics: key -> (numerator column, denominator column); value = 100 * num / den
#: except ``mean_error`` and ``loglik`` (plain num / den).
_YAW_RATIOS = {
    "acc30": ("hit30", "n"), "acc15": ("hit15", "n"), "mean_error": ("err_sum", "n"),
    "yaw_aos": ("aos_sum", "n_all"), "loglik": ("ll_sum", "n"), "coverage50": ("cov50", "n"),
    "coverage90": ("cov90", "n"), "flip_rate": ("flips", "steady"),
    "so3_acc30": ("so3_hit30", "so3_n"), "so3_acc15": ("so3_hit15", "so3_n"),
}
_PLAIN_RATIOS = {"mean_error", "loglik"}
#: Yaw medians: key -> per-video sample of values.
_YAW_MEDIANS = {"median_error": "err", "jitter": "jit", "so3_median_error": "so3"}
#: Tracking keys with an interval (the rates; counts have none).
TRACKING_INTERVAL_KEYS = HOTA_FIELDS + ("MOTA", "MOTP", "IDF1", "IDR", "IDP", "Recall", "Precision")
YAW_INTERVAL_KEYS = tuple(k for k in METRICS_BY_FAMILY["yaw"] if k in _YAW_RATIOS or k in _YAW_MEDIANS)


# --- per-video statistics -----------------------------------------------------------------------

@dataclass
class VideoScores:
    """One scored submission, per video: what a resample needs.

    ``yaw``: name -> :class:`~boatbench.scoring.yaw_metrics.YawStats`; ``tracking``: name ->
    TrackEval-style (HOTA, CLEAR, Identity) dicts (task tracking) or ``None``; ``metrics``: the
    result's ``metrics`` (which keys exist); ``names``: videos in ground-truth order.
    """

    name: str
    task: str
    names: list
    yaw: dict
    count_missing: bool
    tracking: dict | None
    metrics: dict
    _tables: dict = field(default_factory=dict, repr=False, compare=False)   # per video order


def video_scores(result: dict, details: dict, name: str = "") -> VideoScores:
    """:class:`VideoScores` from :func:`boatbench.scoring.scorer.evaluate`'s result and ``details``."""
    yaw = details["video_yaw_stats"]
    return VideoScores(name=name or (result.get("method") or {}).get("name") or "", task=result["task"],
                       names=list(yaw), yaw=yaw, count_missing=bool(details["count_missing"]),
                       tracking=details.get("video_tracking_stats"), metrics=result["metrics"])


class _YawTable:
    """Per-unit (video) sums and counts, and per-unit sorted samples for the medians."""

    def __init__(self, stats: list, count_missing: bool):
        cols = {k: [] for k in ("n", "n_all", "hit30", "hit15", "err_sum", "aos_sum", "ll_sum", "cov50",
                                "cov90", "steady", "flips", "so3_n", "so3_hit30", "so3_hit15")}
        self.samples = {k: [] for k in ("err", "jit", "so3")}
        for st in stats:
            present = ~np.isnan(st.pred)
            scored = np.ones(len(st), bool) if count_missing else present
            err = st.err[scored]
            cols["n"].append(err.size)
            cols["n_all"].append(len(st))
            cols["hit30"].append(np.count_nonzero(err <= 30.0))
            cols["hit15"].append(np.count_nonzero(err <= 15.0))
            cols["err_sum"].append(float(np.sum(err)))
            cols["aos_sum"].append(float(np.sum(np.where(present, (1.0 + np.cos(np.deg2rad(st.err))) / 2.0, 0.0))))
            ll = st.loglik[scored]
            cols["ll_sum"].append(float(np.sum(ll)) if st.has_probs else 0.0)
            above = st.hpd_above[scored]
            cols["cov50"].append(np.count_nonzero(~np.isnan(above) & (above < 0.5)))
            cols["cov90"].append(np.count_nonzero(~np.isnan(above) & (above < 0.9)))
            steady = st.pair_steady
            cols["steady"].append(np.count_nonzero(steady))
            cols["flips"].append(np.count_nonzero(st.pair_flip[steady]))
            applies = ~np.isnan(st.so3_err) & scored
            geo = st.so3_err[applies]
            cols["so3_n"].append(geo.size)
            cols["so3_hit30"].append(np.count_nonzero(geo <= 30.0))
            cols["so3_hit15"].append(np.count_nonzero(geo <= 15.0))
            self.samples["err"].append(np.sort(err))
            self.samples["jit"].append(np.sort(st.pair_jit))
            self.samples["so3"].append(np.sort(geo))
        self.cols = {k: np.asarray(v, dtype=np.float64) for k, v in cols.items()}
        self._pooled: dict = {}

    def values(self, weights: np.ndarray, keys) -> dict:
        """``key -> (R,)`` metric values for unit weights ``(R, U)``; NaN where undefined."""
        out = {}
        for key in keys:
            if key in _YAW_RATIOS:
                num, den = (weights @ self.cols[c] for c in _YAW_RATIOS[key])
                scale = 1.0 if key in _PLAIN_RATIOS else 100.0
                with np.errstate(invalid="ignore", divide="ignore"):
                    out[key] = np.where(den > 0, scale * num / np.where(den > 0, den, 1.0), np.nan)
            elif key in _YAW_MEDIANS:
                name = _YAW_MEDIANS[key]
                if name not in self._pooled:
                    self._pooled[name] = _PooledSamples(self.samples[name])
                out[key] = weighted_median(self._pooled[name], weights)
        return out


class _TrackingTable:
    """Per-unit TrackEval statistics: HOTA's per-alpha counts and TP-weighted ratios, CLEAR and
    Identity counts."""

    _HOTA_WEIGHTED = ("AssA", "AssRe", "AssPr", "LocA")

    def __init__(self, triples: list):
        a = len(ALPHAS)
        h = {k: [] for k in ("HOTA_TP", "HOTA_FN", "HOTA_FP") + self._HOTA_WEIGHTED}
        c = {k: [] for k in ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MOTP_sum", "IDTP", "IDFN", "IDFP")}
        for hota, clear, ident in triples:
            tp = np.broadcast_to(np.asarray(hota["HOTA_TP"], dtype=np.float64), (a,))
            for k in ("HOTA_TP", "HOTA_FN", "HOTA_FP"):
                h[k].append(np.broadcast_to(np.asarray(hota[k], dtype=np.float64), (a,)))
            for k in self._HOTA_WEIGHTED:
                h[k].append(np.broadcast_to(np.asarray(hota[k], dtype=np.float64), (a,)) * tp)
            for k in ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MOTP_sum"):
                c[k].append(float(clear[k]))
            for k in ("IDTP", "IDFN", "IDFP"):
                c[k].append(float(ident[k]))
        self.h = {k: np.asarray(v, dtype=np.float64).reshape(-1, a) for k, v in h.items()}
        self.c = {k: np.asarray(v, dtype=np.float64) for k, v in c.items()}

    def values(self, weights: np.ndarray, keys) -> dict:
        h = {k: weights @ v for k, v in self.h.items()}       # (R, 19)
        c = {k: weights @ v for k, v in self.c.items()}       # (R,)
        tp, fn, fp = h["HOTA_TP"], h["HOTA_FN"], h["HOTA_FP"]
        per_alpha = {k: h[k] / np.maximum(1.0, tp) for k in ("AssA", "AssRe", "AssPr")}
        per_alpha["LocA"] = np.maximum(1e-10, h["LocA"]) / np.maximum(1e-10, tp)
        per_alpha["DetRe"] = tp / np.maximum(1.0, tp + fn)
        per_alpha["DetPr"] = tp / np.maximum(1.0, tp + fp)
        per_alpha["DetA"] = tp / np.maximum(1.0, tp + fn + fp)
        per_alpha["HOTA"] = np.sqrt(per_alpha["DetA"] * per_alpha["AssA"])
        ctp, cfn, cfp = c["CLR_TP"], c["CLR_FN"], c["CLR_FP"]
        itp, ifn, ifp = c["IDTP"], c["IDFN"], c["IDFP"]
        flat = {
            "MOTA": (ctp - cfp - c["IDSW"]) / np.maximum(1.0, ctp + cfn),
            "MOTP": c["MOTP_sum"] / np.maximum(1.0, ctp),
            "Recall": ctp / np.maximum(1.0, ctp + cfn),
            "Precision": ctp / np.maximum(1.0, ctp + cfp),
            "IDR": itp / np.maximum(1.0, itp + ifn),
            "IDP": itp / np.maximum(1.0, itp + ifp),
            "IDF1": itp / np.maximum(1.0, itp + 0.5 * ifp + 0.5 * ifn),
        }
        out = {}
        for key in keys:
            if key in per_alpha:
                out[key] = 100.0 * np.mean(per_alpha[key], axis=1)
            elif key in flat:
                out[key] = 100.0 * flat[key]
        return out


# --- weighted order statistics --------------------------------------------------------------------

class _PooledSamples:
    """Units' sorted samples pooled once, with the count table ``#(samples[u] <= pool[i])`` when it
    fits in :data:`_COUNT_TABLE_CELLS`."""

    def __init__(self, samples: list):
        self.samples = [np.asarray(s, dtype=np.float64) for s in samples]
        self.sizes = np.asarray([len(s) for s in self.samples], dtype=np.float64)
        self.pool = np.sort(np.concatenate(self.samples)) if self.samples else np.zeros(0)
        self.used = [u for u, s in enumerate(self.samples) if len(s)]
        self.table = None
        if self.used and self.pool.size * len(self.used) <= _COUNT_TABLE_CELLS:
            self.table = np.stack([np.searchsorted(self.samples[u], self.pool, side="right") for u in self.used],
                                  axis=1).astype(np.float64)

    def order_statistic(self, weights: np.ndarray, rank: np.ndarray) -> np.ndarray:
        weights = np.asarray(weights, dtype=np.float64)
        rank = np.asarray(rank, dtype=np.float64)
        r = weights.shape[0]
        out = np.full(r, np.nan)
        total = weights @ self.sizes if self.samples else np.zeros(r)
        valid = (rank >= 0) & (rank < total)
        if self.pool.size == 0 or not valid.any():
            return out
        w_used = weights[:, self.used]
        lo = np.zeros(r, np.int64)
        hi = np.full(r, self.pool.size - 1, np.int64)
        while np.any(lo < hi):
            mid = (lo + hi) // 2
            if self.table is not None:
                count = np.einsum("ru,ru->r", w_used, self.table[mid])
            else:
                x = self.pool[mid]
                count = np.zeros(r)
                for j, u in enumerate(self.used):
                    count += w_used[:, j] * np.searchsorted(self.samples[u], x, side="right")
            ok = count >= rank + 1
            hi = np.where(ok, mid, hi)
            lo = np.where(ok, lo, mid + 1)
        out[valid] = self.pool[lo[valid]]
        return out


def weighted_order_statistic(samples: list, weights: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """The ``rank``-th smallest (0-based, per row) of the multiset in which unit ``u``'s sorted
    sample ``samples[u]`` appears ``weights[r, u]`` times; NaN where ``rank`` is out of range.

    Exact: bisection over the pooled sorted values, counting ``sum_u w[r, u] * #(samples[u] <= x)``.
    """
    return _PooledSamples(samples).order_statistic(weights, rank)


def weighted_median(samples, weights: np.ndarray) -> np.ndarray:
    """``numpy.median`` of each row's weighted multiset (mean of the two middle values when the
    count is even); NaN for an empty multiset. ``samples``: a list of sorted arrays (or their
    :class:`_PooledSamples`)."""
    pooled = samples if isinstance(samples, _PooledSamples) else _PooledSamples(samples)
    weights = np.asarray(weights, dtype=np.float64)
    total = weights @ pooled.sizes if pooled.samples else np.zeros(len(weights))
    low = pooled.order_statistic(weights, np.floor((total - 1) / 2))
    high = pooled.order_statistic(weights, np.floor(total / 2))
    return np.where(total > 0, (low + high) / 2.0, np.nan)


# --- resampling ------------------------------------------------------------------------------------

def check_settings(resamples: int, level: float, seed: int = DEFAULT_SEED) -> None:
    """Raise :class:`InputError` (pointing at the flag) for settings the resampling cannot use."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2 ** 63 - 1:
        raise InputError(f"expected an integer 0..{2 ** 63 - 2}, got {seed!r}", pointer="--seed")
    if isinstance(resamples, bool) or not isinstance(resamples, (int, np.integer)) or not 1 <= resamples <= MAX_RESAMPLES:
        raise InputError(f"expected an integer 1..{MAX_RESAMPLES}, got {resamples!r}", pointer="--resamples")
    if not (isinstance(level, float) and 0.0 < level < 1.0):
        raise InputError(f"expected a level in (0, 1), got {level!r}", pointer="--level")


def resample_counts(num_videos: int, resamples: int, seed: int) -> np.ndarray:
    """``(resamples, num_videos)``: how often each video is drawn in each resample (documented draw)."""
    idx = np.random.default_rng(seed).integers(0, num_videos, size=(resamples, num_videos))
    counts = np.zeros((resamples, num_videos), np.float64)
    np.add.at(counts, (np.repeat(np.arange(resamples), num_videos), idx.reshape(-1)), 1.0)
    return counts


def swap_patterns(num_videos: int, resamples: int, seed: int) -> tuple[np.ndarray, bool]:
    """0/1 ``(P, V)`` within-video swap patterns and whether they are all ``2^V`` (exact test)."""
    if num_videos <= 30 and 2 ** num_videos <= resamples:
        return np.array(list(product((0.0, 1.0), repeat=num_videos)), dtype=np.float64).reshape(-1, num_videos), True
    rng = np.random.default_rng(seed + 1)
    return rng.integers(0, 2, size=(resamples, num_videos)).astype(np.float64), False


def _quantiles(values: np.ndarray, level: float):
    v = values[np.isfinite(values)]
    if v.size == 0:
        return None
    lo, hi = np.quantile(v, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return [float(lo), float(hi)]


def _keys(scores: VideoScores) -> dict:
    """``family -> keys`` with an interval that the result reports."""
    out = {"yaw": [k for k in YAW_INTERVAL_KEYS if k in (scores.metrics.get("yaw") or {})]}
    if scores.tracking is not None:
        out["tracking"] = [k for k in TRACKING_INTERVAL_KEYS if k in (scores.metrics.get("tracking") or {})]
    return out


def _values(scores: VideoScores, weights: np.ndarray, keys: dict, names=None) -> dict:
    names = tuple(scores.names if names is None else names)
    if names not in scores._tables:
        scores._tables[names] = (
            _YawTable([scores.yaw[n] for n in names], scores.count_missing),
            None if scores.tracking is None else _TrackingTable([scores.tracking[n] for n in names]))
    yaw_table, tracking_table = scores._tables[names]
    out = {"yaw": yaw_table.values(weights, keys["yaw"])}
    if "tracking" in keys:
        out["tracking"] = tracking_table.values(weights, keys["tracking"])
    return out


def bootstrap_intervals(scores: VideoScores, *, resamples: int = DEFAULT_RESAMPLES, seed: int = DEFAULT_SEED,
                        level: float = DEFAULT_LEVEL) -> dict:
    """``{"yaw": {key: [lo, hi] | None}, "tracking": {...}}``: percentile bootstrap over videos,
    same units as ``metrics`` (``None`` where the metric is undefined in every resample)."""
    check_settings(resamples, level, seed)
    keys = _keys(scores)
    if not scores.names:
        return {fam: {k: None for k in ks} for fam, ks in keys.items()}
    counts = resample_counts(len(scores.names), resamples, seed)
    vals = _values(scores, counts, keys)
    return {fam: {k: _quantiles(v, level) for k, v in fam_vals.items()} for fam, fam_vals in vals.items()}


def _family(key: str) -> str:
    return "yaw" if key in METRICS_BY_FAMILY["yaw"] else "tracking"


def default_compare_metrics(task: str) -> list:
    """The task's headline metrics that have an interval (counts left out)."""
    return [k for f, k in HEADLINE[task] if k in YAW_INTERVAL_KEYS or k in TRACKING_INTERVAL_KEYS]


def paired_comparison(a: VideoScores, b: VideoScores, *, metrics=None, resamples: int = DEFAULT_RESAMPLES,
                      seed: int = DEFAULT_SEED, level: float = DEFAULT_LEVEL) -> list:
    """``b - a`` for each metric on the same videos: ``[{"a", "b", "metric", "difference",
    "interval", "p_value"}]`` (paired bootstrap interval, paired permutation p-value)."""
    check_settings(resamples, level, seed)
    if a.task != b.task:
        raise InputError(f'cannot compare task "{b.task}" with task "{a.task}"', file=b.name)
    if set(a.names) != set(b.names):
        raise InputError("the two submissions were scored on different videos", file=b.name)
    metrics = list(metrics or default_compare_metrics(a.task))
    keys_a, keys_b = _keys(a), _keys(b)
    keys = {}
    for key in metrics:
        fam = _family(key)
        if key not in (keys_a.get(fam) or []) or key not in (keys_b.get(fam) or []):
            raise InputError(f'metric "{key}" has no value in both results (metrics with intervals: '
                             f'{", ".join(keys_a["yaw"] + keys_a.get("tracking", []))})', pointer="--metrics")
        keys.setdefault(fam, []).append(key)
    keys.setdefault("yaw", [])
    names = a.names
    v = len(names)
    ones = np.ones((1, v))
    obs_a, obs_b = _values(a, ones, keys, names), _values(b, ones, keys, names)
    if v:
        counts = resample_counts(v, resamples, seed)
        boot_a, boot_b = _values(a, counts, keys, names), _values(b, counts, keys, names)
        patterns, exact = swap_patterns(v, resamples, seed)
        # joint units: a's videos then b's; a' takes b's video where the pattern says 1
        wa = np.concatenate([1.0 - patterns, patterns], axis=1)
        wb = np.concatenate([patterns, 1.0 - patterns], axis=1)
        joint = _JointScores(a, b, names)
        perm_a, perm_b = joint.values(wa, keys), joint.values(wb, keys)
    out = []
    for key in metrics:
        fam = _family(key)
        d = float(obs_b[fam][key][0] - obs_a[fam][key][0])
        row = {"a": a.name, "b": b.name, "metric": key, "difference": d if np.isfinite(d) else None,
               "interval": None, "p_value": None}
        if v and np.isfinite(d):
            row["interval"] = _quantiles(boot_b[fam][key] - boot_a[fam][key], level)
            dp = perm_b[fam][key] - perm_a[fam][key]
            dp = dp[np.isfinite(dp)]
            extreme = int(np.count_nonzero(np.abs(dp) >= abs(d) - _TIE_RTOL * max(1.0, abs(d))))
            p = extreme / dp.size if exact else (1 + extreme) / (dp.size + 1)
            row["p_value"] = float(min(1.0, p))
        out.append(row)
    return out


def pool_runs(runs: list, name: str = "") -> VideoScores:
    """Several runs of one method on the same videos (its training seeds, say) as one score: per
    video, the boxes of every run pooled.

    A :func:`paired_comparison` of two pooled methods then resamples videos (the same draw for every
    run) and swaps the methods within a video for all runs at once: it compares the methods' rates
    over all their runs (with the same boxes in every run, the mean of the runs' rates) and the median
    of all runs' errors, with the video, not the run, as the unit. Yaw metrics only (tracking
    statistics are not pooled). The runs must be of one task, scored on the same videos."""
    if not runs:
        raise InputError("pool_runs needs at least one run")
    first = runs[0]
    for r in runs[1:]:
        if r.task != first.task or list(r.names) != list(first.names) or r.count_missing != first.count_missing:
            raise InputError("the runs to pool were not scored on the same task and videos", file=r.name or None)
    yaw_keys = [k for k in (first.metrics.get("yaw") or {}) if all(k in (r.metrics.get("yaw") or {}) for r in runs)]
    return VideoScores(name=name or first.name, task=first.task, names=list(first.names),
                       yaw={n: combine([r.yaw[n] for r in runs]) for n in first.names},
                       count_missing=first.count_missing, tracking=None,
                       metrics={"yaw": {k: first.metrics["yaw"][k] for k in yaw_keys}})


class _JointScores:
    """Both submissions' videos as ``2V`` units (a's first), for the within-video swap test."""

    def __init__(self, a: VideoScores, b: VideoScores, names):
        self.yaw = _YawTable([a.yaw[n] for n in names] + [b.yaw[n] for n in names], a.count_missing)
        self.tracking = None
        if a.tracking is not None and b.tracking is not None:
            self.tracking = _TrackingTable([a.tracking[n] for n in names] + [b.tracking[n] for n in names])

    def values(self, weights, keys) -> dict:
        out = {"yaw": self.yaw.values(weights, keys["yaw"])}
        if "tracking" in keys:
            out["tracking"] = self.tracking.values(weights, keys["tracking"])
        return out


# --- entry points ----------------------------------------------------------------------------------

def settings(resamples: int, seed: int, level: float) -> dict:
    """What the results record about how their intervals were made."""
    return {"method": "percentile bootstrap over videos", "resamples": int(resamples), "seed": int(seed),
            "level": float(level)}


def evaluate_with_intervals(submission, *, resamples: int = DEFAULT_RESAMPLES, seed: int = DEFAULT_SEED,
                            level: float = DEFAULT_LEVEL, details: dict | None = None,
                            **evaluate_kwargs) -> dict:
    """:func:`boatbench.scoring.scorer.evaluate` plus ``"intervals"`` (and ``"interval_settings"``).

    ``details``: a dict to fill with the per-box statistics, as ``evaluate``'s (for plots)."""
    from boatbench.scoring.scorer import evaluate

    check_settings(resamples, level, seed)
    details = {} if details is None else details
    result = evaluate(submission, details=details, **evaluate_kwargs)
    result["intervals"] = bootstrap_intervals(video_scores(result, details), resamples=resamples, seed=seed,
                                              level=level)
    result["interval_settings"] = settings(resamples, seed, level)
    return result


def compare_submissions(submissions: list, *, names=None, metrics=None, all_pairs: bool = False,
                        resamples: int = DEFAULT_RESAMPLES, seed: int = DEFAULT_SEED, level: float = DEFAULT_LEVEL,
                        **evaluate_kwargs) -> dict:
    """``{"comparisons": [...], "settings": {...}}``: each later submission against the first
    (``all_pairs``: every pair ``i < j`` as ``b = j`` minus ``a = i``), on the same ground truth."""
    from boatbench.scoring.scorer import evaluate

    check_settings(resamples, level, seed)
    if len(submissions) < 2:
        raise InputError("compare needs at least two submissions")
    scored = []
    for i, sub in enumerate(submissions):
        details: dict = {}
        try:
            result = evaluate(sub, details=details, breakdowns=False, **evaluate_kwargs)
        except InputError as exc:
            for p in exc.problems:
                if p.file is None:
                    p.file = str(sub) if not isinstance(sub, (bytes, bytearray)) else None
            raise
        label = names[i] if names else None
        scored.append((result, video_scores(result, details, name=label or "")))
    first = scored[0][0]
    for (result, vs), sub in zip(scored[1:], submissions[1:]):
        if result["gt_sha256"] != first["gt_sha256"] or result["task"] != first["task"]:
            where = str(sub) if not isinstance(sub, (bytes, bytearray)) else None
            raise InputError(f'is {result["task"]} on {result["dataset"]} {result["split"]}, the first submission '
                             f'{first["task"]} on {first["dataset"]} {first["split"]}: compare needs the same '
                             f'task and ground truth', file=where)
    _unique_names([vs for _, vs in scored], submissions)
    pairs = ([(i, j) for i in range(len(scored)) for j in range(i + 1, len(scored))] if all_pairs
             else [(0, j) for j in range(1, len(scored))])
    comparisons = []
    for i, j in pairs:
        comparisons += paired_comparison(scored[i][1], scored[j][1], metrics=metrics, resamples=resamples,
                                         seed=seed, level=level)
    return {"comparisons": comparisons, "dataset": first["dataset"], "split": first["split"], "task": first["task"],
            "settings": {**settings(resamples, seed, level),
                         "test": "paired permutation (within-video swap), two-sided"}}


def _unique_names(scores: list, submissions: list) -> None:
    """Method names label the comparisons; where they are missing or repeat, the file names do."""
    names = [s.name for s in scores]
    if all(names) and len(set(names)) == len(names):
        return
    for s, sub in zip(scores, submissions):
        s.name = str(sub) if not isinstance(sub, (bytes, bytearray)) else (s.name or "submission")
    seen: dict = {}
    for s in scores:
        seen[s.name] = seen.get(s.name, 0) + 1
        if seen[s.name] > 1:
            s.name = f"{s.name}#{seen[s.name]}"


# --- a compact, JSON-serialisable form (stored by the leaderboard) ---------------------------------

#: Version of the :func:`to_json` layout.
COMPACT_FORMAT = 1
_BOX_FLOATS = ("err", "loglik", "hpd_above", "so3_err", "pair_jit")
_HOTA_KEEP = ("HOTA_TP", "HOTA_FN", "HOTA_FP", "AssA", "AssRe", "AssPr", "LocA")
_CLEAR_KEEP = ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MOTP_sum")
_IDENTITY_KEEP = ("IDTP", "IDFN", "IDFP")


@dataclass
class BoxValues:
    """What a resample needs of one video's boxes (no yaw of ground truth or prediction).

    ``pred`` is a presence mask in :class:`~boatbench.scoring.yaw_metrics.YawStats`' convention
    (NaN: no prediction, 0.0: predicted); the rest are YawStats' arrays of the same name (degrees)."""

    pred: np.ndarray
    err: np.ndarray
    loglik: np.ndarray
    hpd_above: np.ndarray
    so3_err: np.ndarray
    pair_steady: np.ndarray
    pair_flip: np.ndarray
    pair_jit: np.ndarray
    has_probs: bool

    def __len__(self) -> int:
        return int(self.pred.shape[0])


def _pack(values: np.ndarray, dtype: str) -> str:
    import base64

    return base64.b64encode(np.ascontiguousarray(values, dtype=dtype).tobytes()).decode("ascii")


def _unpack(text: str, dtype: str) -> np.ndarray:
    import base64

    return np.frombuffer(base64.b64decode(text.encode("ascii"), validate=True), dtype=dtype).copy()


def to_json(scores: VideoScores) -> dict:
    """``scores`` as plain JSON data: per video the per-box values of the pooled yaw metrics (errors,
    log-likelihoods, HPD levels, SO(3) errors, pair values; float64 little-endian, base64) and, for
    tracking, the per-sequence TrackEval counts and ratios. Neither yaw of the ground truth nor of
    the prediction is kept. :func:`from_json` restores an object whose intervals and comparisons
    equal the original's exactly."""
    videos = []
    for name in scores.names:
        st = scores.yaw[name]
        row = {"name": name, "has_probs": bool(st.has_probs),
               "present": _pack(~np.isnan(np.asarray(st.pred, dtype=np.float64)), "u1"),
               "pair_steady": _pack(np.asarray(st.pair_steady, bool), "u1"),
               "pair_flip": _pack(np.asarray(st.pair_flip, bool), "u1")}
        for key in _BOX_FLOATS:
            row[key] = _pack(np.asarray(getattr(st, key), dtype=np.float64), "<f8")
        if scores.tracking is not None:
            hota, clear, ident = scores.tracking[name]
            row["tracking"] = [
                {k: np.broadcast_to(np.asarray(hota[k], dtype=np.float64), (len(ALPHAS),)).tolist() for k in _HOTA_KEEP},
                {k: float(clear[k]) for k in _CLEAR_KEEP},
                {k: float(ident[k]) for k in _IDENTITY_KEEP}]
        videos.append(row)
    metrics = {fam: {k: v for k, v in (scores.metrics.get(fam) or {}).items()
                     if k in YAW_INTERVAL_KEYS or k in TRACKING_INTERVAL_KEYS}
               for fam in ("yaw", "tracking") if fam in scores.metrics}
    return {"format": COMPACT_FORMAT, "name": scores.name, "task": scores.task,
            "count_missing": bool(scores.count_missing), "tracking": scores.tracking is not None,
            "metrics": metrics, "videos": videos}


def from_json(doc: dict) -> VideoScores:
    """The :class:`VideoScores` of :func:`to_json`'s ``doc`` (yaw entries are :class:`BoxValues`).
    Raises ValueError for a document of another layout."""
    if not isinstance(doc, dict) or doc.get("format") != COMPACT_FORMAT:
        raise ValueError(f"not a per-video scores document of format {COMPACT_FORMAT}")
    yaw, tracking = {}, ({} if doc["tracking"] else None)
    for row in doc["videos"]:
        present = _unpack(row["present"], "u1").astype(bool)
        floats = {k: _unpack(row[k], "<f8") for k in _BOX_FLOATS}
        yaw[row["name"]] = BoxValues(pred=np.where(present, 0.0, np.nan), pair_steady=_unpack(row["pair_steady"], "u1")
                                     .astype(bool), pair_flip=_unpack(row["pair_flip"], "u1").astype(bool),
                                     has_probs=bool(row["has_probs"]), **floats)
        if tracking is not None:
            hota, clear, ident = row["tracking"]
            tracking[row["name"]] = ({k: np.asarray(v, dtype=np.float64) for k, v in hota.items()}, clear, ident)
    return VideoScores(name=doc["name"], task=doc["task"], names=[r["name"] for r in doc["videos"]], yaw=yaw,
                       count_missing=bool(doc["count_missing"]), tracking=tracking, metrics=doc["metrics"])
