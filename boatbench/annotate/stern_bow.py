"""Yaw from two clicks (stern, then bow) and back: the arrow a yaw makes in the image.

Both clicks are back-projected onto the sea plane through :func:`boatbench.camera.pixel_to_ground`
(so a camera pitched towards the horizon foreshortens nothing: the direction is measured on the
water, in metres), the stern -> bow direction gives the bow's heading relative to the camera's
heading, and :func:`boatbench.angles.heading_to_yaw` turns that into boatbench's yaw (degrees,
[0, 360), docs/conventions.md: 0 = bow towards the camera, 90 = port side seen, 180 = stern seen).
The camera heading cancels (the yaw is camera-relative), and so does the altitude (it only scales
the ground plane); the pitch, the roll and the intrinsics do not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from boatbench.angles import heading_to_yaw, yaw_to_heading
from boatbench.camera import Intrinsics, ground_to_pixel, pixel_to_ground
from boatbench.errors import InputError

#: Horizontal field of view assumed when a video has no intrinsics (degrees), as ``baseline predict``.
DEFAULT_HFOV_DEG = 60.0
#: Pitch assumed when a frame has no camera metadata and the user set none (degrees, positive down).
DEFAULT_PITCH_DEG = 90.0


@dataclass(frozen=True)
class FrameCamera:
    """The camera of one frame: intrinsics (pixels), pitch and roll (degrees), compass heading of
    the camera (degrees, NaN = unknown; only for the world ``heading`` of a label)."""

    K: Intrinsics
    pitch: float
    roll: float = 0.0
    heading: float = float("nan")


def yaw_from_clicks(stern, bow, cam: FrameCamera) -> float:
    """Yaw in degrees [0, 360) of a boat whose stern and bow are at the pixels ``stern``, ``bow``."""
    u = np.array([stern[0], bow[0]], dtype=np.float64)
    v = np.array([stern[1], bow[1]], dtype=np.float64)
    east, north = pixel_to_ground(u, v, cam.K, 1.0, cam.pitch, 0.0, cam.roll)
    if not np.isfinite(east).all():
        raise InputError(f"a click at or above the horizon has no point on the water (camera pitch {cam.pitch:g} deg): "
                         "click the stern and the bow where the hull meets the water", pointer="yaw")
    de, dn = float(east[1] - east[0]), float(north[1] - north[0])
    if np.hypot(de, dn) < 1e-9 or np.hypot(u[1] - u[0], v[1] - v[0]) < 1.0:
        raise InputError("stern and bow clicks are at the same point", pointer="yaw")
    relative_heading = np.rad2deg(np.arctan2(de, dn))       # compass, relative to the camera heading
    return float(heading_to_yaw(relative_heading, 0.0))


def world_heading(yaw: float, cam: FrameCamera) -> float:
    """Compass heading of the bow (degrees) for ``yaw``; NaN when the camera heading is unknown."""
    if not np.isfinite(cam.heading) or not np.isfinite(yaw):
        return float("nan")
    return float(yaw_to_heading(yaw, cam.heading))


def yaw_arrow(bbox, yaw: float, cam: FrameCamera) -> list[float]:
    """Arrow ``[x0, y0, x1, y1]`` (pixels) stern -> bow through the box centre for ``yaw``.

    The bow direction is laid on the water at the box's centre and projected back into the image;
    where the centre is at or above the horizon, the top-down reading ``(-sin yaw, cos yaw)`` is
    drawn instead. The arrow spans 90 % of the box along that direction, shortened by the
    foreshortening of the bow direction against the beam direction (so at a low camera a boat
    heading at or away from it gets a short arrow).
    """
    x, y, w, h = (float(t) for t in bbox)
    cu, cv = x + w / 2.0, y + h / 2.0
    e, n = pixel_to_ground(cu, cv, cam.K, 1.0, cam.pitch, 0.0, cam.roll)
    d, shrink = None, 1.0
    if np.isfinite(e) and np.isfinite(n):
        rh = np.deg2rad(yaw_to_heading(yaw, 0.0))
        step = 1e-3 * max(1.0, float(np.hypot(e, n)))
        ends = [(np.sin(rh), np.cos(rh)), (np.cos(rh), -np.sin(rh))]       # bow direction, beam direction
        u1, v1, depth = ground_to_pixel(e + step * np.array([p[0] for p in ends]),
                                        n + step * np.array([p[1] for p in ends]), cam.K, 1.0, cam.pitch, 0.0,
                                        cam.roll)
        vec = np.stack([u1 - cu, v1 - cv], -1)
        lengths = np.hypot(vec[:, 0], vec[:, 1])
        if (depth > 0).all() and np.isfinite(vec).all() and lengths[0] > 1e-12:
            d = vec[0] / lengths[0]
            # foreshortening: a bow pointing at or away from a low camera draws a short arrow
            shrink = float(lengths[0] / max(lengths[0], lengths[1]))
    if d is None:
        r = np.deg2rad(yaw)
        d = np.array([-np.sin(r), np.cos(r)])
    reach = min(w / 2.0 / max(abs(d[0]), 1e-9), h / 2.0 / max(abs(d[1]), 1e-9)) * 0.9
    reach = max(reach * shrink, 6.0)
    return [cu - reach * d[0], cv - reach * d[1], cu + reach * d[0], cv + reach * d[1]]
