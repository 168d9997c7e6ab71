"""Overlapping pairs, per-frame matching and connected components against simple twins."""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from boatbench.scoring.engine.fast import components
from boatbench.scoring.engine.iou import box_iou
from boatbench.scoring.engine.pairs import FramePairs, match_per_frame

EPS = np.finfo(float).eps


def random_frames(rng, num_frames, grid):
    def boxes(n):
        b = np.c_[rng.uniform(0, 40, (n, 2)), rng.uniform(3, 15, (n, 2))]
        return np.round(b / 5) * 5 + np.r_[0, 0, 5, 5] if grid else b
    n_g, n_p = rng.integers(0, 80, 2)
    return (rng.integers(0, num_frames, n_g), boxes(n_g), rng.integers(0, num_frames, n_p), boxes(n_p))


def naive_match(g_t, g_box, p_t, p_box, num_frames, threshold=0.5):
    """The slow twin: one Hungarian per frame, rows in input order."""
    out = []
    for t in range(num_frames):
        gi, pi = np.flatnonzero(g_t == t), np.flatnonzero(p_t == t)
        if not gi.size or not pi.size:
            continue
        iou = box_iou(g_box[gi], p_box[pi])
        s = iou.copy()
        s[s < threshold - EPS] = 0
        r, c = linear_sum_assignment(-s)
        ok = s[r, c] > EPS
        out += [(gi[i], pi[j], iou[i, j]) for i, j in zip(r[ok], c[ok])]
    return out


@pytest.mark.parametrize("grid", [False, True])
def test_match_per_frame_equals_per_frame_hungarian(grid):
    rng = np.random.default_rng(int(grid))
    for _ in range(60):
        num_frames = int(rng.integers(1, 8))
        args = random_frames(rng, num_frames, grid)
        g, p, s = match_per_frame(*args, num_frames)
        assert list(zip(g.tolist(), p.tolist(), s.tolist())) == naive_match(*args, num_frames)


def test_pairs_hold_every_positive_iou():
    rng = np.random.default_rng(5)
    g_t, g_box, p_t, p_box = random_frames(rng, 4, False)
    fp = FramePairs(g_t, g_box, p_t, p_box, 4, normalised=True)
    dense = box_iou(g_box, p_box) * (g_t[:, None] == p_t[None, :])
    gi, pi = fp.g_order[fp.pair_gt_row], fp.p_order[fp.pair_pred_row]
    assert len(gi) == np.count_nonzero(dense)
    assert np.array_equal(dense[gi, pi], fp.sim)
    assert np.all(np.diff(fp.f) >= 0)
    for t in fp.active_frames:          # HOTA's normalised similarity, frame by frame
        lo, hi = fp.frame_slice(t)
        sim = fp.dense(t, fp.sim, lo, hi)
        denom = sim.sum(0)[None, :] + sim.sum(1)[:, None] - sim
        want = np.where(denom > EPS, sim / np.where(denom > EPS, denom, 1), 0)
        assert np.array_equal(fp.dense(t, fp.simiou, lo, hi), want)


def test_components_equal_scipy():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 300))
        m = int(rng.integers(0, 400))
        u, v = rng.integers(0, n, m), rng.integers(0, n, m)
        got = components(u, v, n)
        k, want = connected_components(coo_matrix((np.ones(m), (u, v)), shape=(n, n)), directed=False)
        assert got.max() + 1 == k
        # Same partition: the label maps are a bijection.
        assert len(set(zip(got.tolist(), want.tolist()))) == k
    chain = np.arange(10_000)
    assert components(chain[1:][::-1], chain[:-1][::-1], 10_000).max() == 0


