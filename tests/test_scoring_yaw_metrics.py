"""Yaw metrics on tiny hand-computed cases (the arithmetic is written next to each expectation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boatbench.scoring import registry
from boatbench.scoring import yaw_metrics as ym


def test_error_wraps_around_zero():
    # 359 vs 1: |359 - 1| = 358, min(358, 360 - 358) = 2
    assert ym.yaw_errors([359.0], [1.0])[0] == pytest.approx(2.0)
    # -90 vs 270 are the same angle; 720 + 10 vs 10 too
    assert ym.yaw_errors([-90.0, 730.0], [270.0, 10.0]) == pytest.approx([0.0, 0.0])


def test_missing_prediction_counts_180():
    assert ym.yaw_errors([np.nan], [42.0])[0] == 180.0


def _finalized(err) -> dict:
    """The registry's yaw metrics of boxes with errors ``err`` (all predicted, no pairs)."""
    err = np.asarray(err, dtype=np.float64)
    z = np.zeros(0)
    boxes = registry.ScoredBoxes(err=err, n_labelled=err.size, n_missing=0, similarity=(1 + np.cos(np.deg2rad(err))) / 2,
                                 loglik=None, hpd_above=None, pair_steady=z.astype(bool), pair_flip=z.astype(bool),
                                 pair_jit=z, so3_err=None)
    return registry.finalize_yaw(boxes, has_probs=False, has_so3=False)


def test_acc30_is_inclusive():
    err = np.array([30.0, 30.000001, 15.0, 0.0])
    # <= 30: 30.0, 15.0, 0.0 -> 3 of 4 = 75 %; <= 15: 15.0, 0.0 -> 2 of 4 = 50 %
    assert _finalized(err)["acc30"] == 75.0
    assert _finalized(err)["acc15"] == 50.0
    assert _finalized([])["acc30"] is None


def test_finalize_with_missing():
    # gt 10, 20, 30, 40; predictions 10 (err 0), 60 (err 40), missing (180), 41 (err 1)
    st = ym.video_stats(gt_yaw=[10, 20, 30, 40], pred_yaw=[10, 60, np.nan, 41], track_id=[1, 2, 3, 4],
                        frame=[1, 1, 1, 1], bbox=np.full((4, 4), 10.0))
    m = ym.finalize(st)
    assert m["n"] == 4 and m["n_missing"] == 1
    assert m["acc30"] == 50.0                         # errors 0, 1 of [0, 40, 180, 1]
    assert m["median_error"] == pytest.approx(20.5)   # sorted 0, 1, 40, 180 -> (1 + 40) / 2
    assert m["mean_error"] == pytest.approx(221 / 4)  # (0 + 40 + 180 + 1) / 4
    # AOS: ((1+cos 0)/2 + (1+cos 40)/2 + 0 + (1+cos 1)/2) / 4
    aos = ((1 + 1) / 2 + (1 + math.cos(math.radians(40))) / 2 + (1 + math.cos(math.radians(1))) / 2) / 4
    assert m["yaw_aos"] == pytest.approx(100 * aos)
    # the tracking-task view scores only the 3 predicted boxes
    t = ym.finalize(st, count_missing=False)
    assert t["n"] == 3 and t["n_missing"] == 1 and t["median_error"] == 1.0
    assert t["yaw_aos"] == pytest.approx(100 * aos)   # same denominator: all labelled boxes


def test_loglik_uniform_and_peaked():
    B = 72
    uniform = np.full((3, B), 1.0 / B)
    st = ym.video_stats(gt_yaw=[0, 100, 200], pred_yaw=[0, 0, 0], track_id=[1, 2, 3], frame=[1, 1, 1],
                        bbox=np.ones((3, 4)), yaw_probs=uniform, has_probs=True, yaw_bins=B)
    m = ym.finalize(st)
    # log((1/72) * 72 / (2 pi)) = log(1 / (2 pi)) = -1.8379
    assert m["loglik"] == pytest.approx(-math.log(2 * math.pi)) and m["loglik"] == pytest.approx(-1.8379, abs=1e-4)
    # all mass in the true bin: log(1 * 72 / 2pi) = log(11.459) = 2.4388
    p = np.zeros((1, B)); p[0, 5] = 1.0    # bin 5 is centred at 25 deg, covers [22.5, 27.5)
    st = ym.video_stats(gt_yaw=[24.0], pred_yaw=[25.0], track_id=[1], frame=[1], bbox=np.ones((1, 4)),
                        yaw_probs=p, has_probs=True, yaw_bins=B)
    assert ym.finalize(st)["loglik"] == pytest.approx(math.log(72 / (2 * math.pi)))
    # the truth in an empty bin is floored: log(1e-9 * 72 / 2pi)
    st = ym.video_stats(gt_yaw=[90.0], pred_yaw=[25.0], track_id=[1], frame=[1], bbox=np.ones((1, 4)),
                        yaw_probs=p, has_probs=True, yaw_bins=B)
    assert ym.finalize(st)["loglik"] == pytest.approx(math.log(1e-9 * 72 / (2 * math.pi)))


