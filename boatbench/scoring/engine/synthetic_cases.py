"""Generated tracking cases for engine parity tests and benchmarks (not a data set).

:func:`random_sequence` draws small hostile sequences: id switches, fragments, empty frames,
late starts, non-contiguous ids, duplicated boxes, coordinates on a coarse grid (ties in IoU)
and boxes at exactly IoU 0.5. :func:`large_sequences` builds the big benchmark case fast.
Boxes are x, y, w, h pixels; ``t`` is the time step.
"""

from __future__ import annotations

import numpy as np

from .base import TrackingSequence

PROFILES = ("mixed", "grid", "half", "dense", "no_tracker", "no_gt", "empty", "many_ids")


def _empty_columns():
    return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4))


def _from_rows(name, num_frames, gt_rows, tr_rows):
    def cols(rows):
        if not rows:
            return _empty_columns()
        arr = np.asarray(rows, dtype=float)
        return arr[:, 0].astype(np.int64), arr[:, 1].astype(np.int64), arr[:, 2:6].copy()
    return TrackingSequence(name, num_frames, *cols(gt_rows), *cols(tr_rows))


def random_sequence(rng: np.random.Generator, name: str = "seq", profile: str | None = None) -> TrackingSequence:
    """One random sequence of the given ``profile`` (random profile when None)."""
    if profile is None:
        profile = PROFILES[rng.integers(len(PROFILES))]
    num_frames = int(rng.integers(0 if profile == "empty" else 1, 25))
    n_tracks = int(rng.integers(1, 40 if profile == "many_ids" else 7))
    grid = profile in ("grid", "half") or rng.random() < 0.3
    scene = 40.0 if profile == "dense" else 120.0
    gt_rows, tr_rows = [], []
    next_tr = int(rng.integers(0, 1000))
    for k in range(n_tracks):
        gid = int(rng.integers(0, 10_000)) * n_tracks + k      # unique, non-contiguous
        start = int(rng.integers(0, max(num_frames, 1)))
        stop = int(rng.integers(start, max(num_frames, 1))) + 1
        pos = rng.uniform(0, scene, 2)
        size = rng.uniform(4, 30, 2)
        vel = rng.normal(0, 3, 2)
        tid = next_tr = next_tr + int(rng.integers(1, 50))
        for t in range(start, min(stop, num_frames)):
            if rng.random() < 0.1:            # gt gap: the track leaves and comes back
                continue
            box = np.r_[pos + vel * (t - start), size]
            if grid:
                box = np.round(box / 5) * 5
                box[2:] = np.maximum(box[2:], 5)
            gt_rows.append([t, gid, *box])
            if rng.random() < 0.15:           # missed detection: a fragment
                continue
            if rng.random() < 0.08:           # id switch from here on
                tid = next_tr = next_tr + int(rng.integers(1, 50))
            if profile == "half" or rng.random() < 0.1:
                pbox = box.copy()             # exactly IoU 0.5 (half the height) or identical
                if rng.random() < 0.5:
                    pbox[3] = pbox[3] / 2 if rng.random() < 0.5 else pbox[3] * 2
            elif grid:
                pbox = box + np.r_[np.round(rng.normal(0, 1, 2)) * 5, 0, 0]
            else:
                pbox = box + rng.normal(0, 0.15, 4) * np.r_[box[2:], box[2:]]
                pbox[2:] = np.maximum(pbox[2:], 0.5)
            tr_rows.append([t, tid, *pbox])
            if rng.random() < 0.05:           # a second tracker box on the same object
                next_tr += int(rng.integers(1, 50))
                tr_rows.append([t, next_tr, *pbox])
    if rng.random() < 0.3 and gt_rows:        # identical gt boxes (two objects, one box)
        row = list(gt_rows[int(rng.integers(len(gt_rows)))])
        row[1] = 10_000_000 + int(rng.integers(1000))
        gt_rows.append(row)
    for _ in range(int(rng.integers(0, 6))):  # false positives
        if num_frames:
            t = int(rng.integers(num_frames))
            next_tr += int(rng.integers(1, 50))
            tr_rows.append([t, next_tr, *rng.uniform(0, scene, 2), *rng.uniform(4, 30, 2)])
    order_g = rng.permutation(len(gt_rows))
    order_t = rng.permutation(len(tr_rows))
    gt_rows = [gt_rows[i] for i in order_g]
    tr_rows = [tr_rows[i] for i in order_t]
    gt_rows = _dedupe(gt_rows)
    tr_rows = _dedupe(tr_rows)
    if profile == "no_tracker":
        tr_rows = []
    if profile == "no_gt":
        gt_rows = []
    if profile == "empty":
        gt_rows, tr_rows = [], []
    return _from_rows(name, num_frames, gt_rows, tr_rows)


