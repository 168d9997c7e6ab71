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

Per sequence the engine computes TrackEval's sufficient statistics only (``HOTA_TP`` ...,
``CLR_TP`` ..., ``IDTP`` ..., as :data:`boatbench.scoring.registry.TRACKING_STATISTICS` declares
them); sequences are combined and every field finalized by the registry's entries.
"""

from __future__ import annotations

import os

import numpy as np

from boatbench.scoring.registry import TrackEvalDicts

from .base import TrackingSequence, empty_sequence
from .fields import ALPHAS, statistics_result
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
    """One sequence: boxes sorted by time step, ids relabelled 0..N-1, overlapping pairs.

    ``pairs``: the :class:`FramePairs`; ``gt_label`` / ``tr_label``: each sorted box's id label;
    ``n_gt_ids`` / ``n_tr_ids``: distinct ids; ``gt_id_boxes`` / ``tr_id_boxes``: boxes per id label;
    ``pair_gt`` / ``pair_tr``: the id labels of each overlapping pair's two boxes."""

    def __init__(self, seq: TrackingSequence):
        pairs = seq.pairs
        if not (isinstance(pairs, FramePairs) and pairs.normalised and pairs.num_frames == seq.num_frames
                and len(pairs.g_t) == len(seq.gt_t) and len(pairs.p_t) == len(seq.tr_t)):
            try:
                pairs = FramePairs(seq.gt_t, seq.gt_bbox, seq.tr_t, seq.tr_bbox, seq.num_frames, normalised=True)
            except ValueError as exc:
                raise ValueError(f"sequence {seq.name!r}: {exc}") from None
        self.pairs = pairs
        self.num_frames = pairs.num_frames
        gt_uniq, gt_label = _unique_inverse(np.asarray(seq.gt_id, dtype=np.int64).reshape(-1)[pairs.g_order])
        tr_uniq, tr_label = _unique_inverse(np.asarray(seq.tr_id, dtype=np.int64).reshape(-1)[pairs.p_order])
        self.gt_label, self.tr_label = gt_label.reshape(-1), tr_label.reshape(-1)
        self.n_gt_ids, self.n_tr_ids = len(gt_uniq), len(tr_uniq)
        self.n_gt, self.n_tr = len(self.gt_label), len(self.tr_label)
        for step, label, n_ids in ((pairs.g_t, self.gt_label, self.n_gt_ids), (pairs.p_t, self.tr_label, self.n_tr_ids)):
            code = np.sort(step * max(n_ids, 1) + label)
            if np.any(code[1:] == code[:-1]):
                raise ValueError(f"sequence {seq.name!r}: an id occurs twice in one time step")
        self.gt_id_boxes = np.bincount(self.gt_label, minlength=self.n_gt_ids).astype(np.float64)
        self.tr_id_boxes = np.bincount(self.tr_label, minlength=self.n_tr_ids).astype(np.float64)
        self.pair_gt = self.gt_label[pairs.pair_gt_row]
        self.pair_tr = self.tr_label[pairs.pair_pred_row]

    def id_pair_code(self, gt_label, tr_label):
        """One integer per (gt id, tracker id) label pair."""
        return gt_label * self.n_tr_ids + tr_label


# --------------------------------------------------------------------------------------------
# HOTA