def test_missing_distribution_scores_the_floor():
    B = 4
    p = np.array([[0.25] * 4, [np.nan] * 4])
    st = ym.video_stats(gt_yaw=[0, 0], pred_yaw=[0, np.nan], track_id=[1, 2], frame=[1, 1], bbox=np.ones((2, 4)),
                        yaw_probs=p, has_probs=True, yaw_bins=B)
    # (log(0.25 * 4 / 2pi) + log(1e-9 * 4 / 2pi)) / 2
    expect = (math.log(1 / (2 * math.pi)) + math.log(1e-9 * 4 / (2 * math.pi))) / 2
    assert ym.finalize(st)["loglik"] == pytest.approx(expect)


def test_hpd_coverage():
    # 4 bins (0, 90, 180, 270), p = [0.5, 0.3, 0.15, 0.05].
    p = np.array([[0.5, 0.3, 0.15, 0.05]] * 4)
    gt = [0.0, 90.0, 180.0, 270.0]
    st = ym.video_stats(gt_yaw=gt, pred_yaw=[0] * 4, track_id=[1, 2, 3, 4], frame=[1] * 4, bbox=np.ones((4, 4)),
                        yaw_probs=p, has_probs=True, yaw_bins=4)
    m = ym.finalize(st)
    # mass strictly above the true bin: 0, 0.5, 0.8, 0.95.
    # 50 % set: above < 0.5 -> only bin 0 -> 1 of 4 = 25 %; 90 % set: above < 0.9 -> bins 0,1,2 -> 75 %
    assert m["coverage50"] == 25.0 and m["coverage90"] == 75.0


def test_flip_rate_and_jitter_on_a_tiny_track():
    # one track, frames 1, 2, 4, 5 (3 is unlabelled: the pair is (2, 4)); truth 0, 10, 20, 100
    gt = [0.0, 10.0, 20.0, 100.0]
    pred = [0.0, 180.0, 25.0, 100.0]
    st = ym.video_stats(gt_yaw=gt, pred_yaw=pred, track_id=[7] * 4, frame=[1, 2, 4, 5], bbox=np.ones((4, 4)))
    m = ym.finalize(st)
    # pairs: (1,2) truth turns 10 (<30), prediction turns 180 (>90): flip
    #        (2,4) truth turns 10 (<30), prediction turns err(180, 25) = 155 (>90): flip
    #        (4,5) truth turns 80 (not < 30): not counted for flips
    assert m["n_pairs"] == 3
    assert m["flip_rate"] == pytest.approx(100.0)      # 2 of 2 steady pairs
    # jitter: err(pred diff, gt diff): (180-0) vs 10 -> 170; (25-180 = -155) vs 10 -> 165; (75) vs 80 -> 5
    assert m["jitter"] == pytest.approx(165.0)          # median of 170, 165, 5


def test_pairs_skip_missing_predictions_and_other_tracks():
    st = ym.video_stats(gt_yaw=[0, 0, 0, 0], pred_yaw=[0, np.nan, 0, 0], track_id=[1, 1, 1, 2],
                        frame=[1, 2, 3, 1], bbox=np.ones((4, 4)))
    # track 1 pairs (1,2) and (2,3) both touch the missing frame 2; track 2 has one box
    assert ym.finalize(st)["n_pairs"] == 0 and ym.finalize(st)["flip_rate"] is None


def test_empty_input_values_follow_the_registry():
    from boatbench.scoring.registry import METRICS_BY_FAMILY

    m = ym.finalize(ym.YawStats.empty())
    for key, value in m.items():
        assert value == METRICS_BY_FAMILY["yaw"][key].empty, key


