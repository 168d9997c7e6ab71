"""The flip votes, the yaw-bin HMM (filter and smoother) and the fixed / broken count, on hand-made tracks."""

import itertools

import numpy as np
import pytest

from boatbench.angles import yaw_error_deg
from boatbench.baselines import aggregate as A
from boatbench.baselines import hmm
from boatbench.baselines.temporal_gain import consensus_ceiling, gain_against_single_image

B = 72
CENTRES = np.arange(B) * 5.0


def peak(mu, kappa=10.0, bins=B):
    """A von Mises-shaped yaw distribution over ``bins`` bins, mode at ``mu`` degrees."""
    p = np.exp(kappa * np.cos(np.deg2rad(np.arange(bins) * 360.0 / bins - mu)))
    return p / p.sum()


# --- flip votes ---------------------------------------------------------------------------------

def test_causal_flip_vote_needs_a_majority_of_the_window():
    # frame 3 is a flip; 3 earlier frames, all more than 90 deg from it: 3 > 5 / 2 votes
    flips = A.flip_vote(np.array([10.0, 12.0, 8.0, 190.0, 10.0, 11.0]))
    assert flips.tolist() == [False, False, False, True, False, False]
    # a flipped first frame is never corrected causally, and it outvotes nothing: frame 3 sees
    # [190, 10, 10]: 1 vote against it
    assert not A.flip_vote(np.array([190.0, 10.0, 10.0, 10.0, 10.0])).any()
    # two earlier frames are not a majority of a window of 5
    assert not A.flip_vote(np.array([10.0, 10.0, 190.0])).any()


def test_offline_flip_vote_corrects_a_wrong_first_frame():
    flips = A.flip_vote(np.array([190.0, 10.0, 10.0, 10.0, 10.0]), offline=True)
    assert flips.tolist() == [True, False, False, False, False]
    # a tie (2 of 4 others) does not flip
    assert not A.flip_vote(np.array([190.0, 190.0, 10.0, 10.0, 10.0]), offline=True)[2]


def test_flip_vote_through_aggregate_boxes_turns_yaw_and_distribution():
    modes = np.array([10.0, 10.0, 10.0, 190.0, 10.0])
    probs = np.array([peak(m) for m in modes])
    out_p, yaw = A.aggregate_boxes(np.arange(5), np.zeros(5, int), probs, modes, "flip-vote")
    assert np.allclose(yaw, [10.0, 10.0, 10.0, 10.0, 10.0])
    assert np.allclose(out_p[3], peak(10.0))                # the distribution turned by 36 bins
    assert np.allclose(out_p[:3], probs[:3])


# --- the HMM ------------------------------------------------------------------------------------

def brute_force_posteriors(probs, params, causal):
    """P(state_t | observations) by summing over every state path (tiny B and T only)."""
    T, b = probs.shape
    e = hmm.emissions(probs, params)
    K = hmm._transition(params, b, 1)
    out = np.zeros((T, b))
    for t in range(T):
        last = t if causal else T - 1
        for path in itertools.product(range(b), repeat=last + 1):
            w = e[0, path[0]] / b                           # uniform prior
            for s in range(1, last + 1):
                w *= K[path[s], path[s - 1]] * e[s, path[s]]
            out[t, path[t]] += w
        out[t] /= out[t].sum()
    return out


