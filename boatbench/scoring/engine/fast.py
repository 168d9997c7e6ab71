"""Fast tracking engine: HOTA (all 19 alphas at once), CLEAR and Identity, vectorised.

Same definitions and numbers as TrackEval (the reference engine holds it to 1e-9), computed as:

1. IoU once per sequence, frames of equal shape (gt count, tracker count) stacked so each
   group is one array operation; only overlapping pairs (IoU > 0) are kept, as flat arrays
   ordered by time step.
2. HOTA's id-pair alignment ``A(g, t) = sum_f IoU_f / (|g| + |t| - sum_f IoU_f)`` over the
   overlapping pairs only (sparse, unique pair codes and ``np.bincount`` in time order,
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

import numpy as np

from .base import TrackingSequence, empty_sequence
from .fields import ALPHAS, tracking_result
from .lsa import linear_sum_assignment
from .pairs import FramePairs

_EPS = np.finfo("float").eps
_THRESHOLD = 0.5
_ALPHA_THR = ALPHAS - _EPS          # HOTA: a match counts at alpha when IoU >= alpha - eps
_N_ALPHA = len(ALPHAS)


def _unique_inverse(values) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(values, return_inverse=True)`` of integers, flat: the sorted distinct values and
    each value's index among them. Where the values span a range not much larger than their count
    (ids and id-pair codes of ordinary tracks) a presence table replaces the sort (linear time, the
    same arrays); otherwise ``np.unique``."""
    x = np.asarray(values, dtype=np.int64).reshape(-1)
    if x.size == 0:
        return x.copy(), np.zeros(0, np.intp)
    lo, hi = int(x.min()), int(x.max())
    if hi - lo > 4 * x.size + 65536:           # wide (hostile) ids: a table would not pay
        uniq, inv = np.unique(x, return_inverse=True)
        return uniq, inv.reshape(-1)
    shifted = x - lo
    present = np.zeros(hi - lo + 1, bool)
    present[shifted] = True
    rank = np.cumsum(present, dtype=np.intp) - 1
    return np.flatnonzero(present) + lo, rank[shifted]


