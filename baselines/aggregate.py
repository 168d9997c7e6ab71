"""Temporal aggregation of single-image yaw predictions along a track (the paper's Section "Method").

Inputs are per-box yaw distributions ``probs`` (T, B) over ``B`` equal bins (bin i centred at
``i * 360 / B`` degrees) and/or point predictions ``modes`` (T,) in degrees, ordered by frame
within one track. A track's history restarts when the track starts and after a gap of more than
``max_gap`` frames.

* ``mode-running-mean``: circular mean of the last ``k`` modes (k = 3).
* ``distribution-running-mean``: the paper's prediction
  ``P(R_{k+1}|Z_k) ~ P(R_k|Z_k) + Delta``, ``Delta = sum_l w_l (P_{l+1} - P_l)`` over the last
  ``k`` transitions of the track's (posterior) distributions with window weights ``w`` (equal,
  summing to 1), clipped at 0 and normalised. The new observation is rejected when its mode is more
  than ``reject_deg`` (90) degrees from the prediction's mode (the 180-degree flips of nearly
  symmetric hulls); otherwise prediction and observation are fused (``fuse="product"``: their
  normalised product, the default; ``"mean"``: their average). Optionally (``max_rejections``)
  the track re-initialises from the observation after so many rejections in a row, and returns
  to the hypothesis it left as soon as the observations agree with that one again (``return_after``).
  Choices where the paper leaves them open are listed in docs/baselines.md.
* ``distribution-running-mean-paper``: the paper's equations only, no extension: the same
  prediction from the last ``k`` transitions of the *observed* distributions (the network's
  ``P(R_l|Z_l)``), an observation farther than ``reject_deg`` from it rejected and replaced by the
  prediction, otherwise reported as it is (no fusion, no re-initialisation, no pooling).
* ``flip-vote``: the single-image yaw, turned by 180 degrees when most of the last ``window``
  single-image yaws of the track are more than ``far_deg`` away from it (causal);
  ``flip-vote-offline``: the same vote over all other frames of the track segment.
* ``hmm-filter`` / ``hmm-smoother``: the causal forward filter and the offline forward-backward
  smoother of a yaw-bin HMM (:mod:`boatbench.baselines.hmm`).

Numpy only; no torch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from boatbench.angles import circular_mean_deg, distribution_mode_deg, wrap_deg, yaw_error_deg  # noqa: F401 (re-exported)

METHODS = ("mode-running-mean", "distribution-running-mean", "distribution-running-mean-paper", "flip-vote",
           "flip-vote-offline", "hmm-filter", "hmm-smoother")
#: Methods that look at later frames of a track (not usable online).
OFFLINE_METHODS = ("flip-vote-offline", "hmm-smoother")


@dataclass(frozen=True)
class DRMParams:
    """Parameters of the distribution running mean (defaults chosen on the val splits, docs/baselines.md)."""

    k: int = 3                   # transitions in the window
    reject_deg: float = 90.0     # reject an observation whose mode is farther than this from the prediction's
    fuse: str = "product"        # "product" (normalised product, + floor) | "mean" (weighted average)
    obs_weight: float = 0.5      # weight of the observation in fuse="mean"
    delta_scale: float = 1.0 / 3.0   # multiplies the weighted mean transition: the paper's 1/k in front of the sum
    max_rejections: int = 3      # after so many rejections in a row the next far observation restarts (0: never)
    return_after: int = 0        # back to the hypothesis a re-init left after this many rejections (-1: never)
    memory: float = 0.7          # fuse="product": prediction ** memory (< 1 forgets old evidence, follows turns)
    floor: float = 1e-6          # added before normalising in fuse="product" (keeps mass everywhere)
    pool: bool = True            # fuse="product": report the normalised log-linear pool (see below)


@dataclass(frozen=True)
class FlipVoteParams:
    """Parameters of the flip votes."""

    window: int = 5              # flip-vote: the previous single-image yaws that vote
    far_deg: float = 90.0        # a vote against the current yaw: farther than this from it


def segments(frames: np.ndarray, max_gap: int | None) -> list[slice]:
    """Split one track's sorted frame indices where consecutive frames differ by more than ``max_gap``."""
    frames = np.asarray(frames)
    if frames.size == 0:
        return []
    if max_gap is None:
        return [slice(0, frames.size)]
    cut = np.flatnonzero(np.diff(frames) > max_gap) + 1
    bounds = np.concatenate([[0], cut, [frames.size]])
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def mode_running_mean(modes_deg: np.ndarray, k: int = 3) -> np.ndarray:
    """Circular mean of the last ``k`` modes (fewer at the start of the segment), degrees."""
    m = np.asarray(modes_deg, dtype=np.float64)
    out = np.empty_like(m)
    for t in range(m.size):
        out[t] = circular_mean_deg(m[max(0, t - k + 1):t + 1])
    return np.where(np.isnan(out), m, out)


