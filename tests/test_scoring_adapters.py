"""The EvalAI and Codabench adapters, called the way the platforms call them."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from boatbench.scoring import evaluate
from scoring_helpers import dumps, grid_dataset, tracking_submission, yaw_submission


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from boatbench.dataset.coco_video import save_coco_video

    d = tmp_path_factory.mktemp("adapters")
    ds = grid_dataset(num_videos=2, num_tracks=3, num_frames=6, split="test")
    gt = d / "instances_test.json"
    save_coco_video(ds, gt)
    (d / "yaw.json").write_bytes(dumps(yaw_submission(ds, lambda y, i: y + 40 * (i % 2))))
    (d / "track.json").write_bytes(dumps(tracking_submission(ds)))
    return d, gt, ds


def test_evalai_contract(setup):
    from boatbench.scoring.adapters import evalai

    d, gt, _ = setup
    # EvalAI's worker: evaluate(annotation_file, user_submission_file, phase_codename, submission_metadata=...)
    out = evalai.evaluate(str(gt), str(d / "yaw.json"), "test", submission_metadata={"method_name": "m", "id": 1})
    assert set(out) >= {"result", "submission_result"}
    assert isinstance(out["result"], list) and list(out["result"][0]) == ["test_split"]
    m = out["result"][0]["test_split"]
    assert m["acc30"] == 50.0 and m["median_error"] == pytest.approx(20.0)   # errors 0 and 40, half each
    assert out["submission_result"] == {"test_split": m}
    json.dumps(out, allow_nan=False)                                             # plain JSON numbers
    out = evalai.evaluate(str(gt), str(d / "track.json"), "dev", dataset_split="val_split")
    assert out["result"][0]["val_split"]["HOTA"] == pytest.approx(100.0)


def test_evalai_rejects_with_all_lines(setup, tmp_path):
    from boatbench.scoring.adapters import evalai

    _, gt, _ = setup
    bad = tmp_path / "bad.json"
    bad.write_text('{"dataset": "synth-uav", "split": "test", "task": "yaw", "predictions": [{"yaw": 1}, {"yaw": "x"}]}')
    with pytest.raises(evalai.SubmissionRejected) as e:
        evalai.evaluate(str(gt), str(bad), "test")
    assert "error: bad.json: /predictions/0" in str(e.value) and "/predictions/1/yaw" in str(e.value)


def _codabench(tmp_path, gt, res_files: dict, config=None):
    inp, out = tmp_path / "input", tmp_path / "output"
    (inp / "ref").mkdir(parents=True)
    (inp / "res").mkdir()
    shutil.copy(gt, inp / "ref" / gt.name)
    if config:
        (inp / "ref" / "boatbench.json").write_text(json.dumps(config))
    for name, data in res_files.items():
        (inp / "res" / name).write_bytes(data)
    p = subprocess.run([sys.executable, "-m", "boatbench.scoring.adapters.codabench", str(inp), str(out)],
                       capture_output=True, text=True, timeout=120)
    return p, out


def test_codabench_scoring_program(setup, tmp_path):
    d, gt, _ = setup
    p, out = _codabench(tmp_path, gt, {"yaw.json": (d / "yaw.json").read_bytes()})
    assert p.returncode == 0, p.stderr
    scores = json.loads((out / "scores.json").read_text())
    assert scores["acc30"] == 50.0
    assert "acc30: 50.0" in (out / "scores.txt").read_text()
    assert json.loads((out / "results.json").read_text()) == evaluate(d / "yaw.json", gt_file=gt) | {
        "submission_sha256": json.loads((out / "results.json").read_text())["submission_sha256"]}


def test_codabench_unzipped_mot_files(setup, tmp_path):
    _, gt, ds = setup
    files = {}
    for v in ds:
        b = v.boxes
        files[f"{v.name}.txt"] = "".join(f"{f},{t},{x!r},{y!r},{w!r},{h!r},1\n" for f, t, (x, y, w, h)
                                         in zip(b.frame.tolist(), b.track_id.tolist(), b.bbox.tolist())).encode()
    p, out = _codabench(tmp_path, gt, files, config={"dataset": "synth-uav", "split": "test"})
    assert p.returncode == 0, p.stderr
    assert json.loads((out / "scores.json").read_text())["HOTA"] == pytest.approx(100.0)


def test_codabench_bad_submission_exit_2(setup, tmp_path):
    _, gt, _ = setup
    p, out = _codabench(tmp_path, gt, {"sub.json": b"{"})
    assert p.returncode == 2 and p.stderr.startswith("error: ") and "Traceback" not in p.stderr
    assert not (out / "scores.json").exists()
