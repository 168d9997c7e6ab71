"""`boatbench baseline run` / `list` write and describe valid submissions."""

import json

import numpy as np
import pytest

pytest.importorskip("torch")

from boatbench.cli import main  # noqa: E402


def test_baseline_run_writes_valid_submissions(synth_root, tmp_path, capsys):
    from boatbench.scoring import evaluate, validate

    out = tmp_path / "runs"
    rc = main(["baseline", "run", "--method", "distribution-running-mean", "--method", "mode-running-mean",
               "--method", "trajectory", "--dataset", "synth-usv", "--split", "val", "--task", "all",
               "--out", str(out), "--data-root", str(synth_root), "--no-progress"])
    assert rc == 0
    printed = capsys.readouterr().out.split()
    expected = [str(out / t / f"{m}.json") for t in ("yaw", "tracking")
                for m in ("distribution-running-mean", "mode-running-mean", "trajectory")]
    assert printed == expected
    for path in expected:
        sub = json.loads(open(path).read())
        assert sub["dataset"] == "synth-usv" and sub["split"] == "val"
        assert sub["method"]["name"] in path
        validate(path, data_root=synth_root)
        res = evaluate(path, data_root=synth_root)
        y = res["metrics"]["yaw"]
        if sub["task"] == "yaw":
            assert y["n_missing"] == 0 and y["n"] == len(sub["predictions"])
        else:
            assert "HOTA" in res["metrics"]["tracking"] and y["n"] > 0
        if "distribution" in path:
            assert sub["yaw_bins"] == 72
            p = np.array([e["yaw_probs"] for e in sub["predictions"]])
            assert np.allclose(p.sum(1), 1.0, atol=1e-3)
        else:
            assert "yaw_probs" not in sub["predictions"][0]
    info = json.loads((out / "run_info.json").read_text())
    assert info["boxes"]["yaw"] > 0 and info["total_seconds"] > 0


