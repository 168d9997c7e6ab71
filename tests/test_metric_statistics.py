"""Every registry metric has a bootstrap interval and a paired comparison, and each equals a direct
computation on the resample: the resampled videos' boxes pooled and finalized again (yaw), the
resampled sequences scored again by the engine (tracking), the swapped videos likewise.

The library combines per-video statistics with weights (sums x draw counts, weighted order
statistics); the direct computation concatenates the drawn videos' boxes (a video drawn twice
appears twice) and calls the same public scorer functions a split is scored with. They agree to
1e-9 (only the order of floating-point sums differs).
"""

from __future__ import annotations

import dataclasses
from itertools import product

import numpy as np
import pytest

from boatbench.scoring import intervals as iv
from boatbench.scoring import registry
from boatbench.scoring import yaw_metrics as ym
from boatbench.scoring.engine import fast
from boatbench.scoring.engine.synthetic_cases import random_sequence
from boatbench.scoring.per_video import by_video

VIDEOS = 6
RESAMPLES = 2 ** VIDEOS          # the permutation test enumerates every swap pattern (exact)


def _video(rng, name, noise, bins=36):
    """One video's yaw statistics with everything a metric can need: distributions, full rotations,
    world headings, missing predictions, several tracks over frames."""
    n_tracks, n_frames = int(rng.integers(1, 4)), int(rng.integers(3, 9))
    track = np.repeat(np.arange(n_tracks), n_frames)
    frame = np.tile(np.arange(n_frames), n_tracks)
    n = track.size
    gt = (rng.uniform(0, 360, n_tracks)[track] + 4.0 * frame) % 360
    pred = gt + rng.normal(0, noise, n) + 180.0 * (rng.random(n) < 0.15)
    pred[rng.random(n) < 0.1] = np.nan
    probs = rng.dirichlet(np.full(bins, 0.7), n)
    return ym.video_stats(gt_yaw=gt, pred_yaw=pred, track_id=track, frame=frame, bbox=rng.uniform(10, 150, (n, 4)),
                          yaw_probs=probs, has_probs=True, yaw_bins=bins, so3_err=np.abs(rng.normal(0, noise, n)),
                          heading_err=np.where(rng.random(n) < 0.7, np.abs(rng.normal(0, noise, n)), np.nan),
                          video_name=name)


def _yaw_scores(label, stats: dict) -> iv.VideoScores:
    pooled = ym.combine(list(stats.values()))
    return iv.VideoScores(name=label, task="yaw", names=list(stats), yaw=stats, count_missing=True, tracking=None,
                          metrics={"yaw": ym.finalize(pooled)})


def _direct_yaw(stats: dict, picks) -> dict:
    """The yaw metrics of the picked videos' boxes pooled (repeats counted again)."""
    return ym.finalize(ym.combine([stats[n] for n in picks]))


def _value(x):
    return np.nan if x is None else float(x)


def _quantiles(values, level=0.95):
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return None if v.size == 0 else list(np.quantile(v, [(1 - level) / 2, (1 + level) / 2]))


@pytest.fixture(scope="module")
def yaw_pair():
    rng = np.random.default_rng(5)
    names = [f"v{i}" for i in range(VIDEOS)]
    a = {n: _video(np.random.default_rng(100 + i), n, rng.uniform(10, 60)) for i, n in enumerate(names)}
    b = {n: _video(np.random.default_rng(100 + i), n, 5.0) for i, n in enumerate(names)}
    return a, b


