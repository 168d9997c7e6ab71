"""Yaw metrics as pure functions over arrays, and their per-video sufficient statistics.

Angles are degrees; errors are ``yaw_error_deg`` in [0, 180]. Ratios are percentages (0-100).
Every metric follows *per video -> :class:`YawStats` -> :func:`combine` -> :func:`finalize`*;
one finalize serves a video and the whole set, and it works on pooled per-box arrays, so a
median over the set is the median of all boxes, never a mean of per-video medians.

Conventions fixed here (see docs/metrics.md):

* A missing prediction (task ``yaw``) has error 180 deg; its log-likelihood is the floor and it
  is never covered by a credible set. For task ``tracking`` unmatched boxes are not scored
  (``count_missing=False``) but still count in ``n_missing`` and in the ``yaw_aos`` denominator.
* ``loglik`` = mean of ``log(max(p_bin, PROB_FLOOR) * B / 2pi)`` (nats per radian, uniform = -log 2pi).
* ``coverage{50,90}``: the true bin is in the level-L highest-density set iff the probability mass
  of the bins *strictly* more probable than the true bin is < L (ties count in favour).
* Temporal pairs: consecutive labelled annotations of one ground-truth track (same video and
  track id, next frame_index in order, gaps allowed); pairs with a missing prediction are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from boatbench.angles import yaw_error_deg, yaw_to_bin
from boatbench.records import stable_order
from boatbench.scoring.registry import FLIP_TURN_DEG, STEADY_TURN_DEG, ScoredBoxes, finalize_yaw, temporal_counts

#: Probability floor for ``loglik`` (per bin): log(1e-9 * 72 / 2pi) = -18.28 for 72 bins.
PROB_FLOOR = 1e-9
#: Error (deg) of a missing prediction.
MISSING_ERROR = 180.0
#: Rows per chunk when reducing (N, B) probability arrays.
_CHUNK = 65536


# --- pure metric functions ------------------------------------------------------------------------

def yaw_errors(pred_deg, gt_deg) -> np.ndarray:
    """Per-box error in degrees, [0, 180]; a NaN prediction (missing) gives 180."""
    err = np.asarray(yaw_error_deg(pred_deg, gt_deg), dtype=np.float64).reshape(-1)
    return np.where(np.isnan(err), MISSING_ERROR, err)


def true_bin_stats(yaw_probs, gt_deg) -> tuple[np.ndarray, np.ndarray]:
    """For distributions ``(N, B)`` and true yaws ``(N,)``: the true bin's probability and the mass
    of the bins strictly more probable than it (for highest-density coverage)."""
    probs = np.asarray(yaw_probs, dtype=np.float64)
    n, b = probs.shape
    gt_bin = yaw_to_bin(np.asarray(gt_deg, dtype=np.float64), b) if n else np.zeros(0, np.int64)
    p_true = np.empty(n)
    above = np.empty(n)
    for lo in range(0, n, _CHUNK):
        p = probs[lo:lo + _CHUNK]
        pt = p[np.arange(p.shape[0]), gt_bin[lo:lo + _CHUNK]]
        p_true[lo:lo + _CHUNK] = pt
        above[lo:lo + _CHUNK] = np.where(p > pt[:, None], p, 0.0).sum(axis=1)
    return p_true, above


def loglik_values(p_true, yaw_bins: int) -> np.ndarray:
    """Per-box log density of the truth (nats per radian), with the :data:`PROB_FLOOR`; NaN stays NaN."""
    p = np.asarray(p_true, dtype=np.float64)
    return np.log(np.maximum(p, PROB_FLOOR) * yaw_bins / (2.0 * np.pi))


def consecutive_pairs(group, track_id, frame) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of consecutive boxes of one track: same ``group`` (video) and ``track_id``,
    ``j`` the next ``frame`` after ``i``. Inputs are the labelled boxes only."""
    group = np.asarray(group, dtype=np.int64)
    track_id = np.asarray(track_id, dtype=np.int64)
    frame = np.asarray(frame, dtype=np.int64)
    if group.size < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order = stable_order(group, track_id, frame)
    same = (group[order][1:] == group[order][:-1]) & (track_id[order][1:] == track_id[order][:-1])
    return order[:-1][same], order[1:][same]


