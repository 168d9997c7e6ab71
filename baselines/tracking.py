"""Detections -> tracks with ByteTrack (the maintained Roboflow ``trackers`` package).

Input: per video a :class:`~boatbench.dataset.model.BoxTable` of detections (``track_id`` unused,
``extra["score"]`` the confidence): the dataset's public detections
(:func:`boatbench.dataset.registry.load_public_detections`) or a user's MOTChallenge ``det.txt``
files. Output: per video a BoxTable of tracked boxes (``track_id`` >= 1, score kept), one row per
box that ByteTrack confirmed in that frame. The yaw methods then run on these boxes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from boatbench.dataset.model import BoxTable
from boatbench.errors import InputError


@dataclass(frozen=True)
class TrackerParams:
    """ByteTrack settings (the package's names); frame rate comes from the video."""

    lost_track_buffer: int = 30
    track_activation_threshold: float = 0.5
    minimum_consecutive_frames: int = 1
    minimum_iou_threshold: float = 0.1
    high_conf_det_threshold: float = 0.5


def track_video(dets: BoxTable, frames: np.ndarray, fps: float | None = None,
                params: TrackerParams = TrackerParams()) -> BoxTable:
    """Run ByteTrack over one video's detections; ``frames`` (sorted frame indices) drives the updates."""
    import supervision as sv
    from trackers import ByteTrackTracker

    tracker = ByteTrackTracker(lost_track_buffer=params.lost_track_buffer, frame_rate=float(fps or 30.0),
                               track_activation_threshold=params.track_activation_threshold,
                               minimum_consecutive_frames=params.minimum_consecutive_frames,
                               minimum_iou_threshold=params.minimum_iou_threshold,
                               high_conf_det_threshold=params.high_conf_det_threshold)
    score = dets.extra.get("score", np.ones(len(dets)))
    score = np.where(np.isnan(score), 1.0, score)
    out_f, out_t, out_b, out_s = [], [], [], []
    det_frames, offsets = dets.frame_slices()
    pos = {int(f): (offsets[i], offsets[i + 1]) for i, f in enumerate(det_frames)}
    for f in np.asarray(frames, dtype=np.int64):
        lo, hi = pos.get(int(f), (0, 0))
        b = dets.bbox[lo:hi]
        if hi > lo:
            xyxy = np.concatenate([b[:, :2], b[:, :2] + b[:, 2:]], 1).astype(np.float32)
            d = sv.Detections(xyxy=xyxy, confidence=score[lo:hi].astype(np.float32))
        else:
            d = sv.Detections.empty()
        res = tracker.update(d)
        if len(res) == 0:
            continue
        tid = np.asarray(res.tracker_id)
        ok = tid >= 0
        if not ok.any():
            continue
        xyxy = np.asarray(res.xyxy, dtype=np.float64)[ok]
        conf = res.confidence[ok] if res.confidence is not None else np.ones(int(ok.sum()))
        out_f.append(np.full(int(ok.sum()), f))
        out_t.append(tid[ok] + 1)                    # MOTChallenge ids start at 1
        out_b.append(np.concatenate([xyxy[:, :2], xyxy[:, 2:] - xyxy[:, :2]], 1))
        out_s.append(np.asarray(conf, dtype=np.float64))
    if not out_f:
        return BoxTable.empty()
    return BoxTable.from_columns(frame=np.concatenate(out_f), track_id=np.concatenate(out_t),
                                 bbox=np.concatenate(out_b), extra={"score": np.concatenate(out_s)})


def load_detections(dataset, split: str, data_root=None, det_dir=None) -> dict[str, BoxTable]:
    """Public detections of a split, or ``<det_dir>/<video>.txt`` (or ``<det_dir>/<video>/det/det.txt``)."""
    if det_dir is None:
        from boatbench.dataset.registry import load_public_detections

        return load_public_detections(dataset.dataset, split, data_root=data_root)
    from boatbench.dataset.motchallenge import load_mot_boxes

    det_dir = Path(det_dir)
    out = {}
    for name in dataset.videos:
        for cand in (det_dir / f"{name}.txt", det_dir / name / "det" / "det.txt"):
            if cand.exists():
                out[name] = load_mot_boxes(cand, kind="det")
                break
    if not out:
        raise InputError(f"no detection files for any video of {dataset.dataset}/{split} "
                         f"(expected <video>.txt or <video>/det/det.txt)", file=str(det_dir))
    return out


def track_dataset(dataset, detections: dict[str, BoxTable], params: TrackerParams = TrackerParams(),
                  progress: bool = False) -> dict[str, BoxTable]:
    """ByteTrack on every video that has detections -> tracked boxes per video name."""
    from tqdm import tqdm

    out = {}
    for name, video in tqdm(dataset.videos.items(), desc="tracking", disable=not progress, leave=False):
        dets = detections.get(name)
        if dets is None or len(dets) == 0:
            out[name] = BoxTable.empty()
            continue
        frames = video.frames.frame_index if len(video.frames) else np.unique(dets.frame)
        out[name] = track_video(dets, frames, video.info.fps, params)
    return out
