"""Angles on the circle, in degrees (the unit of every file and result).

Conventions (docs/conventions.md):

* ``yaw`` is camera-relative in [0, 360), PASCAL3D+ azimuth: 0 = bow towards the camera,
  90 = port side faces the camera (bow image-left), 180 = stern towards the camera.
* ``heading`` is the compass heading of the bow, clockwise from north, in [0, 360):
  ``heading = (camera_heading + 180 + yaw) mod 360``.
* yaw error: ``d = |a - b| mod 360; err = min(d, 360 - d)`` in [0, 180].

All functions take scalars or numpy arrays and broadcast.
"""

from __future__ import annotations

import numpy as np

FULL_TURN = 360.0


def wrap_deg(a):
    """Wrap degrees into [0, 360). NaN stays NaN."""
    out = np.mod(np.asarray(a, dtype=np.float64), FULL_TURN)
    # np.mod(-1e-17, 360) == 360.0 in floating point: fold that back to 0.
    out = np.where(out >= FULL_TURN, 0.0, out)
    return out if np.ndim(out) else float(out)


def wrap_deg_signed(a):
    """Wrap degrees into [-180, 180)."""
    out = np.mod(np.asarray(a, dtype=np.float64) + 180.0, FULL_TURN) - 180.0
    out = np.where(out >= 180.0, out - FULL_TURN, out)
    return out if np.ndim(out) else float(out)


def yaw_error_deg(a, b):
    """Absolute angular difference in degrees, in [0, 180]. NaN if either is NaN."""
    # the difference is >= 0, where C's fmod and the floored modulo agree bit for bit (fmod: half the time)
    d = np.fmod(np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)), FULL_TURN)
    out = np.minimum(d, FULL_TURN - d)
    return out if np.ndim(out) else float(out)


def yaw_to_heading(yaw, camera_heading):
    """Camera-relative yaw -> compass heading of the bow (degrees)."""
    return wrap_deg(np.asarray(camera_heading, dtype=np.float64) + 180.0 + np.asarray(yaw, dtype=np.float64))


def heading_to_yaw(heading, camera_heading):
    """Compass heading of the bow -> camera-relative yaw (degrees)."""
    return wrap_deg(np.asarray(heading, dtype=np.float64) - np.asarray(camera_heading, dtype=np.float64) - 180.0)


def circular_mean_deg(angles, weights=None, axis=None):
    """Weighted circular mean in degrees, in [0, 360). NaN where the resultant is zero or empty."""
    a = np.deg2rad(np.asarray(angles, dtype=np.float64))
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=np.float64)
    s = np.sum(w * np.sin(a), axis=axis)
    c = np.sum(w * np.cos(a), axis=axis)
    r = np.hypot(s, c)
    mean = np.rad2deg(np.arctan2(s, c))
    out = np.where(r > 1e-12, wrap_deg(mean), np.nan)
    return out if np.ndim(out) else float(out)


def interpolate_yaw_deg(a, b, t):
    """Interpolate from ``a`` to ``b`` along the shorter arc; ``t`` in [0, 1]."""
    return wrap_deg(np.asarray(a, dtype=np.float64) + np.asarray(t, dtype=np.float64) * wrap_deg_signed(
        np.asarray(b, dtype=np.float64) - np.asarray(a, dtype=np.float64)))


# --- yaw bins (the ``yaw_probs`` of submissions) -------------------------------------------------

def bin_centers_deg(yaw_bins: int) -> np.ndarray:
    """Centres of ``yaw_bins`` equal bins; bin i is centred at ``i * 360 / yaw_bins``."""
    return np.arange(yaw_bins, dtype=np.float64) * (FULL_TURN / yaw_bins)


def yaw_to_bin(yaw, yaw_bins: int):
    """Index of the bin containing ``yaw`` (bin i covers centre +- half a bin width)."""
    width = FULL_TURN / yaw_bins
    idx = np.floor(wrap_deg(np.asarray(yaw, dtype=np.float64) + width / 2.0) / width).astype(np.int64)
    return np.mod(idx, yaw_bins)


def log_density_per_radian(prob_of_bin, yaw_bins: int):
    """Log density (nats per radian) of a piecewise-constant distribution: ``log(p * B / 2pi)``."""
    with np.errstate(divide="ignore"):
        return np.log(np.asarray(prob_of_bin, dtype=np.float64) * yaw_bins / (2.0 * np.pi))


def distribution_mode_deg(probs: np.ndarray) -> np.ndarray:
    """Mode of binned distributions (..., B) in degrees, refined below the bin width.

    The argmax bin, shifted by the vertex of the parabola through the log-probabilities of it and
    its two neighbours (exact for a Gaussian-shaped peak), at most half a bin.
    """
    p = np.asarray(probs, dtype=np.float64)
    B = p.shape[-1]
    top = np.argmax(p, axis=-1)
    lg = np.log(np.maximum(p, 1e-300))
    l0 = np.take_along_axis(lg, top[..., None], -1)[..., 0]
    lm = np.take_along_axis(lg, ((top - 1) % B)[..., None], -1)[..., 0]
    lp = np.take_along_axis(lg, ((top + 1) % B)[..., None], -1)[..., 0]
    den = lm - 2.0 * l0 + lp
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(den < -1e-12, 0.5 * (lm - lp) / den, 0.0)
    off = np.clip(np.nan_to_num(off), -0.5, 0.5)
    return wrap_deg((top + off) * (360.0 / B))
