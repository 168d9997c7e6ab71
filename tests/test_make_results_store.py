"""scripts/make_results.py's store of scored groups: a group scored once is kept and taken again
without its submissions; another generator's or another ground truth's groups are not mixed in."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "make_results.py"


@pytest.fixture(scope="module")
def mr():
    spec = importlib.util.spec_from_file_location("make_results", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _write_yaw_submission(path: Path, gt, method: str, offset_of) -> None:
    preds = []
    for v in gt:
        for k, i in enumerate(np.flatnonzero(v.boxes.labelled)):
            preds.append({"annotation_id": int(v.boxes.ann_id[i]),
                          "yaw": float((v.boxes.yaw[i] + offset_of(v.info.name, k)) % 360.0)})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"dataset": gt.dataset, "split": gt.split, "task": "yaw",
                                "method": {"name": method}, "predictions": preds}))


def test_a_scored_group_is_stored_and_taken_again(mr, synth_root, tmp_path, monkeypatch):
    from boatbench.dataset.registry import load_split
    from boatbench.dataset.root import generator_version
    from boatbench.scoring.intervals import compare_submissions, evaluate_with_intervals

    monkeypatch.setattr(mr, "DATASETS", ("synth-uav",))
    monkeypatch.setattr(mr, "TASKS", (mr.TASKS[0][:4] + (("hyperposepdf", "distribution-running-mean"),),))
    gt = load_split("synth-uav", "val", data_root=synth_root)
    runs, store = tmp_path / "runs", tmp_path / "store"
    folder = mr.run_folder(runs, "synth-uav", "val", "yaw") / "yaw"
    _write_yaw_submission(folder / "hyperposepdf.json", gt, "hyperposepdf", lambda v, k: 180.0 * (k % 4 == 0))
    _write_yaw_submission(folder / "distribution-running-mean.json", gt, "drm", lambda v, k: 180.0 * (k % 7 == 0))

    results, comps, _, _ = mr.run_all(synth_root, ["val"], runs, False, resamples=200, run=False, seeds=[0],
                                      store=store)
    stored = json.loads((store / "synth-uav-val-yaw.json").read_text())
    assert stored["generator"] == generator_version() and stored["resamples"] == 200
    direct = evaluate_with_intervals(folder / "hyperposepdf.json", data_root=synth_root, resamples=200)
    got = results[("synth-uav", "val", "yaw", "hyperposepdf", 0)]
    assert got["metrics"] == json.loads(json.dumps(direct["metrics"]))
    assert got["intervals"] == json.loads(json.dumps(direct["intervals"])) and got["videos"] == len(gt.videos)
    ref = compare_submissions([folder / "hyperposepdf.json", folder / "distribution-running-mean.json"],
                              names=["hyperposepdf", "distribution-running-mean"], metrics=["acc30"],
                              data_root=synth_root, resamples=200)["comparisons"][0]
    c = comps[("synth-uav", "val", "yaw", "hyperposepdf", "distribution-running-mean", 0)]["acc30"]
    assert c["difference"] == pytest.approx(ref["difference"]) and c["p_value"] == pytest.approx(ref["p_value"])
    assert c["difference"] > 0                        # fewer flips: the second submission is better

    # Taken from the store: no submissions needed any more.
    for p in folder.iterdir():
        p.unlink()
    again, comps2, _, _ = mr.run_all(synth_root, ["val"], runs, False, resamples=200, run=False, seeds=[0],
                                     store=store)
    assert again.keys() == results.keys()
    assert all(again[k]["metrics"] == json.loads(json.dumps(results[k]["metrics"])) for k in results)
    assert comps2.keys() == comps.keys()
    # Other resamples or another generator: not taken (nothing to score here, so the group is missing).
    none, _, _, _ = mr.run_all(synth_root, ["val"], runs, False, resamples=300, run=False, seeds=[0], store=store)
    assert none == {}
    stored["generator"] = "0.0.0+gen0"
    (store / "synth-uav-val-yaw.json").write_text(json.dumps(stored))
    assert mr.results_store.load_records(store) == {}


def test_seeds_pooled_comparison_is_stored_and_taken_again(mr, synth_root, tmp_path, monkeypatch):
    """Two seeds of each method: the pooled difference is the mean of the seeds' differences (the
    same boxes in every run), it is stored, and taken from the store once the submissions are gone."""
    from boatbench.dataset.registry import load_split
    from boatbench.scoring.intervals import compare_submissions

    monkeypatch.setattr(mr, "DATASETS", ("synth-uav",))
    monkeypatch.setattr(mr, "TASKS", (mr.TASKS[0],))
    monkeypatch.setattr(mr, "SEED_PAIRS", (("hyperposepdf", "distribution-running-mean"),))
    # every seed counts as trained on this world here (the pooling, not the checkpoints, is tested)
    monkeypatch.setattr(mr, "seed_checkpoints", lambda ds, seed: None if seed == 0 else {"hyperposepdf": Path("x.pt")})
    gt = load_split("synth-uav", "val", data_root=synth_root)
    runs, store = tmp_path / "runs", tmp_path / "store"
    flips = {("hyperposepdf", 0): 4, ("hyperposepdf", 1): 3, ("distribution-running-mean", 0): 7,
             ("distribution-running-mean", 1): 5}
    for (m, sd), every in flips.items():
        _write_yaw_submission(mr.submission_path(runs, "synth-uav", "val", "yaw", m, sd), gt, m,
                              lambda v, k, every=every: 180.0 * (k % every == 0))
    pooled = mr.pooled_seed_comparisons(runs, synth_root, "val", [0, 1], store=store, resamples=200)
    c = pooled[("synth-uav", "yaw", "hyperposepdf", "distribution-running-mean")]
    assert c["seeds"] == [0, 1] and c["acc30"]["interval"][0] <= c["acc30"]["difference"] <= c["acc30"]["interval"][1]
    per_seed = [compare_submissions([mr.submission_path(runs, "synth-uav", "val", "yaw", m, sd)
                                     for m in ("hyperposepdf", "distribution-running-mean")],
                                    metrics=["acc30"], data_root=synth_root, resamples=200)["comparisons"][0]["difference"]
                for sd in (0, 1)]
    assert c["acc30"]["difference"] == pytest.approx(np.mean(per_seed), abs=1e-9)
    assert (store / "synth-uav-val-yaw-seeds-pooled.json").is_file()
    for p in runs.rglob("*.json"):
        p.unlink()
    again = mr.pooled_seed_comparisons(runs, synth_root, "val", [0, 1], store=store, resamples=200)
    assert again.keys() == pooled.keys()
    assert all(json.loads(json.dumps(again[k])) == json.loads(json.dumps(pooled[k])) for k in pooled)
    # other seeds than stored, and no submissions: nothing to show
    assert mr.pooled_seed_comparisons(runs, synth_root, "val", [0, 1, 2], store=store, resamples=200) == {}
    # a seed trained on another world is left out of the pooling: seeds 0 and 1 are pooled, as stored
    monkeypatch.setattr(mr, "seed_checkpoints", lambda ds, seed: None if seed == 0 else
                        ({"hyperposepdf": Path("x.pt")} if seed == 1 else {}))
    assert mr.pooled_seed_comparisons(runs, synth_root, "val", [0, 1, 2], store=store, resamples=200).keys() == pooled.keys()


def test_results_against_two_ground_truths_are_refused(mr):
    results = {("synth-uav", "val", "yaw", "a", 0): {"gt_sha256": "1" * 64},
               ("synth-uav", "val", "tracking", "b", 0): {"gt_sha256": "2" * 64},
               ("synth-uav", "test", "yaw", "a", 0): {"gt_sha256": "3" * 64}}
    with pytest.raises(SystemExit, match="synth-uav val: tracking/b/seed 0 was scored against another ground truth"):
        mr.check_same_ground_truth(results)
    del results[("synth-uav", "val", "tracking", "b", 0)]
    mr.check_same_ground_truth(results)


def test_store_writes_whole_files(tmp_path):
    from boatbench.baselines.results_store import write_record

    write_record(tmp_path, "synth-uav-val-yaw", {"generator": "x", "methods": {}})
    assert [p.name for p in tmp_path.iterdir()] == ["synth-uav-val-yaw.json"]
    assert json.loads((tmp_path / "synth-uav-val-yaw.json").read_text())["generator"] == "x"


@pytest.mark.parametrize("script, extra", [("make_results.py", ["--store", "", "--no-docs"]),
                                           ("train_seeds.py", ["--methods", "hyperposepdf", "--seeds", "9"])])
def test_a_missing_split_is_one_error_line(script, extra, tmp_path):
    """The result scripts report a data root without the split as one `error:` line, exit 2."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, str(Path(__file__).parents[1] / "scripts" / script), "--data-root",
                          str(tmp_path / "empty"), "--datasets", "synth-uav"] + extra,
                         capture_output=True, text=True, cwd=tmp_path)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ") and "not found" in lines[0]