def test_filter_and_smoother_equal_the_sum_over_all_paths():
    params = hmm.HMMParams(drift_deg=40.0, turn_prob=0.1, turn_deg=90.0, flip_prob=0.05, temperature=0.7,
                           floor=0.05)
    rng = np.random.default_rng(3)
    probs = rng.dirichlet(np.ones(6), size=4)
    filt, _ = hmm.hmm_filter(probs, params)
    smooth, _ = hmm.hmm_smoother(probs, params)
    np.testing.assert_allclose(filt, brute_force_posteriors(probs, params, causal=True), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(smooth, brute_force_posteriors(probs, params, causal=False), rtol=1e-10,
                               atol=1e-12)
    np.testing.assert_allclose(filt[-1], smooth[-1])        # the last frame: nothing comes after it


def test_transition_kernel_and_gaps():
    p = hmm.HMMParams(drift_deg=3.0, turn_prob=0.1, turn_deg=20.0, flip_prob=0.01)
    k = hmm.step_kernel(p, B)
    assert abs(k.sum() - 1.0) < 1e-12 and k[0] == k.max()
    assert abs(k[36] - k[35:38].max()) < 1e-15 and k[36] > k[20]     # the flip bump at 180 degrees
    T1, T2 = hmm._transition(p, B, 1), hmm._transition(p, B, 2)
    np.testing.assert_allclose(T2, T1 @ T1, atol=1e-12)               # two frames apart: two steps
    np.testing.assert_allclose(T1.sum(axis=0), 1.0)
    # a gap in the frame numbers uses the longer step: same result as the explicit two steps
    probs = np.array([peak(20.0), peak(40.0, 2.0), peak(60.0)])
    two, _ = hmm.hmm_filter(probs[[0, 2]], p, frames=[0, 2])
    a = hmm.emissions(probs[[0]], p)[0]
    a = hmm.emissions(probs[[2]], p)[0] * (T1 @ (T1 @ (a / a.sum())))
    np.testing.assert_allclose(two[1], a / a.sum())
    with pytest.raises(ValueError):
        hmm.hmm_filter(probs, p, frames=[0, 2, 2])


def test_smoother_fixes_single_flips_and_a_wrong_start():
    truth = np.full(20, 30.0)
    obs = np.array([peak(t) for t in truth])
    obs[[0, 7, 13]] = [peak(210.0)] * 3                      # a wrong first frame and two flips
    _, smooth = hmm.hmm_smoother(obs)
    assert yaw_error_deg(smooth, truth).max() < 3.0
    _, filt = hmm.hmm_filter(obs)
    err = yaw_error_deg(filt, truth)
    assert err[1:].max() < 3.0        # the filter cannot know frame 0 is wrong; it recovers at once


def test_filter_switches_over_after_a_wrong_start_and_follows_a_turn():
    # the first 4 images flipped, then right: the flip transition lets the filter switch over at
    # the first right image (0.01 times its likelihood ratio of about 800 beats staying)
    truth = 100.0 + 2.0 * np.arange(40)                      # a steady turn of 2 deg per frame
    obs = np.array([peak(t + (180.0 if i < 4 else 0.0)) for i, t in enumerate(truth)])
    _, filt = hmm.hmm_filter(obs, hmm.HMMParams(flip_prob=0.01, drift_deg=3.0, temperature=1.0))
    err = yaw_error_deg(filt, truth)
    assert (err[:4] > 170).all() and err[4] < 5.0
    # a random walk has no velocity: it lags a steady turn, here by less than 10 degrees
    assert err[4:].max() < 10.0


def test_fit_motion_recovers_a_known_mixture():
    rng = np.random.default_rng(0)
    n = 20000
    turning = rng.random(n) < 0.1
    steps = np.where(turning, rng.normal(0, 8.0, n), rng.normal(0, 0.5, n))
    fit = hmm.fit_motion(steps)
    assert abs(fit["drift_deg"] - 0.5) < 0.03
    assert abs(fit["turn_deg"] - 8.0) < 0.5
    assert abs(fit["turn_prob"] - 0.1) < 0.01
    assert fit["steps"] == n
    with pytest.raises(ValueError):
        hmm.fit_motion(steps[:5])


def test_hmm_methods_through_aggregate_boxes_keep_tracks_apart():
    # two tracks interleaved in one video; each is smoothed on its own
    frame = np.array([0, 0, 1, 1, 2, 2])
    track = np.array([1, 2, 1, 2, 1, 2])
    truth = np.array([30.0, 300.0, 30.0, 300.0, 30.0, 300.0])
    probs = np.array([peak(t) for t in truth])
    probs[2] = peak(210.0)
    for method in ("hmm-filter", "hmm-smoother"):
        out_p, yaw = A.aggregate_boxes(frame, track, probs, truth, method)
        assert np.allclose(out_p.sum(1), 1.0)
        err = yaw_error_deg(yaw, truth)
        assert err[[1, 3, 5]].max() < 3.0
        assert err[2] < 3.0 if method == "hmm-smoother" else True


# --- fixed / broken and the consensus ceiling ---------------------------------------------------

def test_gain_against_single_image_counts_boxes():
    truth = np.zeros(8)
    #                  track a (4 boxes)      track b (4 boxes)
    single = np.array([0.0, 0.0, 0.0, 180.0, 180.0, 180.0, 180.0, 0.0])
    method = np.array([0.0, 0.0, 0.0, 0.0, 180.0, 180.0, 0.0, 170.0])
    track = np.array(["a"] * 4 + ["b"] * 4)
    g = gain_against_single_image(truth, single, method, track)
    assert (g["fixed"], g["broken"], g["single_right"]) == (2, 1, 4)
    assert g["acc30_single"] == 50.0 and g["acc30"] == 62.5
    # ceiling: track a is mostly right (3 of 4) -> 4 right; track b is not (1 of 4) -> stays 1
    assert g["ceiling"] == 100.0 * 5 / 8
    assert g["share_of_ceiling"] == 100.0                  # (62.5 - 50) / (62.5 - 50)
    assert g["broken_share"] == 25.0 and g["fixed_share"] == 50.0
    # track b is mostly wrong: its one right box is what a majority vote would break
    assert g["right_in_mostly_wrong"] == 1 and g["right_in_mostly_wrong_share"] == 25.0
    assert consensus_ceiling(np.array([True, False]), np.array([1, 1])) == 50.0   # a tie is not "mostly"


# --- the distribution running mean's re-initialisation lag -----------------------------------------

def test_return_after_a_wrong_run_ends_the_lag():
    # right for 5 frames, a run of 5 flipped images, right again
    truth = np.full(15, 30.0)
    obs = np.array([peak(t) for t in truth])
    obs[5:10] = [peak(210.0)] * 5
    # without the return: frames 5-7 rejected (fixed), the 4th flip restarts onto the flip (frame 8);
    # when the images come back, frames 10-12 are rejected (broken: the lag) and frame 13 restarts
    _, old, rej, restarts = A.distribution_running_mean(obs, A.DRMParams(return_after=-1), return_rejected=True,
                                                        return_restarts=True)
    assert np.flatnonzero(rej).tolist() == [5, 6, 7, 10, 11, 12]
    assert np.flatnonzero(restarts).tolist() == [0, 8, 13]
    assert (yaw_error_deg(old[10:13], truth[10:13]) > 170).all()
    # the shipped filter (return_after 0) goes back to the hypothesis it left at the first image that agrees
    _, new, rej, restarts = A.distribution_running_mean(obs, return_rejected=True, return_restarts=True)
    assert np.flatnonzero(rej).tolist() == [5, 6, 7] and np.flatnonzero(restarts).tolist() == [0, 8]
    assert yaw_error_deg(new[10:], truth[10:]).max() < 1.0
    assert yaw_error_deg(new[:8], truth[:8]).max() < 1.0 and (yaw_error_deg(new[8:10], truth[8:10]) > 170).all()
    # return_after 1: the second agreeing image returns
    _, one, rej = A.distribution_running_mean(obs, A.DRMParams(return_after=1), return_rejected=True)
    assert np.flatnonzero(rej).tolist() == [5, 6, 7, 10] and yaw_error_deg(one[11:], truth[11:]).max() < 1.0


def test_decide_keeps_the_single_image_unless_the_posterior_rules_it_out():
    post = np.array([peak(200.0, 4.0), peak(200.0, 40.0)])
    single = np.array([20.0, 20.0])
    near = hmm.mass_near(post, single)
    assert 0.0 < near[0] < 0.2 and near[1] < 1e-6         # a broad posterior leaves the image some mass
    assert abs(hmm.mass_near(peak(20.0)[None], [20.0])[0] - peak(20.0)[np.r_[70:72, 0:11]].sum()) < 1e-12   # centres 350 ... 50
    always = hmm.decide(post, single, hmm.HMMParams(switch_mass=1.0))
    assert np.allclose(always, 200.0, atol=0.5)              # 1.0: always the posterior's mode
    cautious = hmm.decide(post, single, hmm.HMMParams(switch_mass=near[0] / 2))
    assert cautious[0] == 20.0 and abs(cautious[1] - 200.0) < 0.5
