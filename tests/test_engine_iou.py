"""IoU of x, y, w, h boxes: hand-made values and bit-equality with TrackEval's own routine."""

import numpy as np
import pytest
from trackeval.datasets._base_dataset import _BaseDataset

from boatbench.scoring.engine.iou import box_iou


def test_hand_made_values():
    a = np.array([[0, 0, 10, 10]], float)
    b = np.array([[0, 0, 10, 10],      # identical: 1
                  [0, 0, 10, 5],       # half the height: 50 / 100
                  [5, 0, 10, 10],      # half shifted: 50 / (100 + 100 - 50)
                  [10, 0, 10, 10],     # touching edges: 0
                  [20, 20, 5, 5],      # apart: 0
                  [2, 2, 0, 5]], float)  # zero width: 0
    iou = box_iou(a, b)
    assert iou.shape == (1, 6)
    np.testing.assert_allclose(iou[0], [1, 50 / 100, 50 / 150, 0, 0, 0], rtol=0, atol=1e-15)
    assert iou[0, 1] == 0.5            # exactly, so ">= 0.5" holds


def test_empty_shapes():
    assert box_iou(np.zeros((0, 4)), np.zeros((3, 4))).shape == (0, 3)
    assert box_iou(np.zeros((2, 4)), np.zeros((0, 4))).shape == (2, 0)
    assert box_iou(np.zeros((0, 4)), np.zeros((0, 4))).dtype == np.float64


def test_bit_identical_to_trackeval():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = np.round(rng.uniform(0, 40, (rng.integers(0, 12), 4)), int(rng.integers(0, 3)))
        b = np.round(rng.uniform(0, 40, (rng.integers(0, 12), 4)), int(rng.integers(0, 3)))
        want = _BaseDataset._calculate_box_ious(a.copy(), b.copy(), box_format="xywh")
        assert np.array_equal(box_iou(a, b), want)


@pytest.mark.parametrize("box", [[0, 0, 10, 10], [3.5, 1.25, 7.0, 2.0]])
def test_symmetric_and_self_one(box):
    a = np.array([box], float)
    b = np.array([[1, 1, 10, 10]], float)
    assert box_iou(a, a)[0, 0] == 1.0
    assert box_iou(a, b)[0, 0] == box_iou(b, a)[0, 0]
