"""What ``annotate serve`` opens: the frames (a folder or a decoded video), the camera of each
frame, and the labels to start from (``--gt``, or the output file itself when it exists: resume).

Camera, first source wins per frame: the ``--gt`` file's frame metadata (``images[].meta``,
``videos[].camera``), a BOArienT ``camera.csv`` (``--camera``), the pitch the user sets
(``--pitch`` or in the page), else 90 degrees (straight down, shown as "assumed"). Intrinsics:
``--fx``/``--hfov``, else the ``--gt`` video's, else a 60-degree horizontal field of view.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from boatbench.dataset.model import FRAME_META_COLUMNS, Dataset
from boatbench.errors import InputError
from boatbench.annotate.session import Cameras, FrameSource, Session
from boatbench.annotate.stern_bow import DEFAULT_HFOV_DEG, DEFAULT_PITCH_DEG


def frames_from_folder(folder) -> FrameSource:
    """The images of ``folder`` (frame numbers from integer file names, else their rank)."""
    from boatbench.baselines.predict import list_frames

    fr = list_frames(folder, first_frame=0)
    root = Path(fr.root)
    name = root.parent.name if root.name == "img1" else root.name
    prefix = f"{name}/img1" if root.name == "img1" else name
    return FrameSource(name=name, frame_index=fr.frame_index, paths=[root / f for f in fr.file_name],
                       width=fr.width, height=fr.height, fps=fr.fps,
                       file_names=[f"{prefix}/{f}" for f in fr.file_name])


def frames_from_video(path, out_dir) -> FrameSource:
    """A video decoded with PyAV into PNG frames ``out_dir/<frame:06d>.png`` (frame numbers from 0)."""
    from boatbench.baselines.predict import decode_video

    fr = decode_video(path, out_dir, first_frame=0, progress=True)
    name = Path(path).stem
    return FrameSource(name=name, frame_index=fr.frame_index, paths=[Path(fr.root) / f for f in fr.file_name],
                       width=fr.width, height=fr.height, fps=fr.fps,
                       file_names=[f"{name}/{f}" for f in fr.file_name])


def pick_video(ds: Dataset, wanted: str | None, frames_name: str, label: str) -> str:
    """The video of ``ds`` to label: ``wanted``, else the one named like the frames, else the only one."""
    names = list(ds.videos)
    if wanted is not None:
        if wanted not in ds.videos:
            raise InputError(f'no video "{wanted}" (the file has {", ".join(names[:5])}'
                             f'{", ..." if len(names) > 5 else ""})', file=label, pointer="--video-name")
        return wanted
    if frames_name in ds.videos:
        return frames_name
    if len(names) == 1:
        return names[0]
    raise InputError(f"the file has {len(names)} videos and none is named {frames_name!r}: "
                     "name one with --video-name", file=label)


def open_session(frames: FrameSource, out, *, gt=None, video_name=None, camera_csv=None, intrinsics=None,
                 pitch: float | None = None, max_gap: int = 30) -> tuple[Session, str]:
    """A session over ``frames`` writing ``out``, and a line saying where its labels came from."""
    from boatbench.dataset.registry import load_path

    out = Path(out)
    if out.exists() and not out.is_file():
        raise InputError("expected a file name, got a folder", file=str(out), pointer="--out")
    if out.suffix.lower() != ".json":
        raise InputError("expected a .json output file (COCO-video)", file=str(out), pointer="--out")
    start, origin = None, "no labels yet"
    if gt is not None:
        start, origin = Path(gt), f"labels from {gt}"
    elif out.is_file() and out.stat().st_size > 0:
        start, origin = out, f"resuming {out}"
    ds = vname = None
    if start is not None:
        ds = load_path(start, carry=True)
        vname = pick_video(ds, video_name, frames.name, str(start))
    n = len(frames.frame_index)
    meta = {k: np.full(n, np.nan) for k in FRAME_META_COLUMNS}
    K = intrinsics
    if ds is not None:
        v = ds.videos[vname]
        rows = v.frames.row_of(frames.frame_index)
        have = rows >= 0
        for k in FRAME_META_COLUMNS:
            col = v.frames.column(k)
            if len(col):
                meta[k][have] = col[rows[have]]
        if K is None:
            K = v.info.camera
        if (v.info.width, v.info.height) != (frames.width, frames.height):
            raise InputError(f"video {vname} is {v.info.width}x{v.info.height} pixels, the frames are "
                             f"{frames.width}x{frames.height}", file=str(start))
    if camera_csv is not None:
        from boatbench.dataset.user_video import read_camera_csv

        csv_meta = read_camera_csv(camera_csv, frames.frame_index)
        for k in FRAME_META_COLUMNS:
            col = csv_meta.get(k)
            if col is not None:
                fill = ~np.isfinite(meta[k]) & np.isfinite(col)
                meta[k][fill] = col[fill]
    if K is None:
        from boatbench.camera import Intrinsics

        K = Intrinsics.from_fov(frames.width, frames.height, DEFAULT_HFOV_DEG)
    default_pitch = DEFAULT_PITCH_DEG if pitch is None else float(pitch)
    if ds is not None and pitch is None and isinstance(ds.info.get("default_pitch"), (int, float)):
        default_pitch, pitch = float(ds.info["default_pitch"]), float(ds.info["default_pitch"])
    cams = Cameras(K, meta, default_pitch, pitch is not None)
    if pitch is not None and not (np.isfinite(pitch) and -90 <= pitch <= 90):
        raise InputError(f"expected a pitch in [-90, 90] degrees (positive down), got {pitch}", pointer="--pitch")
    session = Session(frames, cams, out, max_gap=max_gap,
                      dataset=ds.dataset if ds is not None else "custom",
                      split=ds.split if ds is not None else "test",
                      video_id=int(ds.videos[vname].info.id) if ds is not None else 1, base=ds)
    if ds is not None:
        n_keys = session.load_labels(ds, vname)
        origin += f" ({n_keys} keyframes of video {vname})"
    return session, origin
