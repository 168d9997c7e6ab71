"""BOArienT layout: MOTChallenge-style sequence folders with a yaw column and camera metadata.

One split folder holds one folder per video::

    <split>/<video>/seqinfo.ini      [Sequence] name, imDir, frameRate, seqLength, imWidth, imHeight,
                                     imExt (, firstFrame, default 1; frameOffset, default 0;
                                     gtColumns; timeOrigin, the absolute time of camera.csv's 0);
                                     [Camera] fx, fy, cx, cy
    <split>/<video>/img1/000001.jpg  frames firstFrame .. firstFrame + seqLength - 1 (= frame_index)
    <split>/<video>/gt/gt.txt        frame,id,x,y,w,h,conf,class,visibility,yaw[,heading,distance]
                                     (the columns named by gtColumns; frame = frame_index + frameOffset)
    <split>/<video>/camera.csv       frame,timestamp,latitude,longitude,altitude,gimbal_pitch,
                                     gimbal_heading,gimbal_roll,compass_heading,speed
    <split>/<video>/det/det.txt      public detections frame,-1,x,y,w,h,conf,-1,-1,-1

Folder names are safe names (:mod:`boatbench.safe_names`; originals in ``sequence_names.json``);
``carried.json`` holds what a converted COCO-video file had beyond these files
(:mod:`boatbench.dataset.carried`). The column names live in :data:`CAMERA_COLUMNS` and :mod:`boatbench.dataset.motchallenge`;
adapt a variant of the layout there. ``gimbal_heading`` of a USV is the IMU heading of the camera.

``gtColumns`` declares the gt layout (the yaw column exists only where it is declared); without
it gt.txt is read as MOTChallenge's (9 columns MOT16/17/20, 10 columns MOT15 world coordinates),
and a 10-column gt beside a ``camera.csv`` (a BOArienT folder written before the key existed) is
refused with the line to add. ``frameOffset`` is added to frame_index in gt.txt and det.txt, so
that the files count frames 1 .. seqLength as MOTChallenge's tools expect.
"""

from __future__ import annotations

import configparser
import csv
import io
import math
from pathlib import Path

import numpy as np

from boatbench.camera import Intrinsics
from boatbench.dataset.model import FRAME_META_COLUMNS, BoxTable, Dataset, FrameTable, Video, VideoInfo
from boatbench.dataset.motchallenge import (GT_MOT15, first_line_columns, fmt_num, gt_columns_of, load_mot_boxes,
                                            parse_gt_columns, save_mot_boxes)
from boatbench.errors import InputError

#: camera.csv header name -> FRAME_META_COLUMNS name (``frame`` is the key column).
CAMERA_COLUMNS: dict[str, str] = {
    "timestamp": "timestamp",
    "latitude": "latitude",
    "longitude": "longitude",
    "altitude": "altitude",
    "gimbal_pitch": "gimbal_pitch",
    "gimbal_heading": "gimbal_heading",
    "gimbal_roll": "gimbal_roll",
    "compass_heading": "compass_heading",
    "speed": "speed",
}
SEQINFO = "seqinfo.ini"
GT_FILE = Path("gt") / "gt.txt"
DET_FILE = Path("det") / "det.txt"
CAMERA_FILE = "camera.csv"
#: seqinfo.ini key: the absolute time (e.g. UTC epoch seconds) of camera.csv's timestamp 0.
TIME_ORIGIN = "timeOrigin"
#: Timestamps from this many seconds on are absolute (epoch seconds, after 1970-01-12), not video time.
ABSOLUTE_TIME_FROM = 1e6


def is_sequence_dir(path: Path) -> bool:
    return (path / SEQINFO).is_file()


def sequence_dirs(split_dir: Path) -> list[Path]:
    return sorted(p for p in split_dir.iterdir() if p.is_dir() and is_sequence_dir(p))