def test_pieces_equal_all_at_once():
    rng = np.random.default_rng(3)
    parts, allgt, allpred, alltrack, allframe = [], [], [], [], []
    for v in range(5):
        n = int(rng.integers(1, 30))
        gt = rng.uniform(0, 360, n); pred = gt + rng.normal(0, 40, n)
        pred[rng.random(n) < 0.1] = np.nan
        track = rng.integers(1, 4, n); frame = np.arange(n)
        parts.append(ym.video_stats(gt_yaw=gt, pred_yaw=pred, track_id=track, frame=frame, bbox=np.ones((n, 4))))
        allgt.append(gt); allpred.append(pred); alltrack.append(track + 10 * v); allframe.append(frame)
    pooled = ym.finalize(ym.combine(parts))
    once = ym.finalize(ym.video_stats(gt_yaw=np.concatenate(allgt), pred_yaw=np.concatenate(allpred),
                                      track_id=np.concatenate(alltrack), frame=np.concatenate(allframe),
                                      bbox=np.ones((sum(map(len, allgt)), 4))))
    assert pooled.keys() == once.keys()
    for k in pooled:
        assert pooled[k] == pytest.approx(once[k], rel=1e-12, abs=1e-12), k


def test_subset_keeps_pairs_inside():
    st = ym.video_stats(gt_yaw=[0, 10, 20], pred_yaw=[0, 10, 20], track_id=[1, 1, 1], frame=[1, 2, 3],
                        bbox=np.array([[0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 100, 100]], float))
    small = st.subset(st.size == 0)
    assert len(small) == 2 and small.pair_i.tolist() == [0] and small.pair_j.tolist() == [1]


def test_size_and_distance_classes():
    # areas 31*31 = 961 < 1024 (small), 32*32 = 1024 (medium), 96*96 = 9216 (large)
    assert ym.size_class([[0, 0, 31, 31], [0, 0, 32, 32], [0, 0, 96, 96]]).tolist() == [0, 1, 2]
    assert ym.distance_class([10.0, 50.0, 200.0, np.nan]).tolist() == [0, 1, 2, -1]


def test_finalize_temporal_equals_the_simple_functions():
    rng = np.random.default_rng(4)
    n = 200
    gt = np.cumsum(rng.normal(0, 20, n)) % 360
    pred = gt + rng.normal(0, 60, n)
    pred[rng.random(n) < 0.1] = np.nan
    track = np.repeat(np.arange(10), 20)
    frame = np.tile(np.arange(20), 10)
    st = ym.video_stats(gt_yaw=gt, pred_yaw=pred, track_id=track, frame=frame, bbox=np.ones((n, 4)))
    i, j = ym.consecutive_pairs(np.zeros(n), track, frame)
    ok = ~np.isnan(pred[i]) & ~np.isnan(pred[j])
    i, j = i[ok], j[ok]
    m = ym.finalize(st)
    assert m["n_pairs"] == i.size
    # the definitions of docs/metrics.md, written out on the pairs
    def err(a, b):
        d = np.abs(np.asarray(a) - np.asarray(b)) % 360.0
        return np.minimum(d, 360.0 - d)

    steady = err(gt[i], gt[j]) < 30.0
    assert m["flip_rate"] == pytest.approx(100.0 * np.mean(err(pred[i], pred[j])[steady] > 90.0))
    assert m["jitter"] == pytest.approx(np.median(err(pred[j] - pred[i], gt[j] - gt[i])))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 8, 9, 1000, 1001, 65536, 65537])
def test_median_of_is_numpys_median_bit_for_bit(n):
    """registry.median_of (one partition) gives numpy's median, ties, repeated values and NaN included."""
    rng = np.random.default_rng(n)
    cases = [rng.uniform(0, 180, n), rng.integers(0, 4, n).astype(np.float64), np.round(rng.uniform(0, 180, n), 1),
             np.full(n, 180.0), rng.uniform(-1e300, 1e300, n)]
    with_nan = rng.uniform(0, 180, n)
    with_nan[rng.integers(0, n)] = np.nan
    cases.append(with_nan)
    for values in cases:
        want = np.median(values)
        got = registry.median_of(values.copy())
        assert np.float64(got).tobytes() == np.float64(want).tobytes(), (values[:5], got, want)
        me = registry.Sample(values).median()
        assert (math.isnan(me) and np.isnan(want)) or me == float(want)