def _normalise(p: np.ndarray) -> np.ndarray:
    s = p.sum()
    return p / s if s > 0 else np.full_like(p, 1.0 / p.size)


def distribution_running_mean(probs: np.ndarray, params: DRMParams = DRMParams(),
                              return_rejected: bool = False, return_restarts: bool = False):
    """Aggregate one track segment of distributions (T, B) -> (distributions (T, B), modes (T,) degrees).

    With ``return_rejected`` also a (T,) bool array: which observations were rejected; with
    ``return_restarts`` (after it) a (T,) bool array: where the filter (re)started from the
    observation alone (the first frame and every re-initialisation).

    Re-initialisation: after ``max_rejections`` far observations in a row the next far one
    restarts the filter from it. With ``return_after`` = r >= 0 the filter keeps the posterior a
    re-initialisation left; a far observation that agrees with it (mode within ``reject_deg``)
    counts towards going back, and the (r + 1)-th in a row fuses the observation with that old
    posterior and goes on from there (the hypothesis the re-initialisation left swaps places with
    the current one). A wrong run of images that outlasted the rejections is left again after
    r + 1 images instead of ``max_rejections + 1``: the lag behind the images' return.

    The filter's posterior after n fused frames is about ``prod_i obs_i ** w_i`` with weights
    ``w_i = memory ** age`` summing to ``S = 1 + memory + ... `` (up to ``1 / (1 - memory)``):
    consecutive frames of one boat are far from independent, so it is over-confident (on generator
    v6 val its 90 % credible sets held the truth 40-62 % of the time). With ``params.pool`` the
    reported distribution is ``posterior ** (1 / S)``, normalised: the log-linear pool
    of the fused observations with weights summing to 1 (a constant observation is reported as
    itself). It has the same mode as the posterior (the log-probabilities are scaled, so the
    argmax and the parabola refinement do not move); the filter itself runs on the posterior.
    """
    P = np.asarray(probs, dtype=np.float64)
    T, B = P.shape
    post = np.zeros_like(P)
    weight = np.ones(T)                  # S: total weight of the observations fused into post[t]
    rejected = np.zeros(T, bool)
    restarted = np.zeros(T, bool)
    hist: list[np.ndarray] = []          # posteriors of this segment
    run = back = 0
    left, left_S = None, 1.0             # the posterior (and its weight) the last re-initialisation left
    for t in range(T):
        obs = _normalise(np.clip(P[t], 0.0, None))
        if not hist:
            post[t] = obs
            hist.append(obs)
            restarted[t] = True
            continue
        S = weight[t - 1]
        pred = hist[-1]
        n_tr = min(params.k, len(hist) - 1)
        if n_tr > 0:
            # Equal window weights over the last n_tr transitions: Delta = (P_k - P_{k-n}) / n.
            delta = (hist[-1] - hist[-1 - n_tr]) / n_tr
            pred = _normalise(np.clip(pred + params.delta_scale * delta, 0.0, None))
        far = yaw_error_deg(distribution_mode_deg(obs), distribution_mode_deg(pred)) > params.reject_deg
        if far:
            run += 1
        agrees_left = (far and left is not None and params.return_after >= 0 and
                       yaw_error_deg(distribution_mode_deg(obs), distribution_mode_deg(left)) <= params.reject_deg)
        back = back + 1 if agrees_left else 0
        if agrees_left and back > params.return_after:
            # The images came back to the hypothesis the last re-initialisation left: return to it.
            (left, left_S), (old, old_S) = (hist[-1], S), (left, left_S)
            new = _normalise(old ** params.memory * obs + params.floor)
            S = params.memory * old_S + 1.0
            run = back = 0
            hist = []
        elif far and (params.max_rejections <= 0 or run <= params.max_rejections):
            rejected[t] = True
            new = pred
        elif far:
            # Too many rejections in a row: trust the images and start over from this observation.
            left, left_S = hist[-1], S
            run = back = 0
            hist = []
            new = obs
            S = 1.0
            restarted[t] = True
        else:
            run = 0
            if params.fuse == "mean":
                new = (1.0 - params.obs_weight) * pred + params.obs_weight * obs
            elif params.fuse == "product":
                new = _normalise(pred ** params.memory * obs + params.floor)
                S = params.memory * S + 1.0
            else:
                raise ValueError(f"fuse must be 'mean' or 'product', got {params.fuse!r}")
        post[t] = new
        weight[t] = S
        hist.append(new)
        if len(hist) > params.k + 1:
            hist.pop(0)
    modes = distribution_mode_deg(post)
    out = post
    if params.pool and params.fuse == "product":
        out = post ** (1.0 / weight[:, None])
        out = out / out.sum(axis=1, keepdims=True)
    extra = ((rejected,) if return_rejected else ()) + ((restarted,) if return_restarts else ())
    return (out, modes, *extra) if extra else (out, modes)


