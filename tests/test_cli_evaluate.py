"""``boatbench evaluate`` / ``boatbench validate`` on files, as a user runs them."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys

import numpy as np
import orjson
import pytest

from boatbench.cli import main
from boatbench.scoring import evaluate
from boatbench.scoring.report import results_json
from scoring_helpers import dumps, grid_dataset, tracking_submission, yaw_submission


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from boatbench.dataset.coco_video import save_coco_video

    d = tmp_path_factory.mktemp("cli")
    ds = grid_dataset(num_videos=2, num_tracks=3, num_frames=8)
    gt = d / "instances_val.json"
    save_coco_video(ds, gt)
    rng = np.random.default_rng(0)
    (d / "good.json").write_bytes(dumps(yaw_submission(ds, lambda y, i: y + rng.normal(0, 25))))
    doc = yaw_submission(ds, lambda y, i: y + 90)
    doc["method"] = {"name": "worse_method"}
    (d / "worse.json").write_bytes(dumps(doc))
    (d / "track.json").write_bytes(dumps(tracking_submission(ds, jitter=4.0, yaw_fn=lambda y: y + 10)))
    (d / "bad.json").write_bytes(b'{"dataset": "synth-uav", "split": "val", "task": "yaw", "predictions": [{"yaw": "abc"}]}')
    return d, gt


def test_json_output_is_the_results_object(files, capsys):
    d, gt = files
    assert main(["evaluate", str(d / "good.json"), "--gt", str(gt), "--format", "json"]) == 0
    out = capsys.readouterr().out
    assert out == results_json(evaluate(d / "good.json", gt_file=gt))
    assert json.loads(out)["metrics"]["yaw"]["n"] == 2 * 3 * 8


def test_output_file_is_written_atomically(files, tmp_path, capsys):
    d, gt = files
    target = tmp_path / "res" / "out.json"
    assert main(["evaluate", str(d / "good.json"), "--gt", str(gt), "--format", "json", "-o", str(target)]) == 0
    before = target.read_bytes()
    # a failing run leaves the old file and no temporary files behind
    assert main(["evaluate", str(d / "bad.json"), "--gt", str(gt), "--format", "json", "-o", str(target)]) == 2
    assert target.read_bytes() == before
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.json"]
    assert capsys.readouterr().err.startswith("error: bad.json: /predictions/0")


def test_every_format(files, capsys):
    d, gt = files
    for fmt in ("table", "csv", "markdown", "latex"):
        assert main(["evaluate", str(d / "good.json"), "--gt", str(gt), "--format", fmt, "--per-video"]) == 0
        out = capsys.readouterr().out
        assert "video01" in out or fmt == "latex" and "video01" in out, (fmt, out)
    assert main(["evaluate", str(d / "good.json"), "--gt", str(gt), "--format", "csv", "--per-video"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [r["video"] for r in rows] == ["all", "video00", "video01"]
    assert float(rows[0]["yaw.acc30"]) == pytest.approx(evaluate(d / "good.json", gt_file=gt)["metrics"]["yaw"]["acc30"])


def test_latex_table_of_several_methods(files, capsys):
    d, gt = files
    assert main(["evaluate", str(d / "good.json"), str(d / "worse.json"), "--gt", str(gt), "--format", "latex"]) == 0
    out = capsys.readouterr().out
    assert r"Method & Dataset & Acc$\uparrow$ & ME$\downarrow$ & Persist$\downarrow$ & Ceiling$\uparrow$ \\" in out
    # every error is exactly 90: every box wrong, every wrong box followed by a wrong one, no mostly right track
    assert r"worse\_method & Synth-UAV & 0.0 & 90.0 & 100.0 & 0.0 \\" in out
    assert out.count(r"\bf") == 4                                   # the better row wins all four columns


def test_validate(files, capsys):
    d, gt = files
    assert main(["validate", str(d / "good.json"), "--gt", str(gt)]) == 0
    assert capsys.readouterr().out == f"ok: {d / 'good.json'}\n"


def test_tracking_engines_agree(files, capsys):
    d, gt = files
    outs = []
    for engine in ("fast", "trackeval"):
        assert main(["evaluate", str(d / "track.json"), "--gt", str(gt), "--format", "json", "--engine", engine]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    for k, v in outs[1]["metrics"]["tracking"].items():
        assert outs[0]["metrics"]["tracking"][k] == pytest.approx(v, abs=1e-9)
    assert outs[0]["metrics"]["yaw"] == outs[1]["metrics"]["yaw"]


def test_plots(files, tmp_path, capsys):
    d, gt = files
    assert main(["evaluate", str(d / "track.json"), "--gt", str(gt), "--plots", str(tmp_path / "figs")]) == 0
    names = sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert names == ["accuracy_curve.png", "error_histogram.png", "per_video.png", "tracks.png"]
    assert all((tmp_path / "figs" / n).read_bytes()[:4] == b"\x89PNG" for n in names)


def test_real_command_line(files):
    d, gt = files
    p = subprocess.run([sys.executable, "-m", "boatbench", "evaluate", str(d / "good.json"), "--gt", str(gt),
                        "--format", "markdown"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("| video | acc30↑ [%]")
    assert p.stderr == ""


def test_usage_error_is_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["evaluate"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["evaluate", "x.json", "--format", "yaml"])
    assert e.value.code == 2
