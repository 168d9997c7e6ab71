"""Trajectory-based yaw: heading from the motion of the box on the sea plane (the paper's naive baseline).

Per track, the bottom centre of each box is projected onto the water
(:func:`boatbench.camera.pixel_to_ground` with the frame's altitude, gimbal pitch, heading and roll),
shifted by the camera's own displacement (per-frame GPS through
:func:`boatbench.camera.gps_to_offset`, relative to the video's first frame with a fix) into one
ENU frame per video. A constant-velocity model over the last three positions gives the velocity
``v = (p_t - p_{t-2}) / (time_t - time_{t-2})``; its compass direction is the heading, turned into
camera-relative yaw with :func:`boatbench.angles.heading_to_yaw` and the frame's camera heading.

Defined fallbacks (the method is expected to do badly; the paper reports 23 % acc30):

* fewer than three positions in the track segment, or a point above the horizon: the previous
  heading of the track if there is one, else yaw ``default_yaw`` (0 = bow towards the camera);
* speed below ``min_speed`` m/s (stationary or drifting boats): the previous heading, else the default.

Headings are kept in the world frame, so a held heading stays put while the camera turns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from boatbench.angles import heading_to_yaw, wrap_deg
from boatbench.camera import Intrinsics, gps_to_offset, pixel_to_ground


@dataclass(frozen=True)
class TrajectoryParams:
    steps: int = 3               # positions in the constant-velocity window
    min_speed: float = 0.5       # m/s; slower boats keep their previous heading
    default_yaw: float = 0.0     # degrees, used before any heading is known
    default_fps: float = 30.0    # when the video states none and frames have no timestamps
    max_gap: int = 5             # frames; a longer gap restarts the track's history
    default_hfov: float = 60.0   # degrees, when the video has no intrinsics


def ground_positions(video, frame: np.ndarray, bbox: np.ndarray, params: TrajectoryParams = TrajectoryParams()):
    """ENU positions (N, 2) in metres of the boxes' bottom centres, in one frame per video.

    Returns (positions, camera_heading (N,) degrees, time (N,) seconds). NaN where unknown.
    """
    frame = np.asarray(frame, dtype=np.int64)
    bbox = np.asarray(bbox, dtype=np.float64).reshape(-1, 4)
    info = video.info
    K = info.camera or Intrinsics.from_fov(info.width, info.height, params.default_hfov)
    ft = video.frames
    rows = ft.row_of(frame)

    def col(name, default=np.nan):
        c = ft.column(name)
        v = np.where(rows >= 0, c[np.maximum(rows, 0)] if len(c) else np.nan, np.nan)
        return np.where(np.isnan(v), default, v)

    altitude = col("altitude")
    pitch = col("gimbal_pitch")
    cam_heading = col("gimbal_heading")
    cam_heading = np.where(np.isnan(cam_heading), col("compass_heading", 0.0), cam_heading)
    roll = col("gimbal_roll", 0.0)
    u = bbox[:, 0] + bbox[:, 2] / 2.0
    v = bbox[:, 1] + bbox[:, 3]
    east, north = pixel_to_ground(u, v, K, altitude, pitch, cam_heading, roll)

    lat, lon = col("latitude"), col("longitude")
    all_lat, all_lon = ft.column("latitude"), ft.column("longitude")
    ok = ~np.isnan(all_lat) & ~np.isnan(all_lon)
    if ok.any():
        i0 = int(np.flatnonzero(ok)[0])
        de, dn = gps_to_offset(all_lat[i0], all_lon[i0], lat, lon)
        east = east + np.nan_to_num(de)
        north = north + np.nan_to_num(dn)

    ts = col("timestamp")
    fps = info.fps or params.default_fps
    t = np.where(np.isnan(ts), frame / fps, ts)
    return np.stack([east, north], -1), cam_heading, t


def trajectory_yaw(video, frame, track_id, bbox, params: TrajectoryParams = TrajectoryParams()) -> np.ndarray:
    """Yaw (degrees) of every box from its track's motion on the sea plane; rows in any order."""
    frame = np.asarray(frame, dtype=np.int64)
    track_id = np.asarray(track_id, dtype=np.int64)
    pos, cam_heading, t = ground_positions(video, frame, bbox, params)
    heading = np.full(frame.shape[0], np.nan)
    order = np.lexsort((frame, track_id))
    tid = track_id[order]
    starts = np.flatnonzero(np.r_[True, tid[1:] != tid[:-1]]) if order.size else np.zeros(0, int)
    ends = np.r_[starts[1:], order.size]
    n = params.steps
    for a, b in zip(starts, ends):
        rows = order[a:b]
        prev = np.nan
        seg_start = 0
        for j in range(rows.size):
            r = rows[j]
            if j > 0 and frame[r] - frame[rows[j - 1]] > params.max_gap:
                seg_start = j
                prev = np.nan
            est = np.nan
            if j - seg_start >= n - 1:
                r0 = rows[j - n + 1]
                dt = t[r] - t[r0]
                d = pos[r] - pos[r0]
                if dt > 0 and np.all(np.isfinite(d)):
                    speed = float(np.hypot(*d)) / dt
                    if speed >= params.min_speed:
                        est = float(np.rad2deg(np.arctan2(d[0], d[1])))   # compass: atan2(east, north)
            if np.isnan(est):
                est = prev
            heading[r] = est
            prev = est
    yaw = heading_to_yaw(heading, cam_heading)
    return wrap_deg(np.where(np.isnan(yaw), params.default_yaw, yaw))
