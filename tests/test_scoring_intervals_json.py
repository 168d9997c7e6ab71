"""The compact JSON form of per-video scores: what is restored gives exactly the same intervals."""

from __future__ import annotations

import json

import numpy as np
import pytest

import test_scoring_intervals as world
from boatbench.scoring import intervals as iv


@pytest.mark.parametrize("task,probs", [("yaw", True), ("yaw", False), ("tracking", False)])
def test_restored_scores_give_the_same_intervals_and_comparisons_exactly(task, probs):
    videos, preds = world._world(6, seed=11)
    _, a = world._scores(videos, preds, "a", task=task, probs=probs)
    _, b = world._scores(videos, preds, "b", task=task, probs=probs)
    text = json.dumps(iv.to_json(a))
    restored = iv.from_json(json.loads(text))
    assert restored.names == a.names and restored.task == a.task
    assert iv.bootstrap_intervals(restored, resamples=200, seed=3) == iv.bootstrap_intervals(a, resamples=200, seed=3)
    rb = iv.from_json(json.loads(json.dumps(iv.to_json(b))))
    want = iv.paired_comparison(a, b, resamples=100, seed=3)
    assert iv.paired_comparison(restored, rb, resamples=100, seed=3) == want


def test_the_compact_form_keeps_no_yaw_of_truth_or_prediction():
    videos, preds = world._world(3, seed=2)
    _, scores = world._scores(videos, preds)
    restored = iv.from_json(iv.to_json(scores))
    for name in scores.names:
        st, back = scores.yaw[name], restored.yaw[name]
        assert not hasattr(back, "gt")
        assert set(np.unique(back.pred[~np.isnan(back.pred)])) <= {0.0}
        assert np.array_equal(np.isnan(back.pred), np.isnan(st.pred))
        assert np.array_equal(back.err, st.err)


@pytest.mark.parametrize("doc", [None, {}, {"format": 99}, []])
def test_another_layout_is_refused(doc):
    with pytest.raises(ValueError, match="format"):
        iv.from_json(doc)


def test_a_document_written_before_the_temporal_statistics_still_gives_the_other_intervals():
    videos, preds = world._world(5, seed=4)
    _, scores = world._scores(videos, preds)
    doc = iv.to_json(scores)
    for row in doc["videos"]:
        for key in ("track", "step", "heading_err"):
            del row[key]
    old = iv.bootstrap_intervals(iv.from_json(doc), resamples=100, seed=2)["yaw"]
    new = iv.bootstrap_intervals(iv.from_json(iv.to_json(scores)), resamples=100, seed=2)["yaw"]
    temporal = {"persistence", "consensus_ceiling", "always_wrong_tracks", "mostly_wrong_tracks"}
    assert temporal <= set(new) and not temporal & set(old)
    assert old == {k: v for k, v in new.items() if k in old}