def _seqinfo(seq: Path) -> tuple[VideoInfo, int, int, str, str, dict]:
    """(VideoInfo without id, first frame, length, imDir, imExt, layout) from seqinfo.ini; layout
    holds the declared ``gtColumns`` (tuple) and ``frameOffset`` (int) where present."""
    label = f"{seq.name}/{SEQINFO}"
    cp = configparser.ConfigParser()
    try:
        cp.read_string((seq / SEQINFO).read_text(encoding="utf-8-sig"))
    except (configparser.Error, UnicodeDecodeError) as exc:
        raise InputError(f"cannot parse: {str(exc).splitlines()[0]}", file=label) from None
    if not cp.has_section("Sequence"):
        raise InputError("missing section [Sequence]", file=label)
    s = cp["Sequence"]

    def get(section, key, conv, default=None, required=True):
        sec = cp[section]
        if key not in sec:
            if required:
                raise InputError(f'missing key "{key}"', pointer=f"[{section}]", file=label)
            return default
        raw = sec[key].strip()
        try:
            v = conv(raw)
        except ValueError:
            raise InputError(f'expected {"an integer" if conv is int else "a number"}, got "{raw[:40]}"',
                             pointer=f"[{section}] {key}", file=label) from None
        if conv is float and not math.isfinite(v):
            raise InputError(f"expected a finite number, got {raw}", pointer=f"[{section}] {key}", file=label)
        if v < 0 or (key in ("frameRate", "fx", "fy") and v <= 0):
            raise InputError(f"expected a {'positive' if key in ('frameRate', 'fx', 'fy') else 'non-negative'} "
                             f"number, got {raw}", pointer=f"[{section}] {key}", file=label)
        return v

    length = get("Sequence", "seqLength", int)
    first = get("Sequence", "firstFrame", int, 1, required=False)
    fps = get("Sequence", "frameRate", float, None, required=False)
    width = get("Sequence", "imWidth", int, 0, required=False)
    height = get("Sequence", "imHeight", int, 0, required=False)
    im_dir = s.get("imDir", "img1").strip()
    im_ext = s.get("imExt", ".jpg").strip()
    name = s.get("name", seq.name).strip() or seq.name
    if name != seq.name:
        raise InputError(f'name "{name}" differs from its folder "{seq.name}"', pointer="[Sequence] name", file=label)
    layout = {}
    if "gtColumns" in s:
        layout["gtColumns"] = parse_gt_columns(s["gtColumns"].strip(), "[Sequence] gtColumns", label)
    if "frameOffset" in s:
        raw = s["frameOffset"].strip()
        try:
            layout["frameOffset"] = int(raw)
        except ValueError:
            raise InputError(f'expected an integer, got "{raw[:40]}"', pointer="[Sequence] frameOffset",
                             file=label) from None
    cam = None
    if cp.has_section("Camera"):
        cam = Intrinsics(*(get("Camera", k, float) for k in ("fx", "fy", "cx", "cy")))
    extra = {k: v for k, v in s.items() if k not in {"name", "imdir", "framerate", "seqlength", "imwidth",
                                                      "imheight", "imext", "firstframe", "gtcolumns",
                                                      "frameoffset"}}
    info = VideoInfo(id=0, name=name, width=width, height=height, fps=fps, camera=cam, extra=extra)
    return info, first, length, im_dir, im_ext, layout


