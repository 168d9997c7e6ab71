"""Labels made the way the real datasets made them: keyframes by an annotator, interpolation between.

SeaDronesSee-3D and BOArienT were labelled on keyframes (about every 10th frame) and interpolated
in between; a human places each keyframe box and yaw with a small error. The synthetic benchmark's
``video_effects`` world (the default preset) labels its videos the same way, so its labels carry
the two errors real labels carry:

* **annotator noise** at each keyframe: every box edge off by ``N(0, box_rel * size + box_px)``
  px, the yaw off by ``N(0, yaw_deg)`` degrees, drawn independently per keyframe;
* **interpolation error** between keyframes: boxes linearly, yaw along the shorter arc
  (:func:`boatbench.angles.interpolate_yaw_deg`), so a boat that turns, bobs or is shaken by the
  camera between two keyframes is labelled off its true box and yaw.

Keyframes of a track: every ``every``-th frame of the video (``frame % every == 0``) on which the
track is present, plus the first and last frame of each contiguous run of the track (an annotator
closes a track where the boat leaves the view). Frames in pixels, yaw in degrees
(``docs/conventions.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from boatbench.angles import interpolate_yaw_deg, wrap_deg


@dataclass(frozen=True)
class Annotator:
    """How an annotator labels a video: keyframe spacing (frames) and keyframe noise."""

    every: int = 10            # a keyframe every this many frames
    yaw_deg: float = 4.0       # std of a keyframe's yaw error, degrees
    box_rel: float = 0.015     # std of a keyframe box edge's error, as a share of the box size
    box_px: float = 0.4        # ... plus this many pixels


#: The annotator of the default preset's world (generator 12).
ANNOTATOR = Annotator()


def keyframe_mask(frames: np.ndarray, every: int) -> np.ndarray:
    """Keyframes among one track's sorted frames: ``frame % every == 0`` and the ends of every
    contiguous run of frames."""
    f = np.asarray(frames, dtype=np.int64)
    key = (f % int(every)) == 0
    if len(f):
        breaks = np.nonzero(np.diff(f) != 1)[0]
        key[0] = key[-1] = True
        key[breaks] = True
        key[breaks + 1] = True
    return key


def _interp_rows(frames: np.ndarray, key: np.ndarray, values: np.ndarray, angle: bool) -> np.ndarray:
    """Values at every frame of one track from those at its keyframes (linear; angles on the arc)."""
    kf = frames[key]
    kv = values[key]
    j = np.clip(np.searchsorted(kf, frames, side="right") - 1, 0, len(kf) - 1)
    nxt = np.minimum(j + 1, len(kf) - 1)
    span = np.maximum(kf[nxt] - kf[j], 1)
    t = np.where(nxt > j, (frames - kf[j]) / span, 0.0)
    if angle:
        a, b = kv[j], kv[nxt]
        res = interpolate_yaw_deg(a, b, t)
        res = np.where(np.isfinite(a) & np.isfinite(b), res, np.nan)
        out = np.where(key, values, res)
    else:
        a, b = kv[j], kv[nxt]
        out = np.where(key[:, None], values, a + (b - a) * t[:, None])
    return out


def annotate(frame: np.ndarray, track_id: np.ndarray, bbox: np.ndarray, yaw: np.ndarray, rng: np.random.Generator,
             width: int, height: int, annotator: Annotator = ANNOTATOR) -> tuple[np.ndarray, np.ndarray]:
    """Keyframe-and-interpolate labels of one video.

    ``frame``, ``track_id``: (N,) rows of the true boxes; ``bbox``: (N, 4) true ``x, y, w, h`` px,
    inside the image; ``yaw``: (N,) true yaw, degrees (NaN: unlabelled). Returns the labelled
    ``bbox`` (N, 4; clipped to the ``width`` x ``height`` image, at least 1 px) and ``yaw`` (N,)
    in the rows' order. Deterministic given ``rng``'s state; rows are visited track by track in
    increasing track id, frames in order.
    """
    frame = np.asarray(frame, dtype=np.int64)
    out_box = np.array(bbox, dtype=np.float64, copy=True)
    out_yaw = np.array(yaw, dtype=np.float64, copy=True)
    for tid in np.unique(track_id):
        rows = np.nonzero(track_id == tid)[0]
        rows = rows[np.argsort(frame[rows], kind="stable")]
        f = frame[rows]
        key = keyframe_mask(f, annotator.every)
        x0, y0 = bbox[rows, 0], bbox[rows, 1]
        x1, y1 = x0 + bbox[rows, 2], y0 + bbox[rows, 3]
        edges = np.stack([x0, y0, x1, y1], 1)
        size = np.sqrt(np.maximum(bbox[rows, 2] * bbox[rows, 3], 0.0))
        sd = annotator.box_rel * size + annotator.box_px
        noisy = edges + rng.normal(0.0, 1.0, edges.shape) * sd[:, None]
        noisy_yaw = wrap_deg(yaw[rows] + rng.normal(0.0, annotator.yaw_deg, len(rows)))
        lab = _interp_rows(f, key, noisy, angle=False)
        lab_yaw = _interp_rows(f, key, noisy_yaw, angle=True)
        lab[:, [0, 2]] = np.clip(lab[:, [0, 2]], 0.0, float(width))
        lab[:, [1, 3]] = np.clip(lab[:, [1, 3]], 0.0, float(height))
        lab[:, 2] = np.maximum(lab[:, 2], lab[:, 0] + 1.0)
        lab[:, 3] = np.maximum(lab[:, 3], lab[:, 1] + 1.0)
        out_box[rows] = np.stack([lab[:, 0], lab[:, 1], lab[:, 2] - lab[:, 0], lab[:, 3] - lab[:, 1]], 1)
        out_yaw[rows] = np.where(np.isfinite(yaw[rows]), lab_yaw, np.nan)
    return out_box, out_yaw
