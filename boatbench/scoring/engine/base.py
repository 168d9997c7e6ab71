"""The input every tracking engine takes (the names of what it returns: ``boatbench.scoring.registry``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

@dataclass
class TrackingSequence:
    """Ground-truth and tracker boxes of one video, ready for the metrics.

    Ignored ground truth (and tracker boxes matched to it) has already been removed. ``t`` is the
    time step 0..num_frames-1 (the position of the frame among the video's evaluated frames).
    Ids are arbitrary non-negative integers (engines relabel them). Boxes are x, y, w, h pixels.
    """

    name: str
    num_frames: int
    gt_t: np.ndarray        # int64 (G,)
    gt_id: np.ndarray       # int64 (G,)
    gt_bbox: np.ndarray     # float64 (G, 4)
    tr_t: np.ndarray        # int64 (P,)
    tr_id: np.ndarray       # int64 (P,)
    tr_bbox: np.ndarray     # float64 (P, 4)
    #: Optional :class:`~boatbench.scoring.engine.pairs.FramePairs` of exactly these boxes (in this
    #: order, built with ``normalised=True``), computed once by whoever also needs them (the yaw
    #: matches); the fast engine then uses it instead of computing the IoU again.
    pairs: object = None


def empty_sequence(name: str = "") -> TrackingSequence:
    """A sequence without frames or boxes (what combining no sequences at all is scored as)."""
    z, box = np.zeros(0, np.int64), np.zeros((0, 4))
    return TrackingSequence(name, 0, z, z, box, z, z, box)


class TrackingResult(NamedTuple):
    """What every engine's ``compute_tracking`` returns: the combined fields of ``metrics.tracking``,
    the fields per sequence name, and (with ``with_curves``) the combined per-alpha HOTA-family values.
    (Its ``statistics`` argument, a dict, receives each sequence's TrackEval-style statistics, name ->
    :class:`~boatbench.scoring.registry.TrackEvalDicts`: what intervals and parts combine.)"""

    combined: dict
    per_sequence: dict
    curves: dict | None = None
