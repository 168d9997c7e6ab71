"""The scorer on the synthetic small benchmark (shared ``synth_root`` fixture): perfect and random submissions."""

from __future__ import annotations

import numpy as np
import pytest

from boatbench.dataset.registry import load_split
from boatbench.scoring import evaluate
from scoring_helpers import dumps, tracking_submission, yaw_submission


@pytest.mark.parametrize("dataset", ["synth-uav", "synth-usv"])
def test_perfect_and_random_on_synth(synth_root, dataset):
    ds = load_split(dataset, "val", data_root=synth_root)
    perfect = evaluate(dumps(yaw_submission(ds, keyed="video")), data_root=synth_root)
    assert perfect["metrics"]["yaw"]["acc30"] == 100.0 and perfect["metrics"]["yaw"]["n"] == ds.num_labelled
    rng = np.random.default_rng(0)
    rand = evaluate(dumps(yaw_submission(ds, lambda y, i: rng.uniform(0, 360), keyed="video")), data_root=synth_root)
    # 60 / 360 = 16.7 % expected; a few hundred boxes -> within 8 points
    assert abs(rand["metrics"]["yaw"]["acc30"] - 100 / 6) < 8
    trk = evaluate(dumps(tracking_submission(ds, include_ignored=False)), data_root=synth_root)
    assert trk["metrics"]["tracking"]["HOTA"] == pytest.approx(100.0)
    assert trk["metrics"]["tracking"]["MOTA"] == pytest.approx(100.0)
    assert trk["gt_sha256"] == perfect["gt_sha256"] and len(trk["gt_sha256"]) == 64
