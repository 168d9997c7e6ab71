"""Consistency of a parsed submission with the ground truth, and where each prediction belongs.

Checks (all problems collected, the first 20 reported): every video name and frame known, every
annotation id known and predicted once, one box per track id per frame, finite numbers, boxes
with positive size, ``yaw_probs`` non-negative and summing to 1 within 1e-3. Warnings (not
errors): yaws that all lie in [0, 2pi] (radians?), boxes that all lie in [0, 1] (normalised?),
predictions for only some of the videos, predictions for unlabelled or ignored boxes.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from boatbench.dataset.model import Dataset
from boatbench.errors import ProblemCollector, describe_value
from boatbench.records import stable_order
from boatbench.scoring.submission import Submission

PROBS_SUM_TOLERANCE = 1e-3
#: Largest accepted box coordinate or size (pixels); beyond it IoU arithmetic overflows.
MAX_COORDINATE = 1e7


@dataclass
class GtIndex:
    """All ground-truth boxes of a split in one set of arrays (video by video, in the dataset's order)."""

    names: list[str]
    offsets: np.ndarray        # (V+1,) box offsets per video
    ann_id: np.ndarray         # (G,) int64
    frame: np.ndarray
    track_id: np.ndarray
    labelled: np.ndarray       # bool (G,): has a yaw label and is not ignored

    @classmethod
    def build(cls, ds: Dataset) -> "GtIndex":
        vids = list(ds.videos.values())
        sizes = [len(v.boxes) for v in vids]
        cat = (lambda f: np.concatenate([f(v) for v in vids]) if vids else np.zeros(0, np.int64))
        return cls(names=[v.name for v in vids], offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                   ann_id=cat(lambda v: v.boxes.ann_id).astype(np.int64),
                   frame=cat(lambda v: v.boxes.frame).astype(np.int64),
                   track_id=cat(lambda v: v.boxes.track_id).astype(np.int64),
                   labelled=cat(lambda v: v.boxes.labelled).astype(bool))


@dataclass
class Resolved:
    """Where the predictions belong.

    task yaw: ``box_row[g]`` = prediction row of global gt box ``g`` (-1 none).
    task tracking: ``video_rows[name]`` = prediction rows of that video (in submission order).
    """

    video_code: np.ndarray                 # (n,) index into GtIndex.names (-1 for none)
    box_row: np.ndarray | None = None
    video_rows: dict | None = None


def _video_codes(sub: Submission, gt: GtIndex, pc: ProblemCollector, needed: np.ndarray) -> np.ndarray:
    lookup = {name: i for i, name in enumerate(gt.names)}
    codes = np.fromiter(map(lookup.get, sub.video, itertools.repeat(-1)), dtype=np.int64, count=sub.n)  # None -> -1
    bad = np.flatnonzero((codes < 0) & needed)
    known = ", ".join(gt.names[:5]) + (", ..." if len(gt.names) > 5 else "")
    for i in bad[:pc.limit]:
        f, p = sub.where(int(i), "video")
        pc.add_at(f, p, f"unknown video {describe_value(sub.video[i])} (expected one of {known})")
    pc.total += max(0, bad.size - pc.limit)
    return codes


class _Collector(ProblemCollector):
    def add_at(self, file: str, pointer: str, message: str) -> None:
        saved, self.file = self.file, file
        try:
            self.add(message, pointer)
        finally:
            self.file = saved


def _rows_by_video(codes: np.ndarray, mask: np.ndarray, videos: int) -> list[np.ndarray]:
    """Per video ``v``: the rows ``i`` under ``mask`` with ``codes[i] == v``, ascending (one stable
    sort instead of a pass over all rows per video)."""
    idx = np.flatnonzero(mask & (codes >= 0))
    c = codes[idx]
    order = np.argsort(c, kind="stable")
    idx = idx[order]
    bounds = np.searchsorted(c[order], np.arange(videos + 1)).tolist()
    return [idx[bounds[v]:bounds[v + 1]] for v in range(videos)]


def _frame_rows(sub, ds, gt, groups, pc) -> np.ndarray:
    """Row of each prediction's frame in its video's FrameTable (-1 unknown); reports unknown frames.
    ``groups``: the rows to look up per video (:func:`_rows_by_video`)."""
    out = np.full(sub.n, -1, np.int64)
    for name, sel in zip(gt.names, groups):
        if sel.size == 0:
            continue
        r = ds.videos[name].frames.row_of(sub.frame[sel])
        out[sel] = r
        bad = sel[r < 0]
        for i in bad[:max(0, pc.limit - len(pc.problems))]:
            f, p = sub.where(int(i), "frame")
            pc.add_at(f, p, f"frame {sub.frame[i]} is not a frame of video \"{name}\"")
        pc.total += max(0, bad.size - max(0, pc.limit - len(pc.problems)))
    return out


def _check_probs(sub: Submission, pc) -> None:
    if sub.yaw_probs is None:
        return
    present = ~np.all(np.isnan(sub.yaw_probs), axis=1)
    rows = np.flatnonzero(present)
    p = sub.yaw_probs[rows]
    neg = (p < 0).any(axis=1)
    s = p.sum(axis=1)
    off = np.abs(s - 1.0) > PROBS_SUM_TOLERANCE
    for k in np.flatnonzero(neg | off | ~np.isfinite(s))[:pc.limit]:
        i = int(rows[k])
        f, ptr = sub.where(i, "yaw_probs")
        if neg[k]:
            j = int(np.flatnonzero(p[k] < 0)[0])
            pc.add_at(f, ptr + f"/{j}" if sub.origin is None else ptr,
                      f"expected a probability >= 0, got {describe_value(float(p[k, j]))}")
        else:
            pc.add_at(f, ptr, f"expected probabilities summing to 1 (within {PROBS_SUM_TOLERANCE}), got a sum of {s[k]:.6g}")
    pc.total += max(0, int(np.count_nonzero(neg | off)) - pc.limit)


def _warn_units(sub: Submission, warnings: list[str]) -> None:
    yaw = sub.yaw
    if np.isnan(yaw).any():           # (no copy where every row has a yaw)
        yaw = yaw[~np.isnan(yaw)]
    if yaw.size >= 10 and yaw.min() >= 0.0 and yaw.max() <= 2 * np.pi + 1e-9 and np.ptp(yaw) > 1.0:
        warnings.append(f"{sub.name}: all yaw values lie in [0, 2pi]: are they radians? boatbench expects degrees")
    if sub.task == "tracking":
        b = sub.bbox
        if np.isnan(b).any():
            b = b[~np.isnan(b).any(axis=1)]
        if b.size and b.min() >= 0.0 and b.max() <= 1.0:
            warnings.append(f"{sub.name}: all boxes lie within [0, 1]: are they normalised? boatbench expects pixels")


def resolve(sub: Submission, ds: Dataset, gt: GtIndex | None = None) -> tuple[Resolved, list[str]]:
    """Check ``sub`` against ``ds``; return where each prediction belongs and the warnings.

    Raises :class:`~boatbench.errors.InputError` with all problems found (first 20 shown).
    """
    gt = gt or GtIndex.build(ds)
    pc = _Collector(file=sub.name)
    warnings: list[str] = []
    n = sub.n
    if sub.task == "yaw":
        has_ann = sub.has_ann if sub.has_ann is not None else np.zeros(n, bool)
        codes = _video_codes(sub, gt, pc, ~has_ann)
        box = np.full(n, -1, np.int64)
        # annotation ids
        ann_rows = np.flatnonzero(has_ann)
        if ann_rows.size:
            order = np.argsort(gt.ann_id, kind="stable")
            sorted_ids = gt.ann_id[order]
            q = sub.annotation_id[ann_rows]
            pos = np.clip(np.searchsorted(sorted_ids, q), 0, max(sorted_ids.size - 1, 0))
            ok = (sorted_ids.size > 0) & (sorted_ids[pos] == q) & (q >= 0) if sorted_ids.size else np.zeros(q.shape, bool)
            box[ann_rows[ok]] = order[pos[ok]]
            bad = ann_rows[~ok]
            for i in bad[:pc.limit]:
                f, p = sub.where(int(i), "annotation_id")
                pc.add_at(f, p, f"unknown annotation id {int(sub.annotation_id[i])} (not in {ds.dataset} {ds.split})")
            pc.total += max(0, bad.size - pc.limit)
        # video / frame / track_id keys
        key_rows = ~has_ann & (codes >= 0)
        groups = _rows_by_video(codes, key_rows, len(gt.names))
        _frame_rows(sub, ds, gt, groups, pc)
        for v, (name, sel) in enumerate(zip(gt.names, groups)):
            if sel.size == 0:
                continue
            lo, hi = gt.offsets[v], gt.offsets[v + 1]
            frames = ds.videos[name].frames
            pos = _key_search(frames.row_of(gt.frame[lo:hi]), gt.track_id[lo:hi],
                              frames.row_of(sub.frame[sel]), sub.track_id[sel], len(frames))
            ok = pos >= 0
            box[sel[ok]] = lo + pos[ok]
            for i in sel[~ok][:max(0, pc.limit - len(pc.problems))]:
                if frames.row_of(np.array([sub.frame[i]]))[0] < 0:
                    continue   # already reported as an unknown frame
                f, p = sub.where(int(i), "track_id")
                pc.add_at(f, p, f"no ground-truth box with track_id {int(sub.track_id[i])} in frame "
                                f"{int(sub.frame[i])} of video \"{name}\"")
            pc.total += max(0, int(np.count_nonzero(~ok)) - pc.limit)
        # duplicates
        have = np.flatnonzero(box >= 0)
        if have.size:
            order = np.argsort(box[have], kind="stable")
            b = box[have][order]
            dup = np.flatnonzero(b[1:] == b[:-1])
            for k in dup[:pc.limit]:
                i, first = int(have[order[k + 1]]), int(have[order[k]])
                f, p = sub.where(i)
                what = f"annotation {int(gt.ann_id[b[k]])}" if gt.ann_id[b[k]] >= 0 else "this ground-truth box"
                pc.add_at(f, p, f"{what} is predicted twice (also at {sub.where(first)[1]})")
            pc.total += max(0, dup.size - pc.limit)
        _check_probs(sub, pc)
        pc.raise_if_any()
        box_row = np.full(gt.labelled.size, -1, np.int64)
        box_row[box[have]] = have
        unl = int(np.count_nonzero(~gt.labelled[box[have]]))
        if unl:
            warnings.append(f"{sub.name}: {unl} predictions are for unlabelled or ignored boxes and are not scored")
        res = Resolved(video_code=codes, box_row=box_row)
        covered = {int(c) for c in np.unique(_box_video(gt, box[have]))} if have.size else set()
    else:
        codes = _video_codes(sub, gt, pc, np.ones(n, bool))
        groups = _rows_by_video(codes, True, len(gt.names))
        _frame_rows(sub, ds, gt, groups, pc)
        # duplicates: one box per track id per frame
        if n:
            order = stable_order(codes, sub.frame, sub.track_id)
            c, f_, t = codes[order], sub.frame[order], sub.track_id[order]
            dup = np.flatnonzero((c[1:] == c[:-1]) & (f_[1:] == f_[:-1]) & (t[1:] == t[:-1]))
            for k in dup[:max(0, pc.limit - len(pc.problems))]:
                i, first = int(order[k + 1]), int(order[k])
                fl, p = sub.where(i, "track_id")
                pc.add_at(fl, p, f"track_id {int(sub.track_id[i])} has two boxes in frame {int(sub.frame[i])} "
                                 f"(also at {sub.where(first)[1]})")
            pc.total += max(0, dup.size - pc.limit)
        bb = sub.bbox
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(~np.isfinite(bb).all(axis=1) | (bb[:, 2] <= 0) | (bb[:, 3] <= 0)
                                 | (np.abs(bb) > MAX_COORDINATE).any(axis=1))
        for i in bad[:max(0, pc.limit - len(pc.problems))]:
            fl, p = sub.where(int(i), "bbox")
            pc.add_at(fl, p, f"expected a box [x, y, w, h] in pixels with w > 0, h > 0 and |values| <= "
                             f"{MAX_COORDINATE:g}, got "
                             f"[{', '.join(f'{x:g}' for x in bb[i])}]")
        pc.total += max(0, bad.size - pc.limit)
        _check_probs(sub, pc)
        pc.raise_if_any()
        rows = dict(zip(gt.names, groups))
        res = Resolved(video_code=codes, video_rows=rows)
        covered = {v for v, g in enumerate(groups) if g.size}     # every code is a video's here
    _warn_units(sub, warnings)
    if sub.yaw_probs is not None:
        has = ~np.all(np.isnan(sub.yaw_probs), axis=1)
        if not has.all():
            warnings.append(f"{sub.name}: {int((~has).sum())} of {n} predictions carry no yaw_probs; "
                            "their boxes score the log-likelihood floor")
    if len(covered) < len(gt.names):
        warnings.append(f"{sub.name}: predictions cover {len(covered)} of {len(gt.names)} videos")
    return res, warnings


def _box_video(gt: GtIndex, boxes: np.ndarray) -> np.ndarray:
    return np.searchsorted(gt.offsets, boxes, side="right") - 1


def _key_search(g_row, g_track, q_row, q_track, num_frames: int) -> np.ndarray:
    """Index of the ground-truth box with each query's (frame row, track id); -1 where none."""
    tracks = np.unique(g_track)
    if tracks.size == 0:
        return np.full(q_row.shape, -1, np.int64)
    t_code = np.searchsorted(tracks, q_track).clip(0, tracks.size - 1)
    known = (tracks[t_code] == q_track) & (q_row >= 0)
    g_key = g_row * tracks.size + np.searchsorted(tracks, g_track)
    q_key = q_row * tracks.size + t_code
    order = np.argsort(g_key, kind="stable")
    sk = g_key[order]
    pos = np.searchsorted(sk, q_key).clip(0, sk.size - 1)
    hit = known & (sk[pos] == q_key)
    return np.where(hit, order[pos], -1)
