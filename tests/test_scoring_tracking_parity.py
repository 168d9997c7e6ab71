"""Parity of boatbench's tracking scores with TrackEval's own file-based MOTChallenge evaluation.

Each case is a random split (several small videos: id switches, fragments, late tracks, empty
frames, false positives, videos with no predictions or no ground truth, ignored boxes with
predictions on them). It is written in the MOTChallenge layout (ignored boxes as the distractor
class 8, which TrackEval removes together with the predictions matched to them) and scored by
``trackeval.Evaluator`` + ``trackeval.datasets.MotChallenge2DBox``; boatbench's ``evaluate`` must
give the same numbers, per video and combined, to 1e-9, with either engine.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import orjson
import pytest

from boatbench.scoring import evaluate
from boatbench.scoring.engine.fields import tracking_fields
from scoring_helpers import make_dataset, make_video

SEEDS = list(range(40))
VIDEOS_PER_CASE = 8        # 40 x 8 = 320 generated sequences


def random_split(rng: np.random.Generator, n_videos: int):
    """A random ground truth and a tracker output for it (lists of box dicts per video)."""
    videos, preds = [], []
    ann = 1
    for v in range(n_videos):
        kind = rng.choice(["normal", "normal", "normal", "no-gt", "no-pred", "empty"])
        F = int(rng.integers(1, 14))
        gt_boxes = []
        if kind not in ("no-gt", "empty"):
            for tr in range(1, int(rng.integers(1, 6)) + 1):
                start = int(rng.integers(1, F + 1))
                end = int(rng.integers(start, F + 1))
                x, y = rng.uniform(0, 400, 2)
                w, h = rng.uniform(10, 80, 2)
                vx, vy = rng.normal(0, 8, 2)
                ignore_track = rng.random() < 0.15
                for f in range(start, end + 1):
                    if rng.random() < 0.1:
                        continue       # a gap in the ground truth
                    gt_boxes.append({"frame": f, "track": tr, "bbox": [x + vx * f, y + vy * f, w, h],
                                     "yaw": None if rng.random() < 0.2 else float(rng.uniform(0, 360)),
                                     "ignore": bool(ignore_track or rng.random() < 0.05), "ann": ann})
                    ann += 1
        pr = []
        if kind not in ("no-pred", "empty"):
            swap_at = int(rng.integers(1, F + 1))
            for b in gt_boxes:
                if rng.random() < 0.15:
                    continue           # fragments / misses
                tid = b["track"] + 100
                if rng.random() < 0.3 and b["frame"] >= swap_at:
                    tid = b["track"] % 5 + 101     # id switch
                box = np.asarray(b["bbox"]) + np.r_[rng.normal(0, rng.choice([0.5, 4.0, 12.0]), 2), rng.normal(0, 2, 2)]
                box[2:] = np.maximum(box[2:], 1.0)
                pr.append({"frame": b["frame"], "track_id": tid, "bbox": box.tolist()})
            for _ in range(int(rng.integers(0, 4))):     # false positives
                pr.append({"frame": int(rng.integers(1, F + 1)), "track_id": int(rng.integers(300, 310)),
                           "bbox": [float(rng.uniform(0, 500)), float(rng.uniform(0, 500)), 30.0, 30.0]})
        # one box per track id per frame
        seen, uniq = set(), []
        for p in pr:
            if (p["frame"], p["track_id"]) not in seen:
                seen.add((p["frame"], p["track_id"]))
                uniq.append(p)
        name = f"seq{v:02d}"
        videos.append(make_video(name, gt_boxes, F, vid=v + 1))
        preds.extend(dict(p, video=name, yaw=float(rng.uniform(0, 360))) for p in uniq)
    return make_dataset(videos, dataset="synth-usv", split="val"), preds


def _write_mot(root, ds, preds):
    gt_dir = root / "gt" / "BB-val"
    tr_dir = root / "trackers" / "BB-val" / "boatbench" / "data"
    tr_dir.mkdir(parents=True)
    by_video = {}
    for p in preds:
        by_video.setdefault(p["video"], []).append(p)
    for video in ds:
        d = gt_dir / video.name
        (d / "gt").mkdir(parents=True)
        F = len(video.frames)
        (d / "seqinfo.ini").write_text(f"[Sequence]\nname={video.name}\nseqLength={F}\n")
        b = video.boxes
        t = video.frames.row_of(b.frame) + 1
        bb, tid, ign = b.bbox.tolist(), b.track_id.tolist(), b.ignore.tolist()
        lines = [f"{t[j]},{tid[j]},{bb[j][0]!r},{bb[j][1]!r},{bb[j][2]!r},{bb[j][3]!r},1,{8 if ign[j] else 1},1\n"
                 for j in range(len(b))]
        (d / "gt" / "gt.txt").write_text("".join(lines))
        rows = by_video.get(video.name, [])
        pt = video.frames.row_of(np.array([p["frame"] for p in rows], dtype=np.int64)) + 1
        (tr_dir / f"{video.name}.txt").write_text("".join(
            f"{pt[k]},{p['track_id']},{p['bbox'][0]!r},{p['bbox'][1]!r},{p['bbox'][2]!r},{p['bbox'][3]!r},1,-1,-1,-1\n"
            for k, p in enumerate(rows)))
    (root / "seqmap.txt").write_text("name\n" + "".join(f"{v.name}\n" for v in ds))


def trackeval_file_based(root, ds, preds) -> tuple[dict, dict]:
    """TrackEval's own MOTChallenge evaluation of the written files: (combined, per video) fields."""
    _write_mot(root, ds, preds)
    with contextlib.redirect_stdout(io.StringIO()):
        import trackeval

        eval_cfg = {"USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False, "TIME_PROGRESS": False,
                    "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False, "PLOT_CURVES": False,
                    "LOG_ON_ERROR": None, "BREAK_ON_ERROR": True, "DISPLAY_LESS_PROGRESS": True}
        ds_cfg = {"GT_FOLDER": str(root / "gt"), "TRACKERS_FOLDER": str(root / "trackers"), "BENCHMARK": "BB",
                  "SPLIT_TO_EVAL": "val", "TRACKERS_TO_EVAL": ["boatbench"], "SEQMAP_FILE": str(root / "seqmap.txt"),
                  "PRINT_CONFIG": False, "DO_PREPROC": True, "OUTPUT_FOLDER": str(root / "out")}
        metric_cfg = {"PRINT_CONFIG": False, "THRESHOLD": 0.5}
        evaluator = trackeval.Evaluator(eval_cfg)
        res, msg = evaluator.evaluate([trackeval.datasets.MotChallenge2DBox(ds_cfg)],
                                      [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR(metric_cfg),
                                       trackeval.metrics.Identity(metric_cfg)])
    assert msg["MotChallenge2DBox"]["boatbench"] == "Success", msg
    out = res["MotChallenge2DBox"]["boatbench"]
    fields = {seq: tracking_fields(v["pedestrian"]["HOTA"], v["pedestrian"]["CLEAR"], v["pedestrian"]["Identity"])
              for seq, v in out.items()}
    return fields.pop("COMBINED_SEQ"), fields


def _close(want: dict, got: dict, where: str):
    assert set(got) == set(want), where
    for k, w in want.items():
        assert got[k] == pytest.approx(w, abs=1e-9, rel=0), f"{where} {k}: trackeval {w}, boatbench {got[k]}"


@pytest.mark.parametrize("seed", SEEDS)
def test_parity_with_trackeval_files(seed, tmp_path):
    rng = np.random.default_rng(1000 + seed)
    ds, preds = random_split(rng, VIDEOS_PER_CASE)
    want_all, want_seq = trackeval_file_based(tmp_path, ds, preds)
    doc = {"dataset": "synth-usv", "split": "val", "task": "tracking", "predictions": preds}
    for engine in ("trackeval", "fast"):
        r = evaluate(orjson.dumps(doc), gt=ds, engine=engine)
        _close(want_all, r["metrics"]["tracking"], f"seed {seed} {engine} combined")
        for name, want in want_seq.items():
            _close(want, r["per_video"][name]["tracking"], f"seed {seed} {engine} {name}")