def test_every_yaw_metric_has_an_interval_equal_to_pooling_the_resampled_boxes(yaw_pair):
    a, _ = yaw_pair
    scores = _yaw_scores("a", a)
    assert set(scores.metrics["yaw"]) == set(registry.METRICS_BY_FAMILY["yaw"])     # the walk covers all
    counts = iv.resample_counts(VIDEOS, 30, seed=3)
    got = iv.resampled_metrics(scores, counts)["yaw"]
    assert set(got) == set(registry.METRICS_BY_FAMILY["yaw"])
    direct = [_direct_yaw(a, [n for n, c in zip(scores.names, row) for _ in range(int(c))]) for row in counts]
    for key in registry.METRICS_BY_FAMILY["yaw"]:
        want = np.array([_value(d[key]) for d in direct])
        assert got[key] == pytest.approx(want, abs=1e-9, nan_ok=True), key
    intervals = iv.bootstrap_intervals(scores, resamples=30, seed=3)["yaw"]
    for key, interval in intervals.items():
        assert interval == pytest.approx(_quantiles([_value(d[key]) for d in direct]), abs=1e-9), key


def test_every_yaw_metric_has_a_paired_comparison_equal_to_direct_resamples_and_swaps(yaw_pair):
    a, b = yaw_pair
    sa, sb = _yaw_scores("a", a), _yaw_scores("b", b)
    keys = list(registry.METRICS_BY_FAMILY["yaw"])
    rows = {r["metric"]: r for r in iv.paired_comparison(sa, sb, metrics=keys, resamples=RESAMPLES, seed=1)}
    assert set(rows) == set(keys)
    counts = iv.resample_counts(VIDEOS, RESAMPLES, seed=1)
    boot = []
    for row in counts:
        picks = [n for n, c in zip(sa.names, row) for _ in range(int(c))]
        boot.append((_direct_yaw(a, picks), _direct_yaw(b, picks)))
    swaps = []
    for pattern in product((False, True), repeat=VIDEOS):
        a_swapped = {n: (b if s else a)[n] for n, s in zip(sa.names, pattern)}
        b_swapped = {n: (a if s else b)[n] for n, s in zip(sa.names, pattern)}
        swaps.append((_direct_yaw(a_swapped, sa.names), _direct_yaw(b_swapped, sa.names)))
    full_a, full_b = _direct_yaw(a, sa.names), _direct_yaw(b, sa.names)
    for key in keys:
        d = _value(full_b[key]) - _value(full_a[key])
        row = rows[key]
        assert row["difference"] == pytest.approx(d, abs=1e-9), key
        assert row["interval"] == pytest.approx(_quantiles([_value(y[key]) - _value(x[key]) for x, y in boot]),
                                                abs=1e-9), key
        dstar = np.array([_value(y[key]) - _value(x[key]) for x, y in swaps])
        dstar = dstar[np.isfinite(dstar)]
        assert row["p_permutation"] == pytest.approx(np.mean(np.abs(dstar) >= abs(d) - 1e-9 * max(1.0, abs(d))),
                                               abs=1e-12), key


def _renamed(seq, name):
    return dataclasses.replace(seq, name=name, pairs=None)


