"""Uncertainty over videos: bootstrap intervals of a score and paired comparisons of two scores.

The unit of resampling is the video (sequence): boxes of one video are not independent, videos
are. A resample draws ``V`` of the split's ``V`` videos with replacement and recomputes every
metric from the *pooled per-video sufficient statistics* (sums and counts; never an average of
per-video ratios), weighting each video by how often it was drawn:

* every metric's statistics are declared in :mod:`boatbench.scoring.registry` and combined by
  :class:`boatbench.scoring.statistics.StatisticsTable`: sums and counts weighted by the draw
  counts, medians (``median_error``, ``jitter``, ``so3_median_error``, ``heading_median_error``)
  the exact median of the resampled pooled errors (every box of a video drawn ``k`` times counted
  ``k`` times), tracking TrackEval's ``combine_sequences`` (HOTA's ``HOTA_TP/FN/FP`` summed per
  alpha, ``AssA/AssRe/AssPr/LocA`` weighted by ``HOTA_TP``; CLEAR and Identity counts summed);
* then the registry's own ``finalize`` of each metric, the function that computes the reported
  value, so an interval can never use another formula than its metric.

Intervals are percentile intervals (``numpy.quantile``, linear) of the replicates at
``(1 - level) / 2`` and ``(1 + level) / 2``. Resample ``r`` draws the videos
``numpy.random.default_rng(seed).integers(0, V, size=(resamples, V))[r]`` (indices into the
videos in ground-truth order), so a result is reproducible from ``(resamples, seed)``.

Paired comparisons (``b - a`` on the same videos): the interval is the paired bootstrap (the same
resampled videos for both); the p-value is a two-sided paired permutation test that swaps the
two methods' statistics within each video (all ``2^V`` swap patterns when ``2^V <= resamples``,
an exact test; else ``resamples`` random patterns from ``default_rng(seed + 1)`` and
``p = (1 + #{|d*| >= |d|}) / (resamples + 1)``). Every metric has an interval and a paired
comparison; a count's (``n``, ``IDSW``, ``FP``, ...) is that of a split with as many videos.

The public functions return plain data; :func:`evaluate_with_intervals` and
:func:`compare_submissions` are the entry points (the CLI and the leaderboard call them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import product

import numpy as np

from boatbench.errors import InputError
from boatbench.scoring.registry import HEADLINE, METRICS_BY_FAMILY, N_ALPHAS, TrackEvalDicts, available_statistics
from boatbench.scoring.registry import combine as combine_statistics
from boatbench.scoring.statistics import StatisticsTable
from boatbench.scoring.yaw_metrics import combine, scored_boxes

DEFAULT_RESAMPLES = 10_000
DEFAULT_SEED = 0
DEFAULT_LEVEL = 0.95
#: Largest ``resamples`` accepted (memory: about 16 bytes x resamples x videos).
MAX_RESAMPLES = 100_000
#: ``|d*| >= |d|`` in the permutation test is taken with this relative slack (summation order).
_TIE_RTOL = 1e-9

#: Metrics with an interval and a paired comparison: every registry entry.
YAW_INTERVAL_KEYS = tuple(METRICS_BY_FAMILY["yaw"])
TRACKING_INTERVAL_KEYS = tuple(METRICS_BY_FAMILY["tracking"])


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


def unit_statistics(scores: VideoScores, names) -> dict:
    """``family -> [statistics of each video in names]``."""
    out = {"yaw": [available_statistics("yaw", scored_boxes(scores.yaw[n], count_missing=scores.count_missing))
                   for n in names]}
    if scores.tracking is not None:
        out["tracking"] = [available_statistics("tracking", TrackEvalDicts(*scores.tracking[n])) for n in names]
    return out


def _tables(scores: VideoScores, names=None) -> dict:
    names = tuple(scores.names if names is None else names)
    if names not in scores._tables:
        scores._tables[names] = {fam: StatisticsTable(fam, units) for fam, units in unit_statistics(scores, names).items()}
    return scores._tables[names]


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
    """``family -> keys`` with an interval that the result reports (and the statistics hold)."""
    tables = _tables(scores)
    out = {}
    for fam, table in tables.items():
        reported = scores.metrics.get(fam) or {}
        out[fam] = [k for k in METRICS_BY_FAMILY[fam] if k in reported and table.has(METRICS_BY_FAMILY[fam][k])]
    return out


def _values(scores: VideoScores, weights: np.ndarray, keys: dict, names=None) -> dict:
    tables = _tables(scores, names)
    return {fam: tables[fam].values(weights, ks) for fam, ks in keys.items()}


def resampled_metrics(scores: VideoScores, counts: np.ndarray) -> dict:
    """``family -> key -> (R,)``: every metric with an interval, for the video weights ``counts``
    ``(R, V)`` (videos in ``scores.names`` order; NaN where undefined). A 0/1 row gives the metrics
    of that subset of videos (a challenge's public or private part)."""
    return _values(scores, np.asarray(counts, dtype=np.float64), _keys(scores))


def part_metrics(scores: VideoScores, names) -> dict:
    """``family -> key -> value`` of the videos ``names`` alone (a public or private part of a
    challenge), from the per-video statistics: combined in ``names`` order and finalized by the
    registry (its ``empty`` where undefined, counts as ``int``); the metrics the result reports."""
    names = list(names)
    unknown = [n for n in names if n not in scores.yaw]
    if unknown:
        raise InputError(f"no video named {unknown[0]!r} in the scores")
    out = {}
    for fam, units in unit_statistics(scores, names).items():
        combined = combine_statistics(fam, units)
        entries = METRICS_BY_FAMILY[fam]
        out[fam] = {k: entries[k].value(combined) for k in entries
                    if k in (scores.metrics.get(fam) or {}) and all(n in combined for n in entries[k].needs)}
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
    """The task's headline metrics that are rates (counts left out)."""
    return [k for f, k in HEADLINE[task] if METRICS_BY_FAMILY[f][k].unit != "count"]


def paired_comparison(a: VideoScores, b: VideoScores, *, metrics=None, resamples: int = DEFAULT_RESAMPLES,
                      seed: int = DEFAULT_SEED, level: float = DEFAULT_LEVEL) -> list:
    """``b - a`` for each metric on the same videos: ``[{"a", "b", "metric", "difference",
    "interval", "p_value", "p_floor", "p_permutation"}]``: the paired bootstrap interval, the p-value
    that inverts it (:func:`bootstrap_p_value`, never below ``p_floor = 1 / (resamples + 1)``, the
    resolution of the resamples) and the paired permutation test's p-value."""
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
               "interval": None, "p_value": None, "p_floor": None, "p_permutation": None}
        if v and np.isfinite(d):
            replicates = boot_b[fam][key] - boot_a[fam][key]
            row["interval"] = _quantiles(replicates, level)
            finite = int(np.count_nonzero(np.isfinite(replicates)))
            if finite:
                row["p_floor"] = 1.0 / (finite + 1)
                row["p_value"] = max(row["p_floor"], bootstrap_p_value(replicates))
            dp = perm_b[fam][key] - perm_a[fam][key]
            dp = dp[np.isfinite(dp)]
            extreme = int(np.count_nonzero(np.abs(dp) >= abs(d) - _TIE_RTOL * max(1.0, abs(d))))
            p = extreme / dp.size if exact else (1 + extreme) / (dp.size + 1)
            row["p_permutation"] = float(min(1.0, p))
        out.append(row)
    return out


