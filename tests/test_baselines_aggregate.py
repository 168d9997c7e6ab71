"""Temporal aggregation and the trajectory baseline on hand-made sequences."""

import numpy as np

from boatbench.angles import yaw_error_deg
from boatbench.baselines import aggregate as A
from boatbench.baselines.trajectory import TrajectoryParams, trajectory_yaw
from boatbench.camera import Intrinsics, ground_to_pixel
from boatbench.dataset.model import BoxTable, FrameTable, Video, VideoInfo

B = 72
CENTRES = np.arange(B) * 5.0


def peak(mu, kappa=10.0):
    """A von Mises-shaped yaw distribution over the 72 bins, mode at ``mu`` degrees."""
    p = np.exp(kappa * np.cos(np.deg2rad(CENTRES - mu)))
    return p / p.sum()


def test_distribution_mode_is_sub_bin():
    assert abs(A.distribution_mode_deg(peak(47.0)) - 47.0) < 0.5
    assert abs(A.distribution_mode_deg(peak(358.0)) % 360 - 358.0) < 0.5


def test_single_flip_is_rejected():
    truth = np.full(12, 30.0)
    obs = np.array([peak(t) for t in truth])
    obs[6] = peak(210.0)                       # one 180-degree flip
    post, modes, rej = A.distribution_running_mean(obs, return_rejected=True)
    assert rej.tolist() == [i == 6 for i in range(12)]
    assert yaw_error_deg(modes, truth).max() < 1.0
    # The single-image modes do flip: error 180 at frame 6.
    assert yaw_error_deg(A.distribution_mode_deg(obs[6]), 30.0) > 179
    # Posteriors stay distributions.
    assert np.allclose(post.sum(1), 1.0) and (post >= 0).all()


def test_steady_turn_is_followed():
    # Defaults (product fusion, memory 0.7): a turn of 2 deg per frame (20 deg/s at 10 FPS), 120 deg in all.
    truth = 10.0 + 2.0 * np.arange(60)
    obs = np.array([peak(t) for t in truth])
    post, modes, rej = A.distribution_running_mean(obs, return_rejected=True)
    assert not rej.any()
    err = yaw_error_deg(modes, truth)
    assert err.max() < 8.0                       # a lag of a few frames, not a lock
    assert yaw_error_deg(modes[-1], truth[-1]) < 8.0
    # The averaging fusion follows even a fast turn of 6 deg per frame (lags about one step).
    truth = 10.0 + 6.0 * np.arange(40)
    obs = np.array([peak(t) for t in truth])
    _, modes, rej = A.distribution_running_mean(obs, A.DRMParams(fuse="mean", delta_scale=1.0), return_rejected=True)
    assert not rej.any() and yaw_error_deg(modes, truth).max() < 10.0


def test_flip_during_turn_is_rejected():
    truth = 10.0 + 2.0 * np.arange(20)
    obs = np.array([peak(t) for t in truth])
    obs[10] = peak(truth[10] + 180.0)
    _, modes, rej = A.distribution_running_mean(obs, return_rejected=True)
    assert np.flatnonzero(rej).tolist() == [10]
    assert yaw_error_deg(modes, truth).max() < 10.0


def test_persistent_change_reinitialises():
    # A wrong first frame must not lock the track: after max_rejections (3) far observations
    # in a row, the fourth one restarts the history.
    obs = np.array([peak(200.0)] + [peak(20.0)] * 8)
    _, modes, rej = A.distribution_running_mean(obs, A.DRMParams(max_rejections=3), return_rejected=True)
    assert rej.tolist() == [False, True, True, True, False, False, False, False, False]
    assert yaw_error_deg(modes[4:], 20.0).max() < 1.0


def test_mode_running_mean():
    m = np.array([10.0, 20.0, 30.0, 350.0, 350.0])
    out = A.mode_running_mean(m, k=3)
    # 10; mean(10, 20) = 15; mean(10, 20, 30) = 20; mean(20, 30, -10) = 13.3; mean(30, -10, -10) ~ 3.3
    assert np.allclose(out[:3], [10.0, 15.0, 20.0])
    assert abs(out[3] - 13.25) < 0.5            # circular mean, close to the arithmetic 13.3
    assert yaw_error_deg(out[4], 3.3) < 0.5


