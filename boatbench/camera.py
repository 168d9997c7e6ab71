"""Pinhole camera over a flat sea, and the flat-earth GPS offset of the paper's equations (1)-(3).

Frames and units:

* Image: pixels, u to the right, v down; intrinsics ``fx, fy, cx, cy`` in pixels.
* World: a local east-north-up (ENU) frame in metres whose origin is the point on the water
  directly below the camera; the camera sits at ``(0, 0, altitude)``.
* Camera pose: ``heading`` (degrees, compass, clockwise from north: the horizontal direction the
  camera looks in), ``pitch`` (degrees, positive down: 0 = horizon, 90 = straight down),
  ``roll`` (degrees about the optical axis, positive = image right side down; 0 after levelling).

Every function broadcasts over numpy arrays, so one call handles all boxes of a video.
A ray above the horizon has no ground point: it gives NaN, never an exception.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EARTH_RADIUS_M = 6378137.0


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> "Intrinsics":
        """Square pixels, principal point at the image centre, horizontal field of view in degrees."""
        f = (width / 2.0) / np.tan(np.deg2rad(hfov_deg) / 2.0)
        return cls(float(f), float(f), width / 2.0, height / 2.0)

    def to_dict(self) -> dict:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}


def camera_axes(heading_deg, pitch_deg, roll_deg=0.0) -> np.ndarray:
    """Camera axes in ENU as the columns of a (..., 3, 3) matrix: [x_right, y_down, z_optical]."""
    th, p, r = np.broadcast_arrays(*(np.deg2rad(np.asarray(a, dtype=np.float64))
                                     for a in (heading_deg, pitch_deg, roll_deg)))
    zero = np.zeros_like(th)
    fwd = np.stack([np.sin(th), np.cos(th), zero], -1)       # horizontal look direction
    right = np.stack([np.cos(th), -np.sin(th), zero], -1)
    down = np.stack([zero, zero, -np.ones_like(th)], -1)
    z = np.cos(p)[..., None] * fwd + np.sin(p)[..., None] * down
    y0 = -np.sin(p)[..., None] * fwd + np.cos(p)[..., None] * down
    x = np.cos(r)[..., None] * right + np.sin(r)[..., None] * y0
    y = -np.sin(r)[..., None] * right + np.cos(r)[..., None] * y0
    return np.stack([x, y, z], -1)


def pixel_to_ground(u, v, K: Intrinsics, altitude, pitch_deg, heading_deg=0.0, roll_deg=0.0):
    """Image point -> point on the sea plane, as (east, north) metres from below the camera.

    Returns NaN for rays that do not hit the water in front of the camera (at or above the horizon).
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    d_cam = np.stack(np.broadcast_arrays((u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)), -1)
    M = camera_axes(heading_deg, pitch_deg, roll_deg)
    d = np.einsum("...ij,...j->...i", M, d_cam)
    down = -d[..., 2]
    h = np.asarray(altitude, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(down > 1e-12, h / down, np.nan)
    return t * d[..., 0], t * d[..., 1]


def world_to_pixel(points_enu, K: Intrinsics, altitude, pitch_deg, heading_deg=0.0, roll_deg=0.0):
    """ENU points (..., 3) in metres -> (u, v, depth). ``depth <= 0`` means behind the camera."""
    P = np.asarray(points_enu, dtype=np.float64)
    h = np.asarray(altitude, dtype=np.float64)
    rel = P - np.stack(np.broadcast_arrays(np.zeros_like(h), np.zeros_like(h), h), -1)
    M = camera_axes(heading_deg, pitch_deg, roll_deg)
    pc = np.einsum("...ji,...j->...i", M, rel)      # M^T @ rel
    z = pc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K.fx * pc[..., 0] / z + K.cx
        v = K.fy * pc[..., 1] / z + K.cy
    return u, v, z


def ground_to_pixel(east, north, K: Intrinsics, altitude, pitch_deg, heading_deg=0.0, roll_deg=0.0):
    """Sea-plane point (east, north) in metres -> (u, v, depth)."""
    e, n = np.broadcast_arrays(np.asarray(east, dtype=np.float64), np.asarray(north, dtype=np.float64))
    return world_to_pixel(np.stack([e, n, np.zeros_like(e)], -1), K, altitude, pitch_deg, heading_deg, roll_deg)


def relative_to_enu(x_right, y_forward, camera_heading_deg):
    """Paper eq. (1): rotate camera-relative ground offsets into east/north.

    The paper writes ``[x_r, y_r] = R(theta) [x, y]`` with a counter-clockwise angle theta; with a
    compass heading (clockwise) that is ``theta = -camera_heading``, x = right, y = forward.
    """
    th = -np.deg2rad(np.asarray(camera_heading_deg, dtype=np.float64))
    x = np.asarray(x_right, dtype=np.float64)
    y = np.asarray(y_forward, dtype=np.float64)
    return np.cos(th) * x - np.sin(th) * y, np.sin(th) * x + np.cos(th) * y


def offset_to_gps(lat_deg, lon_deg, east_m, north_m):
    """Paper eqs. (2)-(3): flat-earth offset in metres -> GPS degrees (R = 6378137 m)."""
    lat = np.asarray(lat_deg, dtype=np.float64)
    lat_o = lat + np.asarray(north_m, dtype=np.float64) / EARTH_RADIUS_M * 180.0 / np.pi
    lon_o = np.asarray(lon_deg, dtype=np.float64) + (np.asarray(east_m, dtype=np.float64) / EARTH_RADIUS_M
                                                     * 180.0 / np.pi / np.cos(np.deg2rad(lat)))
    return lat_o, lon_o


def gps_to_offset(lat0_deg, lon0_deg, lat_deg, lon_deg):
    """Inverse of :func:`offset_to_gps`: (east, north) metres of a GPS point from a reference."""
    lat0 = np.asarray(lat0_deg, dtype=np.float64)
    north = (np.asarray(lat_deg, dtype=np.float64) - lat0) * np.pi / 180.0 * EARTH_RADIUS_M
    east = ((np.asarray(lon_deg, dtype=np.float64) - np.asarray(lon0_deg, dtype=np.float64))
            * np.pi / 180.0 * EARTH_RADIUS_M * np.cos(np.deg2rad(lat0)))
    return east, north