def test_temporal_diagnostics_by_hand():
    # track 1 on labelled frames 0, 5, 6, 9 (gaps do not separate consecutive labelled frames):
    #   errors 40, 40, 0, 40 -> wrong wrong right wrong; track 2 on frames 1-4: 40, missing, 0, 0
    #   (task yaw: the missing box counts 180, wrong) -> wrong wrong right right
    gt = np.zeros(8)
    pred = np.array([40, 40, 0, 40, 40, np.nan, 0, 0], dtype=float)
    track = np.array([1, 1, 1, 1, 2, 2, 2, 2])
    frame = np.array([0, 5, 6, 9, 1, 2, 3, 4])
    m = ym.finalize(ym.video_stats(gt_yaw=gt, pred_yaw=pred, track_id=track, frame=frame, bbox=np.ones((8, 4))))
    # pairs with a wrong first box: (0,5) W->W, (5,6) W->R, (1,2) W->W, (2,3) W->R -> 2 of 4
    assert m["persistence"] == 50.0
    # wrong runs: track 1 [0,5] (2) and [9] (1); track 2 [1,2] (2) -> all 5 wrong boxes in runs of 1-2
    assert m["wrong_in_runs_1_2"] == 100.0 and m["wrong_in_runs_3_4"] == 0.0
    # track 1: 3 of 4 wrong (mostly wrong); track 2: 2 of 4 (neither mostly right nor mostly wrong)
    assert m["mostly_wrong_tracks"] == 100.0 * 4 / 8 and m["always_wrong_tracks"] == 0.0
    # ceiling: no track is mostly right, so it is acc30 itself: 3 right of 8
    assert m["consensus_ceiling"] == m["acc30"] == 100.0 * 3 / 8
    # task tracking: the unmatched box is not scored; it ends track 2's run and its pairs are dropped
    t = ym.finalize(ym.video_stats(gt_yaw=gt, pred_yaw=pred, track_id=track, frame=frame, bbox=np.ones((8, 4))),
                    count_missing=False)
    # pairs: (0,5) W->W, (5,6) W->R; track 2: (1,2) and (2,3) touch the unscored box, (3,4) starts right
    assert t["persistence"] == 50.0
    # track 2 now has 1 wrong of 3 scored: mostly right -> its 3 boxes count right; track 1 stays (1 right)
    assert t["consensus_ceiling"] == 100.0 * (1 + 3) / 7


def test_breakdowns_by_camera_bearing_track_length_and_hull(tmp_path):
    import dataclasses
    import json

    from boatbench.dataset.coco_video import save_coco_video
    from boatbench.scoring.scorer import evaluate
    from scoring_helpers import dumps, make_dataset, make_video

    # track 1: 12 frames, bow-on (yaw 10); track 2: 3 frames, stern-on (yaw 185); frames 1-6 pitched
    # 10 deg (low), 7-12 pitched 70 deg (steep); the camera at 5 m (low)
    boxes = [{"frame": f, "track": 1, "bbox": [10 * f, 10, 40, 30], "yaw": 10.0} for f in range(1, 13)]
    boxes += [{"frame": f, "track": 2, "bbox": [500, 10 * f, 40, 30], "yaw": 185.0} for f in range(1, 4)]
    video = make_video("clip", boxes, 12)
    meta = {"gimbal_pitch": np.where(np.arange(12) < 6, 10.0, 70.0), "altitude": np.full(12, 5.0)}
    video = dataclasses.replace(video, frames=dataclasses.replace(video.frames, meta=meta))
    (tmp_path / "annotations").mkdir()
    gt = tmp_path / "annotations" / "instances_val.json"
    save_coco_video(make_dataset([video]), gt)
    (tmp_path / "synth_tracks_val.json").write_text(json.dumps({"clip": {"1": {"hull": "canoe", "symmetric": True},
                                                                         "2": {"hull": "tug", "symmetric": False}}}))
    preds = [{"video": "clip", "frame": b["frame"], "track_id": b["track"], "yaw": b["yaw"]} for b in boxes]
    doc = dumps({"dataset": "synth-uav", "split": "val", "task": "yaw", "method": {"name": "m"}, "predictions": preds})
    b = evaluate(doc, gt_file=gt)["breakdowns"]
    count = {k: {g: v["n"] for g, v in groups.items()} for k, groups in b.items()}
    assert count["pitch"] == {"low": 6 + 3, "steep": 6}             # track 2 lies in frames 1-3
    assert count["altitude"] == {"low": 15}
    assert count["bearing"] == {"bow": 12, "stern": 3}
    assert count["track_length"] == {"short": 3, "medium": 12}      # 3 < 10 <= 12 < 50
    assert count["hull"] == {"symmetric": 12, "asymmetric": 3}
    # without the tracks file there is no hull breakdown
    (tmp_path / "synth_tracks_val.json").unlink()
    assert "hull" not in evaluate(doc, gt_file=gt)["breakdowns"]