def test_segments_and_reset_after_gap():
    assert A.segments(np.array([1, 2, 3, 10, 11]), 5) == [slice(0, 3), slice(3, 5)]
    obs = np.array([peak(0.0)] * 3 + [peak(180.0)] * 3)
    _, yaw = A.aggregate_track(np.array([1, 2, 3, 20, 21, 22]), obs, A.distribution_mode_deg(obs),
                               "distribution-running-mean", max_gap=5)
    assert yaw_error_deg(yaw[3:], 180.0).max() < 1.0     # new segment: no rejection against the old one


def test_aggregate_boxes_groups_tracks():
    frame = np.array([1, 1, 2, 2, 3, 3])
    track = np.array([1, 2, 1, 2, 1, 2])
    probs = np.array([peak(0), peak(90), peak(180), peak(90), peak(0), peak(90)])
    modes = A.distribution_mode_deg(probs)
    p, yaw = A.aggregate_boxes(frame, track, probs, modes, "distribution-running-mean")
    assert yaw_error_deg(yaw[[0, 2, 4]], 0.0).max() < 1.0        # track 1's flip at frame 2 rejected
    assert yaw_error_deg(yaw[[1, 3, 5]], 90.0).max() < 1.0
    none, yaw_m = A.aggregate_boxes(frame, track, probs, modes, "mode-running-mean")
    assert none is None and np.isclose(yaw_m[1], 90.0, atol=0.5)


# --- trajectory ------------------------------------------------------------------------------------

def _video(n_frames, K, altitude=50.0, pitch=90.0, cam_heading=0.0, fps=10.0):
    meta = {c: np.full(n_frames, np.nan) for c in ("altitude", "gimbal_pitch", "gimbal_heading", "gimbal_roll",
                                                   "compass_heading", "latitude", "longitude", "speed", "timestamp")}
    meta.update(altitude=np.full(n_frames, altitude), gimbal_pitch=np.full(n_frames, pitch),
                gimbal_heading=np.full(n_frames, cam_heading), gimbal_roll=np.zeros(n_frames))
    ft = FrameTable(np.arange(n_frames), np.arange(n_frames), [f"{i:06d}.jpg" for i in range(n_frames)], meta)
    return Video(VideoInfo(1, "v", 640, 480, fps, K), ft, BoxTable.empty())


def test_trajectory_heading_of_a_straight_run():
    K = Intrinsics.from_fov(640, 480, 60.0)
    n = 8
    video = _video(n, K, cam_heading=90.0)              # camera looks east, straight down
    # Boat sails north at 2 m/s (0.2 m per frame at 10 FPS); its bottom centre traces the path.
    east = np.full(n, 3.0)
    north = 1.0 + 0.2 * np.arange(n)
    u, v, _ = ground_to_pixel(east, north, K, 50.0, 90.0, 90.0)
    bbox = np.stack([u - 10, v - 8, np.full(n, 20.0), np.full(n, 8.0)], 1)
    yaw = trajectory_yaw(video, np.arange(n), np.ones(n, int), bbox)
    # heading 0 (north), camera heading 90: yaw = 0 - 90 - 180 = 90 (mod 360).
    assert np.allclose(yaw[2:], 90.0, atol=1e-6)
    assert np.allclose(yaw[:2], 0.0)                     # fewer than three positions: the default yaw 0


def test_trajectory_stationary_boat_keeps_default_or_previous():
    K = Intrinsics.from_fov(640, 480, 60.0)
    n = 6
    video = _video(n, K)
    u, v, _ = ground_to_pixel(np.zeros(n), np.full(n, 5.0), K, 50.0, 90.0, 0.0)
    bbox = np.stack([u - 10, v - 8, np.full(n, 20.0), np.full(n, 8.0)], 1)
    yaw = trajectory_yaw(video, np.arange(n), np.ones(n, int), bbox, TrajectoryParams(min_speed=0.5))
    assert np.allclose(yaw, 0.0)                         # never moved: the documented default
    # Moves east for 3 frames, then stops: the heading of the motion is kept.
    e = np.r_[0.0, 0.3, 0.6, 0.6, 0.6, 0.6]
    u, v, _ = ground_to_pixel(e, np.full(n, 5.0), K, 50.0, 90.0, 0.0)
    bbox = np.stack([u - 10, v - 8, np.full(n, 20.0), np.full(n, 8.0)], 1)
    yaw = trajectory_yaw(video, np.arange(n), np.ones(n, int), bbox)
    # heading 90 (east), camera heading 0: yaw = 90 - 0 - 180 = 270.
    assert np.allclose(yaw[2:], 270.0, atol=1e-6)