def _dedupe(rows):
    """Drop rows repeating a (time step, id) pair: an id occurs once per time step."""
    seen, out = set(), []
    for r in rows:
        key = (int(r[0]), int(r[1]))
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


def random_case(rng: np.random.Generator, max_sequences: int = 4) -> list[TrackingSequence]:
    """A few random sequences with distinct names."""
    n = int(rng.integers(1, max_sequences + 1))
    return [random_sequence(rng, f"video{i:02d}") for i in range(n)]


def large_sequences(videos: int = 20, frames: int = 1500, objects: int = 15, seed: int = 0,
                    distinct_ids: bool = False) -> list[TrackingSequence]:
    """The benchmark case: ``videos`` x ``frames`` with ~``objects`` boats per frame.

    Tracker output: noisy boxes, ~5 % missed (fragments), id switches every ~200 frames per
    track, ~5 % false positives. ``distinct_ids``: every tracker box gets its own id (and
    every ground-truth track lives 1-3 frames), the hostile many-ids case.
    """
    rng = np.random.default_rng(seed)
    seqs = []
    for v in range(videos):
        n_tracks = objects * 3
        life = frames // 3 if not distinct_ids else 3
        starts = rng.integers(0, max(frames - life, 1), n_tracks) if not distinct_ids else None
        t_list, id_list, box_list = [], [], []
        if distinct_ids:
            per = objects * frames // 2
            tid = np.arange(per)
            t0 = rng.integers(0, frames, per)
            ln = rng.integers(1, 4, per)
            tt = np.repeat(t0, ln) + np.concatenate([np.arange(k) for k in ln])
            gid = np.repeat(tid, ln)
            keep = tt < frames
            tt, gid = tt[keep], gid[keep]
            pos = rng.uniform(0, 3840, (per, 2))[gid] + rng.normal(0, 2, (len(gid), 2))
            size = rng.uniform(10, 80, (per, 2))[gid]
            t_list, id_list, box_list = [tt], [gid], [np.c_[pos, size]]
        else:
            for k in range(n_tracks):
                tt = np.arange(starts[k], min(starts[k] + life, frames))
                p0 = rng.uniform(0, 3840, 2)
                vel = rng.normal(0, 2, 2)
                size = rng.uniform(10, 80, 2)
                pos = p0 + vel * (tt - tt[0])[:, None]
                t_list.append(tt)
                id_list.append(np.full(len(tt), k))
                box_list.append(np.c_[pos, np.broadcast_to(size, (len(tt), 2))])
        gt_t = np.concatenate(t_list)
        gt_id = np.concatenate(id_list)
        gt_box = np.concatenate(box_list)
        keep = rng.random(len(gt_t)) > 0.05
        tr_t = gt_t[keep]
        if distinct_ids:
            tr_id = np.arange(len(tr_t)) + 17
        else:
            tr_id = gt_id[keep] * 1000 + (tr_t // int(rng.integers(150, 250)))
        tr_box = gt_box[keep] + rng.normal(0, 1.0, (int(keep.sum()), 4)) * np.c_[gt_box[keep, 2:], gt_box[keep, 2:]] * 0.08
        tr_box[:, 2:] = np.maximum(tr_box[:, 2:], 1.0)
        n_fp = len(tr_t) // 20
        fp_t = rng.integers(0, frames, n_fp)
        fp_box = np.c_[rng.uniform(0, 3840, (n_fp, 2)), rng.uniform(10, 80, (n_fp, 2))]
        fp_id = 10**7 + np.arange(n_fp) if distinct_ids else 10**7 + rng.integers(0, 50, n_fp) * 10**4 + fp_t // 30
        tr_t = np.concatenate([tr_t, fp_t])
        tr_id = np.concatenate([tr_id, fp_id])
        tr_box = np.concatenate([tr_box, fp_box])
        # an id occurs once per time step
        _, first = np.unique(tr_t * (2**40) + tr_id, return_index=True)
        first.sort()
        tr_t, tr_id, tr_box = tr_t[first], tr_id[first], tr_box[first]
        og = np.argsort(gt_t, kind="stable")
        ot = np.argsort(tr_t, kind="stable")
        seqs.append(TrackingSequence(f"video{v:03d}", frames, gt_t[og].astype(np.int64), gt_id[og].astype(np.int64),
                                     gt_box[og], tr_t[ot].astype(np.int64), tr_id[ot].astype(np.int64), tr_box[ot]))
    return seqs