def test_pairs_bit_identical_across_frame_shapes():
    """Stacks of frames with different box counts (padded stacks, one-prediction frames with many
    gt boxes, degenerate boxes): IoU and HOTA's similarity equal the per-frame dense formulas bit
    for bit."""
    rng = np.random.default_rng(11)
    for trial in range(12):
        num_frames = int(rng.integers(5, 60))
        n_g, n_p = rng.integers(50, 600, 2)
        g_t, p_t = rng.integers(0, num_frames, n_g), rng.integers(0, num_frames, n_p)
        if trial % 3 == 0:                       # frames with one prediction and many gt boxes
            p_t = rng.choice(num_frames, n_p, replace=True) % max(1, num_frames // 4)
        in0 = np.flatnonzero(p_t == 0)
        p_t[in0[1:]] = 1 if num_frames > 1 else 0            # frame 0: one prediction, many gt boxes
        g_t[: max(10, n_g // num_frames)] = 0
        g_box = np.c_[rng.uniform(0, 120, (n_g, 2)), rng.uniform(0, 40, (n_g, 2))]
        p_box = g_box[rng.integers(0, n_g, n_p)] + rng.normal(0, 4, (n_p, 4))
        if in0.size:
            p_box[in0[0]] = [50, 50, 60, 60]                  # overlapping many of them
        g_box[rng.random(n_g) < 0.05, 2] = 0.0   # degenerate boxes never overlap
        fp = FramePairs(g_t, g_box, p_t, p_box, num_frames, normalised=True)
        dense = box_iou(g_box, p_box) * (g_t[:, None] == p_t[None, :])
        gi, pi = fp.g_order[fp.pair_gt_row], fp.p_order[fp.pair_pred_row]
        assert len(gi) == np.count_nonzero(dense) and np.array_equal(dense[gi, pi], fp.sim)
        for t in range(num_frames):
            rows, cols = np.flatnonzero(g_t == t), np.flatnonzero(p_t == t)
            if not rows.size or not cols.size:
                continue
            sim = box_iou(g_box[rows], p_box[cols])    # TrackEval's per-frame matrix, rows in input order
            denom = sim.sum(0)[None, :] + sim.sum(1)[:, None] - sim
            want = np.where(denom > EPS, sim / np.where(denom > EPS, denom, 1), 0)
            lo, hi = fp.frame_slice(t)
            assert np.array_equal(fp.dense(t, fp.sim, lo, hi), sim)
            assert np.array_equal(fp.dense(t, fp.simiou, lo, hi), want)


def _hard_boxes(rng, n):
    """Boxes that test the arithmetic: touching edges, identical boxes, zero and sub-eps sizes,
    negative widths, coordinates from 1e-300 to 1e12."""
    kind = rng.integers(0, 6, n)
    b = np.c_[rng.uniform(0, 60, (n, 2)), rng.uniform(0.5, 20, (n, 2))]
    b[kind == 1] = np.round(b[kind == 1])                       # integer grid: touching edges
    b[kind == 2, 2:] = rng.choice([0.0, 1e-17, 1e-300], (int((kind == 2).sum()), 2))
    b[kind == 3, 2] *= -1
    b[kind == 4] *= 1e10
    b[kind == 5] = b[0]                                         # copies of one box
    return b


def test_pairs_equal_the_dense_iou_on_hard_boxes():
    """Touching, identical, zero-size, sub-eps, negative and 1e10-scaled boxes: the pairs are the
    dense per-frame IoU's positive cells, bit for bit, in time order."""
    rng = np.random.default_rng(23)
    for trial in range(40):
        num_frames = int(rng.integers(1, 40))
        n_g, n_p = (int(x) for x in rng.integers(0, 400, 2))
        g_t, p_t = rng.integers(0, num_frames, n_g), rng.integers(0, num_frames, n_p)
        g_box, p_box = _hard_boxes(rng, n_g), _hard_boxes(rng, n_p)
        if n_p and n_g and trial % 2:
            p_box[: n_p // 2] = g_box[rng.integers(0, n_g, n_p // 2)] + rng.normal(0, 1, (n_p // 2, 4))
        fp = FramePairs(g_t, g_box, p_t, p_box, num_frames, normalised=True)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            dense = box_iou(g_box, p_box) * (g_t[:, None] == p_t[None, :])
        dense[~(dense > 0)] = 0
        gi, pi = fp.g_order[fp.pair_gt_row], fp.p_order[fp.pair_pred_row]
        assert len(gi) == np.count_nonzero(dense), trial
        assert dense[gi, pi].tobytes() == fp.sim.tobytes(), trial
        assert np.all(np.diff(fp.f) >= 0)


@pytest.mark.parametrize("values", [
    [], [5], [3, 3, 3], [7, -2, 7, 0, -2, 11], list(range(1000, 0, -3)),
    [-(2**63), -(2**63) + 5, -(2**63)], [2**63 - 1, 0, 2**63 - 1],       # extremes: the table or the sort
    [0, 10**12, 5, 10**12],                                              # wide: the sort
])
def test_unique_inverse_equals_numpy(values):
    """The engine's table-based relabelling gives np.unique's arrays exactly, narrow or wide."""
    from boatbench.scoring.engine.fast import _unique_counts, _unique_inverse

    x = np.array(values, dtype=np.int64)
    want_u, want_inv, want_n = np.unique(x, return_inverse=True, return_counts=True)
    got_u, got_inv = _unique_inverse(x)
    assert got_u.dtype == np.int64 and np.array_equal(got_u, want_u)
    assert np.array_equal(got_inv, want_inv.reshape(-1))
    assert np.array_equal(_unique_counts(x)[1], want_n)


def test_unique_inverse_random_ranges():
    from boatbench.scoring.engine.fast import _unique_inverse

    rng = np.random.default_rng(3)
    for span in (1, 50, 10**4, 10**9):
        x = rng.integers(-span, span, size=rng.integers(1, 3000))
        u, inv = _unique_inverse(x)
        wu, winv = np.unique(x, return_inverse=True)
        assert np.array_equal(u, wu) and np.array_equal(inv, winv.reshape(-1))
