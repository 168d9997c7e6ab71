"""The in-memory dataset model every loader produces and every scorer and baseline reads.

Column-oriented: a :class:`Video` holds a :class:`FrameTable` (one row per image/frame) and a
:class:`BoxTable` (one row per box), both plain numpy arrays, so slicing by frame or track is a
boolean mask, not a loop over Python objects.

Units and conventions: boxes are ``[x, y, w, h]`` in pixels (top-left corner); yaw and heading in
degrees (``NaN`` = not labelled); frame metadata angles in degrees, distances in metres, GPS in
degrees; ``NaN`` = unknown (SeaDronesSee's ``speed = -1`` becomes NaN).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from boatbench.camera import Intrinsics
from boatbench.records import stable_order

#: Per-frame metadata columns (float64, NaN = unknown). Loaders map their key families onto these.
FRAME_META_COLUMNS = (
    "altitude",        # m, camera height above the water plane
    "gimbal_pitch",    # deg, positive down (0 = horizon, 90 = straight down)
    "gimbal_heading",  # deg, compass direction the camera looks in (the camera_heading)
    "gimbal_roll",     # deg, camera roll about the optical axis (0 after levelling)
    "compass_heading", # deg, the platform's (drone's / boat's) own heading
    "latitude",        # deg
    "longitude",       # deg
    "speed",           # m/s of the platform
    "timestamp",       # s since the start of the video (or epoch seconds)
)

#: Optional per-box float columns beyond the required ones (NaN = unknown).
BOX_EXTRA_COLUMNS = ("visibility", "distance", "score")


@dataclass
class VideoInfo:
    """Static properties of one video."""

    id: int
    name: str
    width: int
    height: int
    fps: float | None = None
    camera: Intrinsics | None = None
    extra: dict = field(default_factory=dict)


@dataclass
class FrameTable:
    """One row per frame (image) of a video, sorted by ``frame_index``."""

    frame_index: np.ndarray                 # int64 (F,)
    image_id: np.ndarray                    # int64 (F,), -1 where the layout has none
    file_name: list[str]                    # (F,)
    meta: dict[str, np.ndarray]             # FRAME_META_COLUMNS -> float64 (F,)

    def __len__(self) -> int:
        return int(self.frame_index.shape[0])

    @classmethod
    def empty(cls) -> "FrameTable":
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), [],
                   {k: np.zeros(0) for k in FRAME_META_COLUMNS})

    def column(self, name: str) -> np.ndarray:
        """A metadata column (all-NaN if the layout had none)."""
        col = self.meta.get(name)
        return col if col is not None else np.full(len(self), np.nan)

    def row_of(self, frame_index: np.ndarray) -> np.ndarray:
        """Row numbers for the given frame indices (-1 where the frame is unknown)."""
        fi = np.asarray(frame_index, dtype=np.int64)
        n = len(self)
        if (n and int(self.frame_index[-1]) - int(self.frame_index[0]) == n - 1
                and (n == 1 or bool((self.frame_index[1:] > self.frame_index[:-1]).all()))):
            # increasing frame indices spanning n - 1 are first, first + 1, ...: the row is an offset
            # (a difference beyond int64 wraps to a value outside 0..n-1, so it stays -1)
            pos = fi - self.frame_index[0]
            return np.where((pos >= 0) & (pos < n), pos, -1)
        pos = np.searchsorted(self.frame_index, fi)
        pos = np.clip(pos, 0, max(len(self) - 1, 0))
        ok = (len(self) > 0) & (self.frame_index[pos] == fi) if len(self) else np.zeros(fi.shape, bool)
        return np.where(ok, pos, -1)


@dataclass
class BoxTable:
    """One row per box of a video. Rows are sorted by (frame, track_id)."""

    frame: np.ndarray          # int64 (N,), the frame_index
    track_id: np.ndarray       # int64 (N,)
    bbox: np.ndarray           # float64 (N, 4), x, y, w, h in pixels
    yaw: np.ndarray            # float64 (N,), degrees, NaN = not labelled
    heading: np.ndarray        # float64 (N,), degrees, NaN = unknown
    ignore: np.ndarray         # bool (N,)
    ann_id: np.ndarray         # int64 (N,), -1 where the layout has no annotation ids
    category_id: np.ndarray    # int64 (N,)
    extra: dict[str, np.ndarray] = field(default_factory=dict)   # BOX_EXTRA_COLUMNS -> (N,)

    def __len__(self) -> int:
        return int(self.frame.shape[0])

    @classmethod
    def empty(cls) -> "BoxTable":
        return cls.from_columns(frame=np.zeros(0, np.int64), track_id=np.zeros(0, np.int64),
                                bbox=np.zeros((0, 4)))

    @classmethod
    def from_columns(cls, *, frame, track_id, bbox, yaw=None, heading=None, ignore=None,
                     ann_id=None, category_id=None, extra=None, sort: bool = True) -> "BoxTable":
        """Build a table with defaults for the optional columns, sorted by (frame, track_id)."""
        frame = np.asarray(frame, dtype=np.int64).reshape(-1)
        n = frame.shape[0]
        t = cls(
            frame=frame,
            track_id=np.asarray(track_id, dtype=np.int64).reshape(n),
            bbox=np.asarray(bbox, dtype=np.float64).reshape(n, 4),
            yaw=np.full(n, np.nan) if yaw is None else np.asarray(yaw, dtype=np.float64).reshape(n),
            heading=np.full(n, np.nan) if heading is None else np.asarray(heading, dtype=np.float64).reshape(n),
            ignore=np.zeros(n, bool) if ignore is None else np.asarray(ignore, dtype=bool).reshape(n),
            ann_id=np.full(n, -1, np.int64) if ann_id is None else np.asarray(ann_id, dtype=np.int64).reshape(n),
            category_id=np.ones(n, np.int64) if category_id is None else np.asarray(category_id, dtype=np.int64).reshape(n),
            extra={k: np.asarray(v, dtype=np.float64).reshape(n) for k, v in (extra or {}).items()},
        )
        if sort and n:
            order = stable_order(t.frame, t.track_id)
            if not np.array_equal(order, np.arange(n)):
                t = t.take(order)
        return t

    def take(self, index) -> "BoxTable":
        """Rows selected by an index array or boolean mask (order of ``index`` kept)."""
        kw = {f.name: getattr(self, f.name)[index] for f in fields(self) if f.name != "extra"}
        return BoxTable(**kw, extra={k: v[index] for k, v in self.extra.items()})

    def in_frame(self, frame_index: int) -> "BoxTable":
        lo, hi = np.searchsorted(self.frame, [frame_index, frame_index + 1])
        return self.take(slice(lo, hi))

    def of_track(self, track_id: int) -> "BoxTable":
        return self.take(self.track_id == track_id)

    def frame_slices(self) -> tuple[np.ndarray, np.ndarray]:
        """Unique frames and the row offsets: rows of ``frames[i]`` are ``offsets[i]:offsets[i+1]``."""
        frames, starts = np.unique(self.frame, return_index=True)
        return frames, np.append(starts, len(self))

    @property
    def labelled(self) -> np.ndarray:
        """Mask of boxes with a yaw label that count (not ignored)."""
        return ~np.isnan(self.yaw) & ~self.ignore

    def centers(self) -> np.ndarray:
        return self.bbox[:, :2] + self.bbox[:, 2:] / 2.0

    def bottom_centers(self) -> np.ndarray:
        return np.stack([self.bbox[:, 0] + self.bbox[:, 2] / 2.0, self.bbox[:, 1] + self.bbox[:, 3]], -1)


@dataclass
class Video:
    """One video (or, for still-image sets, one image as a one-frame video)."""

    info: VideoInfo
    frames: FrameTable
    boxes: BoxTable

    @property
    def name(self) -> str:
        return self.info.name

    def frame_meta_for_boxes(self, column: str) -> np.ndarray:
        """A frame metadata column broadcast to the boxes (NaN where unknown)."""
        rows = self.frames.row_of(self.boxes.frame)
        col = self.frames.column(column)
        return np.where(rows >= 0, col[np.maximum(rows, 0)] if len(col) else np.nan, np.nan)


@dataclass
class Dataset:
    """A split of a dataset: videos by name, in a stable order."""

    dataset: str                      # dataset id, e.g. "synth-uav"
    split: str                        # "train" | "val" | "test" | ...
    videos: dict[str, Video]
    categories: list[dict] = field(default_factory=lambda: [{"id": 1, "name": "boat"}])
    info: dict = field(default_factory=dict)
    source: str | None = None         # path it was loaded from, for messages
    image_root: str | None = None     # FrameTable.file_name is relative to this folder
    warnings: list[str] = field(default_factory=list)   # quirks of the source a loader tolerated
    extra: dict = field(default_factory=dict)            # fields without a column (dataset/carried.py)
    #: ``[left out, of all]`` annotations that ``categories="boats"`` left out (empty: none left out)
    left_out_by_category: list = field(default_factory=list)

    def __iter__(self):
        return iter(self.videos.values())

    def __len__(self) -> int:
        return len(self.videos)

    @property
    def num_boxes(self) -> int:
        return sum(len(v.boxes) for v in self)

    @property
    def num_labelled(self) -> int:
        return sum(int(v.boxes.labelled.sum()) for v in self)

    def video(self, name: str) -> Video:
        return self.videos[name]

    def subset(self, names) -> "Dataset":
        return replace(self, videos={n: self.videos[n] for n in names})