def bootstrap_p_value(replicates: np.ndarray) -> float:
    """The two-sided p-value that inverts the percentile interval of ``replicates`` (the paired
    bootstrap differences): the smallest ``alpha`` at which the ``1 - alpha`` interval
    ``numpy.quantile(replicates, [alpha / 2, 1 - alpha / 2])`` (linear) excludes 0. So, by
    construction, the interval at level ``1 - alpha`` excludes 0 exactly when ``p < alpha``.
    NaN replicates are left out; 1.0 for none."""
    x = np.sort(np.asarray(replicates, dtype=np.float64)[np.isfinite(replicates)])
    n = x.size
    if n == 0:
        return 1.0

    def position(i, j):            # the quantile level where the line from x[i] to x[j] reaches 0
        return (i + (0.0 - x[i]) / (x[j] - x[i])) / (n - 1) if n > 1 else float(x[i] <= 0)

    # lower side: sup{tau: q(tau) <= 0}; the interval's lower end is > 0 iff alpha / 2 > it
    last_le = int(np.searchsorted(x, 0.0, side="right")) - 1
    if last_le < 0:
        below = 0.0
    elif last_le == n - 1:
        below = 1.0
    else:
        below = position(last_le, last_le + 1) if x[last_le + 1] > x[last_le] else last_le / (n - 1)
    # upper side: inf{tau: q(tau) >= 0}; the upper end is < 0 iff 1 - alpha / 2 < it
    first_ge = int(np.searchsorted(x, 0.0, side="left"))
    if first_ge >= n:
        above = 1.0
    elif first_ge == 0:
        above = 0.0
    else:
        above = position(first_ge - 1, first_ge) if x[first_ge] > x[first_ge - 1] else first_ge / (n - 1)
    return float(min(1.0, 2.0 * min(below, 1.0 - above)))


#: Multiplicity corrections of :func:`adjust_p_values` (``compare --correction``).
CORRECTIONS = ("holm", "bh", "none")