def test_sea_plane_velocity_across_and_along_the_line_of_sight():
    from boatbench.angles import distribution_mode_deg
    from boatbench.baselines.hmm import HMMParams, with_evidence
    from boatbench.baselines.trajectory import heading_log_weights, line_of_sight_velocity

    K = Intrinsics.from_fov(640, 480, 60.0)
    n = 12
    video = _video(n, K, altitude=20.0, pitch=30.0, cam_heading=0.0)   # a low camera looking north
    # Boat 40 m north of the camera sails east (to the camera's right) at 3 m/s: 0.3 m a frame at 10 FPS.
    east = -1.5 + 0.3 * np.arange(n)
    u, v, _ = ground_to_pixel(east, np.full(n, 40.0), K, 20.0, 30.0, 0.0)
    bbox = np.stack([u - 10, v - 8, np.full(n, 20.0), np.full(n, 8.0)], 1)
    m = line_of_sight_velocity(video, np.arange(n), np.ones(n, int), bbox, window=3)
    assert np.allclose(m.lateral[n // 2], 3.0, atol=0.05) and abs(m.radial[n // 2]) < 0.15
    assert np.allclose(m.bearing[n // 2], np.rad2deg(np.arctan2(east[n // 2], 40.0)) % 360, atol=0.1)
    # heading east, camera heading 0: yaw = 90 - 0 - 180 = 270; the evidence peaks there, its flip loses most
    w = heading_log_weights(m, 72, weight_lateral=1.0, weight_radial=1.0, speed_scale=1.0)
    assert abs(((distribution_mode_deg(np.exp(w[n // 2:n // 2 + 1]))[0] - 270.0 + 180) % 360) - 180) < 6
    assert w[n // 2, 270 // 5] > 0.95 and w[n // 2, 90 // 5] < -0.95
    # the same boat sailing north (away): radial only; a weight of 0 on the radial part leaves it out
    north = 40.0 + 0.3 * np.arange(n)
    u, v, _ = ground_to_pixel(np.zeros(n), north, K, 20.0, 30.0, 0.0)
    bbox_n = np.stack([u - 10, v - 8, np.full(n, 20.0), np.full(n, 8.0)], 1)
    mn = line_of_sight_velocity(video, np.arange(n), np.ones(n, int), bbox_n, window=3)
    assert np.allclose(mn.radial[n // 2], 3.0, atol=0.05) and abs(mn.lateral[n // 2]) < 0.05
    assert np.allclose(heading_log_weights(mn, 72, 1.0, 0.0), 0.0, atol=0.02)
    # causal: frame t's velocity uses frames up to t only; the first two frames have too few positions
    later = bbox.copy()
    later[8:, 0] += 100.0
    mc = line_of_sight_velocity(video, np.arange(n), np.ones(n, int), bbox, window=3, causal=True)
    mc2 = line_of_sight_velocity(video, np.arange(n), np.ones(n, int), later, window=3, causal=True)
    assert np.array_equal(mc.lateral[:8], mc2.lateral[:8]) and (mc.lateral[:2] == 0).all()
    # no altitude (a video without camera metadata): the motion is unknown and weighs nothing
    blind = _video(n, K, altitude=np.nan, pitch=30.0)
    mb = line_of_sight_velocity(blind, np.arange(n), np.ones(n, int), bbox, window=3)
    assert (mb.lateral == 0).all() and (mb.radial == 0).all()
    assert (heading_log_weights(mb, 72, 1.0, 1.0) == 0).all()
    # the HMM's emissions: tempered image x exp(weights); zero weights change nothing
    p = np.random.default_rng(0).dirichlet(np.ones(72), size=n)
    hp = HMMParams(temperature=0.25)
    assert np.allclose(with_evidence(p, np.zeros_like(p), hp), p)
    tilted = with_evidence(p, w, hp)
    assert np.allclose(np.log(tilted[3] / tilted[3, 0]), np.log(p[3] / p[3, 0]) + (w[3] - w[3, 0]) / 0.25)


def test_reported_distribution_is_the_log_linear_pool():
    """The filter's posterior sharpens as frames are fused (consecutive frames are not
    independent); the reported distribution is post ** (1/S): a constant observation is reported
    as itself, with the same mode, while the raw posterior is far sharper."""
    obs = np.array([peak(40.0, kappa=4.0)] * 15)
    raw, modes_raw = A.distribution_running_mean(obs, A.DRMParams(pool=False))
    pooled, modes = A.distribution_running_mean(obs)
    assert np.allclose(modes, modes_raw)
    assert np.allclose(pooled[0], obs[0])                       # first frame: the observation
    # steady state: itself again, up to the prediction step's extrapolation of the sharpening
    assert np.abs(pooled[-1] - obs[-1]).max() < 0.15 * obs[-1].max()
    assert raw[-1].max() > 1.5 * obs[-1].max()                 # the posterior is over-confident
    assert np.allclose(pooled.sum(1), 1.0)
    # with a flip rejected in the middle the modes still agree
    obs[7] = peak(220.0, kappa=4.0)
    raw, modes_raw = A.distribution_running_mean(obs, A.DRMParams(pool=False))
    pooled, modes = A.distribution_running_mean(obs)
    assert np.allclose(modes, modes_raw) and yaw_error_deg(modes, 40.0).max() < 1.0


# --- the paper's equations alone (distribution-running-mean-paper) -----------------------------------

def _paper_prediction(window, k, t):
    """The paper's P(R_k|Z_k) + (1/k) sum_l omega_l (P_{l+1} - P_l), written out with loops."""
    n = min(k, len(window) - 1)
    tt = min(t, n - 1)
    delta = np.zeros_like(window[-1])
    steps = [window[-n - 1 + l + 1] - window[-n - 1 + l] for l in range(n)]
    for l, step in enumerate(steps):
        omega = 0.0 if l < tt else 1.0 / (n - tt)
        delta += omega * step
    pred = np.clip(window[-1] + delta / n, 0.0, None)
    return pred / pred.sum()


def test_paper_window_weights():
    assert A.paper_window_weights(3, 0).tolist() == [1 / 3, 1 / 3, 1 / 3]
    assert A.paper_window_weights(3, 1).tolist() == [0.0, 0.5, 0.5]
    assert A.paper_window_weights(3, 2).tolist() == [0.0, 0.0, 1.0]
    assert A.paper_window_weights(2, 5).tolist() == [0.0, 1.0]       # t < k is clipped to k - 1


def test_paper_method_reports_accepted_observations_unchanged_and_predicts_like_the_equations():
    rng = np.random.default_rng(0)
    truth = 40.0 + 4.0 * np.arange(10)                       # a turn of 4 deg per frame
    obs = np.array([peak(t + rng.normal(0, 3), kappa=rng.uniform(4, 12)) for t in truth])
    obs[5] = peak(truth[5] + 180.0)                          # one flip
    for t_param in (0, 1):
        out, modes, rej = A.paper_running_mean(obs, k=3, t=t_param, return_rejected=True)
        assert rej.tolist() == [i == 5 for i in range(10)]
        window = []
        for i in range(10):
            if not window or not rej[i]:
                want = obs[i]
            else:
                want = _paper_prediction(window, 3, t_param)
            assert np.allclose(out[i], want, atol=1e-12), (t_param, i)
            window = (window + [want])[-4:]
        assert np.allclose(modes, A.distribution_mode_deg(out))


def test_paper_method_has_no_reinitialisation():
    # A persistent change of 180 deg is rejected for ever: the extension (max_rejections) is what follows it.
    obs = np.array([peak(30.0)] * 4 + [peak(210.0)] * 8)
    _, modes, rej = A.paper_running_mean(obs, return_rejected=True)
    assert rej[4:].all() and yaw_error_deg(modes[4:], 30.0).max() < 1.0
    _, m2, rej2 = A.distribution_running_mean(obs, return_rejected=True)
    assert not rej2[-1] and yaw_error_deg(m2[-1], 210.0) < 1.0


def test_paper_method_through_aggregate_boxes():
    frame = np.array([1, 2, 3, 1, 2, 3])
    track = np.array([1, 1, 1, 2, 2, 2])
    probs = np.array([peak(10.0), peak(12.0), peak(192.0), peak(100.0), peak(101.0), peak(102.0)])
    modes = A.distribution_mode_deg(probs)
    p, y = A.aggregate_boxes(frame, track, probs, modes, "distribution-running-mean-paper")
    assert p.shape == probs.shape
    assert yaw_error_deg(y[2], 12.0) < 5.0                   # the flip rejected
    assert np.allclose(p[3:], probs[3:])                     # nothing rejected: the observations
