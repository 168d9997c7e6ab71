"""scripts/ablate_drm.py and scripts/sweep_drm.py re-aggregate what baseline run's temporal methods
see: their shipped rows equal the submissions `baseline run` writes, on the yaw task (where the
unlabelled frames of a track count) and on tracking."""

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")

REPO = Path(__file__).resolve().parents[1]


def _script(name):
    sys.path.insert(0, str(REPO / "scripts"))
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_ablation_and_sweep_rows_equal_baseline_runs_submissions(synth_root, tmp_path):
    from boatbench.baselines.aggregate import DRMParams
    from boatbench.baselines.run import run_methods
    from boatbench.scoring import evaluate

    ablate, sweep = _script("ablate_drm"), _script("sweep_drm")
    run = tmp_path / "run"
    methods = ["hyperposepdf", "distribution-running-mean-paper", "distribution-running-mean"]
    run_methods(methods, "synth-uav", "val", "all", run, data_root=synth_root)
    found = sweep.read_hyperposepdf_runs([run], ["yaw", "tracking"])
    for path, task, sub in found:
        theirs = {m: evaluate(run / task / f"{m}.json", data_root=synth_root)["metrics"]["yaw"] for m in methods}
        rec = ablate.ablation_record(path, sub, task, synth_root, resamples=50, seed=0)
        steps = {s["step"]: s for s in rec["steps"]}
        assert steps["hyperposepdf"]["acc30"] == pytest.approx(theirs["hyperposepdf"]["acc30"])
        assert steps["paper (prediction + rejection)"]["acc30"] == pytest.approx(
            theirs["distribution-running-mean-paper"]["acc30"])
        assert steps["+ pooling (shipped)"]["acc30"] == pytest.approx(theirs["distribution-running-mean"]["acc30"])
        inputs = sweep.TrackInputs(path, task, sub, synth_root)
        acc, _ = sweep.score(sweep.reaggregate(sub, inputs, DRMParams()), synth_root)
        assert acc == pytest.approx(theirs["distribution-running-mean"]["acc30"])
    # the yaw task's inputs were computed once and kept beside the run
    assert (run / "single-image-inputs.npz").is_file()


def test_a_submission_of_another_data_root_is_one_clear_error(synth_root, tmp_path, capsys):
    import json

    from boatbench.errors import exit_code_of

    sweep = _script("sweep_drm")
    run = tmp_path / "run"
    (run / "yaw").mkdir(parents=True)
    sub = {"dataset": "synth-uav", "split": "val", "task": "yaw", "method": {"name": "hyperposepdf"},
           "predictions": [{"annotation_id": 987654321, "yaw": 0.0, "yaw_probs": [1.0] * 72}]}
    (run / "yaw" / "hyperposepdf.json").write_text(json.dumps(sub))
    rc = exit_code_of(sweep.main, [str(run), "--data-root", str(synth_root), "--tasks", "yaw"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert "annotation_id 987654321 is not a box of synth-uav val" in err[0] and "predictions[0]" in err[0]
