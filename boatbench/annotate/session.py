"""The labels of one video while it is annotated: keyframes per track, undo, interpolation, saving.

Model: a track is a set of **keyframes** (frame -> box ``[x, y, w, h]`` in pixels, yaw in degrees
or none, the stern/bow clicks that gave it). The boxes between two keyframes of a track at most
``max_gap`` frames apart are interpolated by :func:`boatbench.dataset.interpolate.interpolate_boxes`
(boxes linearly, yaws along the shorter arc); a keyframe without a yaw between two with one gets
the interpolated yaw too. After a track's last keyframe the tracker's boxes are **proposals**:
shown, not saved, until the user accepts or corrects one (then it is a keyframe).

Every change is an action on :class:`Session` (undoable), and each one rewrites the output file
(COCO-video, docs/formats.md) atomically: keyframes carry ``"keyframe": true`` (and
``"yaw_clicks"``) so that a session resumes from its own file.
"""

from __future__ import annotations

import copy
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from boatbench.camera import Intrinsics
from boatbench.dataset.model import FRAME_META_COLUMNS, BoxTable, Dataset, FrameTable, Video, VideoInfo
from boatbench.errors import InputError
from boatbench.annotate.stern_bow import (DEFAULT_HFOV_DEG, DEFAULT_PITCH_DEG, FrameCamera, world_heading,
                                          yaw_from_clicks)

MAX_UNDO = 500
KEYFRAME_KEY = "keyframe"
CLICKS_KEY = "yaw_clicks"


@dataclass
class Keyframe:
    """A box the user set (pixels), its yaw (degrees, None = not labelled) and the clicks behind it."""

    bbox: list[float]
    yaw: float | None = None
    clicks: list[list[float]] | None = None
    ignore: bool = False


@dataclass
class FrameSource:
    """The frames being labelled: frame numbers, image paths, size, the video's name."""

    name: str
    frame_index: np.ndarray          # int64 (F,), increasing
    paths: list[Path]                # (F,) image files
    width: int
    height: int
    fps: float | None = None
    file_names: list[str] = field(default_factory=list)   # written to images[].file_name


@dataclass
class Cameras:
    """Per-frame camera for the yaw: intrinsics, metadata columns (NaN unknown), the user's pitch."""

    K: Intrinsics
    meta: dict[str, np.ndarray]      # FRAME_META_COLUMNS -> (F,)
    default_pitch: float = DEFAULT_PITCH_DEG
    pitch_given: bool = False        # the user set the default pitch (else it is assumed)

    def at(self, row: int) -> FrameCamera:
        pitch = float(self.meta["gimbal_pitch"][row])
        roll = float(self.meta["gimbal_roll"][row])
        return FrameCamera(self.K, pitch if np.isfinite(pitch) else self.default_pitch,
                           roll if np.isfinite(roll) else 0.0, float(self.meta["gimbal_heading"][row]))

    def pitch_source(self, row: int) -> str:
        """Where the pitch of frame ``row`` comes from: ``metadata``, ``user`` or ``assumed``."""
        if np.isfinite(self.meta["gimbal_pitch"][row]):
            return "metadata"
        return "user" if self.pitch_given else "assumed"


