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

from boatbench.dataset.model import Video
from boatbench.scoring.engine.base import TrackingSequence
from boatbench.scoring.engine.pairs import FramePairs, match_per_frame, matches_of

IOU_THRESHOLD = 0.5


def build_sequence(video: Video, pr_frame, pr_track, pr_bbox, *, pairs: bool = False
                   ) -> tuple[TrackingSequence, np.ndarray]:
    """The sequence the tracking engines take, and the mask of predictions kept (not on ignored gt).

    ``pr_frame`` are frame indices of ``video`` (already validated), boxes x, y, w, h pixels.
    With ``pairs``, the sequence carries its overlapping box pairs
    (:class:`~boatbench.scoring.engine.pairs.FramePairs`, computed once for the fast engine and
    :func:`match_boxes`).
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
        # Hungarian over all boxes (ignored ones included) of the frames that hold an ignored box
        has_ign = np.zeros(F, bool)
        has_ign[g_t[ign]] = True
        gi = np.flatnonzero(in_video & has_ign[np.maximum(g_t, 0)])
        pi = np.flatnonzero(keep & has_ign[np.maximum(p_t, 0)])
        if pi.size:
            mg, mp, _ = match_per_frame(g_t[gi], boxes.bbox[gi], p_t[pi], pr_bbox[pi], F, IOU_THRESHOLD)
            keep[pi[mp[boxes.ignore[gi[mg]]]]] = False
    counted = in_video & ~boxes.ignore
    seq = TrackingSequence(
        name=video.name, num_frames=F,
        gt_t=g_t[counted].astype(np.int64), gt_id=boxes.track_id[counted].astype(np.int64),
        gt_bbox=boxes.bbox[counted], tr_t=p_t[keep].astype(np.int64),
        tr_id=pr_track[keep], tr_bbox=pr_bbox[keep])
    if pairs:
        seq.pairs = FramePairs(seq.gt_t, seq.gt_bbox, seq.tr_t, seq.tr_bbox, F, normalised=True)
    return seq, keep


def match_boxes(video: Video, pr_frame, pr_bbox, keep: np.ndarray | None = None,
                seq: TrackingSequence | None = None) -> np.ndarray:
    """For each ground-truth box of ``video``: the index of its matched prediction, or -1.

    Per frame, Hungarian on IoU >= 0.5 maximising total IoU, between the counted (not ignored)
    ground truth and the predictions under ``keep``. ``seq``: the :func:`build_sequence` result
    for the same ``keep``; its pairs, when it carries them, are used instead of new IoU.
    """
    pr_frame = np.asarray(pr_frame, dtype=np.int64).reshape(-1)
    pr_bbox = np.asarray(pr_bbox, dtype=np.float64).reshape(-1, 4)
    boxes = video.boxes
    F = len(video.frames)
    out = np.full(len(boxes), -1, np.int64)
    g_t = video.frames.row_of(boxes.frame)
    g_ok = np.flatnonzero((g_t >= 0) & ~boxes.ignore)
    p_t = video.frames.row_of(pr_frame)
    p_ok = np.flatnonzero((p_t >= 0) if keep is None else ((p_t >= 0) & keep))
    if not g_ok.size or not p_ok.size:
        return out
    fp = seq.pairs if seq is not None else None
    if not (isinstance(fp, FramePairs) and len(fp.g_t) == g_ok.size and len(fp.p_t) == p_ok.size):
        fp = FramePairs(g_t[g_ok], boxes.bbox[g_ok], p_t[p_ok], pr_bbox[p_ok], F)
    mg, mp, _ = matches_of(fp, IOU_THRESHOLD)
    out[g_ok[mg]] = p_ok[mp]
    return out
