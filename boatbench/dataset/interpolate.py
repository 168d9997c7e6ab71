"""Keyframe interpolation of ground truth (the paper labels every 10th frame and interpolates).

Per track, between consecutive keyframes ``f0 < f1`` with ``f1 - f0 <= max_gap``:

* missing boxes in ``f0+1 .. f1-1`` are inserted: bbox linearly, yaw and heading along the shorter
  arc (:func:`boatbench.angles.interpolate_yaw_deg`; NaN unless both ends are labelled),
  visibility/distance/score linearly, ``ignore`` if either end is ignored, ``ann_id = -1``;
* existing boxes without a yaw between two labelled boxes of the track get the interpolated yaw
  (heading likewise).

Gaps longer than ``max_gap`` frames (the track left the view, an occlusion) are never bridged.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from boatbench.angles import interpolate_yaw_deg
from boatbench.dataset.model import BoxTable, Dataset


def _interp_angle(a0, a1, t):
    out = interpolate_yaw_deg(a0, a1, t)
    return np.where(np.isfinite(a0) & np.isfinite(a1), out, np.nan)


def _fill_angles(frames: np.ndarray, angle: np.ndarray, max_gap: int) -> np.ndarray:
    """Fill NaN angles of one track (sorted frames) between labelled neighbours <= max_gap apart."""
    lab = np.nonzero(np.isfinite(angle))[0]
    out = angle.copy()
    if len(lab) < 2:
        return out
    todo = np.nonzero(~np.isfinite(angle))[0]
    if not len(todo):
        return out
    j = np.searchsorted(lab, todo) - 1                     # previous labelled row
    ok = (j >= 0) & (j + 1 < len(lab))
    todo, j = todo[ok], j[ok]
    p, n = lab[j], lab[j + 1]
    span = frames[n] - frames[p]
    keep = span <= max_gap
    todo, p, n, span = todo[keep], p[keep], n[keep], span[keep]
    t = (frames[todo] - frames[p]) / span
    out[todo] = interpolate_yaw_deg(angle[p], angle[n], t)
    return out


def interpolate_boxes(boxes: BoxTable, max_gap: int = 10) -> BoxTable:
    """Interpolate every track of one video (see module docstring). ``max_gap`` in frames."""
    if max_gap < 1:
        raise ValueError("max_gap must be >= 1")
    if not len(boxes):
        return boxes
    parts = []
    order = np.lexsort((boxes.frame, boxes.track_id))
    b = boxes.take(order)
    tids, starts = np.unique(b.track_id, return_index=True)
    bounds = np.append(starts, len(b))
    for k in range(len(tids)):
        tr = b.take(slice(bounds[k], bounds[k + 1]))
        f = tr.frame
        yaw = _fill_angles(f, tr.yaw, max_gap)
        heading = _fill_angles(f, tr.heading, max_gap)
        tr = replace(tr, yaw=yaw, heading=heading)
        parts.append(tr)
        gap = np.diff(f)
        seg = np.nonzero((gap > 1) & (gap <= max_gap))[0]
        if not len(seg):
            continue
        counts = gap[seg] - 1
        i0 = np.repeat(seg, counts)
        i1 = i0 + 1
        step = np.concatenate([np.arange(1, c + 1) for c in counts])
        t = step / np.repeat(gap[seg], counts)
        tt = t[:, None]
        new = BoxTable(
            frame=f[i0] + step,
            track_id=tr.track_id[i0],
            bbox=tr.bbox[i0] * (1 - tt) + tr.bbox[i1] * tt,
            yaw=_interp_angle(tr.yaw[i0], tr.yaw[i1], t),
            heading=_interp_angle(tr.heading[i0], tr.heading[i1], t),
            ignore=tr.ignore[i0] | tr.ignore[i1],
            ann_id=np.full(len(t), -1, np.int64),
            category_id=tr.category_id[i0],
            extra={k2: v[i0] * (1 - t) + v[i1] * t for k2, v in tr.extra.items()},
        )
        parts.append(new)
    cat = {name: np.concatenate([getattr(p, name) for p in parts])
           for name in ("frame", "track_id", "bbox", "yaw", "heading", "ignore", "ann_id", "category_id")}
    extra = {k: np.concatenate([p.extra[k] for p in parts]) for k in boxes.extra}
    return BoxTable.from_columns(**cat, extra=extra)


def interpolate_dataset(ds: Dataset, max_gap: int = 10) -> Dataset:
    """A copy of ``ds`` with every video's tracks interpolated; frames added where needed."""
    from boatbench.dataset.convert import ensure_frames
    from boatbench.dataset.model import Video

    videos = {n: Video(v.info, v.frames, interpolate_boxes(v.boxes, max_gap)) for n, v in ds.videos.items()}
    return ensure_frames(replace(ds, videos=videos))
