"""scripts/fit_temporal.py on the small preset: the fit on train, the stored measurement, the docs block."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))


@pytest.fixture(scope="module")
def ft():
    spec = importlib.util.spec_from_file_location("fit_temporal", REPO / "scripts" / "fit_temporal.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fit_and_measure_on_the_small_preset(ft, synth_root, tmp_path, monkeypatch):
    from boatbench.baselines import hmm, results_store
    from boatbench.baselines.run import run_methods
    from boatbench.baselines.temporal_gain import gain_against_single_image

    monkeypatch.setattr(ft, "GRID", {"motion_scale": (1.0,), "temperature": (0.4, 1.0), "floor": (0.05,),
                                     "flip_prob": (1e-3,), "switch_mass": (0.1, 1.0)})
    monkeypatch.setattr(ft, "EVIDENCE_GRID", {"evidence_lateral": (0.0, 0.05), "evidence_radial": (0.0,)})
    monkeypatch.setattr(ft, "TOP_POINTS", 1)
    runs = tmp_path / "runs"
    train = ft.labelled_tracks("synth-uav", "train", synth_root)
    assert (np.diff(train["frame"])[(train["track"][1:] == train["track"][:-1])] > 0).all()   # sorted by track, frame
    val = ft.single_image_split("synth-uav", "val", synth_root, runs)
    assert (~val["labelled"]).any() and np.isnan(val["truth"][~val["labelled"]]).all()     # unlabelled frames kept
    again = ft.single_image_split("synth-uav", "val", synth_root, runs)                     # from the cache
    assert again["predictions_sha256"] == val["predictions_sha256"]
    rec = ft.fit("synth-uav", train, "val", val)
    assert rec["format"] == hmm.FITTED_FORMAT and rec["fitted_on"]["split"] == "val"
    assert rec["fitted_on"]["boxes"] == val["labelled"].sum() and rec["fitted_on"]["motion"]["split"] == "train"
    for method, m in rec["methods"].items():
        assert len(m["grid"]) == 4
        # the chosen point: the best val acc30, ties to the one breaking fewer boxes
        assert m["chosen"]["acc30"] == max(r["acc30"] for r in m["grid"])
        assert hmm.HMMParams(**m["params"]).switch_mass == m["chosen"]["switch_mass"]
        # the cross-validation: one video a fold, each scored with the point chosen on the other
        cv = m["cross_validated"]
        assert cv["folds"] == 2 and len(cv["chosen_per_fold"]) == 2 and cv["boxes"] == val["labelled"].sum()
        assert 0 <= cv["acc30"] <= 100
    # the sea-plane motion's weights ride on the best posterior of the HMM without them; weight 0 is that HMM
    for method in ("hmm-smoother", "hmm-filter"):
        best = {k: rec["methods"][method]["chosen"][k] for k in ("motion_scale", "temperature", "floor", "flip_prob")}
        traj = rec["methods"][f"{method}-trajectory"]
        assert {k: traj["chosen"][k] for k in best} == best          # TOP_POINTS = 1: on the plain HMM's best posterior
        with_motion = [r for r in traj["grid"] if {k: r[k] for k in best} == best]
        plain = [r for r in with_motion if r["evidence_lateral"] == 0.0]
        same = [r for r in rec["methods"][method]["grid"] if {k: r[k] for k in best} == best]
        assert [r["acc30"] for r in plain] == [r["acc30"] for r in same]
    # beside the shipped choice, the most accurate point within BROKEN_BOUND % broken, with its own cross-validation
    for method, m in rec["methods"].items():
        b = m["bounded"]
        assert b["max_broken"] == ft.BROKEN_BOUND and b["chosen"] == ft.choose(m["grid"], ft.BROKEN_BOUND)
        assert b["cross_validated"]["boxes"] == val["labelled"].sum()
    # a bound on the broken boxes restricts the choice to the points that keep it (or the least breaking)
    bounded = ft.choose(rec["methods"]["hmm-smoother"]["grid"], max_broken=0.0)
    assert bounded["broken_share"] == min(r["broken_share"] for r in rec["methods"]["hmm-smoother"]["grid"])
    assert rec["motion"]["steps"] > 10 and rec["motion"]["drift_deg"] > 0
    # the measurement is baseline run's own: the same boxes, the same tracks, the same gains
    meas = ft.measure("synth-uav", "val", val)
    assert set(meas["methods"]) == set(ft.METHODS)
    hp = ft.hmm_path("synth-uav")
    shipped = json.loads(hp.read_text())
    for m in ("hmm-smoother", "hmm-filter-trajectory"):
        if "bounded" in shipped["methods"].get(m, {}):       # the shipped fit's bounded point, measured here
            assert meas["methods"][m]["bounded"]["max_broken"] == shipped["methods"][m]["bounded"]["max_broken"]
    info: dict = {}
    run_methods(["hyperposepdf", *ft.METHODS], "synth-uav", "val", "yaw", tmp_path / "run", data_root=synth_root,
                info=info)
    for m in ft.METHODS:
        theirs = info["against_single_image"][m]
        assert {k: meas["methods"][m][k] for k in theirs} == theirs, m
    lab = val["labelled"]
    g = gain_against_single_image(val["truth"][lab], val["yaw"][lab], ft.aggregated(val, "flip-vote")[lab],
                                  ft._track_key(val)[lab])
    assert meas["methods"]["flip-vote"] == g
    results_store.write_record(tmp_path / "store" / "temporal", "val-synth-uav", meas)
    block = ft.docs_block(tmp_path / "store")
    assert "synth-uav val" in block and f"| `flip-vote` (causal) | {g['acc30']:.1f} | {g['fixed']} |" in block
    json.dumps(rec)                                                 # the fitted file is plain JSON