def _comparison(diff, p):
    return {"acc30": {"difference": diff, "interval": [diff - 1, diff + 1], "p_value": p},
            "median_error": {"difference": -diff, "interval": [-diff - 1, -diff + 1], "p_value": p}}


def test_the_primary_comparison_is_holm_corrected_and_the_rest_is_exploratory(mr):
    primary = mr.PRIMARY_PAIR
    comps = {("synth-uav", "val", "yaw") + primary: _comparison(2.0, 0.01),
             ("synth-usv", "val", "yaw") + primary: _comparison(1.0, 0.04),
             ("synth-usv", "val", "tracking") + primary: _comparison(0.5, 0.30),
             ("synth-uav", "val", "yaw", "hyperposepdf", "implicitpdf"): _comparison(3.0, 0.001)}
    adjusted = mr.corrected(comps)
    # Holm over the three primary cells: 3 * 0.01, 2 * 0.04, 1 * 0.30 (monotone): 0.03, 0.08, 0.30
    assert adjusted == pytest.approx({("synth-uav", "val", "yaw") + primary: 0.03,
                                      ("synth-usv", "val", "yaw") + primary: 0.08,
                                      ("synth-usv", "val", "tracking") + primary: 0.30})
    results = {k[:4]: {"videos": 30} for k in comps}
    table = mr.significance_table(comps, results, "val")
    rows = {line.split(" | ")[1] + line.split(" | ")[2][:5]: line for line in table.splitlines()[2:]}
    assert "0.010 (Holm 0.030)" in table and "significant (Holm p < 0.05)" in table
    assert "0.040 (Holm 0.080)" in table and table.count("not significant") == 2
    # the other pair is exploratory whatever its p
    assert rows["yawImpli"].endswith("| exploratory |") and "Holm" not in rows["yawImpli"]


