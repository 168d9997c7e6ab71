"""Conversions between the ground-truth layouts: COCO-video JSON, BOArienT folders, MOT text.

Boxes, track ids, yaw, heading, ignore, category, visibility and distance survive every round
trip; frame metadata survives COCO-video <-> BOArienT (MOT text has no metadata), and so do the
source's other fields (:mod:`boatbench.dataset.carried`). Sequence names on disk are safe names
(:mod:`boatbench.safe_names`). Images are not copied: file names keep pointing at the source's
images (docs/formats.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from boatbench.dataset.model import FRAME_META_COLUMNS, Dataset, FrameTable
from boatbench.dataset.registry import load_path
from boatbench.errors import InputError

FORMATS = ("coco-video", "boarient", "mot")


def save_mot_dataset(ds: Dataset, out_dir) -> Path:
    """A MOTChallenge split folder: ``<seq>/seqinfo.ini`` and ``<seq>/gt/gt.txt`` per video.

    gt.txt holds plain MOTChallenge lines (no ``#`` lines), frames 1 .. seqLength on disk;
    seqinfo.ini records what a reader needs to undo it and to read the columns: ``seqLength``,
    ``firstFrame`` and ``frameOffset`` (where the first frame index is not 1) and ``gtColumns``.
    So TrackEval's ``MotChallenge2DBox`` and py-motmetrics read the files unchanged, and boatbench
    reads them back exactly. No camera metadata and no carried fields (use ``boarient`` for those).
    Folder names are the videos' safe names; ``sequence_names.json`` records changed originals.
    """
    from dataclasses import replace

    from boatbench.dataset.boarient import GT_FILE, SEQINFO, _seqinfo_text
    from boatbench.dataset.motchallenge import gt_columns_of, save_mot_boxes
    from boatbench.safe_names import join_inside, unique_safe_names, write_name_map

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    safe = unique_safe_names(v.name for v in ds)
    for v in ds:
        seq = join_inside(out, safe[v.name])
        seq.mkdir(parents=True, exist_ok=True)
        allf = np.concatenate([v.frames.frame_index, v.boxes.frame])
        first = int(allf.min()) if len(allf) else 1
        length = int(allf.max()) - first + 1 if len(allf) else 0
        ext = Path(v.frames.file_name[0]).suffix if len(v.frames) and v.frames.file_name[0] else ""
        on_disk = replace(v, info=replace(v.info, name=safe[v.name]))
        (seq / SEQINFO).write_text(_seqinfo_text(on_disk, first, length, ext or ".jpg", gt_columns_of(v.boxes)))
        save_mot_boxes(seq / GT_FILE, v.boxes, kind="gt", frame_offset=1 - first, header=False)
    write_name_map(out, safe)
    return out


def ensure_frames(ds: Dataset) -> Dataset:
    """Add FrameTable rows (NaN metadata) for frames that have boxes but no image entry."""
    for v in ds:
        fr = v.frames
        missing = np.setdiff1d(np.unique(v.boxes.frame), fr.frame_index)
        if not len(missing):
            continue
        fi = np.concatenate([fr.frame_index, missing])
        order = np.argsort(fi, kind="stable")
        names = fr.file_name + [guess_file_name(fr, int(f), v.name) for f in missing]
        meta = {k: np.concatenate([fr.column(k), np.full(len(missing), np.nan)])[order] for k in FRAME_META_COLUMNS}
        v.frames = FrameTable(fi[order], np.concatenate([fr.image_id, np.full(len(missing), -1, np.int64)])[order],
                              [names[i] for i in order], meta)
    return ds


def guess_file_name(fr: FrameTable, frame: int, video_name: str) -> str:
    """File name of a frame following its neighbours' pattern (``.../000012.jpg``)."""
    import re

    for name in fr.file_name[:1]:
        m = re.match(r"^(.*?)(\d+)(\.[A-Za-z0-9]+)$", name)
        if m:
            return f"{m.group(1)}{frame:0{len(m.group(2))}d}{m.group(3)}"
    return f"{video_name}/{frame:06d}.jpg"


def convert(src, dst, to: str, dataset_id: str | None = None, split: str | None = None, *,
            categories: str = "all", strict: bool = False, unlisted_videos: str = "keep",
            on_load=None) -> Path:
    """Read ``src`` (any layout) and write it to ``dst`` in format ``to``. Every category and row is
    kept unless ``categories="boats"`` asks to leave the other categories out (a warning counts them).

    ``on_load(dataset)`` is called between reading and writing (the CLI prints the warnings).
    """
    if to not in FORMATS:
        raise InputError(f'unknown format "{to}" (expected one of {", ".join(FORMATS)})', pointer="--to")
    ds = load_path(src, dataset_id, split, categories=categories, strict=strict, carry=True,
                   unlisted_videos=unlisted_videos)
    if on_load is not None:
        on_load(ds)
    return write(ds, dst, to)


def write(ds: Dataset, dst, to: str) -> Path:
    dst = Path(dst)
    if to == "coco-video":
        from boatbench.dataset.coco_video import save_coco_video

        if dst.suffix.lower() != ".json":
            raise InputError("expected a .json output file for --to coco-video", file=str(dst))
        return save_coco_video(ensure_frames(ds), dst)
    if to == "boarient":
        from boatbench.dataset.boarient import save_boarient

        return save_boarient(ds, dst)
    return save_mot_dataset(ds, dst)