def test_every_tracking_metric_has_an_interval_and_comparison_equal_to_scoring_the_resample():
    rng = np.random.default_rng(8)
    seqs_a = [random_sequence(rng, f"s{i}", "mixed") for i in range(5)]
    seqs_b = [dataclasses.replace(s, tr_bbox=s.tr_bbox + rng.normal(0, 2, s.tr_bbox.shape)) for s in seqs_a]
    names = [s.name for s in seqs_a]
    yaw = {n: _video(np.random.default_rng(i), n, 20.0) for i, n in enumerate(names)}

    def scores(label, seqs):
        result = fast.compute_tracking(seqs)
        per = fast.evaluate_sequences(seqs)
        return iv.VideoScores(name=label, task="tracking", names=names, yaw=yaw, count_missing=False,
                              tracking=per, metrics={"yaw": {}, "tracking": result.combined})

    def direct(seqs, picks):
        by_name = {s.name: s for s in seqs}
        return fast.compute_tracking([_renamed(by_name[n], f"c{k}") for k, n in enumerate(picks)]).combined

    sa, sb = scores("a", seqs_a), scores("b", seqs_b)
    keys = list(registry.METRICS_BY_FAMILY["tracking"])
    counts = iv.resample_counts(len(names), 12, seed=2)
    got = iv.resampled_metrics(sa, counts)["tracking"]
    assert set(got) == set(keys)
    picks_of = [[n for n, c in zip(names, row) for _ in range(int(c))] for row in counts]
    reps = [direct(seqs_a, p) for p in picks_of]
    for key in keys:
        assert got[key] == pytest.approx([r[key] for r in reps], abs=1e-9), key
    rows = {r["metric"]: r for r in iv.paired_comparison(sa, sb, metrics=keys, resamples=32, seed=2)}
    boot = [(direct(seqs_a, p), direct(seqs_b, p)) for p in
            [[n for n, c in zip(names, row) for _ in range(int(c))] for row in iv.resample_counts(len(names), 32, 2)]]
    swaps = []
    for pattern in product((False, True), repeat=len(names)):
        mixed_a = [b if s else a for a, b, s in zip(seqs_a, seqs_b, pattern)]
        mixed_b = [a if s else b for a, b, s in zip(seqs_a, seqs_b, pattern)]
        swaps.append((direct(mixed_a, names), direct(mixed_b, names)))
    full_a, full_b = direct(seqs_a, names), direct(seqs_b, names)
    for key in keys:
        d = full_b[key] - full_a[key]
        assert rows[key]["difference"] == pytest.approx(d, abs=1e-9), key
        assert rows[key]["interval"] == pytest.approx(_quantiles([y[key] - x[key] for x, y in boot]), abs=1e-9), key
        dstar = np.array([y[key] - x[key] for x, y in swaps])
        assert rows[key]["p_permutation"] == pytest.approx(np.mean(np.abs(dstar) >= abs(d) - 1e-9 * max(1.0, abs(d))),
                                                     abs=1e-12), key


def test_a_part_of_the_videos_is_the_pooled_part():
    # a 0/1 weight row is a subset (a challenge's public or private part)
    rng = np.random.default_rng(4)
    stats = {f"v{i}": _video(rng, f"v{i}", 30.0) for i in range(5)}
    scores = _yaw_scores("a", stats)
    part = np.array([[1.0, 0.0, 1.0, 1.0, 0.0]])
    got = iv.resampled_metrics(scores, part)["yaw"]
    want = _direct_yaw(stats, ["v0", "v2", "v3"])
    exact = iv.part_metrics(scores, ["v0", "v2", "v3"])["yaw"]
    assert list(exact) == list(want)
    for key, value in want.items():
        assert got[key][0] == pytest.approx(_value(value), abs=1e-9, nan_ok=True), key
        assert exact[key] == pytest.approx(value, abs=1e-9) and type(exact[key]) is type(value), key


def test_each_statistic_a_metric_needs_is_declared():
    for family, metrics in registry.METRICS_BY_FAMILY.items():
        for m in metrics.values():
            assert m.needs and all(n in registry.STATISTICS[family] for n in m.needs), m.key


def test_by_video_replaces_each_videos_rows_in_place():
    video = np.array(["b", "a", "b", "a", "c"])
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    # per video: its values' cumulative sum, in input order; a second output that one video leaves None
    seen = []

    def fn(name, values):
        seen.append((name, values.tolist()))
        return np.cumsum(values), (None if name == "c" else values * 0)

    total, zeros = by_video(video, fn, x, start=(np.zeros(5), np.ones(5)))
    assert seen == [("a", [2.0, 4.0]), ("b", [1.0, 3.0]), ("c", [5.0])]
    assert total.tolist() == [1.0, 2.0, 4.0, 6.0, 5.0] and zeros is None
    empty = by_video(np.array([], dtype=str), fn, np.zeros(0), start=(np.zeros(0), None))
    assert empty[0].size == 0 and empty[1] is None and not seen[3:]