# --- sufficient statistics --------------------------------------------------------------------------

@dataclass
class YawStats:
    """Per-box arrays over the labelled ground-truth boxes of one or more videos (all shape (N,)).

    ``pred`` is NaN where the box has no (matched) prediction. ``loglik``/``hpd_above`` are NaN where
    the prediction carries no distribution; ``so3_err`` NaN where full-rotation scoring does not apply.
    ``pair_i``/``pair_j`` index consecutive labelled boxes of one track (see :func:`consecutive_pairs`).
    Breakdown labels: ``size`` (0 small, 1 medium, 2 large), ``distance`` (m, NaN unknown),
    ``moving`` (1 moving, 0 stationary, -1 unknown), ``video`` (index into ``video_names``).
    """

    gt: np.ndarray
    pred: np.ndarray
    loglik: np.ndarray
    hpd_above: np.ndarray
    so3_err: np.ndarray
    size: np.ndarray
    distance: np.ndarray
    moving: np.ndarray
    video: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray
    video_names: list = field(default_factory=list)
    has_probs: bool = False
    frame: np.ndarray | None = None      # frame_index per box (for plots over time)
    track: np.ndarray | None = None      # ground-truth track id per box
    err: np.ndarray | None = None        # yaw error per box (180 where missing); computed when None
    pair_steady: np.ndarray | None = None   # per pair: truth turns < 30 deg
    pair_flip: np.ndarray | None = None     # per pair: prediction turns > 90 deg
    pair_jit: np.ndarray | None = None      # per pair: err(pred_j - pred_i, gt_j - gt_i)
    heading_err: np.ndarray | None = None   # absolute-heading error per box (deg), NaN where not labelled
    step: np.ndarray | None = None          # position among its track's labelled boxes (0, 1, ...; -1 unknown)
    pitch: np.ndarray | None = None         # camera pitch of the box's frame (deg down from the horizon; NaN unknown)
    altitude: np.ndarray | None = None      # camera height above the water of the box's frame (m; NaN unknown)
    symmetric: np.ndarray | None = None     # the boat's hull is near-symmetric: 1 yes, 0 no, -1 unknown
    track_length: np.ndarray | None = None  # labelled boxes of the box's track (-1 unknown)

    def __post_init__(self):
        for k in ("frame", "track", "step", "symmetric", "track_length"):
            if getattr(self, k) is None:
                setattr(self, k, np.full(self.gt.shape[0], -1, np.int8 if k == "symmetric" else np.int64))
        for k in ("pitch", "altitude"):
            if getattr(self, k) is None:
                setattr(self, k, np.full(self.gt.shape[0], np.nan))
        if self.heading_err is None:
            self.heading_err = np.full(self.gt.shape[0], np.nan)
        if self.err is None:
            self.err = yaw_errors(self.pred, self.gt)
        if self.pair_steady is None:
            self._pair_values()

    def _pair_values(self) -> None:
        """Keep the pairs whose two boxes have a prediction, with their per-pair values."""
        i, j = self.pair_i, self.pair_j
        if i.size:
            both = ~np.isnan(self.pred[i]) & ~np.isnan(self.pred[j])
            i, j = i[both], j[both]
        self.pair_i, self.pair_j = i.astype(np.int64), j.astype(np.int64)
        gi, gj, pi_, pj = self.gt[i], self.gt[j], self.pred[i], self.pred[j]
        self.pair_steady = np.asarray(yaw_error_deg(gi, gj)).reshape(-1) < STEADY_TURN_DEG
        self.pair_flip = np.asarray(yaw_error_deg(pi_, pj)).reshape(-1) > FLIP_TURN_DEG
        self.pair_jit = np.asarray(yaw_error_deg(pj - pi_, gj - gi), dtype=np.float64).reshape(-1)

    @classmethod
    def empty(cls) -> "YawStats":
        z = np.zeros(0)
        zi = np.zeros(0, np.int64)
        return cls(z, z, z, z, z, zi.astype(np.int8), z, zi.astype(np.int8), zi, zi, zi, frame=zi, track=zi)

    def __len__(self) -> int:
        return int(self.gt.shape[0])

    @property
    def has_so3(self) -> bool:
        return any_known(self.so3_err)

    @property
    def has_heading(self) -> bool:
        return any_known(self.heading_err)

    def subset(self, mask) -> "YawStats":
        """The boxes under ``mask``; pairs whose both boxes are kept."""
        mask = np.asarray(mask, dtype=bool)
        new_index = np.cumsum(mask) - 1
        keep = mask[self.pair_i] & mask[self.pair_j] if self.pair_i.size else np.zeros(0, bool)
        kw = {k: getattr(self, k)[mask] for k in _BOX_FIELDS + ("video",)}
        pw = {k: getattr(self, k)[keep] for k in _PAIR_FIELDS}
        return YawStats(**kw, **pw, pair_i=new_index[self.pair_i[keep]], pair_j=new_index[self.pair_j[keep]],
                        video_names=self.video_names, has_probs=self.has_probs)


