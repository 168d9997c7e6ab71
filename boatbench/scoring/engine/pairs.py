"""Overlapping box pairs of every frame at once, and per-frame matching built on them.

Frames with the same (gt count, prediction count) are stacked and their IoU matrices computed
in one array operation; only pairs with IoU > 0 are kept, as flat arrays ordered by time step
(within a frame: gt row, then prediction row, each in input order). Memory grows with the
overlapping pairs, not with frames x boxes squared.
"""

from __future__ import annotations

import numpy as np

from .lsa import linear_sum_assignment

_EPS = np.finfo("float").eps
_CHUNK = 1 << 18                    # IoU cells per stacked batch


def _ladder(top: int) -> np.ndarray:
    """Stack sizes 1, 2, ..., 6, 7, 8, 9, 10, 12, 14, 16, 19, ... (about 20 % apart) up to ``top`` or beyond."""
    out, v = [], 1
    while True:
        out.append(v)
        if v >= top:
            return np.asarray(out, dtype=np.int64)
        v = max(v + 1, int(v * 1.2))


def _stacks(frames, na, nb, key_a, key_b):
    """Chunks of ``frames`` stacked by (``key_a``, ``key_b``) and cut to at most ``_CHUNK`` cells:
    yields (frames of the chunk, a, b), ``a``/``b`` the largest gt/prediction box counts
    (``na``, ``nb``) in its stack, the matrix size the chunk is padded to."""
    key = key_a * (int(key_b.max()) + 1) + key_b
    order = np.argsort(key, kind="stable")
    cuts = np.flatnonzero(np.diff(key[order])) + 1
    for grp in np.split(order, cuts):
        a, b = int(na[grp].max()), int(nb[grp].max())
        step = max(1, _CHUNK // (a * b))
        for s in range(0, len(grp), step):
            yield frames[grp[s:s + step]], a, b


def _corners_and_area(box: np.ndarray):
    """(x0, y0, x1, y1) columns and areas of x, y, w, h boxes, as :mod:`.iou` computes them."""
    x0, y0 = box[:, 0].copy(), box[:, 1].copy()
    x1, y1 = x0 + box[:, 2], y0 + box[:, 3]
    return (x0, y0, x1, y1), (x1 - x0) * (y1 - y0)


class FramePairs:
    """Boxes of one video sorted by time step (stable) and their overlapping pairs.

    ``g_order`` / ``p_order``: input index of each sorted row. Per frame ``f``: ``gt_count[f]``,
    ``pred_count[f]`` boxes starting at sorted rows ``gt_start[f]``, ``pred_start[f]``. Pairs: ``f``
    (time step), ``pair_gt_row`` / ``pair_pred_row`` (sorted rows), ``sim`` (IoU > 0) and, with
    ``normalised``, ``simiou``:
    HOTA's ``IoU / (column sum + row sum - IoU)`` of the frame's IoU matrix, computed with the
    same floating-point operations as TrackEval (bit-identical).
    """

    def __init__(self, g_t, g_box, p_t, p_box, num_frames: int, normalised: bool = False):
        n = self.num_frames = int(num_frames)
        self.normalised = bool(normalised)
        g_t = np.asarray(g_t, dtype=np.int64).reshape(-1)
        p_t = np.asarray(p_t, dtype=np.int64).reshape(-1)
        for t in (g_t, p_t):
            if t.size and (t.min() < 0 or t.max() >= n):
                raise ValueError(f"time steps must lie in 0..{n - 1}")
        self.g_order = np.argsort(g_t, kind="stable")
        self.p_order = np.argsort(p_t, kind="stable")
        self.g_t, self.p_t = g_t[self.g_order], p_t[self.p_order]
        self.g_box = np.asarray(g_box, dtype=np.float64).reshape(-1, 4)[self.g_order]
        self.p_box = np.asarray(p_box, dtype=np.float64).reshape(-1, 4)[self.p_order]
        self.gt_count = np.bincount(self.g_t, minlength=n)
        self.pred_count = np.bincount(self.p_t, minlength=n)
        self.gt_start = np.concatenate([[0], np.cumsum(self.gt_count)])[:-1].astype(np.int64)
        self.pred_start = np.concatenate([[0], np.cumsum(self.pred_count)])[:-1].astype(np.int64)
        self.active_frames = np.flatnonzero((self.gt_count > 0) & (self.pred_count > 0))
        self._g_corners, self._g_area = _corners_and_area(self.g_box)
        self._p_corners, self._p_area = _corners_and_area(self.p_box)
        self._tiny_boxes = bool((self._g_area <= _EPS).any() or (self._p_area <= _EPS).any())
        self._collect(normalised)
        del self._g_corners, self._g_area, self._p_corners, self._p_area, self._tiny_boxes

    def _collect(self, normalised: bool):
        frames = self.active_frames
        if not frames.size:
            z = np.zeros(0, np.int64)
            self.f, self.pair_gt_row, self.pair_pred_row = z, z, z
            self.sim = np.zeros(0)
        else:
            # Frames are stacked by box counts rounded up (about 20 % apart), padded with masked
            # rows and columns: the IoU is elementwise, so padding cannot change it.
            na, nb = self.gt_count[frames], self.pred_count[frames]
            ladder = _ladder(int(max(na.max(), nb.max())))
            ba, bb = ladder[np.searchsorted(ladder, na)], ladder[np.searchsorted(ladder, nb)]
            parts = [self._pairs_of(chunk, a, b) for chunk, a, b in _stacks(frames, na, nb, ba, bb)]
            cols = [np.concatenate(c) for c in zip(*parts)]
            order = np.argsort(cols[0], kind="stable")
            self.f, self.pair_gt_row, self.pair_pred_row, self.sim = (c[order] for c in cols)
        self.simiou = self._normalised() if normalised else np.zeros(len(self.sim))

    def _pairs_of(self, frames, a, b):
        """Pairs with IoU > 0 of a stack of frames with at most ``a`` gt and ``b`` prediction boxes.

        IoU as engine.iou computes it (the same operations on the same numbers, so bit-identical),
        past the overlap test only for the pairs whose boxes intersect. Within a frame, pairs come
        in row-major order (gt row, then prediction row).
        """
        gs, ps = self.gt_start[frames], self.pred_start[frames]
        na, nb = self.gt_count[frames], self.pred_count[frames]
        gi = gs[:, None] + np.arange(a)                       # (k, a) sorted gt rows
        pi = ps[:, None] + np.arange(b)                       # (k, b) sorted prediction rows
        pad_g, pad_p = bool((na < a).any()), bool((nb < b).any())
        if pad_g:
            gi = np.minimum(gi, len(self.g_t) - 1)            # padding: any valid row, masked below
        if pad_p:
            pi = np.minimum(pi, len(self.p_t) - 1)
        gc, pc = self._g_corners, self._p_corners
        # overlap in x over the whole stack, then in y only where x overlaps
        w = np.minimum(gc[2][gi][:, :, None], pc[2][pi][:, None, :])
        w -= np.maximum(gc[0][gi][:, :, None], pc[0][pi][:, None, :])
        cand = w > 0
        if pad_g:
            cand &= (np.arange(a)[None, :] < na[:, None])[:, :, None]
        if pad_p:
            cand &= (np.arange(b)[None, :] < nb[:, None])[:, None, :]
        # flat positions (row-major, as np.nonzero): one take instead of a 3-index gather
        flat = np.flatnonzero(cand)
        w = w.reshape(-1)[flat]
        k, ij = np.divmod(flat, a * b)
        i, j = np.divmod(ij, b)
        g_rows, p_rows = gs[k] + i, ps[k] + j
        h = np.minimum(gc[3][g_rows], pc[3][p_rows]) - np.maximum(gc[1][g_rows], pc[1][p_rows])
        y = h > 0
        if not y.all():
            k, g_rows, p_rows, w, h = k[y], g_rows[y], p_rows[y], w[y], h[y]
        inter = w * h
        area1, area2 = self._g_area[g_rows], self._p_area[p_rows]
        union = area1 + area2 - inter
        degenerate = union <= _EPS
        if self._tiny_boxes:
            degenerate |= (area1 <= _EPS) | (area2 <= _EPS)
        if degenerate.any():              # (rare: the masks stay unapplied where they change nothing)
            inter = np.where(degenerate, 0.0, inter)
            union = np.where(union <= _EPS, 1.0, union)
        sim = inter / union
        pos = sim > 0
        if not pos.all():
            k, g_rows, p_rows, sim = k[pos], g_rows[pos], p_rows[pos], sim[pos]
        return frames[k], g_rows, p_rows, sim

    def _normalised(self) -> np.ndarray:
        """HOTA's similarity per pair, as TrackEval computes it per frame:
        ``sim / (sim.sum(0)[None, :] + sim.sum(1)[:, None] - sim)`` (0 where that is <= eps).

        A row or column sum over at most two non-zero values is the same in any summation order
        (adding zeros is exact), so those come from sparse sums; frames with a box in three or
        more pairs take the sums of their dense matrix, exactly as numpy sums it there.
        """
        gr, pr, sim = self.pair_gt_row, self.pair_pred_row, self.sim
        if not sim.size:
            return np.zeros(0)
        row_sum = np.bincount(gr, weights=sim, minlength=len(self.g_t))
        col_sum = np.bincount(pr, weights=sim, minlength=len(self.p_t))
        denom = col_sum[pr] + row_sum[gr] - sim
        crowded = (np.bincount(gr, minlength=len(self.g_t)) >= 3)[gr] | (np.bincount(pr, minlength=len(self.p_t)) >= 3)[pr]
        if crowded.any():
            fr = self.f[crowded]                                         # sorted: unique by neighbours
            frames = fr[np.r_[True, fr[1:] != fr[:-1]]]
            na, nb = self.gt_count[frames], self.pred_count[frames]
            for fr, a, b in _stacks(frames, na, nb, na, nb):          # exact sizes: no padding
                lo = np.searchsorted(self.f, fr, "left")
                hi = np.searchsorted(self.f, fr, "right")
                idx = np.concatenate([np.arange(x, y) for x, y in zip(lo.tolist(), hi.tolist())])
                k = np.repeat(np.arange(len(fr)), hi - lo)
                i, j = gr[idx] - self.gt_start[fr][k], pr[idx] - self.pred_start[fr][k]
                dense = np.zeros((len(fr), a, b))
                dense[k, i, j] = sim[idx]
                denom[idx] = dense.sum(1)[k, j] + dense.sum(2)[k, i] - sim[idx]
        ok = denom > 0 + _EPS
        return np.where(ok, sim / np.where(ok, denom, 1.0), 0.0)

    def frame_slice(self, f: int) -> tuple[int, int]:
        """Range of pair positions of time step ``f``."""
        return int(np.searchsorted(self.f, f, "left")), int(np.searchsorted(self.f, f, "right"))

    def dense(self, f: int, values: np.ndarray, lo: int, hi: int) -> np.ndarray:
        """Dense (gt, prediction) matrix of time step ``f`` with ``values[lo:hi]`` at its pairs."""
        mat = np.zeros((self.gt_count[f], self.pred_count[f]))
        mat[self.pair_gt_row[lo:hi] - self.gt_start[f], self.pair_pred_row[lo:hi] - self.pred_start[f]] = values[lo:hi]
        return mat

    def conflict_frames(self, support: np.ndarray) -> np.ndarray:
        """Per time step: does a gt or prediction row hold two or more ``support`` pairs?

        Where not, the supported pairs of a frame are disjoint and every maximum-weight
        assignment (non-negative weights, positive on exactly those pairs) takes them all.
        """
        count_g = np.bincount(self.pair_gt_row[support], minlength=len(self.g_t))
        count_p = np.bincount(self.pair_pred_row[support], minlength=len(self.p_t))
        bad = support & ((count_g[self.pair_gt_row] > 1) | (count_p[self.pair_pred_row] > 1))
        out = np.zeros(self.num_frames, bool)
        out[self.f[bad]] = True
        return out


def match_per_frame(g_t, g_box, p_t, p_box, num_frames: int, threshold: float = 0.5):
    """Per time step, Hungarian on IoU maximising total IoU, pairs below ``threshold`` unmatched.

    The same result, tie-breaking included, as running per frame (rows in input order)
    ``s = iou.copy(); s[s < threshold - eps] = 0; r, c = linear_sum_assignment(-s)`` and keeping
    ``s[r, c] > eps`` (TrackEval's CLEAR matching without its id preference). Only frames where
    two candidate pairs share a box run the assignment. Returns ``(g_index, p_index, iou)``:
    input indices of the matched pairs, ordered by time step.
    """
    return matches_of(FramePairs(g_t, g_box, p_t, p_box, num_frames), threshold)


def matches_of(fp: FramePairs, threshold: float = 0.5):
    """:func:`match_per_frame` on already computed pairs (``fp`` with or without ``normalised``)."""
    support = fp.sim >= threshold - _EPS
    bad = fp.conflict_frames(support)
    take = support & ~bad[fp.f]
    gr, pr, sim, f = [fp.pair_gt_row[take]], [fp.pair_pred_row[take]], [fp.sim[take]], [fp.f[take]]
    for t in np.flatnonzero(bad):
        lo, hi = fp.frame_slice(t)
        iou = fp.dense(t, fp.sim, lo, hi)
        s = iou.copy()
        s[s < threshold - _EPS] = 0
        r, c = linear_sum_assignment(-s)
        ok = s[r, c] > 0 + _EPS
        gr.append(fp.gt_start[t] + r[ok])
        pr.append(fp.pred_start[t] + c[ok])
        sim.append(iou[r[ok], c[ok]])
        f.append(np.full(int(ok.sum()), t))
    gr, pr, sim, f = (np.concatenate(x) for x in (gr, pr, sim, f))
    order = np.argsort(f, kind="stable")
    return fp.g_order[gr[order]], fp.p_order[pr[order]], sim[order]