def _unique_counts(values) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(values, return_counts=True)`` of integers, by :func:`_unique_inverse`."""
    uniq, inv = _unique_inverse(values)
    return uniq, np.bincount(inv, minlength=len(uniq))


# --------------------------------------------------------------------------------------------
# Preparation: sort by time, relabel ids, overlapping pairs


class _Prepared:
    """One sequence: boxes sorted by time step, ids relabelled 0..N-1, overlapping pairs."""

    def __init__(self, seq: TrackingSequence):
        fp = seq.pairs
        if not (isinstance(fp, FramePairs) and fp.normalised and fp.num_frames == seq.num_frames
                and len(fp.g_t) == len(seq.gt_t) and len(fp.p_t) == len(seq.tr_t)):
            try:
                fp = FramePairs(seq.gt_t, seq.gt_bbox, seq.tr_t, seq.tr_bbox, seq.num_frames, normalised=True)
            except ValueError as exc:
                raise ValueError(f"sequence {seq.name!r}: {exc}") from None
        self.fp = fp
        self.num_frames = fp.num_frames
        gt_uniq, gt_lab = _unique_inverse(np.asarray(seq.gt_id, dtype=np.int64).reshape(-1)[fp.g_order])
        tr_uniq, tr_lab = _unique_inverse(np.asarray(seq.tr_id, dtype=np.int64).reshape(-1)[fp.p_order])
        self.gt_lab, self.tr_lab = gt_lab.reshape(-1), tr_lab.reshape(-1)
        self.G, self.T = len(gt_uniq), len(tr_uniq)
        self.n_gt, self.n_tr = len(self.gt_lab), len(self.tr_lab)
        for t, lab, m in ((fp.g_t, self.gt_lab, self.G), (fp.p_t, self.tr_lab, self.T)):
            code = np.sort(t * max(m, 1) + lab)
            if np.any(code[1:] == code[:-1]):
                raise ValueError(f"sequence {seq.name!r}: an id occurs twice in one time step")
        self.gc = np.bincount(self.gt_lab, minlength=self.G).astype(np.float64)
        self.tc = np.bincount(self.tr_lab, minlength=self.T).astype(np.float64)
        self.p_g = self.gt_lab[fp.gr]
        self.p_t = self.tr_lab[fp.pr]


# --------------------------------------------------------------------------------------------
# HOTA


def _hota(pr: _Prepared) -> dict:
    res = {k: np.zeros(_N_ALPHA) for k in ("HOTA", "DetA", "AssA", "DetRe", "DetPr", "AssRe", "AssPr",
                                           "LocA", "OWTA", "HOTA_TP", "HOTA_FN", "HOTA_FP")}
    n_gt, n_tr = pr.n_gt, pr.n_tr
    if n_tr == 0 or n_gt == 0:
        res["HOTA_FN" if n_tr == 0 else "HOTA_FP"] = float(n_gt or n_tr) * np.ones(_N_ALPHA)
        res["LocA"] = np.ones(_N_ALPHA)
        res.update({"HOTA(0)": 0, "LocA(0)": 1.0, "HOTALocA(0)": 0})
        return res
    # Global alignment of the overlapping id pairs (time-ordered sums, as TrackEval adds them).
    codes = pr.p_g * pr.T + pr.p_t
    ucode, inv = _unique_inverse(codes)
    pmc = np.bincount(inv, weights=pr.fp.simiou, minlength=len(ucode))
    ug, ut = ucode // pr.T, ucode % pr.T
    align = pmc / (pr.gc[ug] + pr.tc[ut] - pmc)
    score = align[inv] * pr.fp.sim
    support = score > 0
    bad_frames = pr.fp.conflict_frames(support)
    take = support & ~bad_frames[pr.fp.f]
    m_g, m_t, m_sim = [pr.p_g[take]], [pr.p_t[take]], [pr.fp.sim[take]]
    bad = np.flatnonzero(bad_frames)
    if bad.size:
        # one Hungarian per conflicting frame on its dense (gt, prediction) matrices, as
        # FramePairs.dense builds them; the frames' pair ranges and offsets looked up at once
        fp = pr.fp
        los = np.searchsorted(fp.f, bad, "left").tolist()
        his = np.searchsorted(fp.f, bad, "right").tolist()
        gs, ps = fp.gs[bad].tolist(), fp.ps[bad].tolist()
        ng, np_ = fp.ng[bad].tolist(), fp.np_[bad].tolist()
        g_rows, p_rows, sims = [], [], []
        for lo, hi, g0, p0, a, b in zip(los, his, gs, ps, ng, np_):
            i, j = fp.gr[lo:hi] - g0, fp.pr[lo:hi] - p0
            sim = np.zeros((a, b))
            sim[i, j] = fp.sim[lo:hi]
            weight = np.zeros((a, b))
            weight[i, j] = score[lo:hi]
            rows, cols = linear_sum_assignment(-weight)
            s = sim[rows, cols]
            keep = s > 0
            g_rows.append(rows[keep] + g0)
            p_rows.append(cols[keep] + p0)
            sims.append(s[keep])
        m_g.append(pr.gt_lab[np.concatenate(g_rows)])
        m_t.append(pr.tr_lab[np.concatenate(p_rows)])
        m_sim.append(np.concatenate(sims))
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
    mcode, minv = _unique_inverse(m_g * pr.T + m_t)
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
    support = pr.fp.sim >= _THRESHOLD - _EPS
    bad_frames = pr.fp.conflict_frames(support)
    take = support & ~bad_frames[pr.fp.f]
    f_all, g_all, t_all, s_all = pr.fp.f[take], pr.p_g[take], pr.p_t[take], pr.fp.sim[take]
    bad = np.flatnonzero(bad_frames)
    if not bad.size:
        return f_all, g_all, t_all, s_all
    # Conflicting frames, in time order; each needs the matches of the previous active frame.
    prev_active = np.full(pr.num_frames, -1)
    prev_active[pr.fp.active_frames[1:]] = pr.fp.active_frames[:-1]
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
        lo, hi = pr.fp.frame_slice(f)
        sim = pr.fp.dense(f, pr.fp.sim, lo, hi)
        gl = pr.gt_lab[pr.fp.gs[f]:pr.fp.gs[f] + pr.fp.ng[f]]
        tl = pr.tr_lab[pr.fp.ps[f]:pr.fp.ps[f] + pr.fp.np_[f]]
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
    n_gt, n_tr = pr.n_gt, pr.n_tr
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
    active_index[pr.fp.active_frames] = np.arange(len(pr.fp.active_frames))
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


def components(u: np.ndarray, v: np.ndarray, n: int) -> np.ndarray:
    """Connected-component labels 0..C-1 of ``n`` nodes joined by edges (``u[i]``, ``v[i]``).

    Hooking of roots to the smaller root plus pointer jumping, in numpy (no graph library).
    """
    parent = np.arange(n)
    while True:
        ru, rv = parent[u], parent[v]
        differ = ru != rv
        if not differ.any():
            break
        lo = np.minimum(ru[differ], rv[differ])
        np.minimum.at(parent, ru[differ], lo)
        np.minimum.at(parent, rv[differ], lo)
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped
    return np.unique(parent, return_inverse=True)[1].reshape(-1)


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
    label = components(r, nr + c, nr + nc)
    n_comp = int(label.max()) + 1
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
            import scipy.sparse as sp  # noqa: PLC0415  (only for large components)
            from scipy.sparse.csgraph import min_weight_full_bipartite_matching  # noqa: PLC0415

            bi = sp.csr_matrix((data, (ri, ci)), shape=(n, len(uc) + n))
            mr, mcol = min_weight_full_bipartite_matching(bi, maximize=True)
            total += float(np.asarray(bi[mr, mcol]).sum()) - n
    return total


def _identity(pr: _Prepared) -> dict:
    res = {"IDF1": 0, "IDR": 0, "IDP": 0, "IDTP": 0, "IDFN": 0, "IDFP": 0}
    n_gt, n_tr = pr.n_gt, pr.n_tr
    if n_tr == 0:
        res["IDFN"] = n_gt
        return res
    if n_gt == 0:
        res["IDFP"] = n_tr
        return res
    hit = pr.fp.sim >= _THRESHOLD
    ucode, counts = _unique_counts(pr.p_g[hit] * pr.T + pr.p_t[hit])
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
    """``(combined triple, per_sequence {name: triple})``; ``workers`` > 1 spreads sequences
    over processes (None: automatic, several only for large inputs), with identical results."""
    names = [s.name for s in seqs]
    if len(set(names)) != len(names):
        raise ValueError("two sequences share a name")
    if workers is None:
        workers = _default_workers(seqs)
    if workers > 1 and len(seqs) > 1:
        from concurrent.futures import ProcessPoolExecutor   # lazy: 10 ms of start-up, for a pool only

        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(evaluate_sequence, seqs, chunksize=max(1, len(seqs) // (4 * workers))))
    else:
        results = [evaluate_sequence(s) for s in seqs]
    per = dict(zip(names, results))
    # No sequence at all combines like one empty sequence, as in the reference engine.
    return combine(results or [evaluate_sequence(empty_sequence())]), per


def compute_tracking(seqs: list[TrackingSequence], *, with_curves: bool = False, workers: int | None = 1):
    """HOTA, CLEAR and Identity fields (docs/metrics.md), equal to TrackEval's to 1e-9.

    Returns a :class:`~boatbench.scoring.engine.base.TrackingResult` (``curves``: the combined per-alpha
    HOTA-family values with ``with_curves``, else None).
    """
    combined, per = evaluate_sequences(seqs, workers=workers)
    return tracking_result(combined, per, with_curves=with_curves)