_BOX_FIELDS = ("gt", "pred", "loglik", "hpd_above", "so3_err", "size", "distance", "moving", "frame", "track", "err",
               "heading_err", "step", "pitch", "altitude", "symmetric", "track_length")
_PAIR_FIELDS = ("pair_steady", "pair_flip", "pair_jit")


def temporal_order(stats):
    """The boxes of ``stats`` sorted by (video, track, step), computed once per statistics object
    (a breakdown subset takes its parent's order, cut to its boxes); None where not known."""
    order = getattr(stats, "_order", None)
    if order is None and isinstance(stats, YawStats) and len(stats):
        order = np.lexsort((stats.step, stats.track, stats.video))
        stats._order = order
    return order


def any_known(values) -> bool:
    """Whether a per-box column (NaN = unknown; None = not kept) has a known value."""
    return values is not None and not np.isnan(values).all()


def _col(p: YawStats, k: str) -> np.ndarray:
    v = getattr(p, k)
    return np.full(len(p), -1, np.int64) if v is None else v


def combine(parts: list[YawStats]) -> YawStats:
    """Pool the statistics of several videos (concatenate boxes, offset pair indices and video ids)."""
    parts = [p for p in parts if p is not None]
    if not parts:
        return YawStats.empty()
    names: list = []
    offsets, voffsets = [], []
    n = 0
    for p in parts:
        offsets.append(n)
        voffsets.append(len(names))
        n += len(p)
        names.extend(p.video_names)
    kw = {k: np.concatenate([_col(p, k) for p in parts]) for k in _BOX_FIELDS + _PAIR_FIELDS}
    return YawStats(
        **kw,
        video=np.concatenate([p.video + vo for p, vo in zip(parts, voffsets)]),
        pair_i=np.concatenate([p.pair_i + o for p, o in zip(parts, offsets)]).astype(np.int64),
        pair_j=np.concatenate([p.pair_j + o for p, o in zip(parts, offsets)]).astype(np.int64),
        video_names=names, has_probs=any(p.has_probs for p in parts))