def flip_vote(yaw_deg: np.ndarray, params: FlipVoteParams = FlipVoteParams(), offline: bool = False) -> np.ndarray:
    """Which yaws of one track segment (T,) degrees to turn by 180 degrees: (T,) bool.

    Causal: yaw t is flipped when more than ``window / 2`` of the ``window`` yaws before it are
    farther than ``far_deg`` from it (so nothing flips before ``window // 2 + 1`` earlier frames
    exist). Offline: when more than half of the segment's other yaws are.
    """
    y = np.asarray(yaw_deg, dtype=np.float64)
    far = yaw_error_deg(y[:, None], y[None, :]) > params.far_deg            # (T, T): far[t, s]
    if offline:
        return far.sum(axis=1) > (y.size - 1) / 2.0
    out = np.zeros(y.size, bool)
    for t in range(y.size):
        votes = far[t, max(0, t - params.window):t]
        out[t] = votes.sum() > params.window / 2.0
    return out


def paper_window_weights(n: int, t: int = 0) -> np.ndarray:
    """The paper's ``omega_l`` over ``n`` transitions: 0 for ``l < t``, ``1 / (n - t)`` for ``l >= t``."""
    t = min(max(int(t), 0), n - 1)
    w = np.zeros(n)
    w[t:] = 1.0 / (n - t)
    return w


def paper_running_mean(probs: np.ndarray, *, k: int = 3, t: int = 0, reject_deg: float = 90.0,
                       return_rejected: bool = False):
    """The paper's prediction and rejection, literally, on one track segment (T, B).

    ``P(R_{k+1}|Z_k) ~ P(R_k|Z_k) + Delta``, ``Delta = (1/k) sum_l omega_l (P(R_{l+1}|Z_{l+1}) - P(R_l|Z_l))``
    over the last ``k`` transitions of the window (fewer at the start of a segment: ``k`` is then
    the number available), ``omega`` from :func:`paper_window_weights`; the prediction is clipped at 0
    and normalised (the one step a distribution needs). The window holds the network's distributions;
    an observation whose mode is more than ``reject_deg`` from the prediction's is "excluded": the
    prediction is reported and takes its place in the window. Accepted observations are reported
    unchanged. Returns (distributions (T, B), modes (T,) degrees[, rejected (T,) bool]).
    """
    P = np.asarray(probs, dtype=np.float64)
    T, _ = P.shape
    out = np.zeros_like(P)
    rejected = np.zeros(T, bool)
    window: list[np.ndarray] = []
    for i in range(T):
        obs = _normalise(np.clip(P[i], 0.0, None))
        n = min(k, len(window) - 1)
        if not window:
            new = obs
        else:
            pred = window[-1]
            if n > 0:
                steps = np.diff(np.stack(window[-1 - n:]), axis=0)          # (n, B) transitions, oldest first
                delta = (paper_window_weights(n, t)[:, None] * steps).sum(axis=0) / n
                pred = _normalise(np.clip(pred + delta, 0.0, None))
            far = yaw_error_deg(distribution_mode_deg(obs), distribution_mode_deg(pred)) > reject_deg
            rejected[i] = bool(far)
            new = pred if far else obs
        out[i] = new
        window.append(new)
        if len(window) > k + 1:
            window.pop(0)
    modes = distribution_mode_deg(out)
    return (out, modes, rejected) if return_rejected else (out, modes)


