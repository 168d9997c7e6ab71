"""Reference tracking engine: the ``trackeval`` package's HOTA, CLEAR and Identity, in memory.

Each :class:`~boatbench.scoring.engine.base.TrackingSequence` becomes the data dict TrackEval's
datasets hand to ``eval_sequence`` after preprocessing (ids relabelled to 0..N-1 per sequence,
one array per time step, IoU as similarity); sequences are combined with TrackEval's own
``combine_sequences`` (pooled statistics, never a mean of ratios). Nothing is written or printed.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np

from boatbench.scoring.registry import TrackEvalDicts

from .base import TrackingSequence, empty_sequence
from .fields import tracking_result
from .iou import box_iou

_METRICS = None


def _metrics():
    """TrackEval's metric objects (imported once, silently; lazily, as the package pulls in OpenCV,
    which the scoring path must not load unless the reference engine is asked for)."""
    global _METRICS
    if _METRICS is None:
        with contextlib.redirect_stdout(io.StringIO()):
            import trackeval.metrics as tm
            config = {"PRINT_CONFIG": False, "THRESHOLD": 0.5}
            _METRICS = (tm.HOTA(), tm.CLEAR(dict(config)), tm.Identity(dict(config)))
    return _METRICS


def _split_by_time(t: np.ndarray, num_frames: int, *columns):
    """Stable split of row-aligned columns into ``num_frames`` per-time-step pieces."""
    t = np.asarray(t, dtype=np.int64)
    if t.size and (t.min() < 0 or t.max() >= num_frames):
        raise ValueError(f"time steps must lie in 0..{num_frames - 1}")
    order = np.argsort(t, kind="stable")
    bounds = np.cumsum(np.bincount(t, minlength=num_frames))[:-1] if num_frames else []
    return [np.split(np.asarray(c)[order], bounds) if num_frames else [] for c in columns]


def sequence_data(seq: TrackingSequence) -> dict:
    """The dict TrackEval's ``eval_sequence`` expects for one sequence."""
    n = int(seq.num_frames)
    gt_id = np.asarray(seq.gt_id, dtype=np.int64)
    tr_id = np.asarray(seq.tr_id, dtype=np.int64)
    gt_uniq, gt_lab = np.unique(gt_id, return_inverse=True)
    tr_uniq, tr_lab = np.unique(tr_id, return_inverse=True)
    gt_ids, gt_boxes = _split_by_time(seq.gt_t, n, gt_lab.reshape(-1).astype(int),
                                      np.asarray(seq.gt_bbox, dtype=float).reshape(-1, 4))
    tr_ids, tr_boxes = _split_by_time(seq.tr_t, n, tr_lab.reshape(-1).astype(int),
                                      np.asarray(seq.tr_bbox, dtype=float).reshape(-1, 4))
    for t in range(n):
        if len(np.unique(gt_ids[t])) != len(gt_ids[t]) or len(np.unique(tr_ids[t])) != len(tr_ids[t]):
            raise ValueError(f"sequence {seq.name!r}: an id occurs twice in time step {t}")
    return {
        "num_timesteps": n,
        "num_gt_ids": len(gt_uniq),
        "num_tracker_ids": len(tr_uniq),
        "num_gt_dets": int(gt_id.size),
        "num_tracker_dets": int(tr_id.size),
        "gt_ids": gt_ids,
        "tracker_ids": tr_ids,
        "similarity_scores": [box_iou(g, p) for g, p in zip(gt_boxes, tr_boxes)],
        "seq": seq.name,
    }


def evaluate_sequences(seqs: list[TrackingSequence]):
    """TrackEval result dicts: ``(combined triple, per_sequence {name: (hota, clear, identity)})``."""
    metrics = _metrics()
    per = {}
    for seq in seqs:
        if seq.name in per:
            raise ValueError(f"two sequences are named {seq.name!r}")
        data = sequence_data(seq)
        per[seq.name] = tuple(m.eval_sequence(data) for m in metrics)
    # No sequence at all combines like one empty sequence (TrackEval cannot combine nothing).
    pool = per or {"": tuple(m.eval_sequence(sequence_data(empty_sequence())) for m in metrics)}
    combined = tuple(m.combine_sequences({k: v[i] for k, v in pool.items()})
                     for i, m in enumerate(metrics))
    return combined, per


def compute_tracking(seqs: list[TrackingSequence], *, with_curves: bool = False, statistics: dict | None = None):
    """HOTA, CLEAR and Identity fields (docs/metrics.md) computed by ``trackeval``, its own final fields.

    Returns a :class:`~boatbench.scoring.engine.base.TrackingResult` (``curves``: the combined per-alpha
    HOTA-family values with ``with_curves``; ``statistics``, a dict, receives TrackEval's per-sequence dicts).
    """
    combined, per = evaluate_sequences(seqs)
    if statistics is not None:
        statistics.update({k: TrackEvalDicts(*v) for k, v in per.items()})
    return tracking_result(combined, per, with_curves=with_curves)
