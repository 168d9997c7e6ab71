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

**Heading evidence for the HMM** (``hmm-smoother-trajectory`` / ``hmm-filter-trajectory``): the
same sea-plane positions give each box a velocity (least squares over the track's positions within
``window`` frames: centred for the offline smoother, trailing for the causal filter;
:func:`line_of_sight_velocity`), split into its **lateral** part (across the camera's line of
sight to the boat, positive to the right) and its **radial** part (along it, positive away). The
radial part carries the projection's range noise (a low camera's range error grows with the
square of the distance), the lateral part mostly does not: its sign survives a wrong range. A
boat sails bow first, so :func:`heading_log_weights` gives a yaw bin whose heading points the way
the boat moves more weight: ``w_lat * clip(v_lat / speed_scale, -1, 1) * sin(H - bearing) +
w_rad * clip(v_rad / speed_scale, -1, 1) * cos(H - bearing)`` (log units; H the bin's compass
heading), so a stationary boat adds nothing and the two weights, fitted per platform on val, say
how far each part is to be trusted.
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
    pos, _bearing, cam_heading, t = _sea_plane(video, frame, bbox, params)
    return pos, cam_heading, t


def _sea_plane(video, frame: np.ndarray, bbox: np.ndarray, params: TrajectoryParams):
    """(positions (N, 2) ENU metres in the video's frame, compass bearing (N,) degrees of each box
    from the camera, camera heading (N,) degrees, time (N,) seconds); NaN where unknown."""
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
    bearing = wrap_deg(np.rad2deg(np.arctan2(east, north)))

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
    return np.stack([east, north], -1), bearing, cam_heading, t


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


# --- heading evidence for the HMM -----------------------------------------------------------------

@dataclass(frozen=True)
class SeaMotion:
    """Per box: ``lateral`` and ``radial`` velocity (m/s) relative to the line of sight (lateral
    positive to the camera's right, radial positive away from it; 0 where unknown),
    ``bearing`` (compass degrees of the box from the camera) and ``camera_heading`` (degrees)."""

    lateral: np.ndarray
    radial: np.ndarray
    bearing: np.ndarray
    camera_heading: np.ndarray


def _window_slopes(t: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Least-squares slope of x over t within rows lo[j] .. hi[j] - 1 of each j; NaN below 3 points."""
    ok = np.isfinite(t) & np.isfinite(x)
    tt = np.where(ok, t - (t[ok].mean() if ok.any() else 0.0), 0.0)
    xx = np.where(ok, x, 0.0)

    def csum(a):
        return np.r_[0.0, np.cumsum(a)]

    n, st, sx, stt, stx = (csum(a) for a in (ok.astype(float), tt, xx, tt * tt, tt * xx))

    def win(c):
        return c[hi] - c[lo]

    cnt, s_t, s_x, s_tt, s_tx = win(n), win(st), win(sx), win(stt), win(stx)
    den = cnt * s_tt - s_t * s_t
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (cnt * s_tx - s_t * s_x) / den
    return np.where((cnt >= 3) & (den > 1e-12), slope, np.nan)


def line_of_sight_velocity(video, frame, track_id, bbox, window: int = 15, causal: bool = False,
                           params: TrajectoryParams = TrajectoryParams()) -> SeaMotion:
    """Velocity on the sea plane of every box (rows in any order), from a least-squares line
    through its track's positions within ``window`` frames (``causal``: frames t - window .. t,
    else t - window .. t + window), split along and across the line of sight (:class:`SeaMotion`)."""
    frame = np.asarray(frame, dtype=np.int64)
    track_id = np.asarray(track_id, dtype=np.int64)
    pos, bearing, cam_heading, t = _sea_plane(video, frame, bbox, params)
    ve = np.full(frame.shape[0], np.nan)
    vn = np.full(frame.shape[0], np.nan)
    order = np.lexsort((frame, track_id))
    tid = track_id[order]
    starts = np.flatnonzero(np.r_[True, tid[1:] != tid[:-1]]) if order.size else np.zeros(0, int)
    for a, b in zip(starts, np.r_[starts[1:], order.size]):
        rows = order[a:b]
        f = frame[rows]
        lo = np.searchsorted(f, f - window, side="left")
        hi = np.searchsorted(f, f if causal else f + window, side="right")
        ve[rows] = _window_slopes(t[rows], pos[rows, 0], lo, hi)
        vn[rows] = _window_slopes(t[rows], pos[rows, 1], lo, hi)
    b = np.deg2rad(np.nan_to_num(bearing))
    lateral = ve * np.cos(b) - vn * np.sin(b)
    radial = ve * np.sin(b) + vn * np.cos(b)
    known = np.isfinite(lateral) & np.isfinite(radial) & np.isfinite(bearing)
    return SeaMotion(np.where(known, lateral, 0.0), np.where(known, radial, 0.0),
                     np.where(np.isfinite(bearing), bearing, 0.0), np.nan_to_num(cam_heading))


def heading_log_weights(motion: SeaMotion, yaw_bins: int, weight_lateral: float, weight_radial: float,
                        speed_scale: float = 1.0) -> np.ndarray:
    """(N, yaw_bins) additive log-weights of the camera-relative yaw bins (bin i centred at
    ``i * 360 / yaw_bins`` degrees) from the boat's motion: a bin whose bow points the way the box
    moves gains, the opposite bin loses; a component's weight is reached at ``speed_scale`` m/s."""
    from boatbench.angles import bin_centers_deg, yaw_to_heading

    heading = yaw_to_heading(bin_centers_deg(yaw_bins)[None, :], motion.camera_heading[:, None])
    rel = np.deg2rad(heading - motion.bearing[:, None])
    lat = np.clip(motion.lateral / speed_scale, -1.0, 1.0)[:, None]
    rad = np.clip(motion.radial / speed_scale, -1.0, 1.0)[:, None]
    return weight_lateral * lat * np.sin(rel) + weight_radial * rad * np.cos(rel)
