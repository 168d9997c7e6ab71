"""The camera's viewpoint of a box: the elevation and in-plane angle of the relative rotation.

The single-image models learn the full relative rotation
``R = viewpoint_to_rotation(yaw, elevation, theta)`` (PASCAL3D+ convention, degrees):

* ``elevation``: how far the camera is above the boat's horizontal plane, seen from the boat:
  the depression angle of the ray from the camera through the box's bottom centre (the waterline;
  the box centre of a distant boat seen from a USV can lie above the horizon),
  ``asin(-d_up / |d|)`` with the ray ``d`` in ENU from :func:`boatbench.camera.camera_axes`
  (UAV: the frame's gimbal pitch and the box position with the pinhole model; USV: the same
  formula gives a few degrees, the camera being a metre or two above the water).
* ``theta``: the camera roll (``gimbal_roll``; 0 after levelling, NaN -> 0).

Where the pitch is unknown the elevation falls back to ``default_elevation``.
"""

from __future__ import annotations

import numpy as np

from boatbench.camera import Intrinsics, camera_axes


def box_viewpoint(video, frame, bbox, default_elevation: float = 30.0, default_hfov: float = 60.0):
    """(elevation, theta) in degrees for boxes (N, 4) xywh in frames ``frame`` (N,) of ``video``."""
    frame = np.asarray(frame, dtype=np.int64)
    bbox = np.asarray(bbox, dtype=np.float64).reshape(-1, 4)
    n = frame.shape[0]
    info = video.info
    K = info.camera or Intrinsics.from_fov(max(info.width, 1), max(info.height, 1), default_hfov)
    rows = video.frames.row_of(frame)

    def col(name):
        c = video.frames.column(name)
        return np.where(rows >= 0, c[np.maximum(rows, 0)] if len(c) else np.nan, np.nan)

    pitch = col("gimbal_pitch")
    roll = np.nan_to_num(col("gimbal_roll"), nan=0.0)
    u = bbox[:, 0] + bbox[:, 2] / 2.0
    v = bbox[:, 1] + bbox[:, 3]                      # bottom centre: where the hull meets the water
    d_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(n)], -1)
    M = camera_axes(np.zeros(n), np.nan_to_num(pitch, nan=0.0), roll)
    d = np.einsum("nij,nj->ni", M, d_cam)
    el = np.rad2deg(np.arcsin(np.clip(-d[:, 2] / np.linalg.norm(d, axis=1), -1.0, 1.0)))
    el = np.where(np.isnan(pitch), default_elevation, el)
    return el, roll
