"""How the camera sees a box: the rotation that the single-image models learn, and back to yaw.

A crop shows the boat as seen along the ray through the crop's centre, not along the optical
axis: a boat at the edge of a 90-degree USV image is seen 45 degrees off its camera-relative
``yaw``. The models therefore learn the *ray-relative* (allocentric) rotation and the yaw is
recovered with the box's geometry afterwards, as in Mousavian et al. (CVPR 2017) and
Kundu et al. (3D-RCNN, CVPR 2018).

Frames (all rotations are 3 x 3 matrices, degrees at the edges):

* the **level frame**: east-north-up with north turned to the camera heading (so the compass
  heading of a bow in it is ``yaw + 180``, the formula of docs/conventions.md with ``camera_heading = 0``);
* the **boat**: PASCAL3D+ object axes (x to port, y aft, z up), ``boat_rotation(yaw)`` maps
  them into the level frame for a level boat;
* the **ray camera** of a box: the real camera turned by the smallest rotation that takes its
  optical axis onto the ray through the box centre (a crop is, to first order, that camera's
  view: no in-plane twist), with OpenGL axes (x right, y up, z towards the viewer) as
  :func:`boatbench.rotations.viewpoint_to_rotation` uses. ``view_rotations`` gives ``W`` (ray
  camera -> level frame) from the intrinsics, the box and the frame's gimbal pitch and roll.

The label of a box is ``R = W^T @ boat_rotation(yaw)`` (boat -> ray camera); for a box at the
image centre of a camera with zero roll it equals PASCAL3D+'s ``viewpoint_to_rotation(yaw,
pitch, 0)``. A predicted ``R`` goes back to yaw by ``yaw_of(R, W)``: the compass direction of the
bow ``W @ R @ (0, -1, 0)`` minus 180. Unlike the PASCAL3D+ angles this has no singularity when
the camera looks straight down.
"""

from __future__ import annotations

import numpy as np

from boatbench.camera import Intrinsics, camera_axes
from boatbench.rotations import rotation_about_z

#: OpenCV camera axes (x right, y down, z forward) -> OpenGL (x right, y up, z backward).
GL_FROM_CV = np.diag([1.0, -1.0, -1.0])
#: Boat axes -> level frame for a boat heading along the level frame's north (yaw 180).
BOAT_AXES = np.diag([-1.0, -1.0, 1.0])
#: The bow in boat axes.
BOW = np.array([0.0, -1.0, 0.0])
#: A horizontal flip of the crop: x -> -x in the ray camera and port <-> starboard on the boat.
MIRROR = np.diag([-1.0, 1.0, 1.0])


def boat_rotation(yaw_deg) -> np.ndarray:
    """Level boat with camera-relative ``yaw`` -> rotation (..., 3, 3) boat axes -> level frame."""
    heading = np.deg2rad(np.asarray(yaw_deg, dtype=np.float64) + 180.0)
    return rotation_about_z(-heading) @ BOAT_AXES


def ray_turn(d_cam: np.ndarray) -> np.ndarray:
    """Smallest rotations (N, 3, 3) taking the optical axis (0, 0, 1) onto the unit rays ``d_cam``."""
    d = d_cam / np.linalg.norm(d_cam, axis=-1, keepdims=True)
    k = np.stack([-d[:, 1], d[:, 0], np.zeros(len(d))], -1)          # (0, 0, 1) x d
    c = d[:, 2]
    kx = np.zeros((len(d), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2] = -k[:, 2], k[:, 1]
    kx[:, 1, 0], kx[:, 1, 2] = k[:, 2], -k[:, 0]
    kx[:, 2, 0], kx[:, 2, 1] = -k[:, 1], k[:, 0]
    return np.eye(3) + kx + (kx @ kx) / (1.0 + c)[:, None, None]


def view_rotations_from(K: Intrinsics, bbox, pitch_deg, roll_deg) -> np.ndarray:
    """``W`` (N, 3, 3): ray camera (OpenGL axes) -> level frame, for boxes (N, 4) xywh in pixels."""
    bbox = np.asarray(bbox, dtype=np.float64).reshape(-1, 4)
    n = bbox.shape[0]
    u = bbox[:, 0] + bbox[:, 2] / 2.0
    v = bbox[:, 1] + bbox[:, 3] / 2.0
    d_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(n)], -1)
    M = camera_axes(np.zeros(n), np.broadcast_to(pitch_deg, (n,)), np.broadcast_to(roll_deg, (n,)))
    return M @ ray_turn(d_cam) @ GL_FROM_CV


def view_rotations(video, frame, bbox, default_pitch: float = 30.0, default_hfov: float = 60.0) -> np.ndarray:
    """``W`` (N, 3, 3) for boxes (N, 4) xywh in frames ``frame`` (N,) of ``video``.

    Uses the video's intrinsics (else a ``default_hfov`` pinhole) and the frame's recorded
    ``gimbal_pitch`` (NaN or missing -> ``default_pitch``) and ``gimbal_roll`` (NaN -> 0).
    """
    frame = np.asarray(frame, dtype=np.int64)
    info = video.info
    K = info.camera or Intrinsics.from_fov(max(info.width, 1), max(info.height, 1), default_hfov)
    rows = video.frames.row_of(frame)

    def col(name):
        c = video.frames.column(name)
        return np.where(rows >= 0, c[np.maximum(rows, 0)] if len(c) else np.nan, np.nan)

    pitch = np.nan_to_num(col("gimbal_pitch"), nan=default_pitch)
    roll = np.nan_to_num(col("gimbal_roll"), nan=0.0)
    return view_rotations_from(K, bbox, pitch, roll)


def label_rotations(yaw_deg, W) -> np.ndarray:
    """Training targets (N, 3, 3): boat -> ray camera, ``W^T @ boat_rotation(yaw)``."""
    return np.swapaxes(W, -1, -2) @ boat_rotation(yaw_deg)


def yaw_of(R, W) -> np.ndarray:
    """Camera-relative yaw in [0, 360) of boat -> ray camera rotations ``R`` (..., 3, 3) seen through ``W``."""
    bow = np.einsum("...ij,...jk,k->...i", W, R, BOW)
    return np.mod(np.rad2deg(np.arctan2(bow[..., 0], bow[..., 1])) - 180.0, 360.0)


def grid_yaws(grid, W) -> np.ndarray:
    """Yaw (B, G) in degrees of every grid rotation (G, 3, 3) seen through each view ``W`` (B, 3, 3)."""
    bow_grid = np.asarray(grid, dtype=np.float64) @ BOW                   # (G, 3) bow in ray camera
    bow = np.einsum("bij,gj->bgi", np.asarray(W, dtype=np.float64), bow_grid)
    return np.mod(np.rad2deg(np.arctan2(bow[..., 0], bow[..., 1])) - 180.0, 360.0)


def mirror(R) -> np.ndarray:
    """The label of a horizontally flipped crop: ``MIRROR @ R @ MIRROR`` (a rotation again)."""
    return MIRROR @ R @ MIRROR