def aggregate_track(frames, probs=None, modes=None, method: str = "distribution-running-mean", *,
                    k: int = 3, max_gap: int | None = 5, params=None):
    """Aggregate one track (rows sorted by frame) -> (probs or None, yaw degrees (T,)).

    ``mode-running-mean`` and the flip votes need ``modes``; the others need ``probs`` (the HMMs
    both: ``modes`` is the single-image yaw that ``hmm.decide`` may keep).
    ``params``: the method's parameters (``DRMParams``, ``FlipVoteParams`` or
    ``hmm.HMMParams``; default: their defaults).
    """
    frames = np.asarray(frames)
    order_ok = np.all(np.diff(frames) > 0) if frames.size > 1 else True
    if not order_ok:
        raise ValueError("frames of a track must be strictly increasing")
    T = frames.size
    yaw = np.zeros(T)
    out_p = None if probs is None else np.zeros_like(np.asarray(probs, dtype=np.float64))
    for seg in segments(frames, max_gap):
        if method == "mode-running-mean":
            yaw[seg] = mode_running_mean(np.asarray(modes)[seg], k)
            if out_p is not None:
                out_p[seg] = np.asarray(probs)[seg]
        elif method == "distribution-running-mean":
            p, m = distribution_running_mean(np.asarray(probs)[seg], params or DRMParams(k=k))
            out_p[seg] = p
            yaw[seg] = m
        elif method == "distribution-running-mean-paper":
            p, m = paper_running_mean(np.asarray(probs)[seg], k=k, reject_deg=(params or DRMParams()).reject_deg)
            out_p[seg] = p
            yaw[seg] = m
        elif method in ("flip-vote", "flip-vote-offline"):
            m = np.asarray(modes, dtype=np.float64)[seg]
            flip = flip_vote(m, params or FlipVoteParams(), offline=method == "flip-vote-offline")
            yaw[seg] = np.where(flip, m + 180.0, m)
            if out_p is not None:
                p = np.asarray(probs, dtype=np.float64)[seg]
                out_p[seg] = np.where(flip[:, None], np.roll(p, p.shape[1] // 2, axis=1), p)
        elif method in ("hmm-filter", "hmm-smoother"):
            from boatbench.baselines import hmm

            run = hmm.hmm_smoother if method == "hmm-smoother" else hmm.hmm_filter
            hp = params or hmm.HMMParams()
            p, _ = run(np.asarray(probs)[seg], hp, frames=frames[seg])
            out_p[seg] = p
            yaw[seg] = hmm.decide(p, np.asarray(modes, dtype=np.float64)[seg], hp)
        else:
            raise ValueError(f"unknown aggregation {method!r}; expected one of {METHODS}")
    return out_p, wrap_deg(yaw)


def aggregate_boxes(frame, track_id, probs, modes, method: str, *, k: int = 3, max_gap: int | None = 5,
                    params=None):
    """Aggregate all boxes of one video: rows in any order, grouped by ``track_id``, ordered by frame.

    Returns (probs (N, B) or None for mode-running-mean, yaw (N,) degrees), aligned with the input rows.
    A track with two boxes in one frame keeps the first box of that frame in the history and
    passes the other through unchanged.
    """
    frame = np.asarray(frame, dtype=np.int64)
    track_id = np.asarray(track_id, dtype=np.int64)
    probs = np.asarray(probs, dtype=np.float64)
    modes = np.asarray(modes, dtype=np.float64)
    yaw = modes.copy()
    out_p = probs.copy()
    order = np.lexsort((frame, track_id))
    tid_sorted = track_id[order]
    starts = np.flatnonzero(np.r_[True, tid_sorted[1:] != tid_sorted[:-1]])
    ends = np.r_[starts[1:], order.size]
    for a, b in zip(starts, ends):
        rows = order[a:b]
        f = frame[rows]
        keep = np.r_[True, f[1:] != f[:-1]]
        rows = rows[keep]
        p, y = aggregate_track(frame[rows], probs[rows], modes[rows], method, k=k, max_gap=max_gap, params=params)
        yaw[rows] = y
        if p is not None and method != "mode-running-mean":
            out_p[rows] = p
    return (None if method == "mode-running-mean" else out_p), yaw
