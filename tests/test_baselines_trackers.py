"""Trackers of the `trackers` package as `baseline run --tracker`, and the yaw task's `--boxes`.

References come from the package itself (each tracker class run directly in the test) and from
brute-force matching written here."""

import itertools
import json

import numpy as np
import pytest

pytest.importorskip("torch")
trackers = pytest.importorskip("trackers")

from boatbench.baselines import box_noise, tracking  # noqa: E402
from boatbench.cli import main  # noqa: E402
from boatbench.dataset.model import BoxTable  # noqa: E402


def _write_mot_det(folder, dets: dict) -> None:
    """MOTChallenge det.txt files, `frame,-1,x,y,w,h,conf,-1,-1,-1` as MOT16/17 ship them."""
    for name, d in dets.items():
        p = folder / name / "det"
        p.mkdir(parents=True)
        lines = [f"{int(f)},-1,{b[0]:.2f},{b[1]:.2f},{b[2]:.2f},{b[3]:.2f},{s:.4f},-1,-1,-1"
                 for f, b, s in zip(d.frame, d.bbox, d.extra["score"])]
        (p / "det.txt").write_text("\n".join(lines) + "\n")


def _package_tracks(name, video, dets, images):
    """The package's tracker run directly with the registry's settings -> {(frame, id): xyxy}."""
    import supervision as sv

    spec = tracking.TRACKERS[name]
    trk = getattr(trackers, spec.class_name)(**spec.settings, frame_rate=float(video.info.fps))
    out = {}
    for f in video.frames.frame_index:
        sel = dets.frame == f
        b = dets.bbox[sel]
        d = (sv.Detections(xyxy=np.c_[b[:, :2], b[:, :2] + b[:, 2:]].astype(np.float32),
                           confidence=dets.extra["score"][sel].astype(np.float32)) if sel.any()
             else sv.Detections.empty())
        res = trk.update(d, frame=images(int(f)) if spec.needs_frames else None)
        for tid, xyxy in zip(np.asarray(res.tracker_id if len(res) else []), np.asarray(res.xyxy)):
            if tid >= 0:
                out[(int(f), int(tid) + 1)] = xyxy
    return out


def test_registry_covers_the_package():
    """Every box tracker class the package exports is a choice, and the CLI's list is the registry's."""
    from boatbench.cli.baseline import TRACKER_CHOICES

    shipped = {n for n in trackers.__all__ if n.endswith("Tracker")}
    assert {s.class_name for s in tracking.TRACKERS.values()} == shipped
    assert TRACKER_CHOICES == tuple(tracking.TRACKERS)
    for spec in tracking.TRACKERS.values():
        getattr(trackers, spec.class_name)(**spec.settings)      # the settings are the package's names


