"""Fast tracking engine: HOTA (all 19 alphas at once), CLEAR and Identity, vectorised.

Same definitions and numbers as TrackEval (the reference engine holds it to 1e-9), computed as:

1. IoU once per sequence, frames of equal shape (gt count, tracker count) stacked so each
   group is one array operation; only overlapping pairs (IoU > 0) are kept, as flat arrays
   ordered by time step.
2. HOTA's id-pair alignment ``A(g, t) = sum_f IoU_f / (|g| + |t| - sum_f IoU_f)`` over the
   overlapping pairs only (sparse, ``np.unique`` on pair codes and ``np.bincount`` in time order,
   which repeats TrackEval's floating-point operations exactly).
3. Per-frame assignment: a frame whose positive scores form a matching (each row and column at
   most one) is matched without search, since every optimal assignment contains all of them;
   only the remaining frames run ``linear_sum_assignment`` on the very matrix TrackEval builds.
   CLEAR's previous-frame id preference is resolved the same way, in time order.
4. Identity's global assignment is a maximum-weight bipartite matching on the id pairs that
   overlap (IoU >= 0.5) at least once; it is solved per connected component (sparse), so memory
   grows with the overlapping pairs, not with the square of the number of ids.

Results are TrackEval-style dicts (``HOTA_TP`` ...), turned into fields by
:mod:`~boatbench.scoring.engine.fields`.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linear_sum_assignment
from scipy.sparse.csgraph import connected_components, min_weight_full_bipartite_matching

from .base import TrackingSequence
from .fields import ALPHAS, alpha_curves, tracking_fields
from .iou import box_iou_batched

_EPS = np.finfo("float").eps
_THRESHOLD = 0.5
_ALPHA_THR = ALPHAS - _EPS          # HOTA: a match counts at alpha when IoU >= alpha - eps
_N_ALPHA = len(ALPHAS)
_CHUNK = 1 << 18                    # IoU cells per stacked batch


# --------------------------------------------------------------------------------------------
# Preparation: sort by time, relabel ids, overlapping pairs


class _Prepared:
    """One sequence as sorted, relabelled arrays plus its overlapping pairs (IoU > 0)."""

    def __init__(self, seq: TrackingSequence):
        n = self.num_frames = int(seq.num_frames)
        gt_t = np.asarray(seq.gt_t, dtype=np.int64).reshape(-1)
        tr_t = np.asarray(seq.tr_t, dtype=np.int64).reshape(-1)
        for t in (gt_t, tr_t):
            if t.size and (t.min() < 0 or t.max() >= n):
                raise ValueError(f"sequence {seq.name!r}: time steps must lie in 0..{n - 1}")
        og = np.argsort(gt_t, kind="stable")
        ot = np.argsort(tr_t, kind="stable")
        self.gt_t, self.tr_t = gt_t[og], tr_t[ot]
        gt_uniq, gt_lab = np.unique(np.asarray(seq.gt_id, dtype=np.int64).reshape(-1)[og], return_inverse=True)
        tr_uniq, tr_lab = np.unique(np.asarray(seq.tr_id, dtype=np.int64).reshape(-1)[ot], return_inverse=True)
        self.gt_lab, self.tr_lab = gt_lab.reshape(-1), tr_lab.reshape(-1)
        self.G, self.T = len(gt_uniq), len(tr_uniq)
        for t, lab, m in ((self.gt_t, self.gt_lab, self.G), (self.tr_t, self.tr_lab, self.T)):
            if len(np.unique(t * max(m, 1) + lab)) != len(t):
                raise ValueError(f"sequence {seq.name!r}: an id occurs twice in one time step")
        self.gt_box = np.asarray(seq.gt_bbox, dtype=np.float64).reshape(-1, 4)[og]
        self.tr_box = np.asarray(seq.tr_bbox, dtype=np.float64).reshape(-1, 4)[ot]
        self.ng = np.bincount(self.gt_t, minlength=n)
        self.nt = np.bincount(self.tr_t, minlength=n)
        self.gs = np.concatenate([[0], np.cumsum(self.ng)])[:-1]
        self.ts = np.concatenate([[0], np.cumsum(self.nt)])[:-1]
        self.gc = np.bincount(self.gt_lab, minlength=self.G).astype(np.float64)
        self.tc = np.bincount(self.tr_lab, minlength=self.T).astype(np.float64)
        active = (self.ng > 0) & (self.nt > 0)
        self.active_frames = np.flatnonzero(active)
        self._pairs()

    def _pairs(self):
        """Flat arrays over the overlapping pairs of all frames, ordered by time step.

        ``p_gr``/``p_tr``: gt / tracker row (in the time-sorted arrays), ``p_sim``: IoU,
        ``p_simiou``: HOTA's per-frame normalised similarity ``IoU / (row sum + col sum - IoU)``.
        """
        frames = self.active_frames
        parts = []
        if frames.size:
            nb = self.nt[frames].max() + 1
            key = self.ng[frames] * nb + self.nt[frames]
            order = np.argsort(key, kind="stable")
            key_sorted = key[order]
            cuts = np.flatnonzero(np.diff(key_sorted)) + 1
            for grp in np.split(order, cuts):
                a, b = int(self.ng[frames[grp[0]]]), int(self.nt[frames[grp[0]]])
                step = max(1, _CHUNK // (a * b))
                for s in range(0, len(grp), step):
                    parts.append(self._pairs_of(frames[grp[s:s + step]], a, b))
        if parts:
            cols = [np.concatenate(c) for c in zip(*parts)]
            order = np.argsort(cols[0], kind="stable")
            self.p_f, self.p_gr, self.p_tr, self.p_sim, self.p_simiou = (c[order] for c in cols)
        else:
            z = np.zeros(0, np.int64)
            self.p_f, self.p_gr, self.p_tr = z, z, z
            self.p_sim = self.p_simiou = np.zeros(0)
        self.p_g = self.gt_lab[self.p_gr]
        self.p_t = self.tr_lab[self.p_tr]

    def _pairs_of(self, frames, a, b):
        gi = self.gs[frames][:, None] + np.arange(a)          # (k, a) gt rows
        ti = self.ts[frames][:, None] + np.arange(b)          # (k, b) tracker rows
        sim = box_iou_batched(self.gt_box[gi], self.tr_box[ti])
        # Same operations as TrackEval per frame: column sums (over gt) + row sums - IoU.
        denom = sim.sum(1)[:, None, :] + sim.sum(2)[:, :, None] - sim
        mask = denom > 0 + _EPS
        simiou = np.zeros_like(sim)
        simiou[mask] = sim[mask] / denom[mask]
        k, i, j = np.nonzero(sim > 0)
        return frames[k], gi[k, i], ti[k, j], sim[k, i, j], simiou[k, i, j]

    def frame_slice(self, f):
        """Range of pair positions of time step ``f``."""
        return np.searchsorted(self.p_f, f, "left"), np.searchsorted(self.p_f, f, "right")


def _conflicts(pr: _Prepared, support: np.ndarray) -> np.ndarray:
    """Boolean per pair: its frame has a row or column with two or more supported pairs."""
    rows_g = np.bincount(pr.p_gr[support], minlength=len(pr.gt_t))
    rows_t = np.bincount(pr.p_tr[support], minlength=len(pr.tr_t))
    bad = support & ((rows_g[pr.p_gr] > 1) | (rows_t[pr.p_tr] > 1))
    bad_frames = np.zeros(pr.num_frames, bool)
    bad_frames[pr.p_f[bad]] = True
    return bad_frames


def _dense(pr: _Prepared, f: int, values: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Dense (gt, tracker) matrix of time step ``f`` holding ``values[lo:hi]`` at its pairs."""
    mat = np.zeros((pr.ng[f], pr.nt[f]))
    mat[pr.p_gr[lo:hi] - pr.gs[f], pr.p_tr[lo:hi] - pr.ts[f]] = values[lo:hi]
    return mat