def _camera_meta(path: Path, frames: np.ndarray, label: str) -> dict[str, np.ndarray]:
    meta = {k: np.full(len(frames), np.nan) for k in FRAME_META_COLUMNS}
    if not path.is_file():
        return meta
    text = path.read_text(encoding="utf-8-sig")
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        return meta
    if "frame" not in header:
        raise InputError(f'expected a header with a "frame" column, got "{",".join(header)[:60]}"',
                         pointer="line 1", file=label)
    fcol = header.index("frame")
    cols = [(j, CAMERA_COLUMNS[h]) for j, h in enumerate(header) if h in CAMERA_COLUMNS]
    seen = set()
    for ln, row in enumerate(reader, 2):
        if not row or not "".join(row).strip():
            continue
        if len(row) != len(header):
            raise InputError(f"expected {len(header)} columns like the header, got {len(row)}",
                             pointer=f"line {ln}", file=label)
        try:
            f = int(row[fcol])
        except ValueError:
            raise InputError(f'expected an integer, got "{row[fcol].strip()[:40]}"',
                             pointer=f"line {ln}: column {fcol + 1} (frame)", file=label) from None
        r = np.searchsorted(frames, f)
        if r >= len(frames) or frames[r] != f:
            raise InputError(f"frame {f} is outside the sequence ({frames[0]}..{frames[-1]})" if len(frames)
                             else f"frame {f} in an empty sequence", pointer=f"line {ln}: column {fcol + 1} (frame)",
                             file=label)
        if f in seen:
            raise InputError(f"frame {f} appears twice", pointer=f"line {ln}", file=label)
        seen.add(f)
        for j, name in cols:
            cell = row[j].strip()
            if cell == "" or cell.lower() in ("nan", "null", "none"):
                continue
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f'expected a number, got "{cell[:40]}"', pointer=f"line {ln}: column {j + 1} ({header[j]})",
                                 file=label) from None
            if not math.isfinite(v):
                raise InputError(f"expected a finite number, got {cell}", pointer=f"line {ln}: column {j + 1} ({header[j]})",
                                 file=label)
            meta[name][r] = v
    sp = meta["speed"]
    sp[sp == -1] = np.nan
    return meta


def _gt_columns(seq: Path, layout: dict) -> tuple[str, ...] | None:
    """The declared gt columns; refuses an undeclared 10-column gt in a BOArienT folder (with camera.csv)."""
    if "gtColumns" in layout:
        return layout["gtColumns"]
    gt = seq / GT_FILE
    if (seq / CAMERA_FILE).is_file() and gt.is_file():
        with open(gt, encoding="utf-8-sig", errors="replace") as f:
            first = next((ln for ln in f if ln.strip() and not ln.lstrip().startswith("#")), "")
        if first_line_columns(first) == len(GT_MOT15):
            raise InputError("gt/gt.txt has 10 columns and seqinfo.ini declares none: add gtColumns="
                             "frame,id,x,y,w,h,conf,class,visibility,yaw (a BOArienT folder of an older "
                             "boatbench) or gtColumns=" + ",".join(GT_MOT15) + " (MOT15 world coordinates)",
                             pointer="[Sequence] gtColumns", file=f"{seq.name}/{SEQINFO}")
    return None


def load_sequence(seq: Path, video_id: int = 1, split_dir: Path | None = None) -> Video:
    """One sequence folder -> Video (file names relative to ``split_dir``, default its parent)."""
    seq = Path(seq)
    split_dir = split_dir or seq.parent
    info, first, length, im_dir, im_ext, layout = _seqinfo(seq)
    info.id = video_id
    frames = np.arange(first, first + length, dtype=np.int64)
    rel = seq.relative_to(split_dir).as_posix() if seq.is_relative_to(split_dir) else seq.name
    names = [f"{rel}/{im_dir}/{f:06d}{im_ext}" for f in frames]
    meta = _camera_meta(seq / CAMERA_FILE, frames, f"{seq.name}/{CAMERA_FILE}")
    origin = info.extra.pop(TIME_ORIGIN.lower(), None)
    if origin is not None:
        try:
            t0 = float(origin)
        except ValueError:
            raise InputError(f'expected a number, got "{str(origin)[:40]}"', pointer=f"[Sequence] {TIME_ORIGIN}",
                             file=f"{seq.name}/{SEQINFO}") from None
        meta["timestamp"] = meta["timestamp"] + t0
    gt = seq / GT_FILE
    offset = layout.get("frameOffset", 0)
    if gt.is_file():
        label = f"{seq.name}/{GT_FILE.as_posix()}"
        boxes = load_mot_boxes(gt, kind="gt", columns=_gt_columns(seq, layout), frame_offset=offset, label=label)
        if len(boxes):
            bad = (boxes.frame < first) | (boxes.frame >= first + length)
            if bad.any():
                f = int(boxes.frame[bad][0]) + offset
                raise InputError(f"frame {f} is outside the sequence ({first + offset}..{first + length - 1 + offset}, "
                                 f"seqinfo.ini)", file=label)
    else:
        boxes = BoxTable.empty()
    return Video(info, FrameTable(frames, np.full(length, -1, np.int64), names, meta), boxes)