@pytest.mark.parametrize("name", list(tracking.TRACKERS))
def test_baseline_run_tracker_matches_the_package(name, synth_root, tmp_path, capsys):
    """`baseline run --task tracking --tracker NAME` on MOT det files = the package's tracker run here."""
    from boatbench.dataset.registry import load_public_detections, load_split
    from boatbench.scoring import evaluate, validate

    ds = load_split("synth-uav", "val", data_root=synth_root)
    dets = load_public_detections("synth-uav", "val", data_root=synth_root)
    dets = {k: BoxTable.from_columns(frame=v.frame, track_id=v.track_id, bbox=np.round(v.bbox, 2),
                                     extra={"score": np.round(v.extra["score"], 4)}) for k, v in dets.items()}
    det_dir = tmp_path / "det"
    _write_mot_det(det_dir, dets)
    out = tmp_path / "runs"
    rc = main(["baseline", "run", "--task", "tracking", "--tracker", name, "--method", "trajectory",
               "--dataset", "synth-uav", "--split", "val", "--data-root", str(synth_root),
               "--detections", str(det_dir), "--out", str(out), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    path = out / "tracking" / "trajectory.json"
    validate(path, data_root=synth_root)
    sub = json.loads(path.read_text())
    assert tracking.TRACKERS[name].label in sub["method"]["description"]
    got = {(e["video"], e["frame"], e["track_id"]): e["bbox"] for e in sub["predictions"]}
    ref = {}
    for vname, video in ds.videos.items():
        images = tracking._image_reader(ds, video)
        for (f, t), xyxy in _package_tracks(name, video, dets[vname], images).items():
            ref[(vname, f, t)] = [xyxy[0], xyxy[1], xyxy[2] - xyxy[0], xyxy[3] - xyxy[1]]
    assert set(got) == set(ref) and len(ref) > 0
    for k in ref:
        assert np.allclose(got[k], ref[k], atol=0.006)
    t = evaluate(path, data_root=synth_root)["metrics"]["tracking"]
    assert 0 < t["HOTA"] <= 100 and t["IDSW"] >= 0 and t["Frag"] >= 0


def test_bytetrack_settings_unchanged():
    """The default tracker keeps the shipped ByteTrack settings (TrackerParams)."""
    s = tracking.TRACKERS["bytetrack"].settings
    p = tracking.TrackerParams()
    assert {k: s[k] for k in tracking.TrackerParams.__dataclass_fields__} == vars(p)


def test_bad_tracker_and_boxes_are_input_errors(synth_root, tmp_path, capsys):
    for flag, value in (("--tracker", "deepsort"), ("--boxes", "../gt")):
        with pytest.raises(SystemExit) as exc:
            main(["baseline", "run", flag, value, "--dataset", "synth-uav", "--data-root", str(synth_root),
                  "--out", str(tmp_path)])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert f"argument {flag}: invalid choice" in err and "Traceback" not in err
    with pytest.raises(Exception, match='unknown tracker "DeepSORT"'):
        tracking.check_tracker("DeepSORT")
    rc = main(["baseline", "run", "--task", "yaw", "--boxes", "detections", "--detections", str(tmp_path / "none"),
               "--method", "trajectory", "--dataset", "synth-uav", "--data-root", str(synth_root),
               "--out", str(tmp_path / "o")])
    assert rc == 2
    assert "no detection files for any video" in capsys.readouterr().err


def _brute_match(g, d, thr=0.5):
    """Best one-to-one matching by enumeration: the maximum total IoU over pairs with IoU >= thr."""
    def iou(a, b):
        ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
        iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
        inter = ix * iy
        return inter / (a[2] * a[3] + b[2] * b[3] - inter)

    best, best_m = -1.0, None
    n, m = len(g), len(d)
    for perm in itertools.permutations(list(range(m)) + [-1] * n, n):
        tot, ok = 0.0, True
        for i, j in enumerate(perm):
            if j >= 0:
                v = iou(g[i], d[j])
                if v < thr:
                    ok = False
                    break
                tot += v
        if ok and tot > best + 1e-12:
            best, best_m = tot, perm
    return np.array(best_m)


def test_match_boxes_is_the_best_assignment():
    rng = np.random.default_rng(3)
    for _ in range(60):
        g = np.c_[rng.uniform(0, 20, (3, 2)), rng.uniform(5, 12, (3, 2))]
        d = g[rng.permutation(3)][: rng.integers(1, 4)] + rng.normal(0, 2.0, (1, 4))
        d[:, 2:] = np.abs(d[:, 2:]) + 1
        got = box_noise.match_boxes(g, d)
        ref = _brute_match(g, d)
        assert np.array_equal(got >= 0, ref >= 0)
        assert np.array_equal(got, ref) or np.isclose(_total(g, d, got), _total(g, d, ref))


def _total(g, d, m):
    from boatbench.scoring.engine.iou import box_iou

    return sum(box_iou(g[i:i + 1], d[j:j + 1])[0, 0] for i, j in enumerate(m) if j >= 0)


def test_measured_noise_recovers_a_known_model(synth_root):
    """Detections drawn from a known noise model are measured back to it (within sampling error)."""
    from boatbench.dataset.registry import load_split

    ds = load_split("synth-usv", "train", data_root=synth_root)
    known = box_noise.DetectorNoise(bias=(0.01, -0.02, 0.0, 0.03), rel_std=(0.05, 0.04, 0.06, 0.03),
                                    abs_std=(0.4, 0.3, 0.2, 0.5))
    rng = np.random.default_rng(0)
    dets = {}
    for name, v in ds.videos.items():
        copies = [box_noise.jitter_boxes(v.boxes, known, rng) for _ in range(6)]
        dets[name] = copies
    # one copy per "detector run": measure each and average, so every gt box has one detection per run
    fits = [box_noise.measure_detector_noise(ds, {n: d[i] for n, d in dets.items()}) for i in range(6)]
    bias = np.mean([f.bias for f in fits], 0)
    rel = np.mean([f.rel_std for f in fits], 0)
    ab = np.mean([f.abs_std for f in fits], 0)
    assert np.allclose(bias, known.bias, atol=0.006)
    assert np.allclose(rel, known.rel_std, atol=0.01)
    assert np.allclose(ab, known.abs_std, atol=0.25)
    assert all(f.n_pairs > 0.9 * sum(len(v.boxes) for v in ds.videos.values()) for f in fits)


@pytest.mark.parametrize("boxes", ["jittered", "detections"])
def test_yaw_task_on_detector_boxes(boxes, synth_root, tmp_path, capsys):
    """`--task yaw --boxes ...`: valid yaw submissions; detections mode predicts exactly the matched
    labelled boxes (the rest are evaluate's missing), jittered predicts all, both reproducibly."""
    from boatbench.dataset.registry import load_public_detections, load_split
    from boatbench.scoring import evaluate, validate

    paths = []
    for rep in range(2):
        out = tmp_path / f"r{rep}"
        rc = main(["baseline", "run", "--task", "yaw", "--boxes", boxes, "--method", "hyperposepdf",
                   "--dataset", "synth-usv", "--split", "val", "--data-root", str(synth_root),
                   "--out", str(out), "--no-progress"])
        assert rc == 0, capsys.readouterr().err
        paths.append(out / "yaw" / "hyperposepdf.json")
    assert paths[0].read_bytes() == paths[1].read_bytes()
    validate(paths[0], data_root=synth_root)
    res = evaluate(paths[0], data_root=synth_root)["metrics"]["yaw"]
    ds = load_split("synth-usv", "val", data_root=synth_root)
    n_lab = sum(int(v.boxes.labelled.sum()) for v in ds.videos.values())
    assert res["n"] == n_lab
    sub = json.loads(paths[0].read_text())
    assert f"Boxes: {boxes}" in sub["method"]["description"]
    if boxes == "jittered":
        assert res["n_missing"] == 0
        info = json.loads((tmp_path / "r0" / "run_info.json").read_text())
        assert set(info["detector_noise"]) == {"bias", "rel_std", "abs_std", "n_pairs"}
    else:
        from boatbench.scoring.engine.iou import box_iou

        dets = load_public_detections("synth-usv", "val", data_root=synth_root)
        unmatched = 0
        for name, v in ds.videos.items():
            for f in np.unique(v.boxes.frame):
                g = v.boxes.in_frame(int(f))
                d = dets[name].in_frame(int(f)) if name in dets else BoxTable.empty()
                m = box_noise.match_boxes(g.bbox, d.bbox)
                if len(d):
                    iou = box_iou(g.bbox, d.bbox)
                    assert all(iou[i, j] >= 0.5 for i, j in enumerate(m) if j >= 0)
                unmatched += int((g.labelled & (m < 0)).sum())
        assert res["n_missing"] == unmatched > 0
        assert len(sub["predictions"]) == n_lab - unmatched


def test_training_on_jittered_boxes(synth_root, tmp_path):
    """`data.box_jitter_copies`: the train crops followed by that many jittered copies, labels kept."""
    from boatbench.baselines.train import load_config, load_crops
    from boatbench.errors import InputError

    cfg = load_config(method="hyperposepdf", dataset="synth-uav")
    assert cfg["data"]["box_jitter_copies"] == 1              # the shipped models train on one jittered copy
    f = tmp_path / "plain.json"
    f.write_text('{"method": "hyperposepdf", "dataset": "synth-uav"}')
    cfg = load_config(f)
    assert "box_jitter_copies" not in cfg["data"]            # absent unless given: older configs unchanged
    _, plain = load_crops("synth-uav", "train", cfg, synth_root)
    f = tmp_path / "c.json"
    f.write_text('{"method": "hyperposepdf", "dataset": "synth-uav", "data": {"box_jitter_copies": 2}}')
    cfg = load_config(f)
    assert cfg["data"]["box_jitter_copies"] == 2
    _, aug = load_crops("synth-uav", "train", cfg, synth_root)
    n = len(plain)
    assert len(aug) == 3 * n
    assert np.array_equal(aug.crops[:n], plain.crops)
    for i in (1, 2):
        part = aug.take(slice(i * n, (i + 1) * n))
        assert np.array_equal(part.ann_id, plain.ann_id) and np.array_equal(part.yaw, plain.yaw, equal_nan=True)
        moved = np.abs(part.bbox - plain.bbox).max(1)
        assert np.median(moved) > 0.1 and np.all(moved < 0.5 * plain.bbox[:, 2:].max(1) + 5)
        assert not np.allclose(part.view, plain.view)         # the view follows the jittered box
    assert not np.array_equal(aug.bbox[n:2 * n], aug.bbox[2 * n:])
    for bad in (-1, "2", 2.5, True, 10**6):
        cfg["data"]["box_jitter_copies"] = bad
        with pytest.raises(InputError, match="expected an integer from 0 to 16"):
            load_crops("synth-uav", "train", cfg, synth_root)


def test_make_tracker_table(synth_root, tmp_path):
    """The table script: one row per (dataset, tracker) and per (dataset, boxes), numbers from evaluate
    on the submissions it wrote, in every format; --docs replaces its own section only."""
    import csv
    import importlib.util
    from pathlib import Path

    from boatbench.scoring import evaluate

    spec = importlib.util.spec_from_file_location("mtt", Path(__file__).parents[1] / "scripts" / "make_tracker_table.py")
    mtt = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mtt)
    runs = tmp_path / "runs"
    # its own store: the rows are kept there, never in the repository's results/
    base = ["--data-root", str(synth_root), "--runs", str(runs), "--methods", "trajectory",
            "--store", str(tmp_path / "store")]
    assert mtt.main(base + ["--format", "csv", "--out", str(tmp_path / "t.csv")]) == 0
    rows = list(csv.reader(open(tmp_path / "t.csv")))
    track_rows = [r for r in rows if len(r) == 7 and r[0] in mtt.DATASETS]
    assert [(r[0], r[1]) for r in track_rows] == [(d, s.label) for d in mtt.DATASETS
                                                  for s in tracking.TRACKERS.values()]
    for r in track_rows:
        key = next(k for k, s in tracking.TRACKERS.items() if s.label == r[1])
        res = evaluate(runs / f"{r[0]}-val-{key}" / "tracking" / "trajectory.json", data_root=synth_root)["metrics"]
        assert r[2] == f"{res['tracking']['HOTA']:.1f}" and r[4] == str(res["tracking"]["IDSW"])
        assert r[6] == f"{res['yaw']['acc30']:.1f} / {res['yaw']['median_error']:.1f}"
    box_rows = [r for r in rows if len(r) == 4 and r[0] in mtt.DATASETS]
    assert [(r[0], r[1]) for r in box_rows] == [(d, b) for d in mtt.DATASETS for b in box_noise.YAW_BOXES]
    assert mtt.main(base + ["--reuse", "--format", "latex", "--out", str(tmp_path / "t.tex")]) == 0
    tex = (tmp_path / "t.tex").read_text()
    assert tex.count(r"\toprule") == 2 and tex.count(r"\bottomrule") == 2 and "BoT-SORT" in tex
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nkept above\n")
    for _ in range(2):
        assert mtt.main(base + ["--reuse", "--docs", str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("# Results\n\nkept above\n") and text.count(mtt.BEGIN) == 1
    assert "| synth-usv | McByte |" in text


def test_csv_cells_are_not_formulas():
    from pathlib import Path
    import importlib.util

    spec = importlib.util.spec_from_file_location("mtt", Path(__file__).parents[1] / "scripts" / "make_tracker_table.py")
    mtt = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mtt)
    import csv
    import io

    out = mtt.render("csv", [("t", (["a", "b"], [["=HYPERLINK(\"x\")", "+1"], ["@SUM(A1)", "-3.5"]]), 1)])
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[1] == ["'=HYPERLINK(\"x\")", "'+1"] and rows[2] == ["'@SUM(A1)", "-3.5"]   # numbers stay numbers


def test_make_tracker_table_reports_a_missing_split_in_one_line(tmp_path):
    """A data root without the split: one `error:` line, exit 2, no traceback."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[1] / "scripts" / "make_tracker_table.py"
    out = subprocess.run([sys.executable, str(script), "--data-root", str(tmp_path / "empty"), "--datasets",
                          "synth-uav", "--runs", str(tmp_path / "runs"), "--store", ""],
                         capture_output=True, text=True)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "not found" in lines[0], out.stderr
