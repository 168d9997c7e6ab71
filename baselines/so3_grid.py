"""Equivolumetric grids on SO(3) and the yaw marginal of a distribution over them.

The grid follows Implicit-PDF (Murphy et al. 2021, after Yershova et al. 2010): HEALPix pixel
centres on the 2-sphere (``12 * 4^L`` points, equal area) give the first two ZYZ Euler angles
(azimuth ``alpha``, polar ``beta``), and ``6 * 2^L`` equally spaced tilts give the third; the
Haar measure in ZYZ Euler angles is ``sin(beta) d alpha d beta d gamma``, so every cell has the same
volume. Level ``L`` has ``72 * 8^L`` rotations: 576 (L=1), 4608 (L=2), 36864 (L=3).

A probability vector ``p`` over a grid of ``N`` rotations is a piecewise-constant density on
SO(3) (total volume ``pi^2`` for the Haar measure normalised as in Implicit-PDF):
``density_i = p_i * N / pi^2``.

Yaw is the PASCAL3D+ azimuth of a rotation (:func:`boatbench.rotations.rotation_to_viewpoint`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from boatbench.rotations import rotation_about_y, rotation_about_z, rotation_to_viewpoint

SO3_VOLUME = np.pi ** 2


def grid_size(level: int) -> int:
    """Number of rotations of the level-``level`` grid: ``72 * 8^level``."""
    return 72 * 8 ** int(level)


def healpix_ring_vectors(nside: int) -> np.ndarray:
    """Unit vectors (12 nside^2, 3) of the HEALPix pixel centres, RING ordering (as healpy's pix2vec)."""
    nside = int(nside)
    npix = 12 * nside * nside
    p = np.arange(npix, dtype=np.int64)
    ncap = 2 * nside * (nside - 1)
    z = np.empty(npix)
    phi = np.empty(npix)

    north = p < ncap
    pn = p[north]
    i = np.floor((1 + np.sqrt(1 + 2 * pn)) / 2).astype(np.int64)     # ring 1 .. nside-1
    j = pn - 2 * i * (i - 1) + 1                                       # 1 .. 4i
    z[north] = 1.0 - i * i / (3.0 * nside * nside)
    phi[north] = (j - 0.5) * np.pi / (2.0 * i)

    eq = (p >= ncap) & (p < npix - ncap)
    pe = p[eq] - ncap
    i = pe // (4 * nside) + nside                                      # ring nside .. 3 nside
    j = pe % (4 * nside) + 1
    s = (i - nside + 1) % 2
    z[eq] = (2 * nside - i) * 2.0 / (3.0 * nside)
    phi[eq] = (j - s / 2.0) * np.pi / (2.0 * nside)

    south = p >= npix - ncap
    ps = npix - p[south]
    i = np.floor((1 + np.sqrt(2 * ps - 1)) / 2).astype(np.int64)
    j = 4 * i + 1 - (ps - 2 * i * (i - 1))
    z[south] = -(1.0 - i * i / (3.0 * nside * nside))
    phi[south] = (j - 0.5) * np.pi / (2.0 * i)

    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


@lru_cache(maxsize=8)
def _grid_cached(level: int) -> np.ndarray:
    nside = 2 ** level
    v = healpix_ring_vectors(nside)
    alpha = np.arctan2(v[:, 1], v[:, 0])
    beta = np.arccos(np.clip(v[:, 2], -1.0, 1.0))
    tilts = np.linspace(0.0, 2.0 * np.pi, 6 * 2 ** level, endpoint=False)
    a = np.repeat(alpha[None], len(tilts), 0).reshape(-1)
    b = np.repeat(beta[None], len(tilts), 0).reshape(-1)
    g = np.repeat(tilts[:, None], len(alpha), 1).reshape(-1)
    R = rotation_about_z(a) @ rotation_about_y(b) @ rotation_about_z(g)
    R.setflags(write=False)
    return R


def so3_grid(level: int) -> np.ndarray:
    """Equivolumetric grid of ``72 * 8^level`` rotation matrices, shape (N, 3, 3), float64 (read-only)."""
    if level < 0:
        raise ValueError(f"grid level must be >= 0, got {level}")
    return _grid_cached(int(level))


@lru_cache(maxsize=8)
def grid_yaw_deg(level: int) -> np.ndarray:
    """Yaw (PASCAL3D+ azimuth, degrees in [0, 360)) of every rotation of the level grid."""
    az, _, _ = rotation_to_viewpoint(so3_grid(level))
    az.setflags(write=False)
    return az


def random_rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` rotations drawn uniformly (Haar) on SO(3), shape (n, 3, 3), via random unit quaternions."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def density(probs, n: int | None = None) -> np.ndarray:
    """Grid probabilities -> density on SO(3) (per unit Haar volume, total ``pi^2``): ``p * N / pi^2``."""
    p = np.asarray(probs, dtype=np.float64)
    return p * (p.shape[-1] if n is None else n) / SO3_VOLUME


def yaw_spacing_deg(yaw_deg) -> float:
    """Spacing of the yaw lattice of a grid (degrees): ``360 / (6 * 2^L)`` for the level-L grid."""
    u = np.unique(np.round(np.mod(np.asarray(yaw_deg, dtype=np.float64), 360.0), 6))
    if u.size < 2:
        return 360.0
    return float(np.min(np.diff(np.r_[u, u[0] + 360.0])))


def yaw_marginal_matrix(yaw_deg, yaw_bins: int = 72, mode: str = "triangle") -> np.ndarray:
    """The (N, yaw_bins) matrix M with ``yaw_marginal(p) == p @ M`` (build once, reuse for many images).

    The grid's yaws lie on a lattice of spacing ``s`` (7.5 deg at L=3), coarser than or not aligned
    with the bins (5 deg for 72 bins). ``mode="triangle"`` (default) spreads each rotation's mass
    as a triangular density of half-width ``s`` around its yaw and integrates it over every bin:
    the triangles of the lattice sum to a constant, so a uniform distribution on SO(3) gives a
    uniform yaw marginal and no bin is left empty. ``mode="hard"`` puts all mass into the bin
    containing the yaw. Every row sums to 1.
    """
    y = np.mod(np.asarray(yaw_deg, dtype=np.float64), 360.0)
    width = 360.0 / yaw_bins
    centres = np.arange(yaw_bins) * width
    rows = np.arange(y.shape[0])
    if mode == "hard":
        M = np.zeros((y.shape[0], yaw_bins))
        M[rows, np.mod(np.floor(y / width + 0.5).astype(np.int64), yaw_bins)] = 1.0
        return M
    if mode != "triangle":
        raise ValueError(f"mode must be 'triangle' or 'hard', got {mode!r}")
    s = min(yaw_spacing_deg(y), 90.0)
    d = np.mod(centres[None, :] - y[:, None] + 180.0, 360.0) - 180.0     # (N, B) signed, degrees
    M = _triangle_cdf(d + width / 2.0, s) - _triangle_cdf(d - width / 2.0, s)
    return M / M.sum(axis=1, keepdims=True)


def _triangle_cdf(x, s):
    """CDF of the triangular density of half-width ``s`` centred at 0 (degrees)."""
    x = np.clip(x / s, -1.0, 1.0)
    return np.where(x < 0, 0.5 * (1 + x) ** 2, 1.0 - 0.5 * (1 - x) ** 2)


def yaw_histogram(probs, yaw_deg, yaw_bins: int = 72, spacing_deg: float = 15.0) -> np.ndarray:
    """Per-row yaw marginals: probabilities (B, N) at yaws (B, N) degrees -> (B, yaw_bins).

    The same triangular spreading as :func:`yaw_marginal_matrix` (half-width ``spacing_deg``, the
    grid's yaw lattice spacing), for yaws that differ per row: the grid seen through each box's
    view (:func:`boatbench.baselines.viewpoint.grid_yaws`). Each row keeps its total mass.
    """
    p = np.asarray(probs, dtype=np.float64)
    y = np.mod(np.asarray(yaw_deg, dtype=np.float64), 360.0)
    B = p.shape[0]
    width = 360.0 / yaw_bins
    s = float(spacing_deg)
    reach = int(np.ceil((s + width / 2.0) / width))
    nearest = np.floor(y / width + 0.5).astype(np.int64)
    out = np.zeros(B * yaw_bins)
    base = (np.arange(B) * yaw_bins)[:, None]
    parts = []
    for k in range(-reach, reach + 1):
        j = nearest + k
        d = j * width - y
        parts.append((j, _triangle_cdf(d + width / 2.0, s) - _triangle_cdf(d - width / 2.0, s)))
    total = sum(w for _, w in parts)
    for j, w in parts:
        out += np.bincount((base + np.mod(j, yaw_bins)).ravel(), (p * w / total).ravel(), B * yaw_bins)
    return out.reshape(B, yaw_bins)


def yaw_marginal(probs, yaw_deg, yaw_bins: int = 72, mode: str = "triangle") -> np.ndarray:
    """Sum grid probabilities (..., N) into ``yaw_bins`` bins centred at ``i * 360 / yaw_bins``.

    ``yaw_deg`` (N,) is the yaw of each grid rotation (:func:`grid_yaw_deg`); see
    :func:`yaw_marginal_matrix` for ``mode``. The result keeps the input's total mass.
    """
    p = np.asarray(probs, dtype=np.float64)
    return p @ yaw_marginal_matrix(yaw_deg, yaw_bins, mode)
