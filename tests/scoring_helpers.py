"""Small ground-truth datasets and submissions built in memory, for the scoring tests.

Every value is chosen by the test that uses it; nothing here is random unless a seed is given.
"""

from __future__ import annotations

import numpy as np
import orjson

from boatbench.dataset.model import BoxTable, Dataset, FrameTable, Video, VideoInfo


def make_video(name: str, boxes: list[dict], num_frames: int, vid: int = 1, first_ann: int = 1,
               width: int = 1920, height: int = 1080, fps: float | None = 30.0) -> Video:
    """A video from box dicts ``{frame, track, bbox, yaw (None = unlabelled), ignore?, distance?}``."""
    n = len(boxes)
    frames = FrameTable(np.arange(1, num_frames + 1, dtype=np.int64), np.arange(1, num_frames + 1) + 1000 * vid,
                        [f"{name}/{i:06d}.jpg" for i in range(1, num_frames + 1)], {})
    extra = {}
    if any("distance" in b for b in boxes):
        extra["distance"] = [b.get("distance", np.nan) for b in boxes]
    for k in ("elevation", "theta"):
        if any(k in b for b in boxes):
            extra[k] = [b.get(k, np.nan) for b in boxes]
    bt = BoxTable.from_columns(
        frame=[b["frame"] for b in boxes], track_id=[b["track"] for b in boxes],
        bbox=np.array([b["bbox"] for b in boxes], dtype=float).reshape(n, 4),
        yaw=[np.nan if b.get("yaw") is None else b["yaw"] for b in boxes],
        ignore=[bool(b.get("ignore", False)) for b in boxes],
        ann_id=[b.get("ann", first_ann + i) for i, b in enumerate(boxes)], extra=extra)
    return Video(VideoInfo(vid, name, width, height, fps), frames, bt)


def make_dataset(videos: list[Video], dataset: str = "synth-uav", split: str = "val") -> Dataset:
    return Dataset(dataset=dataset, split=split, videos={v.name: v for v in videos})


def grid_dataset(num_videos: int = 3, num_tracks: int = 4, num_frames: int = 10, seed: int = 0,
                 dataset: str = "synth-uav", split: str = "val", ignore_every: int = 0) -> Dataset:
    """Tracks moving across frames with random yaws (drifting slowly); every box labelled."""
    rng = np.random.default_rng(seed)
    videos = []
    ann = 1
    for v in range(num_videos):
        boxes = []
        for t in range(num_tracks):
            yaw0 = rng.uniform(0, 360)
            x0, y0 = 50 + 300 * t, 100 + 40 * v
            w, h = rng.uniform(20, 150), rng.uniform(20, 120)
            for f in range(1, num_frames + 1):
                boxes.append({"frame": f, "track": t + 1, "bbox": [x0 + 3 * f, y0 + 2 * f, w, h],
                              "yaw": float((yaw0 + 2 * f) % 360), "ann": ann,
                              "ignore": bool(ignore_every and (ann % ignore_every == 0)),
                              "distance": float(20 + 40 * t)})
                ann += 1
        videos.append(make_video(f"video{v:02d}", boxes, num_frames, vid=v + 1))
    return make_dataset(videos, dataset, split)


def yaw_submission(ds: Dataset, yaw_fn=None, *, keyed: str = "annotation_id", probs_fn=None, yaw_bins: int = 72,
                   skip=None, task: str = "yaw") -> dict:
    """A task-yaw submission document: one prediction per labelled box (``yaw_fn(gt_yaw, i)``)."""
    preds = []
    i = 0
    for video in ds:
        b = video.boxes
        for j in np.flatnonzero(b.labelled):
            if skip is not None and skip(i):
                i += 1
                continue
            y = float(b.yaw[j]) if yaw_fn is None else float(yaw_fn(float(b.yaw[j]), i))
            if keyed == "annotation_id":
                p = {"annotation_id": int(b.ann_id[j]), "yaw": y}
            else:
                p = {"video": video.name, "frame": int(b.frame[j]), "track_id": int(b.track_id[j]), "yaw": y}
            if probs_fn is not None:
                p["yaw_probs"] = [float(x) for x in probs_fn(float(b.yaw[j]), i)]
            preds.append(p)
            i += 1
    doc = {"dataset": ds.dataset, "split": ds.split, "task": task, "method": {"name": "test"}, "predictions": preds}
    if probs_fn is not None:
        doc["yaw_bins"] = yaw_bins
    return doc


def tracking_submission(ds: Dataset, *, yaw_fn=None, drop=None, id_offset: int = 0, jitter: float = 0.0,
                        seed: int = 0, include_ignored: bool = True) -> dict:
    """A task-tracking submission: the ground-truth boxes as predictions (optionally perturbed)."""
    rng = np.random.default_rng(seed)
    preds = []
    for video in ds:
        b = video.boxes
        for j in range(len(b)):
            if drop is not None and drop(video.name, int(b.frame[j]), int(b.track_id[j])):
                continue
            if b.ignore[j] and not include_ignored:
                continue
            box = b.bbox[j] + (rng.normal(0, jitter, 4) * [1, 1, 0, 0] if jitter else 0)
            p = {"video": video.name, "frame": int(b.frame[j]), "track_id": int(b.track_id[j]) + id_offset,
                 "bbox": [float(x) for x in box], "score": 0.9}
            if not np.isnan(b.yaw[j]):
                p["yaw"] = float(b.yaw[j]) if yaw_fn is None else float(yaw_fn(float(b.yaw[j])))
            preds.append(p)
    return {"dataset": ds.dataset, "split": ds.split, "task": "tracking", "method": {"name": "gt-copy"},
            "predictions": preds}


def dumps(doc) -> bytes:
    return orjson.dumps(doc)