def test_baseline_list(capsys):
    assert main(["baseline", "list"]) == 0
    text = capsys.readouterr().out
    for m in ("hyperposepdf", "hyperposepdf-marginal-mode", "implicitpdf", "mode-running-mean",
              "distribution-running-mean", "distribution-running-mean-paper", "trajectory"):
        assert m in text
    assert main(["baseline", "list", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert any(r["checkpoint"] == "hyperposepdf-synth-uav.pt" and r["val"]["acc30"] > 0 for r in rows)


def test_bad_method_and_checkpoint_are_input_errors(synth_root, tmp_path, capsys):
    rc = main(["baseline", "run", "--method", "nope", "--dataset", "synth-uav", "--data-root", str(synth_root),
               "--out", str(tmp_path)])
    assert rc == 2
    assert 'error: method: unknown method "nope"' in capsys.readouterr().err
    bad = tmp_path / "x.pt"
    bad.write_text("hello")
    rc = main(["baseline", "run", "--checkpoint", str(bad), "--dataset", "synth-uav", "--data-root", str(synth_root),
               "--out", str(tmp_path)])
    assert rc == 2
    assert f"error: {bad}: not a readable torch checkpoint" in capsys.readouterr().err


def test_train_config_errors(tmp_path, capsys):
    cfg = tmp_path / "c.json"
    cfg.write_text("{not json")
    assert main(["baseline", "train", "--config", str(cfg)]) == 2
    assert "expected JSON" in capsys.readouterr().err
    assert main(["baseline", "train", "--method", "hyperposepdf", "--dataset", "boarient"]) == 2
    assert "no shipped config" in capsys.readouterr().err
    cfg.write_text('{"method": "hyperposepdf", "dataset": "synth-uav", "data": {"default_elevation": 60}}')
    assert main(["baseline", "train", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert f"error: {cfg}: /data/default_elevation: unknown key 'default_elevation' (renamed to default_pitch)" in err
    cfg.write_text('{"method": "hyperposepdf", "dataset": "synth-uav", "model": {"hiddn": 32}}')
    assert main(["baseline", "train", "--config", str(cfg)]) == 2
    assert f"error: {cfg}: /model/hiddn: unknown key 'hiddn' for hyperposepdf" in capsys.readouterr().err
    cfg.write_text('{"method": "posenet", "dataset": "synth-uav"}')
    assert main(["baseline", "train", "--config", str(cfg)]) == 2
    assert f"error: {cfg}: /method: unknown method 'posenet'" in capsys.readouterr().err


def test_camera_relative_checkpoints_are_refused(synth_root, tmp_path, capsys):
    """Format /1 checkpoints learned camera-relative rotations: loading one says to retrain."""
    import torch

    old = tmp_path / "old.pt"
    torch.save({"format": "boatbench-baseline/1", "method": "hyperposepdf", "config": {}, "state_dict": {}}, old)
    rc = main(["baseline", "run", "--checkpoint", str(old), "--dataset", "synth-uav", "--data-root", str(synth_root),
               "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err
    assert f"error: {old}: /format:" in err and "retrain it" in err and "Traceback" not in err


def test_marginal_mode_and_paper_aggregation_methods(synth_root, tmp_path, capsys):
    from boatbench.angles import yaw_error_deg
    from boatbench.baselines.aggregate import distribution_mode_deg
    from boatbench.scoring import validate

    out = tmp_path / "runs"
    methods = ("hyperposepdf", "hyperposepdf-marginal-mode", "distribution-running-mean-paper")
    rc = main(["baseline", "run", *sum((["--method", m] for m in methods), []), "--dataset", "synth-uav",
               "--split", "val", "--task", "yaw", "--out", str(out), "--data-root", str(synth_root), "--no-progress"])
    assert rc == 0
    capsys.readouterr()
    subs = {m: json.loads((out / "yaw" / f"{m}.json").read_text()) for m in methods}
    for m in methods:
        validate(out / "yaw" / f"{m}.json", data_root=synth_root)
    single = np.array([e["yaw_probs"] for e in subs["hyperposepdf"]["predictions"]])
    marginal = subs["hyperposepdf-marginal-mode"]["predictions"]
    # the same distributions; the yaw is their mode (the written probabilities are rounded to 1e-6)
    assert np.array_equal(np.array([e["yaw_probs"] for e in marginal]), single)
    assert yaw_error_deg(np.array([e["yaw"] for e in marginal]), distribution_mode_deg(single)).max() < 0.05
    # the paper's method reports the network's distribution wherever it accepts the observation
    paper = np.array([e["yaw_probs"] for e in subs["distribution-running-mean-paper"]["predictions"]])
    same = np.all(np.abs(paper - single) <= 1e-6, axis=1)
    assert same.mean() > 0.5


def test_temporal_methods_and_their_fixed_and_broken_boxes(synth_root, tmp_path, capsys):
    from boatbench.angles import yaw_error_deg
    from boatbench.dataset.registry import load_split
    from boatbench.scoring import evaluate, validate

    out = tmp_path / "runs"
    methods = ("hyperposepdf", "flip-vote", "flip-vote-offline", "hmm-filter", "hmm-smoother", "hmm-filter-trajectory",
               "hmm-smoother-trajectory")
    rc = main(["baseline", "run", *sum((["--method", m] for m in methods), []), "--dataset", "synth-uav",
               "--split", "val", "--task", "yaw", "--out", str(out), "--data-root", str(synth_root), "--no-progress"])
    assert rc == 0
    err = capsys.readouterr().err
    subs = {m: json.loads((out / "yaw" / f"{m}.json").read_text()) for m in methods}
    for m in methods:
        validate(out / "yaw" / f"{m}.json", data_root=synth_root)
    single = np.array([e["yaw"] for e in subs["hyperposepdf"]["predictions"]])
    # a flip vote only ever turns the single-image yaw by 180 degrees
    for m in ("flip-vote", "flip-vote-offline"):
        d = yaw_error_deg(np.array([e["yaw"] for e in subs[m]["predictions"]]), single)
        assert np.all((d < 0.002) | (d > 179.998))
    # the fixed / broken count of run_info, recomputed from the written files and the ground truth
    truth = {int(a): y for v in load_split("synth-uav", "val", data_root=synth_root)
             for a, y in zip(v.boxes.ann_id, v.boxes.yaw)}
    gains = json.loads((out / "run_info.json").read_text())["against_single_image"]
    assert sorted(gains) == sorted(methods[1:])
    for m in methods[1:]:
        ids = [e["annotation_id"] for e in subs[m]["predictions"]]
        t = np.array([truth[i] for i in ids])
        ok1 = yaw_error_deg(single, t) <= 30
        ok2 = yaw_error_deg(np.array([e["yaw"] for e in subs[m]["predictions"]]), t) <= 30
        g = gains[m]
        assert (g["fixed"], g["broken"], g["single_right"]) == (int((ok2 & ~ok1).sum()), int((ok1 & ~ok2).sum()),
                                                                 int(ok1.sum()))
        assert abs(g["acc30"] - evaluate(out / "yaw" / f"{m}.json", data_root=synth_root)["metrics"]["yaw"]["acc30"]) < 1e-3
        assert f"  {m} " in err


def test_hmm_choice_bounded_uses_the_fitted_files_second_point(synth_root, tmp_path):
    from boatbench.baselines.hmm import fitted_path, load_fitted
    from boatbench.baselines.run import run_methods
    from boatbench.errors import InputError

    rec = json.loads(fitted_path("hyperposepdf", "synth-uav").read_text())
    m = "hmm-smoother-trajectory"
    bounded, source = load_fitted("hyperposepdf", "synth-uav", m, "bounded")
    assert bounded.as_dict() == rec["methods"][m]["bounded"]["params"] and "at most 2 %" in source
    assert load_fitted("hyperposepdf", "synth-uav", m)[0].as_dict() == rec["methods"][m]["params"]
    out = tmp_path / "runs"
    rc = main(["baseline", "run", "--method", m, "--hmm-choice", "bounded", "--dataset", "synth-uav", "--split",
               "val", "--task", "yaw", "--out", str(out), "--data-root", str(synth_root), "--no-progress"])
    assert rc == 0
    sub = json.loads((out / "yaw" / f"{m}.json").read_text())
    assert "breaking at most 2 %" in sub["method"]["description"]
    assert json.loads((out / "run_info.json").read_text())["parameters"][m] == source
    from boatbench.baselines.hmm import CHOICES
    from boatbench.cli.baseline import HMM_CHOICES

    assert HMM_CHOICES == CHOICES
    with pytest.raises(InputError, match="unknown HMM choice"):
        run_methods([m], "synth-uav", "val", "yaw", tmp_path / "x", data_root=synth_root, hmm_choice="lenient")
