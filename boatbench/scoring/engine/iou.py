"""Intersection over union of axis-aligned boxes given as x, y, w, h (pixels).

The arithmetic follows TrackEval's ``_calculate_box_ious(..., box_format='xywh')`` operation for
operation (corners ``x1 = x + w`` first, areas from the corners, degenerate boxes and unions
``<= eps`` give 0), so the values are bit-identical to the reference and thresholds such as
``IoU >= 0.5`` decide the same way in both engines.
"""

from __future__ import annotations

import numpy as np

_EPS = np.finfo("float").eps


def _corners(boxes: np.ndarray) -> np.ndarray:
    """x, y, w, h -> x0, y0, x1, y1 (float64 copy)."""
    out = np.array(boxes, dtype=np.float64, copy=True)
    out[..., 2] = out[..., 0] + out[..., 2]
    out[..., 3] = out[..., 1] + out[..., 3]
    return out


def _iou_of_corners(c1: np.ndarray, c2: np.ndarray) -> np.ndarray:
    """IoU of corner boxes that broadcast against each other (last axis: x0, y0, x1, y1)."""
    x0 = np.maximum(c1[..., 0], c2[..., 0])
    y0 = np.maximum(c1[..., 1], c2[..., 1])
    x1 = np.minimum(c1[..., 2], c2[..., 2])
    y1 = np.minimum(c1[..., 3], c2[..., 3])
    inter = np.maximum(x1 - x0, 0) * np.maximum(y1 - y0, 0)
    area1 = (c1[..., 2] - c1[..., 0]) * (c1[..., 3] - c1[..., 1])
    area2 = (c2[..., 2] - c2[..., 0]) * (c2[..., 3] - c2[..., 1])
    union = area1 + area2 - inter
    inter = np.where((area1 <= _EPS) | (area2 <= _EPS) | (union <= _EPS), 0.0, inter)
    union = np.where(union <= _EPS, 1.0, union)
    return inter / union


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix (N, M) between boxes ``a`` (N, 4) and ``b`` (M, 4), both x, y, w, h."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    return _iou_of_corners(_corners(a)[:, None, :], _corners(b)[None, :, :])
