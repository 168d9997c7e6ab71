"""Labels made like the real datasets' (boatbench.synth.labels): keyframes plus interpolation."""

import numpy as np
import pytest

from boatbench.synth.labels import Annotator, annotate, keyframe_mask

EXACT = Annotator(every=10, yaw_deg=0.0, box_rel=0.0, box_px=0.0)


def test_keyframes_are_every_tenth_frame_and_the_ends_of_each_run():
    f = np.r_[np.arange(3, 25), np.arange(40, 46)]
    key = keyframe_mask(f, 10)
    assert f[key].tolist() == [3, 10, 20, 24, 40, 45]


def test_exact_annotator_reproduces_linear_motion_between_keyframes():
    f = np.arange(0, 31)
    box = np.stack([10 + 2.0 * f, 20 + 0.5 * f, np.full(31, 30.0), np.full(31, 12.0)], 1)
    yaw = (350 + 1.5 * f) % 360                      # crosses 0: interpolated along the short arc
    b, y = annotate(f, np.ones(31), box, yaw, np.random.default_rng(0), 1000, 1000, EXACT)
    assert np.allclose(b, box) and np.allclose((y - yaw + 180) % 360 - 180, 0, atol=1e-9)


def test_interpolation_misses_a_turn_between_keyframes():
    f = np.arange(0, 21)
    yaw = 5.0 * np.sin(2 * np.pi * f / 20) * 4       # a zigzag of +-20 deg over 20 frames
    box = np.tile([100.0, 100.0, 40.0, 15.0], (21, 1))
    _, y = annotate(f, np.ones(21), box, yaw % 360, np.random.default_rng(0), 1000, 1000, EXACT)
    err = np.abs((y - yaw + 180) % 360 - 180)
    assert err[[0, 10, 20]].max() < 1e-9 and err.max() > 10.0


def test_keyframe_noise_has_the_stated_size_and_is_reproducible():
    n = 4001
    f = np.arange(n)
    box = np.tile([200.0, 100.0, 50.0, 50.0], (n, 1))
    yaw = np.full(n, 90.0)
    ann = Annotator(every=10, yaw_deg=4.0, box_rel=0.02, box_px=0.5)
    b, y = annotate(f, np.ones(n), box, yaw, np.random.default_rng(7), 2000, 2000, ann)
    b2, y2 = annotate(f, np.ones(n), box, yaw, np.random.default_rng(7), 2000, 2000, ann)
    assert np.array_equal(b, b2) and np.array_equal(y, y2)
    key = keyframe_mask(f, 10)
    assert np.std(y[key] - 90.0) == pytest.approx(4.0, rel=0.15)
    assert np.std(b[key, 0] - 200.0) == pytest.approx(0.02 * 50 + 0.5, rel=0.15)
    # between keyframes the error is a blend of two keyframes' errors: smaller, never larger
    assert np.std(y[~key] - 90.0) < np.std(y[key] - 90.0)


def test_labels_stay_inside_the_image_and_unlabelled_yaw_stays_unlabelled():
    f = np.arange(0, 12)
    box = np.tile([0.0, 0.0, 3.0, 3.0], (12, 1))
    yaw = np.full(12, 45.0)
    yaw[4] = np.nan
    b, y = annotate(f, np.ones(12), box, yaw, np.random.default_rng(1), 50, 40,
                    Annotator(every=10, yaw_deg=4.0, box_rel=0.5, box_px=3.0))
    assert (b[:, :2] >= 0).all() and (b[:, 0] + b[:, 2] <= 50 + 1e-9).all() and (b[:, 2:] >= 1.0 - 1e-9).all()
    assert np.isnan(y[4]) and np.isfinite(np.delete(y, 4)).all()


def test_default_world_labels_follow_the_true_boxes_closely():
    """With the video effects the labels are annotated keyframes: near the true boxes, not equal."""
    pytest.importorskip("av")
    import dataclasses

    from boatbench.synth.generate import PRESETS, render_video

    p = dataclasses.replace(PRESETS["small"]["synth-uav"], frames=20, video_frames=20)
    plain, _, _ = render_video(0, "synth-uav", "val", 0, p, None)
    world, _, _ = render_video(0, "synth-uav", "val", 0, p, None, video_effects=True)
    assert len(world.boxes) > 0
    assert not np.array_equal(plain.boxes.bbox, world.boxes.bbox) or not np.array_equal(plain.boxes.yaw, world.boxes.yaw)
    # heading stays tied to the labelled yaw and the recorded camera heading
    from boatbench.angles import yaw_to_heading

    cam = world.frames.meta["gimbal_heading"][np.searchsorted(world.frames.frame_index, world.boxes.frame)]
    m = np.isfinite(world.boxes.yaw)
    d = (world.boxes.heading[m] - yaw_to_heading(world.boxes.yaw[m], cam[m]) + 180) % 360 - 180
    assert np.abs(d).max() < 0.01