def scored_boxes(stats, *, count_missing: bool = True) -> ScoredBoxes:
    """What the registry's yaw statistics read of ``stats`` (a :class:`YawStats`, a subset view or
    a stored per-video record): the scored boxes' values.

    ``count_missing=True`` (task yaw): missing predictions are scored as 180 deg.
    ``count_missing=False`` (task tracking): only boxes with a matched prediction are scored.
    """
    present = ~np.isnan(stats.pred)
    n_all = len(stats)
    err_all = stats.err
    so3 = heading = None
    if any_known(getattr(stats, "so3_err", None)):
        so3 = stats.so3_err[~np.isnan(stats.so3_err) & (True if count_missing else present)]
    if any_known(getattr(stats, "heading_err", None)):
        heading = stats.heading_err[~np.isnan(stats.heading_err) & (True if count_missing else present)]
    # (1 + cos err) / 2 where predicted, else 0: the same operations in place (no temporaries)
    similarity = np.deg2rad(err_all)
    np.cos(similarity, out=similarity)
    similarity += 1.0
    similarity /= 2.0
    similarity[~present] = 0.0
    temporal = None
    step = getattr(stats, "step", None)
    if step is not None and not np.any(step < 0):          # tracks known (a stored record may lack them)
        video = getattr(stats, "video", None)
        temporal = temporal_counts(err_all, np.ones(n_all, bool) if count_missing else present,
                                   np.zeros(n_all, np.int64) if video is None else video, stats.track, step,
                                   order=temporal_order(stats))
    return ScoredBoxes(
        err=err_all if count_missing else err_all[present], n_labelled=n_all,
        n_missing=int(n_all - np.count_nonzero(present)), similarity=similarity,
        # the floor already stands in loglik where a distribution is missing
        loglik=(stats.loglik if count_missing else stats.loglik[present]) if stats.has_probs else None,
        hpd_above=(stats.hpd_above if count_missing else stats.hpd_above[present]) if stats.has_probs else None,
        pair_steady=stats.pair_steady, pair_flip=stats.pair_flip, pair_jit=stats.pair_jit, so3_err=so3,
        heading_err=heading, temporal=temporal)


def finalize(stats: YawStats, *, count_missing: bool = True) -> dict:
    """Metric values (docs/metrics.md, ``metrics.yaw``) from pooled statistics (see
    :func:`scored_boxes` for ``count_missing``). Keys for distributions (``loglik``, ``coverage*``)
    appear only when ``stats.has_probs``; ``so3_*`` only where full-rotation ground truth exists."""
    boxes = scored_boxes(stats, count_missing=count_missing)
    return finalize_yaw(boxes, has_probs=stats.has_probs, has_so3=boxes.so3_err is not None,
                        has_heading=boxes.heading_err is not None)


# --- building statistics for one video --------------------------------------------------------------

#: Box-size classes by pixel area w*h (COCO's thresholds): small < 32^2 <= medium < 96^2 <= large.
SIZE_THRESHOLDS_PX2 = (32.0 ** 2, 96.0 ** 2)
SIZE_NAMES = ("small", "medium", "large")
#: Distance classes in metres: near < 50 <= mid < 150 <= far.
DISTANCE_THRESHOLDS_M = (50.0, 150.0)
DISTANCE_NAMES = ("near", "mid", "far")


#: Camera pitch classes (deg down from the horizon): low < 20 <= mid < 50 <= steep.
PITCH_THRESHOLDS_DEG = (20.0, 50.0)
PITCH_NAMES = ("low", "mid", "steep")
#: Camera altitude classes (m above the water): low < 10 <= mid < 50 <= high.
ALTITUDE_THRESHOLDS_M = (10.0, 50.0)
ALTITUDE_NAMES = ("low", "mid", "high")
#: Track length classes (labelled boxes of the ground-truth track): short < 10 <= medium < 50 <= long.
TRACK_LENGTH_THRESHOLDS = (10, 50)
TRACK_LENGTH_NAMES = ("short", "medium", "long")
#: Bearing bands of the true yaw (docs/conventions.md: 0 = bow towards the camera): bow within
#: 45 deg of 0, stern within 45 deg of 180, side otherwise (45 and 135 themselves are side).
BEARING_NAMES = ("bow", "side", "stern")


def band(values, thresholds) -> np.ndarray:
    """0, 1, 2 ... by ``thresholds`` (a value equal to one goes up), -1 where NaN."""
    v = np.asarray(values, dtype=np.float64)
    cls = np.searchsorted(np.asarray(thresholds, dtype=np.float64), v, side="right").astype(np.int8)
    return np.where(np.isnan(v), -1, cls).astype(np.int8)


def bearing_band(gt_yaw) -> np.ndarray:
    """0 bow, 1 side, 2 stern from the true (camera-relative) yaw in degrees."""
    off = np.asarray(yaw_error_deg(gt_yaw, 0.0), dtype=np.float64).reshape(-1)     # 0 bow-on ... 180 stern-on
    return np.where(off < 45.0, 0, np.where(off > 135.0, 2, 1)).astype(np.int8)