def _hota(seq: _Prepared) -> dict:
    """HOTA's statistics of one sequence: per alpha ``HOTA_TP/FN/FP`` and ``AssA/AssRe/AssPr/LocA``."""
    res = {k: np.zeros(_N_ALPHA) for k in ("HOTA_TP", "HOTA_FN", "HOTA_FP", "AssA", "AssRe", "AssPr")}
    n_gt, n_tr = seq.n_gt, seq.n_tr
    if n_tr == 0 or n_gt == 0:
        res["HOTA_FN" if n_tr == 0 else "HOTA_FP"] = float(n_gt or n_tr) * np.ones(_N_ALPHA)
        res["LocA"] = np.ones(_N_ALPHA)
        return res
    pairs = seq.pairs
    # Global alignment of the overlapping id pairs (time-ordered sums, as TrackEval adds them).
    id_pair, pair_of = _unique_inverse(seq.id_pair_code(seq.pair_gt, seq.pair_tr))
    overlap_sum = np.bincount(pair_of, weights=pairs.simiou, minlength=len(id_pair))
    pair_gt_id, pair_tr_id = id_pair // seq.n_tr_ids, id_pair % seq.n_tr_ids
    alignment = overlap_sum / (seq.gt_id_boxes[pair_gt_id] + seq.tr_id_boxes[pair_tr_id] - overlap_sum)
    score = alignment[pair_of] * pairs.sim
    support = score > 0
    conflict = pairs.conflict_frames(support)
    take = support & ~conflict[pairs.f]
    match_gt, match_tr, match_sim = [seq.pair_gt[take]], [seq.pair_tr[take]], [pairs.sim[take]]
    conflict_frames = np.flatnonzero(conflict)
    if conflict_frames.size:
        # one Hungarian per conflicting frame on its dense (gt, prediction) matrices, as
        # FramePairs.dense builds them; the frames' pair ranges and offsets looked up at once
        los = np.searchsorted(pairs.f, conflict_frames, "left").tolist()
        his = np.searchsorted(pairs.f, conflict_frames, "right").tolist()
        gt_start, pred_start = pairs.gt_start[conflict_frames].tolist(), pairs.pred_start[conflict_frames].tolist()
        n_gt_in, n_pred_in = pairs.gt_count[conflict_frames].tolist(), pairs.pred_count[conflict_frames].tolist()
        gt_rows, pred_rows, sims = [], [], []
        for lo, hi, g0, p0, a, b in zip(los, his, gt_start, pred_start, n_gt_in, n_pred_in):
            i, j = pairs.pair_gt_row[lo:hi] - g0, pairs.pair_pred_row[lo:hi] - p0
            sim = np.zeros((a, b))
            sim[i, j] = pairs.sim[lo:hi]
            weight = np.zeros((a, b))
            weight[i, j] = score[lo:hi]
            rows, cols = linear_sum_assignment(-weight)
            matched = sim[rows, cols]
            keep = matched > 0
            gt_rows.append(rows[keep] + g0)
            pred_rows.append(cols[keep] + p0)
            sims.append(matched[keep])
        match_gt.append(seq.gt_label[np.concatenate(gt_rows)])
        match_tr.append(seq.tr_label[np.concatenate(pred_rows)])
        match_sim.append(np.concatenate(sims))
    match_gt, match_tr, match_sim = np.concatenate(match_gt), np.concatenate(match_tr), np.concatenate(match_sim)
    # passes[i]: number of alphas at which match i counts (alphas ascending).
    passes = np.searchsorted(_ALPHA_THR, match_sim, side="right")
    per_pass = np.bincount(passes, minlength=_N_ALPHA + 1)
    tp = np.cumsum(per_pass[::-1])[::-1][1:].astype(np.float64)            # (19,)
    loc = np.cumsum(np.bincount(passes, weights=match_sim, minlength=_N_ALPHA + 1)[::-1])[::-1][1:]
    res["HOTA_TP"] = tp
    res["HOTA_FN"] = n_gt - tp
    res["HOTA_FP"] = n_tr - tp
    # Association: matches per id pair and alpha.
    matched_pair, matched_of = _unique_inverse(seq.id_pair_code(match_gt, match_tr))
    hist = np.bincount(matched_of * (_N_ALPHA + 1) + passes, minlength=len(matched_pair) * (_N_ALPHA + 1))
    hist = hist.reshape(len(matched_pair), _N_ALPHA + 1)
    matches = np.cumsum(hist[:, ::-1], axis=1)[:, ::-1][:, 1:].astype(np.float64)  # (id pairs, 19)
    gt_boxes = seq.gt_id_boxes[matched_pair // seq.n_tr_ids][:, None]
    tr_boxes = seq.tr_id_boxes[matched_pair % seq.n_tr_ids][:, None]
    denom_tp = np.maximum(1, tp)
    res["AssA"] = np.sum(matches * (matches / np.maximum(1, gt_boxes + tr_boxes - matches)), axis=0) / denom_tp
    res["AssRe"] = np.sum(matches * (matches / np.maximum(1, gt_boxes)), axis=0) / denom_tp
    res["AssPr"] = np.sum(matches * (matches / np.maximum(1, tr_boxes)), axis=0) / denom_tp
    res["LocA"] = np.maximum(1e-10, loc) / np.maximum(1e-10, tp)
    return res


# --------------------------------------------------------------------------------------------
# CLEAR


#: CLEAR's statistics (TrackEval's names).
_CLEAR_STATISTICS = ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MT", "PT", "ML", "Frag", "CLR_Frames", "MOTP_sum")


def _clear_matches(seq: _Prepared):
    """CLEAR's per-frame matches as (frame, gt label, tracker label, IoU), time-ordered."""
    pairs = seq.pairs
    support = pairs.sim >= _THRESHOLD - _EPS
    conflict = pairs.conflict_frames(support)
    take = support & ~conflict[pairs.f]
    frame, gt, tr, sim_all = pairs.f[take], seq.pair_gt[take], seq.pair_tr[take], pairs.sim[take]
    conflict_frames = np.flatnonzero(conflict)
    if not conflict_frames.size:
        return frame, gt, tr, sim_all
    # Conflicting frames, in time order; each needs the matches of the previous active frame.
    prev_active = np.full(seq.num_frames, -1)
    prev_active[pairs.active_frames[1:]] = pairs.active_frames[:-1]
    solved = {}
    extra = []
    for f in conflict_frames:
        p = prev_active[f]
        previous_match = np.full(seq.n_gt_ids, -1)
        if p >= 0:
            if p in solved:
                prev_gt, prev_tr = solved[p]
            else:
                lo, hi = np.searchsorted(frame, p, "left"), np.searchsorted(frame, p, "right")
                prev_gt, prev_tr = gt[lo:hi], tr[lo:hi]
            previous_match[prev_gt] = prev_tr
        lo, hi = pairs.frame_slice(f)
        sim = pairs.dense(f, pairs.sim, lo, hi)
        gt_in = seq.gt_label[pairs.gt_start[f]:pairs.gt_start[f] + pairs.gt_count[f]]
        tr_in = seq.tr_label[pairs.pred_start[f]:pairs.pred_start[f] + pairs.pred_count[f]]
        score = 1000 * (tr_in[None, :] == previous_match[gt_in][:, None]) + sim
        score[sim < _THRESHOLD - _EPS] = 0
        rows, cols = linear_sum_assignment(-score)
        keep = score[rows, cols] > 0 + _EPS
        rows, cols = rows[keep], cols[keep]
        solved[f] = (gt_in[rows], tr_in[cols])
        extra.append((np.full(len(rows), f), gt_in[rows], tr_in[cols], sim[rows, cols]))
    frame, gt, tr, sim_all = (np.concatenate([a] + [e[i] for e in extra])
                              for i, a in enumerate((frame, gt, tr, sim_all)))
    order = np.argsort(frame, kind="stable")
    return frame[order], gt[order], tr[order], sim_all[order]


def _clear(seq: _Prepared) -> dict:
    """CLEAR's statistics of one sequence (counts and the IoU sum of the matches)."""
    res = {k: 0 for k in _CLEAR_STATISTICS}
    n_gt, n_tr = seq.n_gt, seq.n_tr
    if n_tr == 0:
        res.update(CLR_FN=n_gt, ML=seq.n_gt_ids)
        return res
    if n_gt == 0:
        res.update(CLR_FP=n_tr)
        return res
    frame, gt, tr, sim = _clear_matches(seq)
    tp = len(frame)
    res["CLR_TP"], res["CLR_FN"], res["CLR_FP"] = tp, n_gt - tp, n_tr - tp
    res["MOTP_sum"] = float(np.sum(sim))
    # IDSW: a gt id matched to a tracker id other than the one it was last matched to.
    order = np.lexsort((frame, gt))
    gt_o, tr_o, frame_o = gt[order], tr[order], frame[order]
    same_gt = gt_o[1:] == gt_o[:-1]
    res["IDSW"] = int(np.sum(same_gt & (tr_o[1:] != tr_o[:-1])))
    # Frag: a gt id tracked in an active frame but not in the active frame before it.
    active_index = np.full(seq.num_frames, -1)
    active_index[seq.pairs.active_frames] = np.arange(len(seq.pairs.active_frames))
    active_o = active_index[frame_o]
    starts = np.ones(len(gt_o), bool)
    starts[1:] = ~(same_gt & (active_o[1:] == active_o[:-1] + 1))
    n_starts = np.bincount(gt_o[starts], minlength=seq.n_gt_ids)
    res["Frag"] = int(np.sum(n_starts[n_starts > 0] - 1))
    # MT / PT / ML from the share of its frames in which each gt id is matched.
    matched = np.bincount(gt, minlength=seq.n_gt_ids)
    has_boxes = seq.gt_id_boxes > 0
    ratio = matched[has_boxes] / seq.gt_id_boxes[has_boxes]
    res["MT"] = int(np.sum(ratio > 0.8))
    res["PT"] = int(np.sum(ratio >= 0.2)) - res["MT"]
    res["ML"] = seq.n_gt_ids - res["MT"] - res["PT"]
    res["CLR_Frames"] = seq.num_frames
    return res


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


def _identity(seq: _Prepared) -> dict:
    """Identity's statistics of one sequence: ``IDTP``, ``IDFN``, ``IDFP``."""
    res = {"IDTP": 0, "IDFN": 0, "IDFP": 0}
    n_gt, n_tr = seq.n_gt, seq.n_tr
    if n_tr == 0:
        res["IDFN"] = n_gt
        return res
    if n_gt == 0:
        res["IDFP"] = n_tr
        return res
    hit = seq.pairs.sim >= _THRESHOLD
    id_pair, overlaps = _unique_counts(seq.id_pair_code(seq.pair_gt[hit], seq.pair_tr[hit]))
    idtp = int(round(max_weight_matching(id_pair // seq.n_tr_ids, id_pair % seq.n_tr_ids, overlaps)))
    res["IDTP"], res["IDFN"], res["IDFP"] = idtp, n_gt - idtp, n_tr - idtp
    return res


# --------------------------------------------------------------------------------------------
# Entry points


def evaluate_sequence(seq: TrackingSequence) -> TrackEvalDicts:
    """TrackEval-style (HOTA, CLEAR, Identity) statistics of one sequence."""
    prepared = _Prepared(seq)
    return TrackEvalDicts(_hota(prepared), _clear(prepared), _identity(prepared))


def _default_workers(seqs) -> int:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    boxes = sum(len(s.gt_t) + len(s.tr_t) for s in seqs)
    return min(cores, len(seqs)) if boxes >= 200_000 and len(seqs) >= 4 else 1


def evaluate_sequences(seqs: list[TrackingSequence], workers: int | None = 1) -> dict:
    """``{name: statistics}`` (:func:`evaluate_sequence`) of every sequence; ``workers`` > 1 spreads
    sequences over processes (None: automatic, several only for large inputs), with identical results."""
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
    return dict(zip(names, results))


def compute_tracking(seqs: list[TrackingSequence], *, with_curves: bool = False, workers: int | None = 1,
                     statistics: dict | None = None):
    """HOTA, CLEAR and Identity fields (docs/metrics.md), equal to TrackEval's to 1e-9: the
    sequences' statistics combined and finalized by the registry's entries.

    Returns a :class:`~boatbench.scoring.engine.base.TrackingResult` (``curves``: the combined per-alpha
    HOTA-family values with ``with_curves``; ``statistics``, a dict, receives the per-sequence statistics).
    """
    per = evaluate_sequences(seqs, workers=workers)
    if statistics is not None:
        statistics.update(per)
    # No sequence at all combines like one empty sequence, as in the reference engine.
    return statistics_result(per, per or {"": evaluate_sequence(empty_sequence())}, with_curves=with_curves)
