"""The ray-relative labels of the single-image models (baselines/viewpoint.py)."""

import numpy as np
import pytest

from boatbench.baselines import so3_grid
from boatbench.baselines import viewpoint as vp
from boatbench.camera import Intrinsics, ground_to_pixel
from boatbench.rotations import viewpoint_to_rotation

K = Intrinsics.from_fov(960, 540, 80.0)


def _boxes_at(u, v, side=20.0):
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    return np.stack([u - side / 2, v - side / 2, np.full(u.shape, side), np.full(u.shape, side)], -1)


def _angle_err(a, b):
    return np.abs(np.mod(np.asarray(a) - b + 180.0, 360.0) - 180.0)


def test_centred_box_gives_the_pascal3d_rotation():
    rng = np.random.default_rng(0)
    n = 200
    yaw, pitch, roll = rng.uniform(0, 360, n), rng.uniform(-5, 90, n), rng.uniform(-10, 10, n)
    W = vp.view_rotations_from(K, _boxes_at(np.full(n, K.cx), np.full(n, K.cy)), pitch, roll)
    np.testing.assert_allclose(vp.label_rotations(yaw, W), viewpoint_to_rotation(yaw, pitch, roll), atol=1e-12)


def test_level_camera_box_on_the_horizon_row_turns_yaw_by_the_bearing():
    """A USV camera (pitch 0, roll 0): a boat at bearing alpha right of the optical axis is seen
    from a ray turned by alpha, so its ray-relative azimuth is yaw - alpha."""
    u = np.linspace(0, 960, 41)
    W = vp.view_rotations_from(K, _boxes_at(u, np.full_like(u, K.cy)), np.zeros_like(u), np.zeros_like(u))
    alpha = np.rad2deg(np.arctan2(u - K.cx, K.fx))
    yaw = np.full_like(u, 90.0)
    np.testing.assert_allclose(vp.label_rotations(yaw, W), viewpoint_to_rotation(yaw - alpha, 0.0, 0.0), atol=1e-12)
    assert alpha.min() < -39 and alpha.max() > 39      # up to 40 degrees at the edges of an 80-degree image


