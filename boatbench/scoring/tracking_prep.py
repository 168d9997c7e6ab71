"""From a ground-truth video and predicted boxes to a :class:`TrackingSequence`, and the yaw matches.

Ignore handling is MOTChallenge's (TrackEval ``MotChallenge2DBox`` with ignored boxes as a
distractor class): in each frame, predictions are matched to *all* ground-truth boxes, ignored
ones included, by the Hungarian algorithm on IoU (pairs below IoU 0.5 cannot match); predictions
matched to an ignored box are removed, then the ignored boxes are removed. Time steps are the
video's frames (row ``t`` of its :class:`~boatbench.dataset.model.FrameTable`).

Yaw in the tracking task is scored on per-frame matches of the remaining predictions to the
counted ground truth: Hungarian on IoU >= 0.5 maximising the total IoU.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from boatbench.dataset.model import Video
from boatbench.scoring.engine.base import TrackingSequence
from boatbench.scoring.engine.iou import box_iou

IOU_THRESHOLD = 0.5
_EPS = np.finfo("float").eps


def _groups(t: np.ndarray, num_frames: int):
    """Row indices per time step (stable)."""
    order = np.argsort(t, kind="stable")
    bounds = np.searchsorted(t[order], np.arange(num_frames + 1))
    return order, bounds


def _hungarian(iou: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns matched at IoU >= 0.5 (TrackEval's thresholding with float eps)."""
    scores = iou.copy()
    scores[scores < IOU_THRESHOLD - _EPS] = 0.0
    r, c = linear_sum_assignment(-scores)
    ok = scores[r, c] > 0.0 + _EPS
    return r[ok], c[ok]


def build_sequence(video: Video, pr_frame, pr_track, pr_bbox) -> tuple[TrackingSequence, np.ndarray]:
    """The sequence the tracking engines take, and the mask of predictions kept (not on ignored gt).

    ``pr_frame`` are frame indices of ``video`` (already validated), boxes x, y, w, h pixels.
    """
    pr_frame = np.asarray(pr_frame, dtype=np.int64).reshape(-1)
    pr_track = np.asarray(pr_track, dtype=np.int64).reshape(-1)
    pr_bbox = np.asarray(pr_bbox, dtype=np.float64).reshape(-1, 4)
    F = len(video.frames)
    boxes = video.boxes
    g_t = video.frames.row_of(boxes.frame)
    in_video = g_t >= 0        # ground truth on frames outside the frame table cannot be evaluated
    p_t = video.frames.row_of(pr_frame)
    keep = p_t >= 0
    ign = boxes.ignore & in_video
    if ign.any() and pr_frame.size:
        g_order, g_bounds = _groups(np.where(in_video, g_t, F), F)
        p_order, p_bounds = _groups(np.where(keep, p_t, F), F)
        ign_frames = np.unique(g_t[ign])
        for t in ign_frames:
            gi = g_order[g_bounds[t]:g_bounds[t + 1]]
            pi = p_order[p_bounds[t]:p_bounds[t + 1]]
            if pi.size == 0:
                continue
            r, c = _hungarian(box_iou(boxes.bbox[gi], pr_bbox[pi]))
            drop = pi[c[boxes.ignore[gi[r]]]]
            keep[drop] = False
    counted = in_video & ~boxes.ignore
    seq = TrackingSequence(
        name=video.name, num_frames=F,
        gt_t=g_t[counted].astype(np.int64), gt_id=boxes.track_id[counted].astype(np.int64),
        gt_bbox=boxes.bbox[counted], tr_t=p_t[keep].astype(np.int64),
        tr_id=pr_track[keep], tr_bbox=pr_bbox[keep])
    return seq, keep


def match_boxes(video: Video, pr_frame, pr_bbox, keep: np.ndarray | None = None) -> np.ndarray:
    """For each ground-truth box of ``video``: the index of its matched prediction, or -1.

    Per frame, Hungarian on IoU >= 0.5 maximising total IoU, between the counted (not ignored)
    ground truth and the predictions under ``keep``.
    """
    pr_frame = np.asarray(pr_frame, dtype=np.int64).reshape(-1)
    pr_bbox = np.asarray(pr_bbox, dtype=np.float64).reshape(-1, 4)
    boxes = video.boxes
    F = len(video.frames)
    out = np.full(len(boxes), -1, np.int64)
    g_t = video.frames.row_of(boxes.frame)
    g_ok = (g_t >= 0) & ~boxes.ignore
    p_t = video.frames.row_of(pr_frame)
    p_ok = (p_t >= 0) if keep is None else ((p_t >= 0) & keep)
    if not g_ok.any() or not p_ok.any():
        return out
    g_order, g_bounds = _groups(np.where(g_ok, g_t, F), F)
    p_order, p_bounds = _groups(np.where(p_ok, p_t, F), F)
    both = np.flatnonzero((np.diff(g_bounds)[:F] > 0) & (np.diff(p_bounds)[:F] > 0))
    for t in both:
        gi = g_order[g_bounds[t]:g_bounds[t + 1]]
        pi = p_order[p_bounds[t]:p_bounds[t + 1]]
        r, c = _hungarian(box_iou(boxes.bbox[gi], pr_bbox[pi]))
        out[gi[r]] = pi[c]
    return out