def track_lengths(track) -> np.ndarray:
    """Per box of one video: the number of labelled boxes of its ground-truth track."""
    track = np.asarray(track, dtype=np.int64).reshape(-1)
    if not track.size:
        return np.zeros(0, np.int64)
    _, inv, counts = np.unique(track, return_inverse=True, return_counts=True)
    return counts[inv.reshape(-1)]


def size_class(bbox) -> np.ndarray:
    """0 small, 1 medium, 2 large from ``[x, y, w, h]`` pixel boxes (area thresholds 32^2, 96^2)."""
    bbox = np.asarray(bbox, dtype=np.float64).reshape(-1, 4)
    return np.searchsorted(np.asarray(SIZE_THRESHOLDS_PX2), bbox[:, 2] * bbox[:, 3], side="right").astype(np.int8)


def distance_class(distance) -> np.ndarray:
    """0 near, 1 mid, 2 far, -1 unknown from distances in metres."""
    d = np.asarray(distance, dtype=np.float64)
    cls = np.searchsorted(np.asarray(DISTANCE_THRESHOLDS_M), d, side="right").astype(np.int8)
    return np.where(np.isnan(d), -1, cls).astype(np.int8)


def track_steps(track_id, frame) -> np.ndarray:
    """Each box's position among its track's boxes in frame order (0, 1, 2, ...; one video)."""
    track_id = np.asarray(track_id, dtype=np.int64).reshape(-1)
    frame = np.asarray(frame, dtype=np.int64).reshape(-1)
    order = stable_order(np.zeros(track_id.size, np.int64), track_id, frame) if track_id.size else np.zeros(0, np.int64)
    t = track_id[order]
    start = np.r_[True, t[1:] != t[:-1]] if t.size else np.zeros(0, bool)
    position = np.arange(t.size) - np.maximum.accumulate(np.where(start, np.arange(t.size), 0)) if t.size else t
    step = np.empty(t.size, np.int64)
    step[order] = position
    return step


def video_stats(*, gt_yaw, pred_yaw, track_id, frame, bbox, yaw_probs=None, has_probs=False,
                so3_err=None, distance=None, moving=None, video_name: str = "", yaw_bins: int | None = None,
                heading_err=None, pitch=None, altitude=None, symmetric=None) -> YawStats:
    """Statistics of one video from its labelled ground-truth boxes (all arrays (N,) or (N, 4)).

    ``pred_yaw`` is NaN where no prediction; ``yaw_probs`` (N, B) with NaN rows where none.
    """
    gt_yaw = np.asarray(gt_yaw, dtype=np.float64).reshape(-1)
    n = gt_yaw.size
    pred_yaw = np.asarray(pred_yaw, dtype=np.float64).reshape(n)
    ll = np.full(n, np.nan)
    above = np.full(n, np.nan)
    if yaw_probs is not None and n:
        probs = np.asarray(yaw_probs, dtype=np.float64)
        rows = ~np.isnan(probs[:, 0])
        if rows.any():
            p_true, ab = true_bin_stats(probs[rows], gt_yaw[rows])
            ll[rows] = loglik_values(p_true, probs.shape[1])
            above[rows] = ab
    if has_probs:
        # boxes without a distribution (missing prediction or none given) score the floor
        ll[np.isnan(ll)] = np.log(PROB_FLOOR * (yaw_bins or 72) / (2.0 * np.pi))
    i, j = consecutive_pairs(np.zeros(n, np.int64), track_id, frame)
    st = YawStats(step=track_steps(track_id, frame), track_length=track_lengths(track_id),
        gt=gt_yaw, pred=pred_yaw, loglik=ll, hpd_above=above,
        so3_err=np.full(n, np.nan) if so3_err is None else np.asarray(so3_err, dtype=np.float64).reshape(n),
        size=size_class(bbox) if n else np.zeros(0, np.int8),
        distance=np.full(n, np.nan) if distance is None else np.asarray(distance, dtype=np.float64).reshape(n),
        moving=np.full(n, -1, np.int8) if moving is None else np.asarray(moving, dtype=np.int8).reshape(n),
        video=np.zeros(n, np.int64), pair_i=i, pair_j=j, video_names=[video_name],
        has_probs=bool(has_probs), frame=np.asarray(frame, dtype=np.int64).reshape(n),
        track=np.asarray(track_id, dtype=np.int64).reshape(n),
        heading_err=None if heading_err is None else np.asarray(heading_err, dtype=np.float64).reshape(n),
        pitch=None if pitch is None else np.asarray(pitch, dtype=np.float64).reshape(n),
        altitude=None if altitude is None else np.asarray(altitude, dtype=np.float64).reshape(n),
        symmetric=None if symmetric is None else np.asarray(symmetric, dtype=np.int8).reshape(n))
    return st