def mot_split(split_dir) -> str | None:
    """Whose split folder of sequence folders this is: ``"motchallenge"`` (as MOTChallenge releases
    it: no sequence declares ``gtColumns``), ``"boatbench"`` (MOTChallenge text written by
    ``data convert --to mot``: ``gtColumns`` declared, no yaw or heading column), or None: a
    BOArienT split (a camera.csv, or a declared yaw or heading column)."""
    split_dir = Path(split_dir)
    seqs = [split_dir] if is_sequence_dir(split_dir) else sequence_dirs(split_dir)
    declared_any = False
    for seq in seqs:
        if (seq / CAMERA_FILE).is_file():
            return None
        declared = _seqinfo(seq)[5].get("gtColumns")
        if declared and ("yaw" in declared or "heading" in declared):
            return None
        declared_any |= bool(declared)
    return None if not seqs else "boatbench" if declared_any else "motchallenge"


def load_boarient(split_dir, dataset_id: str = "boarient", split: str | None = None) -> Dataset:
    """Load every sequence folder of a split folder."""
    split_dir = Path(split_dir)
    if not split_dir.is_dir():
        raise InputError("no such folder", file=str(split_dir))
    if is_sequence_dir(split_dir):
        seqs, base = [split_dir], split_dir.parent
    else:
        seqs, base = sequence_dirs(split_dir), split_dir
    if not seqs:
        raise InputError(f"expected sequence folders with {SEQINFO}, found none", file=str(split_dir))
    from boatbench.safe_names import read_name_map

    originals = read_name_map(base)
    videos = {}
    for i, seq in enumerate(seqs, 1):
        v = load_sequence(seq, i, base)
        v.info.name = originals.get(v.info.name, v.info.name)
        if v.name in videos:
            raise InputError(f'two sequences are named "{v.name}" (sequence_names.json)', file=str(split_dir))
        videos[v.name] = v
    ds = Dataset(dataset=dataset_id, split=split or split_dir.name, videos=videos, source=str(split_dir),
                 image_root=str(base))
    if not is_sequence_dir(split_dir):
        from boatbench.dataset.carried import apply_sidecar

        apply_sidecar(ds, split_dir)
    return ds


def load_boarient_detections(split_dir) -> dict[str, BoxTable]:
    """Public detections ``<video>/det/det.txt`` of every sequence that has them."""
    split_dir = Path(split_dir)
    out = {}
    for seq in sequence_dirs(split_dir):
        det = seq / DET_FILE
        if det.is_file():
            offset = _seqinfo(seq)[5].get("frameOffset", 0)
            out[seq.name] = load_mot_boxes(det, kind="det", frame_offset=offset,
                                           label=f"{seq.name}/{DET_FILE.as_posix()}")
    return out


def _seqinfo_text(video: Video, first: int, length: int, im_ext: str, gt_columns: tuple[str, ...],
                  time_origin: float = 0.0) -> str:
    vi = video.info
    lines = ["[Sequence]", f"name={vi.name}", "imDir=img1"]
    if time_origin:
        lines.append(f"{TIME_ORIGIN}={fmt_num(time_origin)}")
    if vi.fps:
        lines.append(f"frameRate={fmt_num(vi.fps)}")         # omitted when unknown
    lines += [f"seqLength={length}", f"imWidth={int(vi.width)}", f"imHeight={int(vi.height)}", f"imExt={im_ext}"]
    if first != 1:
        lines += [f"firstFrame={first}", f"frameOffset={1 - first}"]
    lines.append("gtColumns=" + ",".join(gt_columns))
    for k, v in vi.extra.items():
        if isinstance(v, (str, int, float)) and k.isidentifier() and k.lower() != TIME_ORIGIN.lower():
            lines.append(f"{k}={v}")
    if vi.camera is not None:
        lines += ["", "[Camera]"] + [f"{k}={fmt_num(v)}" for k, v in vi.camera.to_dict().items()]
    return "\n".join(lines) + "\n"


