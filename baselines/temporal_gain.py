"""What a temporal method changes against the single image, box by box, and against what time can give.

On one set of labelled boxes (the yaw task: ground-truth track ids), with ``right`` = yaw error at
most 30 degrees (acc30's rule):

* ``fixed``: boxes the single image had wrong and the method has right; ``broken``: the reverse;
  ``broken_share`` = broken / boxes the single image had right (%), ``fixed_share`` = fixed /
  boxes it had wrong (%);
* ``ceiling`` (the consensus ceiling of the single image, acc30 %): every box of a track whose
  labelled boxes the single image has mostly (more than half) right counted right, the boxes of
  the other tracks as the single image has them;
* ``share_of_ceiling`` (%): ``(acc30_method - acc30_single) / (ceiling - acc30_single)``, the
  part of what a perfect per-track consensus could add that the method adds (None when the
  ceiling equals the single image);
* ``right_in_mostly_wrong`` / ``right_in_mostly_wrong_share``: the single image's right boxes that
  lie in tracks it has mostly wrong (count, and % of its right boxes). The ceiling leaves them
  right; a method that makes every track agree with its majority breaks them, so without knowing
  which tracks are mostly wrong this share is about the least a method reaching the ceiling breaks.

Pure numpy over row-aligned arrays.
"""

from __future__ import annotations

import numpy as np

from boatbench.angles import yaw_error_deg
from boatbench.scoring.registry import RIGHT_DEG, temporal_counts


def consensus_ceiling(right: np.ndarray, track_key: np.ndarray) -> float:
    """acc30 (%) if every box of a mostly-right track were right; ``track_key`` (N,) identifies the
    track (the registry's ``consensus_ceiling``: :func:`boatbench.scoring.registry.temporal_counts`)."""
    right = np.asarray(right, dtype=bool)
    if right.size == 0:
        return float("nan")
    _, track = np.unique(np.asarray(track_key), return_inverse=True)
    track = track.reshape(-1)
    counts = temporal_counts(np.where(right, 0.0, 180.0), np.ones(right.size, bool), np.zeros(right.size, np.int64),
                             track, np.arange(right.size))
    return float(100.0 * counts["ceiling_right"] / right.size)


def right_in_mostly_wrong_tracks(right: np.ndarray, track_key: np.ndarray) -> int:
    """Right boxes (count) of the tracks whose boxes are more than half wrong."""
    right = np.asarray(right, dtype=bool)
    _, track = np.unique(np.asarray(track_key), return_inverse=True)
    track = track.reshape(-1)
    n = np.bincount(track)
    n_right = np.bincount(track, weights=right, minlength=n.size)
    return int(n_right[2 * (n - n_right) > n].sum())


def gain_against_single_image(truth_deg, single_deg, method_deg, track_key) -> dict:
    """Fixed / broken boxes and the share of the consensus ceiling of one method (arrays (N,), degrees)."""
    truth = np.asarray(truth_deg, dtype=np.float64)
    ok_single = yaw_error_deg(np.asarray(single_deg, dtype=np.float64), truth) <= RIGHT_DEG
    ok_method = yaw_error_deg(np.asarray(method_deg, dtype=np.float64), truth) <= RIGHT_DEG
    n = int(truth.size)
    fixed = int((ok_method & ~ok_single).sum())
    broken = int((ok_single & ~ok_method).sum())
    n_right = int(ok_single.sum())
    acc_single = 100.0 * n_right / n if n else float("nan")
    acc_method = 100.0 * int(ok_method.sum()) / n if n else float("nan")
    ceiling = consensus_ceiling(ok_single, track_key)
    room = ceiling - acc_single
    in_wrong = right_in_mostly_wrong_tracks(ok_single, track_key) if n else 0
    return {"boxes": n, "single_right": n_right, "fixed": fixed, "broken": broken,
            "fixed_share": round(100.0 * fixed / max(n - n_right, 1), 2),
            "broken_share": round(100.0 * broken / max(n_right, 1), 2),
            "acc30_single": round(acc_single, 3), "acc30": round(acc_method, 3), "ceiling": round(ceiling, 3),
            "share_of_ceiling": round(100.0 * (acc_method - acc_single) / room, 1) if room > 1e-9 else None,
            "right_in_mostly_wrong": in_wrong, "right_in_mostly_wrong_share": round(100.0 * in_wrong / max(n_right, 1), 2)}