# --------------------------------------------------------------------------------------------
# HOTA


def _hota(pr: _Prepared) -> dict:
    res = {k: np.zeros(_N_ALPHA) for k in ("HOTA", "DetA", "AssA", "DetRe", "DetPr", "AssRe", "AssPr",
                                           "LocA", "OWTA", "HOTA_TP", "HOTA_FN", "HOTA_FP")}
    n_gt, n_tr = len(pr.gt_t), len(pr.tr_t)
    if n_tr == 0 or n_gt == 0:
        res["HOTA_FN" if n_tr == 0 else "HOTA_FP"] = float(n_gt or n_tr) * np.ones(_N_ALPHA)
        res["LocA"] = np.ones(_N_ALPHA)
        res.update({"HOTA(0)": 0, "LocA(0)": 1.0, "HOTALocA(0)": 0})
        return res
    # Global alignment of the overlapping id pairs (time-ordered sums, as TrackEval adds them).
    codes = pr.p_g * pr.T + pr.p_t
    ucode, inv = np.unique(codes, return_inverse=True)
    inv = inv.reshape(-1)
    pmc = np.bincount(inv, weights=pr.p_simiou, minlength=len(ucode))
    ug, ut = ucode // pr.T, ucode % pr.T
    align = pmc / (pr.gc[ug] + pr.tc[ut] - pmc)
    score = align[inv] * pr.p_sim
    support = score > 0
    bad_frames = _conflicts(pr, support)
    take = support & ~bad_frames[pr.p_f]
    m_g, m_t, m_sim = [pr.p_g[take]], [pr.p_t[take]], [pr.p_sim[take]]
    for f in np.flatnonzero(bad_frames):
        lo, hi = pr.frame_slice(f)
        sim = _dense(pr, f, pr.p_sim, lo, hi)
        rows, cols = linear_sum_assignment(-_dense(pr, f, score, lo, hi))
        keep = sim[rows, cols] > 0
        rows, cols = rows[keep], cols[keep]
        m_g.append(pr.gt_lab[pr.gs[f] + rows])
        m_t.append(pr.tr_lab[pr.ts[f] + cols])
        m_sim.append(sim[rows, cols])
    m_g, m_t, m_sim = np.concatenate(m_g), np.concatenate(m_t), np.concatenate(m_sim)
    # passes[i]: number of alphas at which match i counts (alphas ascending).
    passes = np.searchsorted(_ALPHA_THR, m_sim, side="right")
    per_pass = np.bincount(passes, minlength=_N_ALPHA + 1)
    tp = np.cumsum(per_pass[::-1])[::-1][1:].astype(np.float64)            # (19,)
    loc = np.cumsum(np.bincount(passes, weights=m_sim, minlength=_N_ALPHA + 1)[::-1])[::-1][1:]
    res["HOTA_TP"] = tp
    res["HOTA_FN"] = n_gt - tp
    res["HOTA_FP"] = n_tr - tp
    # Association: matches per id pair and alpha.
    mcode, minv = np.unique(m_g * pr.T + m_t, return_inverse=True)
    minv = minv.reshape(-1)
    hist = np.bincount(minv * (_N_ALPHA + 1) + passes, minlength=len(mcode) * (_N_ALPHA + 1))
    hist = hist.reshape(len(mcode), _N_ALPHA + 1)
    mc = np.cumsum(hist[:, ::-1], axis=1)[:, ::-1][:, 1:].astype(np.float64)  # (U, 19)
    gcm = pr.gc[mcode // pr.T][:, None]
    tcm = pr.tc[mcode % pr.T][:, None]
    denom_tp = np.maximum(1, tp)
    res["AssA"] = np.sum(mc * (mc / np.maximum(1, gcm + tcm - mc)), axis=0) / denom_tp
    res["AssRe"] = np.sum(mc * (mc / np.maximum(1, gcm)), axis=0) / denom_tp
    res["AssPr"] = np.sum(mc * (mc / np.maximum(1, tcm)), axis=0) / denom_tp
    res["LocA"] = np.maximum(1e-10, loc) / np.maximum(1e-10, tp)
    return _hota_final(res)


def _hota_final(res: dict) -> dict:
    tp, fn, fp = res["HOTA_TP"], res["HOTA_FN"], res["HOTA_FP"]
    res["DetRe"] = tp / np.maximum(1, tp + fn)
    res["DetPr"] = tp / np.maximum(1, tp + fp)
    res["DetA"] = tp / np.maximum(1, tp + fn + fp)
    res["HOTA"] = np.sqrt(res["DetA"] * res["AssA"])
    res["OWTA"] = np.sqrt(res["DetRe"] * res["AssA"])
    res["HOTA(0)"] = res["HOTA"][0]
    res["LocA(0)"] = res["LocA"][0]
    res["HOTALocA(0)"] = res["HOTA(0)"] * res["LocA(0)"]
    return res


def _hota_combine(all_res: list[dict]) -> dict:
    res = {k: sum(r[k] for r in all_res) for k in ("HOTA_TP", "HOTA_FN", "HOTA_FP")}
    for k in ("AssRe", "AssPr", "AssA"):
        res[k] = sum(r[k] * r["HOTA_TP"] for r in all_res) / np.maximum(1.0, res["HOTA_TP"])
    loc = sum(r["LocA"] * r["HOTA_TP"] for r in all_res)
    res["LocA"] = np.maximum(1e-10, loc) / np.maximum(1e-10, res["HOTA_TP"])
    res = {k: np.broadcast_to(np.asarray(v, dtype=float), ALPHAS.shape).copy() for k, v in res.items()}
    return _hota_final(res)


# --------------------------------------------------------------------------------------------
# CLEAR


_CLEAR_INT = ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MT", "PT", "ML", "Frag", "CLR_Frames")
_CLEAR_FLOAT = ("MOTA", "MOTP", "MODA", "CLR_Re", "CLR_Pr", "MTR", "PTR", "MLR", "sMOTA",
                "CLR_F1", "FP_per_frame", "MOTAL", "MOTP_sum")


def _clear_matches(pr: _Prepared):
    """CLEAR's per-frame matches as (frame, gt label, tracker label, IoU), time-ordered."""
    support = pr.p_sim >= _THRESHOLD - _EPS
    bad_frames = _conflicts(pr, support)
    take = support & ~bad_frames[pr.p_f]
    f_all, g_all, t_all, s_all = pr.p_f[take], pr.p_g[take], pr.p_t[take], pr.p_sim[take]
    bad = np.flatnonzero(bad_frames)
    if not bad.size:
        return f_all, g_all, t_all, s_all
    # Conflicting frames, in time order; each needs the matches of the previous active frame.
    prev_active = np.full(pr.num_frames, -1)
    prev_active[pr.active_frames[1:]] = pr.active_frames[:-1]
    solved = {}
    extra = []
    for f in bad:
        p = prev_active[f]
        prev = np.full(pr.G, -1)
        if p >= 0:
            if p in solved:
                pg, pt = solved[p]
            else:
                lo, hi = np.searchsorted(f_all, p, "left"), np.searchsorted(f_all, p, "right")
                pg, pt = g_all[lo:hi], t_all[lo:hi]
            prev[pg] = pt
        lo, hi = pr.frame_slice(f)
        sim = _dense(pr, f, pr.p_sim, lo, hi)
        gl = pr.gt_lab[pr.gs[f]:pr.gs[f] + pr.ng[f]]
        tl = pr.tr_lab[pr.ts[f]:pr.ts[f] + pr.nt[f]]
        score = 1000 * (tl[None, :] == prev[gl][:, None]) + sim
        score[sim < _THRESHOLD - _EPS] = 0
        rows, cols = linear_sum_assignment(-score)
        keep = score[rows, cols] > 0 + _EPS
        rows, cols = rows[keep], cols[keep]
        solved[f] = (gl[rows], tl[cols])
        extra.append((np.full(len(rows), f), gl[rows], tl[cols], sim[rows, cols]))
    f_all, g_all, t_all, s_all = (np.concatenate([a] + [e[i] for e in extra])
                                  for i, a in enumerate((f_all, g_all, t_all, s_all)))
    order = np.argsort(f_all, kind="stable")
    return f_all[order], g_all[order], t_all[order], s_all[order]


def _clear(pr: _Prepared) -> dict:
    res = {k: 0 for k in _CLEAR_INT + _CLEAR_FLOAT}
    n_gt, n_tr = len(pr.gt_t), len(pr.tr_t)
    if n_tr == 0:
        res.update(CLR_FN=n_gt, ML=pr.G, MLR=1.0)
        return res
    if n_gt == 0:
        res.update(CLR_FP=n_tr, MLR=1.0)
        return res
    f, g, t, s = _clear_matches(pr)
    tp = len(f)
    res["CLR_TP"], res["CLR_FN"], res["CLR_FP"] = tp, n_gt - tp, n_tr - tp
    res["MOTP_sum"] = float(np.sum(s))
    # IDSW: a gt id matched to a tracker id other than the one it was last matched to.
    order = np.lexsort((f, g))
    g_o, t_o, f_o = g[order], t[order], f[order]
    same_g = g_o[1:] == g_o[:-1]
    res["IDSW"] = int(np.sum(same_g & (t_o[1:] != t_o[:-1])))
    # Frag: a gt id tracked in an active frame but not in the active frame before it.
    active_index = np.full(pr.num_frames, -1)
    active_index[pr.active_frames] = np.arange(len(pr.active_frames))
    a_o = active_index[f_o]
    starts = np.ones(len(g_o), bool)
    starts[1:] = ~(same_g & (a_o[1:] == a_o[:-1] + 1))
    n_starts = np.bincount(g_o[starts], minlength=pr.G)
    res["Frag"] = int(np.sum(n_starts[n_starts > 0] - 1))
    # MT / PT / ML from the share of its frames in which each gt id is matched.
    matched = np.bincount(g, minlength=pr.G)
    ratio = matched[pr.gc > 0] / pr.gc[pr.gc > 0]
    res["MT"] = int(np.sum(ratio > 0.8))
    res["PT"] = int(np.sum(ratio >= 0.2)) - res["MT"]
    res["ML"] = pr.G - res["MT"] - res["PT"]
    res["CLR_Frames"] = pr.num_frames
    return _clear_final(res)


def _clear_final(res: dict) -> dict:
    tp, fn, fp, idsw = res["CLR_TP"], res["CLR_FN"], res["CLR_FP"], res["IDSW"]
    n_ids = res["MT"] + res["ML"] + res["PT"]
    res["MTR"] = res["MT"] / np.maximum(1.0, n_ids)
    res["MLR"] = res["ML"] / np.maximum(1.0, n_ids)
    res["PTR"] = res["PT"] / np.maximum(1.0, n_ids)
    res["CLR_Re"] = tp / np.maximum(1.0, tp + fn)
    res["CLR_Pr"] = tp / np.maximum(1.0, tp + fp)
    res["MODA"] = (tp - fp) / np.maximum(1.0, tp + fn)
    res["MOTA"] = (tp - fp - idsw) / np.maximum(1.0, tp + fn)
    res["MOTP"] = res["MOTP_sum"] / np.maximum(1.0, tp)
    res["sMOTA"] = (res["MOTP_sum"] - fp - idsw) / np.maximum(1.0, tp + fn)
    res["CLR_F1"] = tp / np.maximum(1.0, tp + 0.5 * fn + 0.5 * fp)
    res["FP_per_frame"] = fp / np.maximum(1.0, res["CLR_Frames"])
    safe_log_idsw = np.log10(idsw) if idsw > 0 else idsw
    res["MOTAL"] = (tp - fp - safe_log_idsw) / np.maximum(1.0, tp + fn)
    return res


def _clear_combine(all_res: list[dict]) -> dict:
    res = {k: sum(r[k] for r in all_res) for k in _CLEAR_INT + ("MOTP_sum",)}
    return _clear_final(res)


# --------------------------------------------------------------------------------------------
# Identity


def max_weight_matching(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray,
                        dense_cells: int = 4096) -> float:
    """Largest total weight of a bipartite matching, given its positive-weight edges only.

    Edges (``rows[i]``, ``cols[i]``) with weight ``weights[i] > 0``, each pair at most once.
    Solved per connected component: a component with one row or one column (a star, a lone
    edge included) takes its heaviest edge; small ones run ``linear_sum_assignment``, large
    ones the sparse Jonker-Volgenant solver with one escape column per row (so a row may stay
    unmatched). Memory grows with the number of edges, not with rows x columns.
    ``dense_cells``: largest rows x columns of a component solved densely.
    """
    if len(rows) == 0:
        return 0.0
    r_uniq, r = np.unique(rows, return_inverse=True)
    c_uniq, c = np.unique(cols, return_inverse=True)
    r, c = r.reshape(-1), c.reshape(-1)
    nr, nc = len(r_uniq), len(c_uniq)
    w = np.asarray(weights, dtype=np.float64)
    graph = sp.coo_matrix((np.ones(len(r)), (r, nr + c)), shape=(nr + nc, nr + nc)).tocsr()
    n_comp, label = connected_components(graph, directed=False)
    rows_in = np.bincount(label[:nr], minlength=n_comp)
    cols_in = np.bincount(label[nr:], minlength=n_comp)
    comp = label[r]
    star = (rows_in == 1) | (cols_in == 1)
    best = np.zeros(n_comp)
    np.maximum.at(best, comp, w)
    total = float(np.sum(best[star]))
    rest = ~star[comp]
    if not rest.any():
        return total
    r, c, w, comp = r[rest], c[rest], w[rest], comp[rest]
    order = np.argsort(comp, kind="stable")
    cuts = np.flatnonzero(np.diff(comp[order])) + 1
    for edges in np.split(order, cuts):
        ur, lr = np.unique(r[edges], return_inverse=True)
        uc, lc = np.unique(c[edges], return_inverse=True)
        lr, lc, ew = lr.reshape(-1), lc.reshape(-1), w[edges]
        if len(ur) * len(uc) <= dense_cells:
            mat = np.zeros((len(ur), len(uc)))
            mat[lr, lc] = ew
            mr, mcol = linear_sum_assignment(mat, maximize=True)
            total += float(mat[mr, mcol].sum())
        else:
            # Weights shifted by +1 so none is zero; an escape column per row with weight 1.
            n = len(ur)
            data = np.concatenate([ew + 1.0, np.ones(n)])
            ri = np.concatenate([lr, np.arange(n)])
            ci = np.concatenate([lc, len(uc) + np.arange(n)])
            bi = sp.csr_matrix((data, (ri, ci)), shape=(n, len(uc) + n))
            mr, mcol = min_weight_full_bipartite_matching(bi, maximize=True)
            total += float(np.asarray(bi[mr, mcol]).sum()) - n
    return total


def _identity(pr: _Prepared) -> dict:
    res = {"IDF1": 0, "IDR": 0, "IDP": 0, "IDTP": 0, "IDFN": 0, "IDFP": 0}
    n_gt, n_tr = len(pr.gt_t), len(pr.tr_t)
    if n_tr == 0:
        res["IDFN"] = n_gt
        return res
    if n_gt == 0:
        res["IDFP"] = n_tr
        return res
    hit = pr.p_sim >= _THRESHOLD
    ucode, counts = np.unique(pr.p_g[hit] * pr.T + pr.p_t[hit], return_counts=True)
    idtp = int(round(max_weight_matching(ucode // pr.T, ucode % pr.T, counts)))
    res["IDTP"], res["IDFN"], res["IDFP"] = idtp, n_gt - idtp, n_tr - idtp
    return _identity_final(res)


def _identity_final(res: dict) -> dict:
    tp, fn, fp = res["IDTP"], res["IDFN"], res["IDFP"]
    res["IDR"] = tp / np.maximum(1.0, tp + fn)
    res["IDP"] = tp / np.maximum(1.0, tp + fp)
    res["IDF1"] = tp / np.maximum(1.0, tp + 0.5 * fp + 0.5 * fn)
    return res


def _identity_combine(all_res: list[dict]) -> dict:
    return _identity_final({k: sum(r[k] for r in all_res) for k in ("IDTP", "IDFN", "IDFP")})


# --------------------------------------------------------------------------------------------
# Entry points


def evaluate_sequence(seq: TrackingSequence) -> tuple[dict, dict, dict]:
    """TrackEval-style (HOTA, CLEAR, Identity) result dicts of one sequence."""
    pr = _Prepared(seq)
    return _hota(pr), _clear(pr), _identity(pr)


def combine(per: list[tuple[dict, dict, dict]]) -> tuple[dict, dict, dict]:
    """Pooled (HOTA, CLEAR, Identity) dicts of several sequences (sums, never mean ratios)."""
    return (_hota_combine([p[0] for p in per]), _clear_combine([p[1] for p in per]),
            _identity_combine([p[2] for p in per]))


def _default_workers(seqs) -> int:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    boxes = sum(len(s.gt_t) + len(s.tr_t) for s in seqs)
    return min(cores, len(seqs)) if boxes >= 200_000 and len(seqs) >= 4 else 1


def evaluate_sequences(seqs: list[TrackingSequence], workers: int | None = 1):
    """``(per_sequence {name: triple}, combined triple)``; ``workers`` > 1 spreads sequences
    over processes (None: automatic, several only for large inputs), with identical results."""
    names = [s.name for s in seqs]
    if len(set(names)) != len(names):
        raise ValueError("two sequences share a name")
    if workers is None:
        workers = _default_workers(seqs)
    if workers > 1 and len(seqs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(evaluate_sequence, seqs, chunksize=max(1, len(seqs) // (4 * workers))))
    else:
        results = [evaluate_sequence(s) for s in seqs]
    per = dict(zip(names, results))
    return per, combine(results)


def compute_tracking(seqs: list[TrackingSequence], *, with_curves: bool = False, workers: int | None = 1):
    """HOTA, CLEAR and Identity fields (DESIGN.md section 4), equal to TrackEval's to 1e-9.

    Returns ``(combined, per_sequence)``; with ``with_curves`` a third item holds the combined
    per-alpha HOTA-family values (:func:`~boatbench.scoring.engine.fields.alpha_curves`).
    """
    per, combined = evaluate_sequences(seqs, workers=workers)
    out = (tracking_fields(*combined), {k: tracking_fields(*v) for k, v in per.items()})
    return out + (alpha_curves(combined[0]),) if with_curves else out