class Session:
    """Keyframes of every track of one video, with undo/redo and an output file kept up to date."""

    def __init__(self, frames: FrameSource, cameras: Cameras, out: Path, *, max_gap: int = 30,
                 dataset: str = "custom", split: str = "test", video_id: int = 1, base: Dataset | None = None):
        if max_gap < 1:
            raise InputError(f"expected at least 1 frame, got {max_gap}", pointer="--max-gap")
        self.frames = frames
        self.cameras = cameras
        self.out = Path(out)
        self.max_gap = int(max_gap)
        self.dataset, self.split, self.video_id = dataset, split, video_id
        self.base = base
        #: ``(format, folder)``: also write this layout (``mot`` or ``boarient``) on every save
        self.also_write: tuple[str, Path] | None = None
        self.tracks: dict[int, dict[int, Keyframe]] = {}
        self.proposals: dict[int, dict[int, list[float]]] = {}
        self._undo: list[dict] = []
        self._redo: list[dict] = []
        self.version = 0
        self._derived: BoxTable | None = None
        self._row = {int(f): i for i, f in enumerate(frames.frame_index.tolist())}

    # --- frames ----------------------------------------------------------------------------
    def row_of(self, frame: int) -> int:
        try:
            return self._row[int(frame)]
        except (KeyError, ValueError, TypeError):
            raise InputError(f"no frame {frame} in this video", pointer="frame") from None

    # --- undo ------------------------------------------------------------------------------
    def _snapshot(self) -> dict:
        return {"tracks": copy.deepcopy(self.tracks), "proposals": copy.deepcopy(self.proposals),
                "pitch": (self.cameras.default_pitch, self.cameras.pitch_given)}

    def _restore(self, snap: dict) -> None:
        self.tracks = copy.deepcopy(snap["tracks"])
        self.cameras.default_pitch, self.cameras.pitch_given = snap["pitch"]
        self.proposals = copy.deepcopy(snap["proposals"])

    def _changing(self) -> None:
        self._undo.append(self._snapshot())
        del self._undo[:-MAX_UNDO]
        self._redo.clear()

    def _changed(self) -> None:
        self.version += 1
        self._derived = None
        self.save()

    def undo(self) -> bool:
        if not self._undo:
            return False
        self._redo.append(self._snapshot())
        self._restore(self._undo.pop())
        self._changed()
        return True

    def redo(self) -> bool:
        if not self._redo:
            return False
        self._undo.append(self._snapshot())
        self._restore(self._redo.pop())
        self._changed()
        return True

    # --- actions ---------------------------------------------------------------------------
    def new_track_id(self) -> int:
        return max(self.tracks, default=0) + 1

    def _check_box(self, bbox) -> list[float]:
        try:
            x, y, w, h = (float(t) for t in bbox)
        except (TypeError, ValueError):
            raise InputError("expected a box [x, y, w, h] of 4 numbers", pointer="bbox") from None
        if not all(np.isfinite([x, y, w, h])) or w < 1 or h < 1:
            raise InputError("expected a finite box at least 1 pixel wide and high", pointer="bbox")
        W, H = self.frames.width, self.frames.height
        x0, y0, x1, y1 = max(0.0, x), max(0.0, y), min(float(W), x + w), min(float(H), y + h)
        if x1 - x0 < 1 or y1 - y0 < 1:
            raise InputError(f"the box lies outside the image ({W}x{H} pixels)", pointer="bbox")
        return [round(x0, 2), round(y0, 2), round(x1 - x0, 2), round(y1 - y0, 2)]

    def set_box(self, frame: int, bbox, track: int | None = None) -> int:
        """Make ``bbox`` the keyframe of ``track`` (a new track when None) at ``frame``; its track id."""
        self.row_of(frame)
        bbox = self._check_box(bbox)
        self._changing()
        tid = self.new_track_id() if track is None else int(track)
        keys = self.tracks.setdefault(tid, {})
        old = keys.get(int(frame))
        keys[int(frame)] = Keyframe(bbox, old.yaw if old else None, old.clicks if old else None,
                                    old.ignore if old else False)
        self._drop_proposals(tid, upto=int(frame))
        self._changed()
        return tid

    def _drop_proposals(self, track: int, upto: int | None = None) -> None:
        props = self.proposals.get(track)
        if props is None:
            return
        for f in [f for f in props if upto is None or f <= upto]:
            del props[f]

    def delete_box(self, frame: int, track: int) -> str:
        """Remove the keyframe (or proposal) of ``track`` at ``frame``; what was removed."""
        keys = self.tracks.get(int(track), {})
        if int(frame) in keys:
            self._changing()
            del keys[int(frame)]
            if not keys:
                del self.tracks[int(track)]
            self._changed()
            return "keyframe"
        if int(frame) in self.proposals.get(int(track), {}):
            self._drop_proposals(int(track))        # the tracker went wrong from here on
            self.version += 1
            return "proposal"
        raise InputError(f"track {track} has no keyframe at frame {frame} (an interpolated box: delete a "
                         "keyframe around it, or split the track)", pointer="track")

    def delete_track(self, track: int) -> None:
        if int(track) not in self.tracks:
            raise InputError(f"no track {track}", pointer="track")
        self._changing()
        del self.tracks[int(track)]
        self.proposals.pop(int(track), None)
        self._changed()

    def _key_for_edit(self, frame: int, track: int) -> Keyframe:
        """The keyframe of ``track`` at ``frame``, made from the shown box (interpolated or proposed) if needed."""
        keys = self.tracks.get(int(track))
        if keys is None:
            raise InputError(f"no track {track}", pointer="track")
        if int(frame) not in keys:
            shown = {b["track"]: b for b in self.boxes_at(frame)}
            if int(track) not in shown:
                raise InputError(f"track {track} has no box at frame {frame}", pointer="track")
            keys[int(frame)] = Keyframe(list(shown[int(track)]["bbox"]))
            self._drop_proposals(int(track), upto=int(frame))
        return keys[int(frame)]

    def set_yaw(self, frame: int, track: int, stern, bow) -> float:
        """Yaw of ``track`` at ``frame`` from the stern and bow clicks (pixels); the yaw in degrees."""
        cam = self.cameras.at(self.row_of(frame))
        for name, p in (("stern", stern), ("bow", bow)):
            if not (isinstance(p, (list, tuple)) and len(p) == 2 and all(np.isfinite(np.asarray(p, float)))):
                raise InputError("expected a point [x, y] in pixels", pointer=name)
        yaw = round(yaw_from_clicks(stern, bow, cam), 3)
        self._changing()
        key = self._key_for_edit(frame, track)
        key.yaw = yaw
        key.clicks = [[round(float(stern[0]), 2), round(float(stern[1]), 2)],
                      [round(float(bow[0]), 2), round(float(bow[1]), 2)]]
        self._changed()
        return yaw

    def clear_yaw(self, frame: int, track: int) -> None:
        self._changing()
        key = self._key_for_edit(frame, track)
        key.yaw, key.clicks = None, None
        self._changed()

    def toggle_ignore(self, frame: int, track: int) -> bool:
        self._changing()
        key = self._key_for_edit(frame, track)
        key.ignore = not key.ignore
        self._changed()
        return key.ignore

    def accept(self, frame: int) -> int:
        """Turn every proposal at ``frame`` into a keyframe; how many."""
        todo = [(t, p[int(frame)]) for t, p in self.proposals.items() if int(frame) in p and t in self.tracks]
        if not todo:
            return 0
        self._changing()
        for t, bbox in todo:
            self.tracks[t][int(frame)] = Keyframe(list(bbox))
            self._drop_proposals(t, upto=int(frame))
        self._changed()
        return len(todo)

    def merge_tracks(self, into: int, other: int) -> int:
        """Move the keyframes of track ``other`` into track ``into``; refused where both have one."""
        into, other = int(into), int(other)
        if into == other:
            raise InputError("cannot merge a track with itself", pointer="track")
        for t in (into, other):
            if t not in self.tracks:
                raise InputError(f"no track {t}", pointer="track")
        both = sorted(set(self.tracks[into]) & set(self.tracks[other]))
        if both:
            raise InputError(f"tracks {into} and {other} both have a keyframe at frame {both[0]}"
                             f"{f' (and {len(both) - 1} more)' if len(both) > 1 else ''}: delete one first",
                             pointer="track")
        self._changing()
        self.tracks[into].update(self.tracks.pop(other))
        self.proposals.pop(other, None)
        self.proposals.pop(into, None)
        self._changed()
        return into

    def split_track(self, track: int, frame: int) -> int:
        """Give the keyframes of ``track`` from ``frame`` on a new track id; the new id."""
        keys = self.tracks.get(int(track))
        if keys is None:
            raise InputError(f"no track {track}", pointer="track")
        later = {f: k for f, k in keys.items() if f >= int(frame)}
        if not later or len(later) == len(keys):
            raise InputError(f"track {track} has no keyframes on both sides of frame {frame}", pointer="frame")
        self._changing()
        new = self.new_track_id()
        self.tracks[new] = later
        for f in later:
            del keys[f]
        self.proposals.pop(int(track), None)
        self._changed()
        return new

    def set_default_pitch(self, pitch: float) -> None:
        """The pitch (degrees, positive down) of frames without camera metadata; yaws from clicks
        on those frames are computed again."""
        if not (np.isfinite(pitch) and -90.0 <= pitch <= 90.0):
            raise InputError(f"expected a pitch in [-90, 90] degrees (positive down), got {pitch}", pointer="pitch")
        self._changing()
        self.cameras.default_pitch, self.cameras.pitch_given = float(pitch), True
        for keys in self.tracks.values():
            for f, k in keys.items():
                row = self.row_of(f)
                if k.clicks and self.cameras.pitch_source(row) != "metadata":
                    try:
                        k.yaw = round(yaw_from_clicks(k.clicks[0], k.clicks[1], self.cameras.at(row)), 3)
                    except InputError:
                        k.yaw = None           # the clicks are above this pitch's horizon
        self._changed()

    def add_proposals(self, track: int, frames: list[int], boxes: list[list[float]]) -> None:
        """Tracker boxes of ``track`` after its last keyframe (not saved, not undoable)."""
        props = self.proposals.setdefault(int(track), {})
        for f, b in zip(frames, boxes):
            props[int(f)] = [round(float(t), 2) for t in b]
        self.version += 1

    # --- derived boxes ---------------------------------------------------------------------
    def keyframe_table(self) -> BoxTable:
        rows = [(f, t, k) for t, keys in self.tracks.items() for f, k in keys.items()]
        if not rows:
            return BoxTable.empty()
        return BoxTable.from_columns(
            frame=[r[0] for r in rows], track_id=[r[1] for r in rows], bbox=[r[2].bbox for r in rows],
            yaw=[np.nan if r[2].yaw is None else r[2].yaw for r in rows],
            ignore=[r[2].ignore for r in rows])

    def labels(self) -> BoxTable:
        """Keyframes and interpolated boxes of every track (rows sorted by frame, track)."""
        if self._derived is None:
            from boatbench.dataset.interpolate import interpolate_boxes

            self._derived = interpolate_boxes(self.keyframe_table(), self.max_gap)
        return self._derived

    def boxes_at(self, frame: int) -> list[dict]:
        """What the frame shows: ``{"track", "bbox", "kind": key|interpolated|proposal, "yaw", "clicks", "ignore"}``."""
        b = self.labels().in_frame(int(frame))
        out = []
        for j in range(len(b)):
            t = int(b.track_id[j])
            key = self.tracks.get(t, {}).get(int(frame))
            yaw = float(b.yaw[j])
            out.append({"track": t, "bbox": [round(float(v), 2) for v in b.bbox[j]],
                        "kind": "key" if key is not None else "interpolated",
                        "yaw": round(yaw, 3) if np.isfinite(yaw) else None,
                        "clicks": key.clicks if key is not None else None, "ignore": bool(b.ignore[j])})
        have = {o["track"] for o in out}
        for t, props in sorted(self.proposals.items()):
            if int(frame) in props and t not in have and t in self.tracks:
                out.append({"track": t, "bbox": props[int(frame)], "kind": "proposal", "yaw": None,
                            "clicks": None, "ignore": False})
        return out

    def labelled_rows(self) -> np.ndarray:
        """Bool (F,): frames with at least one saved box (keyframe or interpolated)."""
        lab = self.labels()
        rows = np.array([self._row[int(f)] for f in np.unique(lab.frame)], dtype=np.int64)
        out = np.zeros(len(self.frames.frame_index), bool)
        out[rows] = True
        return out

    def keyframe_rows(self) -> np.ndarray:
        out = np.zeros(len(self.frames.frame_index), bool)
        for keys in self.tracks.values():
            for f in keys:
                out[self._row[f]] = True
        return out

    def track_ends(self) -> dict[int, tuple[int, int]]:
        """First and last keyframe of each track."""
        return {t: (min(k), max(k)) for t, k in self.tracks.items() if k}

    # --- output ----------------------------------------------------------------------------
    def dataset_view(self) -> Dataset:
        """The labels as a one-video :class:`Dataset` (what is written)."""
        fs = self.frames
        lab = self.labels()
        rows = np.array([self._row[int(f)] for f in lab.frame], dtype=np.int64)
        heading = np.array([world_heading(float(y), self.cameras.at(int(r))) for y, r in zip(lab.yaw, rows)])
        boxes = replace(lab, heading=heading if len(lab) else lab.heading)
        meta = {k: np.asarray(self.cameras.meta[k], dtype=np.float64) for k in FRAME_META_COLUMNS}
        ft = FrameTable(fs.frame_index.copy(), np.full(len(fs.frame_index), -1, np.int64), list(fs.file_names), meta)
        info = VideoInfo(id=self.video_id, name=fs.name, width=fs.width, height=fs.height, fps=fs.fps,
                         camera=self.cameras.K)
        marks = {}
        for t, keys in self.tracks.items():
            for f, k in keys.items():
                marks[f"{f}/{t}"] = {KEYFRAME_KEY: True, **({CLICKS_KEY: k.clicks} if k.clicks else {})}
        extra = {"top": {}, "images": {}, "boxes": {fs.name: marks}}
        info_doc = {"annotation_tool": "boatbench annotate", "max_gap": self.max_gap}
        if self.cameras.pitch_given:
            info_doc["default_pitch"] = self.cameras.default_pitch
        base = self.base
        return Dataset(dataset=self.dataset, split=self.split, videos={fs.name: Video(info, ft, boxes)},
                       categories=list(base.categories) if base is not None else [{"id": 1, "name": "boat"}],
                       info=info_doc, extra=extra)

    def save(self) -> Path:
        """Write the output file atomically (a temporary file in its folder, then renamed)."""
        from boatbench.dataset.coco_video import coco_video_document

        import orjson

        data = orjson.dumps(coco_video_document(self.dataset_view()))
        path = self.out
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        except OSError as exc:
            raise InputError(f"cannot write: {exc.strerror}", file=str(path)) from None
        if self.also_write is not None:
            from boatbench.dataset.convert import write

            fmt, folder = self.also_write
            write(self.dataset_view(), folder, fmt)
        return path

    # --- resuming --------------------------------------------------------------------------
    def load_labels(self, ds: Dataset, video_name: str) -> int:
        """Take the boxes of ``video_name`` in ``ds`` as keyframes (those marked ``keyframe`` when the
        file marks any, else all); their frames must be frames of this video. How many keyframes."""
        from boatbench.dataset.carried import box_extra

        v = ds.videos[video_name]
        b = v.boxes
        missing = sorted(set(b.frame.tolist()) - set(self._row))
        if missing:
            raise InputError(f"frame {missing[0]} of video {video_name} has no image among the frames"
                             f"{f' (and {len(missing) - 1} more frames)' if len(missing) > 1 else ''}",
                             file=ds.source)
        marked = [bool(box_extra(ds, video_name, f, t).get(KEYFRAME_KEY)) for f, t in zip(b.frame, b.track_id)]
        use_all = not any(marked)
        self.tracks = {}
        n = 0
        for j in range(len(b)):
            if not (use_all or marked[j]):
                continue
            f, t = int(b.frame[j]), int(b.track_id[j])
            clicks = box_extra(ds, video_name, f, t).get(CLICKS_KEY)
            ok = (isinstance(clicks, list) and len(clicks) == 2
                  and all(isinstance(p, list) and len(p) == 2 and all(isinstance(c, (int, float)) for c in p)
                          for p in clicks))
            yaw = float(b.yaw[j])
            self.tracks.setdefault(t, {})[f] = Keyframe([float(x) for x in b.bbox[j]],
                                                        yaw if np.isfinite(yaw) else None,
                                                        clicks if ok else None, bool(b.ignore[j]))
            n += 1
        self._derived = None
        self.version += 1
        return n