def test_labels_are_rotations_and_yaw_round_trips():
    rng = np.random.default_rng(1)
    n = 500
    yaw, pitch, roll = rng.uniform(0, 360, n), rng.uniform(-5, 90, n), rng.uniform(-10, 10, n)
    W = vp.view_rotations_from(K, _boxes_at(rng.uniform(0, 960, n), rng.uniform(0, 540, n)), pitch, roll)
    R = vp.label_rotations(yaw, W)
    np.testing.assert_allclose(np.swapaxes(R, -1, -2) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    assert _angle_err(vp.yaw_of(R, W), yaw).max() < 1e-9
    # the flipped crop's label is a rotation whose ray-relative azimuth is mirrored
    Rm = vp.mirror(R)
    np.testing.assert_allclose(np.linalg.det(Rm), 1.0, atol=1e-12)


def test_bow_direction_in_the_image_matches_the_label():
    """Project a boat's bow with the real pinhole camera and with the label seen from the ray
    camera: the image direction of the bow agrees (to the small foreshortening of an off-axis
    crop), wherever the boat is in the image and however the camera is pitched; the camera-frame
    label (azimuth = yaw) does not for off-centre boats of a level camera."""
    from boatbench.camera import pixel_to_ground

    rng = np.random.default_rng(2)
    worst_ray, worst_camera = 0.0, 0.0
    for _ in range(300):
        pitch = rng.uniform(0.0, 30.0)
        alt = rng.uniform(2.0, 50.0)
        u, v = rng.uniform(50, 910), rng.uniform(300, 530)
        e, nn = pixel_to_ground(u, v, K, alt, pitch)
        if not np.isfinite(e) or np.hypot(e, nn) > 300:
            continue
        yaw = rng.uniform(0, 360)
        heading = np.deg2rad(yaw + 180.0)
        step = 0.5
        ue, ve, _ = ground_to_pixel(e + step * np.sin(heading), nn + step * np.cos(heading), K, alt, pitch)
        us, vs, _ = ground_to_pixel(e - step * np.sin(heading), nn - step * np.cos(heading), K, alt, pitch)
        true_dir = np.rad2deg(np.arctan2(-(ve - vs), ue - us))          # image angle, y up
        if np.hypot(ue - us, ve - vs) < 0.5:
            continue                                                   # bow points at the camera
        W = vp.view_rotations_from(K, _boxes_at([u], [v], 1e-6), [pitch], [0.0])

        def image_dir(R):
            b = R[0] @ vp.BOW                                          # bow in GL camera axes
            return np.rad2deg(np.arctan2(b[1], b[0]))

        worst_ray = max(worst_ray, float(_angle_err(image_dir(vp.label_rotations([yaw], W)), true_dir)))
        worst_camera = max(worst_camera, float(_angle_err(image_dir(viewpoint_to_rotation([yaw], pitch, 0.0)),
                                                          true_dir)))
    assert worst_ray < 12.0
    assert worst_camera > 25.0


def test_grid_yaws_agree_with_yaw_of():
    rng = np.random.default_rng(3)
    G = so3_grid.so3_grid(1)
    W = vp.view_rotations_from(K, _boxes_at(rng.uniform(0, 960, 4), rng.uniform(0, 540, 4)),
                               rng.uniform(0, 90, 4), rng.uniform(-5, 5, 4))
    gy = vp.grid_yaws(G, W)
    assert gy.shape == (4, len(G))
    assert _angle_err(gy, vp.yaw_of(G[None], W[:, None])).max() < 1e-9


def test_per_view_yaw_histogram():
    level = 2
    G = so3_grid.so3_grid(level)
    spacing = so3_grid.yaw_spacing_deg(so3_grid.grid_yaw_deg(level))
    rng = np.random.default_rng(4)
    p = rng.dirichlet(np.ones(len(G)), 3)
    # with the grid's own yaws it is the fixed marginal
    same = np.broadcast_to(so3_grid.grid_yaw_deg(level), p.shape)
    np.testing.assert_allclose(so3_grid.yaw_histogram(p, same, 72, spacing), so3_grid.yaw_marginal(p, so3_grid.grid_yaw_deg(level)),
                               atol=1e-12)
    # through real views: mass kept, a uniform grid distribution stays near-uniform in yaw
    W = vp.view_rotations_from(K, _boxes_at(rng.uniform(0, 960, 8), rng.uniform(0, 540, 8)),
                               rng.uniform(0, 90, 8), rng.uniform(-10, 10, 8))
    uni = np.full((8, len(G)), 1.0 / len(G))
    h = so3_grid.yaw_histogram(uni, vp.grid_yaws(G, W), 72, spacing)
    np.testing.assert_allclose(h.sum(axis=1), 1.0, atol=1e-12)
    assert h.max() / h.min() < 1.35
    # a point mass lands at its yaw
    one = np.zeros((1, len(G)))
    one[0, 17] = 1.0
    h1 = so3_grid.yaw_histogram(one, vp.grid_yaws(G, W[:1]), 72, spacing)
    centre = np.sum(h1[0] * np.exp(1j * np.deg2rad(np.arange(72) * 5.0)))
    assert _angle_err(np.rad2deg(np.angle(centre)), vp.grid_yaws(G, W[:1])[0, 17]) < 1.0


@pytest.mark.parametrize("pitch", [90.0, 89.999])
def test_no_singularity_looking_straight_down(pitch):
    """At nadir PASCAL3D+'s azimuth and theta couple; the bow direction does not."""
    rng = np.random.default_rng(5)
    n = 100
    yaw = rng.uniform(0, 360, n)
    W = vp.view_rotations_from(K, _boxes_at(rng.uniform(0, 960, n), rng.uniform(0, 540, n)),
                               np.full(n, pitch), np.zeros(n))
    assert _angle_err(vp.yaw_of(vp.label_rotations(yaw, W), W), yaw).max() < 1e-9


def test_flip_augmentation_mirrors_the_label():
    """A horizontally flipped crop gets MIRROR R MIRROR: for a centred box yaw -> 360 - yaw."""
    import torch

    from boatbench.baselines.crops import augment

    n = 64
    rng = np.random.default_rng(6)
    yaw = rng.uniform(0, 360, n)
    W = vp.view_rotations_from(K, _boxes_at(np.full(n, K.cx), np.full(n, K.cy)), np.full(n, 20.0), np.zeros(n))
    R = vp.label_rotations(yaw, W)
    images = torch.from_numpy(rng.integers(0, 255, (n, 8, 8, 3), dtype=np.uint8))
    out, R2 = augment(images, R, torch.Generator().manual_seed(0), jitter=0.0, shift=0, flip=True)
    flipped = (out.numpy() != images.numpy()).any(axis=(1, 2, 3))
    assert 0 < flipped.sum() < n
    np.testing.assert_array_equal(out.numpy()[flipped], images.numpy()[flipped][:, :, ::-1])
    got = vp.yaw_of(R2.numpy(), W)
    assert _angle_err(got[flipped], 360.0 - yaw[flipped]).max() < 1e-9
    assert _angle_err(got[~flipped], yaw[~flipped]).max() < 1e-9