def save_sequence(video: Video, seq_dir, detections: BoxTable | None = None) -> Path:
    """Write one video as a sequence folder (seqinfo.ini, gt/gt.txt, camera.csv, det/det.txt).

    Images are not written (the caller puts them in ``img1/``). The sequence spans
    ``min(frame_index) .. max(frame_index)`` of frames and boxes; gt.txt and det.txt count its
    frames 1 .. seqLength (``frameOffset = 1 - firstFrame`` recorded in seqinfo.ini), and
    ``gtColumns`` names the gt columns written.
    """
    seq = Path(seq_dir)
    seq.mkdir(parents=True, exist_ok=True)
    fr = video.frames
    allf = np.concatenate([fr.frame_index, video.boxes.frame])
    first = int(allf.min()) if len(allf) else 1
    length = int(allf.max()) - first + 1 if len(allf) else 0
    ext = Path(fr.file_name[0]).suffix if len(fr) and fr.file_name[0] else ".jpg"
    times = fr.column("timestamp")
    finite = times[np.isfinite(times)]
    # camera.csv holds seconds from the start; absolute times (epoch seconds) are shifted by the
    # first one, recorded as timeOrigin (exact: times within a factor 2 of it subtract exactly)
    origin = float(finite[0]) if len(finite) and finite[0] >= ABSOLUTE_TIME_FROM else 0.0
    (seq / SEQINFO).write_text(_seqinfo_text(video, first, length, ext or ".jpg", gt_columns_of(video.boxes), origin))
    save_mot_boxes(seq / GT_FILE, video.boxes, kind="gt", frame_offset=1 - first, header=False)
    header = ["frame"] + list(CAMERA_COLUMNS)
    rows = [",".join(header)]
    metas = [fr.column(CAMERA_COLUMNS[h]) - (origin if CAMERA_COLUMNS[h] == "timestamp" else 0.0)
             for h in CAMERA_COLUMNS]
    for j in range(len(fr)):
        rows.append(",".join([str(int(fr.frame_index[j]))] + ["" if m[j] != m[j] else fmt_num(m[j]) for m in metas]))
    (seq / CAMERA_FILE).write_text("\n".join(rows) + "\n")
    if detections is not None:
        save_mot_boxes(seq / DET_FILE, detections, kind="det", frame_offset=1 - first, header=False)
    return seq


def save_boarient(ds: Dataset, split_dir, detections: dict[str, BoxTable] | None = None) -> Path:
    """Write a dataset split as BOArienT sequence folders under ``split_dir``.

    Folder names are the videos' safe names (:mod:`boatbench.safe_names`); where one differs from
    the video's name, ``sequence_names.json`` in ``split_dir`` records the original.
    """
    from dataclasses import replace

    from boatbench.safe_names import join_inside, unique_safe_names, write_name_map

    split_dir = Path(split_dir)
    split_dir.mkdir(parents=True, exist_ok=True)
    safe = unique_safe_names(v.name for v in ds)
    for video in ds:
        on_disk = replace(video, info=replace(video.info, name=safe[video.name]))
        save_sequence(on_disk, join_inside(split_dir, safe[video.name]), (detections or {}).get(video.name))
    write_name_map(split_dir, safe)
    if ds.extra:                       # what the text files cannot hold (dataset/carried.py)
        from boatbench.dataset.carried import save_sidecar

        save_sidecar(ds, split_dir, safe)
    return split_dir