def adjust_p_values(p_values, method: str) -> list:
    """Adjusted p-values of one family of tests, in the input order (``None`` stays ``None`` and
    does not count): ``holm`` (Holm's step-down, controls the family-wise error rate), ``bh``
    (Benjamini-Hochberg step-up, controls the false discovery rate) or ``none``."""
    if method not in CORRECTIONS:
        raise InputError(f'unknown correction "{method}" (expected one of {", ".join(CORRECTIONS)})',
                         pointer="--correction")
    index = [i for i, p in enumerate(p_values) if p is not None]
    out = list(p_values)
    if method == "none" or not index:
        return out
    p = np.array([p_values[i] for i in index], dtype=np.float64)
    m = p.size
    order = np.argsort(p, kind="stable")
    ranked = p[order]
    if method == "holm":
        adjusted = np.maximum.accumulate(np.minimum(1.0, (m - np.arange(m)) * ranked))
    else:
        adjusted = np.minimum.accumulate(np.minimum(1.0, m / np.arange(1, m + 1) * ranked)[::-1])[::-1]
    back = np.empty(m)
    back[order] = adjusted
    for i, v in zip(index, back):
        out[i] = float(v)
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
        units_a, units_b = unit_statistics(a, names), unit_statistics(b, names)
        self.tables = {fam: StatisticsTable(fam, units_a[fam] + units_b[fam]) for fam in units_a if fam in units_b}

    def values(self, weights, keys) -> dict:
        return {fam: self.tables[fam].values(weights, ks) for fam, ks in keys.items()}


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
                        correction: str | None = None, **evaluate_kwargs) -> dict:
    """``{"correction", "comparisons": [...], "settings": {...}}``: each later submission against the
    first (``all_pairs``: every pair ``i < j`` as ``b = j`` minus ``a = i``), on the same ground
    truth. Every comparison of the call is one family: ``p_adjusted`` by ``correction`` (``holm``,
    ``bh``, ``none``; default: ``holm`` when there is more than one comparison, else ``none``)."""
    if correction is not None and correction not in CORRECTIONS:
        adjust_p_values([], correction)            # the one error message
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
    if correction is None:
        correction = "holm" if len(comparisons) > 1 else "none"
    for row, p in zip(comparisons, adjust_p_values([c["p_value"] for c in comparisons], correction)):
        row["p_adjusted"] = p
    return {"correction": correction, "comparisons": comparisons, "dataset": first["dataset"], "split": first["split"],
            "task": first["task"],
            "settings": {**settings(resamples, seed, level),
                         "test": "paired bootstrap, two-sided: p inverts the percentile interval "
                                 "(p_permutation: paired permutation, within-video swap)"}}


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
#: Per-box values written since a later version; a document without them reads as NaN (none).
_LATER_BOX_FLOATS = ("heading_err",)
#: Per-box integers written since a later version (a document without them: no temporal diagnostics).
_LATER_BOX_INTS = ("track", "step")
_HOTA_KEEP = ("HOTA_TP", "HOTA_FN", "HOTA_FP", "AssA", "AssRe", "AssPr", "LocA")
#: (``MT``, ``PT``, ``ML``, ``Frag``: since a later version; documents without them give those
#: counts no interval.)
_CLEAR_KEEP = ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MOTP_sum", "MT", "PT", "ML", "Frag")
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
    heading_err: np.ndarray | None = None
    track: np.ndarray | None = None      # ground-truth track id per box (None: not stored)
    step: np.ndarray | None = None       # position among its track's labelled boxes (-1: not stored)

    def __post_init__(self):
        if self.heading_err is None:
            self.heading_err = np.full(len(self), np.nan)
        if self.track is None or self.step is None:
            self.track, self.step = np.full(len(self), -1, np.int64), np.full(len(self), -1, np.int64)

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
        for key in _BOX_FLOATS + _LATER_BOX_FLOATS:
            row[key] = _pack(np.asarray(getattr(st, key), dtype=np.float64), "<f8")
        for key in _LATER_BOX_INTS:
            row[key] = _pack(np.asarray(getattr(st, key), dtype=np.int64), "<i8")
        if scores.tracking is not None:
            hota, clear, ident = scores.tracking[name]
            row["tracking"] = [
                {k: np.broadcast_to(np.asarray(hota[k], dtype=np.float64), (N_ALPHAS,)).tolist() for k in _HOTA_KEEP},
                {k: float(clear[k]) for k in _CLEAR_KEEP if k in clear},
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
        floats.update({k: _unpack(row[k], "<f8") for k in _LATER_BOX_FLOATS if k in row})
        floats.update({k: _unpack(row[k], "<i8") for k in _LATER_BOX_INTS if k in row})
        yaw[row["name"]] = BoxValues(pred=np.where(present, 0.0, np.nan), pair_steady=_unpack(row["pair_steady"], "u1")
                                     .astype(bool), pair_flip=_unpack(row["pair_flip"], "u1").astype(bool),
                                     has_probs=bool(row["has_probs"]), **floats)
        if tracking is not None:
            hota, clear, ident = row["tracking"]
            tracking[row["name"]] = ({k: np.asarray(v, dtype=np.float64) for k, v in hota.items()}, clear, ident)
    return VideoScores(name=doc["name"], task=doc["task"], names=[r["name"] for r in doc["videos"]], yaw=yaw,
                       count_missing=bool(doc["count_missing"]), tracking=tracking, metrics=doc["metrics"])