class _Subset:
    """What :func:`finalize` reads of ``stats.subset(mask)``, without copying the other columns."""

    def __init__(self, stats: YawStats, mask: np.ndarray, has_so3: bool, has_heading: bool):
        # columns finalize does not read (no distributions, no full rotations, no headings in the
        # whole set) are left out
        for k in ("pred", "err") + (("loglik", "hpd_above") if stats.has_probs else ()):
            setattr(self, k, getattr(stats, k)[mask])
        keep = mask[stats.pair_i] & mask[stats.pair_j] if stats.pair_i.size else np.zeros(0, bool)
        for k in _PAIR_FIELDS:
            setattr(self, k, getattr(stats, k)[keep])
        self.pair_i = stats.pair_i[keep]
        self.video, self.track, self.step = stats.video[mask], stats.track[mask], stats.step[mask]
        parent = temporal_order(stats)
        self._order = None if parent is None else (np.cumsum(mask) - 1)[parent[mask[parent]]]
        self.has_probs = stats.has_probs
        self.so3_err = stats.so3_err[mask] if has_so3 else None
        self.heading_err = stats.heading_err[mask] if has_heading else None

    def __len__(self) -> int:
        return int(self.pred.shape[0])


def breakdowns(stats: YawStats, *, count_missing: bool = True) -> dict:
    """Metrics per box size, distance class, motion, camera pitch, camera altitude, bearing band
    of the true yaw, track length and hull symmetry (groups without boxes, and breakdowns whose
    label is unknown for every box, are left out)."""
    out: dict[str, dict] = {}

    has_so3, has_heading = stats.has_so3, stats.has_heading

    def parts(label, classes):
        masks = ((name, label == k) for k, name in classes)
        return {name: finalize(_Subset(stats, m, has_so3, has_heading), count_missing=count_missing)
                for name, m in masks if m.any()}

    out["size"] = parts(stats.size, enumerate(SIZE_NAMES))
    dcls = distance_class(stats.distance)
    if np.any(dcls >= 0):
        out["distance"] = parts(dcls, enumerate(DISTANCE_NAMES))
    if np.any(stats.moving >= 0):
        out["motion"] = parts(stats.moving, ((1, "moving"), (0, "stationary")))
    for key, values, thresholds, names in (("pitch", stats.pitch, PITCH_THRESHOLDS_DEG, PITCH_NAMES),
                                           ("altitude", stats.altitude, ALTITUDE_THRESHOLDS_M, ALTITUDE_NAMES)):
        cls = band(values, thresholds)
        if np.any(cls >= 0):
            out[key] = parts(cls, enumerate(names))
    if len(stats):
        out["bearing"] = parts(bearing_band(stats.gt), enumerate(BEARING_NAMES))
        if np.all(stats.track_length >= 0):
            lengths = np.where(stats.track_length >= 0, stats.track_length, np.nan)
            out["track_length"] = parts(band(lengths, TRACK_LENGTH_THRESHOLDS), enumerate(TRACK_LENGTH_NAMES))
    if np.any(stats.symmetric >= 0):
        out["hull"] = parts(stats.symmetric, ((1, "symmetric"), (0, "asymmetric")))
    return out
