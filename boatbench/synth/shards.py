"""Rendering the synthetic benchmark in shards (one job of a cluster's job array each) and merging them.

``write_shard(out, shard, shards, ...)`` renders the videos whose number in the render order
(datasets, then splits, then videos) is ``shard`` modulo ``shards``: whole videos, their images
straight into their place in the usual layout under ``out``, and each video's labels, frame
table, public detections and track table into ``out/.synth-shards/<dataset>-<split>-<NNN>.npz``
(numpy arrays and JSON text only; read back without pickle). ``merge_shards(out, ...)``, once
every shard is done, writes the split files (annotations, detections, track tables) from them and
removes the folder: the result is byte-identical to :func:`boatbench.synth.generate.write_benchmark`
with the same settings (``tests/test_synth.py``). Every shard and the merge take the same preset,
seed, datasets, splits and video-effects setting; the merge checks them.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np

from boatbench.camera import Intrinsics
from boatbench.dataset.model import BoxTable, FrameTable, Video, VideoInfo
from boatbench.synth.generate import SPLITS, _render_jobs, _video_jobs, _write_splits

SHARD_FOLDER = ".synth-shards"
_BOX_FIELDS = ("frame", "track_id", "bbox", "yaw", "heading", "ignore", "ann_id", "category_id")


class ShardError(ValueError):
    """Shards missing, or rendered with other settings than the merge's."""


def _settings(preset, seed, datasets, splits, video_effects) -> dict:
    return {"preset": preset, "seed": int(seed), "datasets": list(datasets), "splits": list(splits),
            "video_effects": video_effects}


def _record_path(out: Path, job) -> Path:
    _, ds, split, index = job[:4]
    return out / SHARD_FOLDER / f"{ds}-{split}-{index:03d}.npz"


def _boxes_arrays(prefix: str, b: BoxTable, arrays: dict) -> list[str]:
    for f in _BOX_FIELDS:
        arrays[f"{prefix}.{f}"] = getattr(b, f)
    for k, v in b.extra.items():
        arrays[f"{prefix}.extra.{k}"] = v
    return list(b.extra)


def _boxes_from(prefix: str, z, extra_keys) -> BoxTable:
    return BoxTable(**{f: z[f"{prefix}.{f}"] for f in _BOX_FIELDS},
                    extra={k: z[f"{prefix}.extra.{k}"] for k in extra_keys})


def _save_record(path: Path, video: Video, det: BoxTable, tracks: dict, settings: dict) -> None:
    arrays = {"frames.frame_index": video.frames.frame_index, "frames.image_id": video.frames.image_id}
    for k, v in video.frames.meta.items():
        arrays[f"frames.meta.{k}"] = v
    header = {"settings": settings, "info": {**dataclasses.asdict(video.info), "camera": None},
              "camera": dataclasses.asdict(video.info.camera) if video.info.camera else None,
              "file_name": list(video.frames.file_name), "meta": list(video.frames.meta),
              "boxes_extra": _boxes_arrays("boxes", video.boxes, arrays),
              "det_extra": _boxes_arrays("det", det, arrays), "tracks": tracks}
    arrays["header"] = np.array(json.dumps(header))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)


def _load_record(path: Path, settings: dict):
    with np.load(path, allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        if header["settings"] != settings:
            raise ShardError(f"{path.name} was rendered with {header['settings']}, not {settings}")
        info = VideoInfo(**{**header["info"], "camera": Intrinsics(**header["camera"]) if header["camera"] else None})
        frames = FrameTable(z["frames.frame_index"], z["frames.image_id"], header["file_name"],
                            {k: z[f"frames.meta.{k}"] for k in header["meta"]})
        video = Video(info, frames, _boxes_from("boxes", z, header["boxes_extra"]))
        det = _boxes_from("det", z, header["det_extra"])
    return video, det, header["tracks"]


def _jobs(out: Path, preset, seed, datasets, splits, video_effects):
    splits = tuple(sp for sp in SPLITS if sp in splits)
    return splits, *_video_jobs(out, preset, seed, datasets, splits, video_effects)


def write_shard(out_dir, shard: int, shards: int, preset: str = "default", seed: int = 0, datasets=None,
                splits=SPLITS, video_effects: bool | None = None, workers: int | None = None,
                progress: bool = False) -> int:
    """Render shard ``shard`` (0-based) of ``shards`` into ``out_dir``; returns its number of videos."""
    from boatbench.synth.generate import DATASETS

    datasets = tuple(datasets or DATASETS)
    if not 0 <= int(shard) < int(shards):
        raise ValueError(f"shard {shard + 1} of {shards}: expected 1..{shards}")
    out = Path(out_dir)
    splits, jobs, _ = _jobs(out, preset, seed, datasets, splits, video_effects)
    mine = jobs[int(shard)::int(shards)]
    settings = _settings(preset, seed, datasets, splits, video_effects)
    for job, (video, det, tracks) in zip(mine, _render_jobs(mine, workers, progress, f"shard {shard + 1}/{shards}")):
        _save_record(_record_path(out, job), video, det, tracks, settings)
    return len(mine)


def merge_shards(out_dir, preset: str = "default", seed: int = 0, datasets=None, splits=SPLITS,
                 video_effects: bool | None = None) -> dict:
    """Write the split files from the shards' records in ``out_dir`` and remove the records;
    returns :func:`write_benchmark`'s summary. Raises :class:`ShardError` when a video's record is
    missing or was rendered with other settings."""
    from boatbench.synth.generate import DATASETS

    datasets = tuple(datasets or DATASETS)
    out = Path(out_dir)
    splits, jobs, where = _jobs(out, preset, seed, datasets, splits, video_effects)
    missing = [j for j in jobs if not _record_path(out, j).is_file()]
    if missing:
        raise ShardError(f"{len(missing)} of {len(jobs)} videos not rendered yet (first: "
                         f"{_record_path(out, missing[0]).name}); run every shard first")
    settings = _settings(preset, seed, datasets, splits, video_effects)
    results = [_load_record(_record_path(out, j), settings) for j in jobs]
    summary = _write_splits(out, preset, seed, datasets, splits, video_effects, results, where)
    shutil.rmtree(out / SHARD_FOLDER, ignore_errors=True)
    return summary