def test_seeds_pooled_rows_show_the_per_seed_gains_and_a_test_over_seeds(mr):
    primary = mr.PRIMARY_PAIR
    pooled = {("synth-usv", "tracking") + primary: {"seeds": [0, 1, 2], **_comparison(2.2, 0.0002)}}
    comps = {("synth-usv", "val", "tracking") + primary + (sd,): _comparison(g, 0.1)
             for sd, g in zip((0, 1, 2), (2.48, 0.54, 3.56))}
    table = mr.pooled_table(pooled, comps, "val")
    from scipy.stats import ttest_1samp

    p = ttest_1samp([2.48, 0.54, 3.56], 0.0).pvalue          # about 0.13: training variance counts
    assert "+2.48, +0.54, +3.56" in table and f"mean +2.19, t-test p = {p:.3f}" in table
    assert mr.seed_test([1.0]) == (1.0, None) and mr.seed_test([0.0, 0.0]) == (0.0, 1.0)


def test_a_seed_trained_on_another_world_is_left_out(mr, tmp_path, monkeypatch):
    """A training seed's checkpoint counts only if its side file says it was trained on the current
    generator: an older world's seed is no sample of this world's recipe."""
    from boatbench.baselines import checkpoint
    from boatbench.dataset.root import GENERATOR_VERSION

    monkeypatch.setattr(checkpoint, "CHECKPOINT_DIR", tmp_path)
    (tmp_path / "seeds").mkdir()
    for method, gen in (("hyperposepdf", GENERATOR_VERSION), ("implicitpdf", GENERATOR_VERSION - 3)):
        ckpt = checkpoint.seed_checkpoint(method, "synth-uav", 1)
        ckpt.write_bytes(b"weights")
        ckpt.with_suffix(".json").write_text(json.dumps({"generator_version": gen}))
    assert set(mr.seed_checkpoints("synth-uav", 1)) == {"hyperposepdf"}
    assert mr.group_methods("synth-uav", mr.METHODS, 1) == ["hyperposepdf", "distribution-running-mean",
                                                            "hmm-smoother-trajectory"]
    assert mr.seed_checkpoints("synth-uav", 2) == {}                  # none trained: the seed is left out
