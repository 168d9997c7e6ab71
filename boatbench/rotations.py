"""Rotations for full-pose (SO(3)) evaluation and for the PASCAL3D+ viewpoint convention.

PASCAL3D+ viewpoint angles are degrees at the edges: ``azimuth`` (the same as boatbench's yaw),
``elevation`` (camera above the object's horizontal plane, positive up) and ``theta`` (in-plane
rotation). The rotation is ``R = Rz(theta) @ Rx(elevation - 90deg) @ Rz(-azimuth)`` as in the
Implicit-PDF and Tulsiani-Malik loaders. Arrays broadcast over leading dimensions: shape (..., 3, 3).
"""

from __future__ import annotations

import numpy as np


def _stacked(rows) -> np.ndarray:
    return np.stack([np.stack(r, -1) for r in rows], -2)


def rotation_about_x(angle_rad) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about the x axis by ``angle_rad`` (radians, counter-clockwise)."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s, z, o = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return _stacked([[o, z, z], [z, c, -s], [z, s, c]])


def rotation_about_y(angle_rad) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about the y axis by ``angle_rad`` (radians, counter-clockwise)."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s, z, o = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return _stacked([[c, z, s], [z, o, z], [-s, z, c]])


def rotation_about_z(angle_rad) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about the z axis by ``angle_rad`` (radians, counter-clockwise)."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s, z, o = np.cos(a), np.sin(a), np.zeros_like(a), np.ones_like(a)
    return _stacked([[c, -s, z], [s, c, z], [z, z, o]])


def viewpoint_to_rotation(azimuth_deg, elevation_deg, theta_deg=0.0) -> np.ndarray:
    """PASCAL3D+ (azimuth, elevation, theta) in degrees -> rotation matrices (..., 3, 3)."""
    az, el, th = np.broadcast_arrays(*(np.deg2rad(np.asarray(v, dtype=np.float64))
                                       for v in (azimuth_deg, elevation_deg, theta_deg)))
    return rotation_about_z(th) @ rotation_about_x(el - np.pi / 2.0) @ rotation_about_z(-az)


def rotation_to_viewpoint(R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`viewpoint_to_rotation`: (azimuth in [0,360), elevation in [-90,90], theta).

    Undefined (returns some valid triple) at elevation +-90, where azimuth and theta couple.
    """
    R = np.asarray(R, dtype=np.float64)
    # Row 2 of R is [-sin(b) sin(az), sin(b) cos(az), cos(b)] and column 2 is
    # [sin(th) sin(b), -cos(th) sin(b), cos(b)], with b = elevation - 90deg in [-180, 0] (sin b <= 0).
    az = np.arctan2(R[..., 2, 0], -R[..., 2, 1])
    th = np.arctan2(-R[..., 0, 2], R[..., 1, 2])
    el = np.pi / 2.0 - np.arccos(np.clip(R[..., 2, 2], -1.0, 1.0))
    az_deg = np.mod(np.rad2deg(az), 360.0)
    return az_deg, np.rad2deg(el), np.rad2deg(th)


def geodesic_distance_deg(R1: np.ndarray, R2: np.ndarray) -> np.ndarray:
    """Geodesic angle between rotations, ``arccos(clip((trace(R1 R2^T) - 1) / 2, -1, 1))``, degrees."""
    R1 = np.asarray(R1, dtype=np.float64)
    R2 = np.asarray(R2, dtype=np.float64)
    tr = np.einsum("...ij,...ij->...", R1, R2)   # trace(R1 @ R2.T)
    return np.rad2deg(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))
