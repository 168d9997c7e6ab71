"""The equivolumetric SO(3) grid, its density and the yaw marginal."""

import numpy as np
import pytest

from boatbench.baselines import so3_grid as G
from boatbench.rotations import geodesic_distance_deg, viewpoint_to_rotation


@pytest.mark.parametrize("level", [0, 1, 2])
def test_grid_size_and_rotations(level):
    R = G.so3_grid(level)
    assert R.shape == (72 * 8 ** level, 3, 3)                       # 72, 576, 4608
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)


def test_healpix_ring_centres():
    # nside = 1: 12 pixels on three rings z = 2/3, 0, -2/3, four each (HEALPix base resolution).
    v = G.healpix_ring_vectors(1)
    assert v.shape == (12, 3)
    assert np.allclose(np.sort(np.round(v[:, 2], 12)), np.repeat([-2 / 3, 0, 2 / 3], 4))
    # Equal area: for any nside the z of the pixel centres is symmetric and the centres average to 0.
    for nside in (2, 4):
        v = G.healpix_ring_vectors(nside)
        assert v.shape == (12 * nside ** 2, 3)
        assert np.allclose(np.linalg.norm(v, axis=1), 1.0)
        assert np.allclose(v.mean(0), 0.0, atol=1e-12)
        # Equal-area cells: the fraction of centres with z > t matches the cap area (1 - t) / 2.
        for t in (0.5, 0.0, -0.5):
            assert abs(np.mean(v[:, 2] > t) - (1 - t) / 2) < 1.5 / nside ** 2 / 2


def test_grid_is_near_uniform():
    R = G.so3_grid(1)
    # The Haar mean of a rotation matrix is the zero matrix; a uniform grid's mean is ~0.
    assert np.abs(R.mean(0)).max() < 1e-12
    # Nearest-neighbour geodesic distances are all of one scale (spread small).
    d = geodesic_distance_deg(R[:, None], R[None, :])
    np.fill_diagonal(d, np.inf)
    nn = d.min(1)
    assert nn.max() / nn.min() < 2.0
    assert 15.0 < np.median(nn) < 40.0                               # 576 cells of pi^2 / 576 volume each
    # Every rotation of SO(3) is close to some grid point (covering radius).
    rng = np.random.default_rng(0)
    Q = G.random_rotations(200, rng)
    cover = geodesic_distance_deg(Q[:, None], R[None, :]).min(1)
    assert cover.max() < 45.0


def test_density_integrates_to_one():
    rng = np.random.default_rng(1)
    for level in (1, 2):
        N = G.grid_size(level)
        p = rng.random(N)
        p /= p.sum()
        dens = G.density(p)
        # Each cell has volume pi^2 / N: the integral of the density is sum(dens * pi^2 / N) = 1.
        assert np.isclose(np.sum(dens * np.pi ** 2 / N), 1.0)
        # Uniform distribution: density 1 / pi^2 everywhere.
        assert np.allclose(G.density(np.full(N, 1.0 / N)), 1.0 / np.pi ** 2)


def test_yaw_marginal():
    for level in (2, 3):
        yaw = G.grid_yaw_deg(level)
        N = yaw.size
        # Uniform on SO(3) -> uniform over the 72 yaw bins (no empty bins despite 7.5 / 15 deg lattice).
        m = G.yaw_marginal(np.full(N, 1.0 / N), yaw, 72)
        assert np.allclose(m, 1.0 / 72, atol=1e-12)
    # All mass at one grid rotation of yaw 45: the marginal is centred on 45 deg (bin 9).
    yaw = G.grid_yaw_deg(3)
    R = G.so3_grid(3)
    target = viewpoint_to_rotation(45.0, 30.0, 0.0)
    i = int(np.argmin(geodesic_distance_deg(R, target)))
    p = np.zeros(yaw.size)
    p[i] = 1.0
    m = G.yaw_marginal(p, yaw, 72)
    assert np.isclose(m.sum(), 1.0)
    assert np.argmax(m) == round(yaw[i] / 5) % 72
    centres = np.arange(72) * 5.0
    mean = np.rad2deg(np.arctan2((m * np.sin(np.deg2rad(centres))).sum(), (m * np.cos(np.deg2rad(centres))).sum()))
    assert abs(mean - yaw[i]) < 1e-6
    # Hard binning: the whole mass in the bin containing the yaw.
    h = G.yaw_marginal(p, yaw, 72, mode="hard")
    assert h.max() == 1.0 and np.argmax(h) == int(np.floor(yaw[i] / 5 + 0.5)) % 72


def test_grid_yaw_matches_viewpoint():
    from boatbench.rotations import rotation_to_viewpoint

    az, _, _ = rotation_to_viewpoint(G.so3_grid(2))
    assert np.allclose(az, G.grid_yaw_deg(2))
    assert G.yaw_spacing_deg(az) == pytest.approx(15.0)
