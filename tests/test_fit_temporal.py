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
    from boatbench.baselines.temporal_gain import gain_against_single_image

    monkeypatch.setattr(ft, "GRID", {"motion_scale": (1.0,), "temperature": (0.4, 1.0), "floor": (0.05,),
                                     "flip_prob": (1e-3,), "switch_mass": (0.1, 1.0)})
    runs = tmp_path / "runs"
    train = ft.single_image_split("synth-uav", "train", synth_root, runs)
    assert (np.diff(train["frame"])[(train["track"][1:] == train["track"][:-1])] > 0).all()   # sorted by track, frame
    rec = ft.fit("synth-uav", train)
    assert rec["format"] == hmm.FITTED_FORMAT and rec["fitted_on"]["split"] == "train"
    for method, m in rec["methods"].items():
        assert len(m["grid"]) == 4
        # the chosen point: the best acc30 among those breaking at most 2 % (or the least breaking)
        ok = [r for r in m["grid"] if r["broken_share"] <= ft.MAX_BROKEN] or m["grid"]
        assert m["chosen"]["acc30"] == max(r["acc30"] for r in ok) or not any(
            r["broken_share"] <= ft.MAX_BROKEN for r in m["grid"])
        assert hmm.HMMParams(**m["params"]).switch_mass == m["chosen"]["switch_mass"]
    assert rec["motion"]["steps"] > 10 and rec["motion"]["drift_deg"] > 0
    # the measurement: the gains are those of the arrays, the record is stamped and stored
    val = ft.single_image_split("synth-uav", "val", synth_root, runs)
    meas = ft.measure("synth-uav", "val", val)
    g = gain_against_single_image(val["truth"], val["yaw"], ft.aggregated(val, "flip-vote"), ft._track_key(val))
    assert meas["methods"]["flip-vote"] == g and set(meas["methods"]) == set(ft.METHODS)
    results_store.write_record(tmp_path / "store" / "temporal", "val-synth-uav", meas)
    block = ft.docs_block(tmp_path / "store")
    assert "synth-uav val" in block and f"| `flip-vote` (causal) | {g['acc30']:.1f} | {g['fixed']} |" in block
    json.dumps(rec)                                                 # the fitted file is plain JSON
