"""Build the synthetic benchmark: presets, splits, labels, public detections, files on disk.

``synth-uav`` is written in the COCO-video layout (like SeaDronesSee-3D), ``synth-usv`` in the
BOArienT layout, both through the writers of :mod:`boatbench.dataset`. Every video is a pure
function of ``(seed, dataset, split, video number)``, so a process pool gives byte-identical
files to a serial run.

Labels (all frames labelled, like the paper's interpolated labels):

* ``bbox``: the tight box of the projected 3D model, clipped to the image; boxes with less than
  half of their area inside the image are dropped.
* ``yaw = heading_to_yaw(true bow heading, true camera heading)`` (what the image shows);
  ``heading = yaw_to_heading(yaw, recorded gimbal_heading)``, as for real data whose headings
  come from image yaw and the camera's recorded heading (off the true bow heading by the heading
  noise of ``META_NOISE``, a few degrees).
* Frame metadata (GPS, altitude, gimbal angles, compass) is the RECORDED one: the exact render
  camera plus bias, slow drift and jitter (``META_NOISE``); images use the exact camera.
* ``ignore: true`` for boats smaller than 4 px (longer side), cut by the image border (less than
  75 % inside) or almost hidden (visibility < 0.1).
* ``yaw: null`` on short runs of frames of some tracks (an annotator who skipped them).
* ``visibility``: fraction of the boat's own pixels not covered by nearer boats; ``distance``:
  metres from the camera to the model's 3D centre.
"""

from __future__ import annotations

import json
import os
import shutil
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from boatbench.angles import heading_to_yaw, yaw_to_heading
from boatbench.camera import offset_to_gps
from boatbench.dataset.model import BoxTable, Dataset, FrameTable, Video, VideoInfo
from boatbench.dataset.root import PRESET_VIDEO_EFFECTS
from boatbench.safe_names import join_inside

SPLITS = ("train", "val", "test")
DATASETS = ("synth-uav", "synth-usv")
JPEG_QUALITY = 90
MIN_SIZE_PX = 4.0            # boxes below this (longer side) are ignore
MIN_INSIDE = 0.5             # fraction of the projected box inside the image to keep it
IGNORE_INSIDE = 0.75         # ... and to count it (else ignore)
MIN_VISIBILITY = 0.1         # below: ignore
MANOEUVRE_SHARE = 0.6        # video_effects: share of the moving boats that zigzag, U-turn or circle


@dataclass(frozen=True)
class DatasetPreset:
    width: int
    height: int
    fps: float
    frames: int                       # per video
    videos: dict                      # split -> number of videos
    boats: tuple[int, int]            # boats per video (min, max)
    video_frames: int = 0             # per val / test video with video_effects (0: ``frames``)
    video_effects: bool = False       # rendered with the video effects unless told otherwise
    train_frames: int = 0             # per train video with video_effects (0: ``video_frames``)

    def with_effects(self, video_effects: bool, split: str = "val") -> "DatasetPreset":
        """The preset as rendered with or without the video effects (longer videos with them;
        with them, train videos may be shorter: a single-image model learns from distinct boats,
        not from frames, while val and test need long tracks for the temporal methods)."""
        if video_effects and split == "train" and self.train_frames:
            return replace(self, frames=self.train_frames)
        if video_effects and self.video_frames:
            return replace(self, frames=self.video_frames)
        return self


PRESETS: dict[str, dict[str, DatasetPreset]] = {
    "small": {
        "synth-uav": DatasetPreset(480, 270, 10.0, 30, {"train": 2, "val": 2, "test": 2}, (4, 7),
                                   video_effects=PRESET_VIDEO_EFFECTS["small"]),
        "synth-usv": DatasetPreset(480, 270, 30.0, 40, {"train": 2, "val": 2, "test": 2}, (2, 5), 90,
                                   video_effects=PRESET_VIDEO_EFFECTS["small"]),
    },
    "default": {
        "synth-uav": DatasetPreset(960, 540, 10.0, 30, {"train": 60, "val": 30, "test": 30}, (4, 9), 60,
                                   video_effects=PRESET_VIDEO_EFFECTS["default"], train_frames=30),
        "synth-usv": DatasetPreset(960, 540, 30.0, 30, {"train": 50, "val": 30, "test": 30}, (4, 9), 90,
                                   video_effects=PRESET_VIDEO_EFFECTS["default"], train_frames=45),
    },
}

# Noise of the RECORDED frame metadata (GPS receiver, compass/IMU, gimbal encoders); the images
# are rendered with the exact camera. Per key: (per-video bias std, slow drift std, drift
# correlation time s, white jitter std); metres for positions, degrees for angles.
META_NOISE = {
    "position": (1.2, 1.0, 10.0, 0.03),      # east and north, each (receivers filter: little jitter)
    "altitude_uav": (0.4, 0.3, 10.0, 0.02),
    "heading": (1.2, 0.8, 5.0, 0.03),         # gimbal_heading
    "compass": (1.5, 1.0, 5.0, 0.1),          # compass_heading (independent of the gimbal's)
    "attitude": (0.4, 0.4, 2.0, 0.03),        # gimbal_pitch and gimbal_roll, each
}


def _drift(rng, n, dt, tau, sigma):
    """Smooth stationary drift of std ``sigma``: an OU process (time constant ``tau / 2``) passed
    through a first-order low-pass of the same time constant, started after a burn-in, so its
    frame-to-frame change is small (like a receiver's filtered output), unlike a bare OU."""
    from boatbench.synth.scene import _smooth_noise

    burn = int(np.ceil(2.5 * tau / dt))
    x = _smooth_noise(rng, n + burn, dt, tau / 2, sigma * np.sqrt(2.0))
    a = np.exp(-dt / (tau / 2))
    y = np.empty_like(x)
    y[0] = x[0]
    for i in range(1, len(x)):
        y[i] = a * y[i - 1] + (1 - a) * x[i]
    return y[burn:]


def _meta_noise(rng, n, dt, key):
    """Bias + smooth drift + white noise of length ``n`` for a ``META_NOISE`` key."""
    bias, drift, tau, white = META_NOISE[key]
    return rng.normal(0, bias) + _drift(rng, n, dt, tau, drift) + rng.normal(0, white, n)


def recorded_metadata(cam, rng, dt: float, usv: bool) -> dict:
    """The camera path as the platform records it: ``east``, ``north``, ``altitude``, ``pitch``,
    ``heading``, ``roll``, ``compass`` with realistic sensor noise (see ``META_NOISE``)."""
    n = len(cam.east)
    return {
        "east": cam.east + _meta_noise(rng, n, dt, "position"),
        "north": cam.north + _meta_noise(rng, n, dt, "position"),
        "altitude": cam.altitude + (0.0 if usv else _meta_noise(rng, n, dt, "altitude_uav")),
        "pitch": cam.pitch + _meta_noise(rng, n, dt, "attitude"),
        "heading": np.mod(cam.heading + _meta_noise(rng, n, dt, "heading"), 360),
        "roll": cam.roll + _meta_noise(rng, n, dt, "attitude"),
        "compass": np.mod(cam.compass + _meta_noise(rng, n, dt, "compass"), 360),
    }

_DS_CODE = {"synth-uav": 1, "synth-usv": 2}
_SPLIT_CODE = {"train": 1, "val": 2, "test": 3}


def video_seed(seed: int, dataset: str, split: str, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), _DS_CODE[dataset], _SPLIT_CODE[split], int(index)])


def video_name(dataset: str, split: str, index: int) -> str:
    return f"{dataset.split('-')[1]}-{split}-{index:03d}"


# --- one video --------------------------------------------------------------------------------

#: Camera draws stratified over the videos of a split, per platform kind (see :func:`split_strata`).
STRATIFIED = {"uav": ("altitude", "pitch"), "usv": ("height", "sea_state")}


def split_strata(seed: int, dataset: str, split: str, index: int, n_videos: int) -> dict:
    """Latin-hypercube quantiles in [0, 1) of the camera draws of video ``index`` of a split.

    Each stratified key gets its own permutation of the ``n_videos`` strata (seeded by
    ``(seed, dataset, split)``), and the video a uniform point inside its stratum: every split,
    however few videos it has, covers the whole range of altitudes and pitches (UAV) or camera
    heights and sea states (USV) evenly, so that val and test do not differ in these by chance.
    """
    keys = STRATIFIED[dataset.split("-")[1]]
    n = max(1, int(n_videos))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _DS_CODE[dataset], _SPLIT_CODE[split], 0xA5]))
    perms = {k: rng.permutation(n) for k in keys}
    jitter = np.random.default_rng(np.random.SeedSequence([int(seed), _DS_CODE[dataset], _SPLIT_CODE[split],
                                                            int(index), 0x5A])).uniform(size=len(keys))
    return {k: float((perms[k][int(index) % n] + jitter[j]) / n) for j, k in enumerate(keys)}


def build_scene(seed: int, dataset: str, split: str, index: int, preset: DatasetPreset,
                video_effects: bool = False):
    """The scene (camera, boats, light) of one video; with ``video_effects``, longer synth-usv
    videos and manoeuvring boats (:func:`boatbench.synth.scene.add_manoeuvres`)."""
    from boatbench.synth.scene import add_camera_shake, add_gimbal_pans, add_manoeuvres, make_scene

    preset = preset.with_effects(video_effects, split)

    ss = video_seed(seed, dataset, split, index)
    rng = np.random.default_rng(ss.spawn(1)[0])
    kind = dataset.split("-")[1]
    strata = split_strata(seed, dataset, split, index, preset.videos[split])
    scene = make_scene(rng, kind, video_name(dataset, split, index), preset.frames, preset.width,
                      preset.height, preset.fps, preset.boats, track_id_base=(index + 1) * 1000, strata=strata)
    if video_effects:
        r_scene = np.random.default_rng(_effects_seed(seed, dataset, split, index).spawn(1)[0])
        add_manoeuvres(scene, r_scene, share=MANOEUVRE_SHARE)
        add_gimbal_pans(scene, r_scene)
        add_camera_shake(scene, r_scene)
    return scene


def _effects_seed(seed, dataset, split, index):
    from boatbench.synth.video import effects_seed

    return effects_seed(seed, _DS_CODE[dataset], _SPLIT_CODE[split], index)


def render_video(seed: int, dataset: str, split: str, index: int, preset: DatasetPreset,
                 image_dir: Path | None, video_effects: bool = False):
    """Render one video; write its JPEGs into ``image_dir`` (if given).

    ``video_effects``: the frame-to-frame variation of real video (:mod:`boatbench.synth.video`).

    Returns ``(Video, public detections BoxTable, tracks)``; image and annotation ids are left
    at -1 for the split to number; ``tracks`` maps track id to the boat's hull type, motion and
    size (written to ``synth_tracks_<split>.json``).
    """
    from boatbench.synth.render import SeaTextures, render_frame

    scene = build_scene(seed, dataset, split, index, preset, video_effects)
    ss = video_seed(seed, dataset, split, index)
    r_frames, r_labels, r_det, r_meta = (np.random.default_rng(s) for s in ss.spawn(5)[1:])
    tex = SeaTextures(scene.sea["tex_seed"], scene.sea["wind_dir"])
    usv = scene.kind == "usv"
    first = 1 if usv else 0
    W, H = scene.width, scene.height
    cam = scene.cam
    rec = recorded_metadata(cam, r_meta, 1.0 / scene.fps, usv)
    rec_heading = np.round(rec["heading"], 3)
    rows = []        # (frame, track, x, y, w, h, heading, yaw, ignore, vis, dist)
    glints = []
    if image_dir is not None:
        image_dir.mkdir(parents=True, exist_ok=True)
    if video_effects:
        from boatbench.synth.video import apply_frame_effects, draw_look

        r_fx = np.random.default_rng(_effects_seed(seed, dataset, split, index).spawn(2)[1])
        look, recorded = draw_look(r_fx, scene), []
    for f in range(scene.num_frames):
        img, res, gl = render_frame(scene, tex, f, r_frames)
        if video_effects and image_dir is not None:
            recorded.append(apply_frame_effects(img, scene, f, res, look, r_fx))
        elif image_dir is not None:
            img.save(image_dir / f"{f + first:06d}.jpg", quality=JPEG_QUALITY)
        glints.append(gl)
        step = scene.preroll + f
        for r in res:
            x0, y0, x1, y1 = r.extent
            raw = max((x1 - x0) * (y1 - y0), 1e-9)
            cx0, cy0, cx1, cy1 = max(x0, 0.0), max(y0, 0.0), min(x1, float(W)), min(y1, float(H))
            if cx1 - cx0 < 1.0 or cy1 - cy0 < 1.0:
                continue
            inside = (cx1 - cx0) * (cy1 - cy0) / raw
            if inside < MIN_INSIDE:
                continue
            vis = r.visible / r.area if r.area > 0 else 1.0
            b = scene.boats[r.index]
            ign = (max(cx1 - cx0, cy1 - cy0) < MIN_SIZE_PX or inside < IGNORE_INSIDE or vis < MIN_VISIBILITY)
            # yaw: what the image shows (true bow heading vs the true camera heading); heading: as
            # the annotators of real data get it, from the yaw and the RECORDED camera heading
            yw = round(float(heading_to_yaw(float(b.heading[step]), cam.heading[f])), 3)
            hd = float(yaw_to_heading(yw, rec_heading[f]))
            rows.append((f + first, b.track_id, cx0, cy0, cx1 - cx0, cy1 - cy0, hd,
                         yw, ign, vis, r.distance))
    if video_effects and image_dir is not None:
        from PIL import Image

        from boatbench.synth.video import h264_roundtrip

        for f, arr in enumerate(h264_roundtrip(recorded, scene.fps, look.crf)):
            Image.fromarray(arr).save(image_dir / f"{f + first:06d}.jpg", quality=JPEG_QUALITY)
    a = np.array(rows, dtype=np.float64).reshape(-1, 11)
    # the public detections see the image: they jitter the TRUE boxes, not the labels
    true_boxes = BoxTable.from_columns(frame=a[:, 0], track_id=a[:, 1], bbox=a[:, 2:6],
                                       extra={"visibility": np.round(a[:, 9], 4)})
    if video_effects:
        # labels as the real datasets made them: annotated keyframes, interpolated between
        from boatbench.synth.labels import annotate

        r_ann = np.random.default_rng(_effects_seed(seed, dataset, split, index).spawn(3)[2])
        a[:, 2:6], a[:, 7] = annotate(a[:, 0].astype(np.int64), a[:, 1], a[:, 2:6], a[:, 7], r_ann, W, H)
        a[:, 7] = np.round(a[:, 7], 3)
        fidx = a[:, 0].astype(np.int64) - first
        a[:, 6] = yaw_to_heading(a[:, 7], rec_heading[fidx])
    yaw = a[:, 7].copy()
    # a few unlabelled runs (the annotator skipped some frames of some tracks)
    for tid in np.unique(a[:, 1]):
        if r_labels.random() < 0.15:
            m = np.nonzero(a[:, 1] == tid)[0]
            if len(m) > 6:
                ln = int(r_labels.integers(3, min(15, len(m) // 2) + 1))
                s0 = int(r_labels.integers(0, len(m) - ln + 1))
                yaw[m[s0:s0 + ln]] = np.nan
    boxes = BoxTable.from_columns(frame=a[:, 0], track_id=a[:, 1], bbox=a[:, 2:6], yaw=yaw, heading=a[:, 6],
                                  ignore=a[:, 8].astype(bool), category_id=np.ones(len(a)),
                                  extra={"visibility": np.round(a[:, 9], 4), "distance": np.round(a[:, 10], 3)})
    corners = np.round(np.concatenate([boxes.bbox[:, :2], boxes.bbox[:, :2] + boxes.bbox[:, 2:]], 1), 2)
    boxes.bbox = np.concatenate([corners[:, :2], np.round(corners[:, 2:] - corners[:, :2], 2)], 1)
    boxes.yaw = np.round(boxes.yaw, 3)
    boxes.heading = np.round(boxes.heading, 3)
    lat, lon = offset_to_gps(scene.lat0, scene.lon0, rec["east"], rec["north"])
    fi = np.arange(scene.num_frames, dtype=np.int64) + first
    sub = "img1/" if usv else ""
    meta = {
        "altitude": np.round(rec["altitude"], 3), "gimbal_pitch": np.round(rec["pitch"], 3),
        "gimbal_heading": rec_heading, "gimbal_roll": np.round(rec["roll"], 3),
        "compass_heading": np.round(rec["compass"], 3), "latitude": np.round(lat, 8), "longitude": np.round(lon, 8),
        "speed": np.round(cam.speed, 3), "timestamp": np.round(cam.timestamp, 4),
    }
    frames = FrameTable(fi, np.full(len(fi), -1, np.int64), [f"{scene.name}/{sub}{i:06d}.jpg" for i in fi], meta)
    info = VideoInfo(id=index + 1, name=scene.name, width=W, height=H, fps=scene.fps, camera=scene.K)
    det = public_detections(true_boxes, glints, r_det, first, W, H)
    from boatbench.synth.hulls import SYMMETRIC_TYPES

    seen = set(np.unique(boxes.track_id).tolist())
    tracks = {str(b.track_id): {"hull": b.mesh.hull_type, "symmetric": b.mesh.hull_type in SYMMETRIC_TYPES,
                                "motion": b.motion, "length_m": round(b.mesh.length, 2),
                                "beam_m": round(b.mesh.beam, 2)}
              for b in scene.boats if b.track_id in seen}
    return Video(info, frames, boxes), det, tracks


def public_detections(gt: BoxTable, glints, rng, first: int, W: int, H: int) -> BoxTable:
    """Detector-like boxes: ground truth jittered (scaled with size), missed more often when small
    or occluded, plus false positives on sun glint; ``extra["score"]`` is the confidence."""
    n = len(gt)
    w, h = gt.bbox[:, 2], gt.bbox[:, 3]
    size = np.sqrt(w * h)
    vis = gt.extra["visibility"]
    p_det = np.clip(0.97 - 0.8 * np.exp(-size / 7.0) - 0.6 * (1 - vis) ** 2, 0.03, 0.98)
    hit = rng.random(n) < p_det
    jit = rng.normal(0.0, 1.0, (n, 4)) * (0.04 * np.stack([w, h, w, h], 1) + 0.3)
    x = gt.bbox[:, 0] + jit[:, 0]
    y = gt.bbox[:, 1] + jit[:, 1]
    ww = np.maximum(w + jit[:, 2], 1.0)
    hh = np.maximum(h + jit[:, 3], 1.0)
    score = np.clip(0.3 + 0.65 * p_det + rng.normal(0, 0.08, n), 0.05, 0.99)
    fr = [gt.frame[hit]]
    bb = [np.stack([x, y, ww, hh], 1)[hit]]
    sc = [score[hit]]
    for f, gl in enumerate(glints):
        k = int(rng.poisson(0.08 + (0.5 if len(gl) else 0.0)))
        for _ in range(k):
            if len(gl) and rng.random() < 0.85:
                cu, cv = gl[int(rng.integers(len(gl)))][:2]
            else:
                cu, cv = rng.uniform(0, W), rng.uniform(0, H)
            s = rng.uniform(3, 16)
            bw, bh = s * rng.uniform(1.0, 2.5), s
            fr.append(np.array([f + first]))
            bb.append(np.array([[cu - bw / 2, cv - bh / 2, bw, bh]]))
            sc.append(np.array([rng.uniform(0.05, 0.5)]))
    fr_a = np.concatenate(fr)
    bb_a = np.round(np.concatenate(bb), 2)
    bb_a[:, 0] = np.clip(bb_a[:, 0], 0, W - 1)
    bb_a[:, 1] = np.clip(bb_a[:, 1], 0, H - 1)
    return BoxTable.from_columns(frame=fr_a, track_id=np.full(len(fr_a), -1), bbox=bb_a,
                                 extra={"score": np.round(np.concatenate(sc), 3)})


def _render_job(job):
    seed, dataset, split, index, preset, image_dir, effects = job
    return render_video(seed, dataset, split, index, preset, Path(image_dir) if image_dir else None, effects)


# --- a split and the benchmark ----------------------------------------------------------------

def _number(videos: list[Video]) -> None:
    """Image ids and annotation ids, 1-based, consecutive over the split (in video order)."""
    next_img, next_ann = 1, 1
    for v in videos:
        n = len(v.frames)
        v.frames.image_id = np.arange(next_img, next_img + n, dtype=np.int64)
        next_img += n
        m = len(v.boxes)
        v.boxes.ann_id = np.arange(next_ann, next_ann + m, dtype=np.int64)
        next_ann += m


def split_paths(dataset_dir: Path, dataset: str, split: str) -> list[Path]:
    """The files and folders of one split of a synth-* dataset folder that are on disk.

    synth-uav: ``images/uav-<split>-*``, ``annotations/instances_<split>.json``,
    ``detections/<split>``; synth-usv: ``<split>``; both: ``synth_tracks_<split>.json``. Splits
    share nothing else (``synth_generator.json`` is the same for every split of a render)."""
    d = Path(dataset_dir)
    if dataset == "synth-uav":
        found = sorted((d / "images").glob(f"{video_name(dataset, split, 0)[:-3]}*"))
        found += [d / "annotations" / f"instances_{split}.json", d / "detections" / split]
    else:
        found = [d / split]
    found.append(d / f"synth_tracks_{split}.json")
    return [p for p in found if p.exists()]


def write_benchmark(out_dir, preset: str = "default", seed: int = 0, datasets=DATASETS,
                    progress: bool = False, workers: int | None = None, video_effects: bool | None = None,
                    splits=SPLITS) -> dict:
    """Write the synthetic benchmark under ``out_dir`` (``synth-uav``, ``synth-usv``).

    ``workers``: processes to render with (default: the CPUs available, at most one per video);
    the files do not depend on it. ``video_effects``: frames that vary like video (noise, drift,
    blur, H.264, waves, flicker; longer synth-usv videos with manoeuvres); ``None`` (default): the
    preset's setting (on for ``default``, off for ``small``); recorded in the datasets' ``info``. ``splits``: the splits to write (default all); the files
    of a split do not depend on which others are written with it, and only the written splits'
    files (:func:`split_paths`) are replaced. Returns ``{dataset: {split: {"videos", "frames",
    "boxes", "labelled", "ignored"}}}``.
    """
    out = Path(out_dir)
    splits = tuple(sp for sp in SPLITS if sp in splits)
    jobs, where = _video_jobs(out, preset, seed, datasets, splits, video_effects)
    for ds in datasets:
        root = out / ds
        if splits == SPLITS and root.exists():
            shutil.rmtree(root)
        for split in splits:
            for old in split_paths(root, ds, split):
                shutil.rmtree(old) if old.is_dir() else old.unlink()
    desc = f"{datasets[0]} {splits[0]}" if len(datasets) == 1 and len(splits) == 1 else "synth videos"
    results = _render_jobs(jobs, workers, progress, desc)
    return _write_splits(out, preset, seed, datasets, splits, video_effects, results, where)


def _video_jobs(out: Path, preset: str, seed: int, datasets, splits, video_effects):
    """The render jobs of the videos of ``datasets`` x ``splits`` (in split order) and the
    ``(dataset, split)`` of each."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r} (expected one of {', '.join(PRESETS)})")
    jobs, where = [], []
    for ds in datasets:
        if ds not in PRESETS[preset]:
            raise ValueError(f"unknown synthetic dataset {ds!r} (expected one of {', '.join(DATASETS)})")
        p = PRESETS[preset][ds]
        effects = p.video_effects if video_effects is None else bool(video_effects)
        root = out / ds
        for split in splits:
            for i in range(p.videos[split]):
                name = video_name(ds, split, i)
                img_dir = (join_inside(root / "images", name) if ds == "synth-uav"
                           else join_inside(root / split, name) / "img1")
                jobs.append((int(seed), ds, split, i, p, str(img_dir), effects))
                where.append((ds, split))
    return jobs, where


def _render_jobs(jobs, workers, progress: bool, desc: str) -> list:
    """``render_video`` of every job, in a process pool of ``workers`` (default: the CPUs), in order."""
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    workers = max(1, min(int(workers), len(jobs)))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc=desc, unit="video")
    results = []
    if workers == 1:
        for j in jobs:
            results.append(_render_job(j))
            if bar:
                bar.update(1)
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
            for r in ex.map(_render_job, jobs, chunksize=1):
                results.append(r)
                if bar:
                    bar.update(1)
    if bar:
        bar.close()
    return results


def _write_splits(out: Path, preset, seed, datasets, splits, video_effects, results, where) -> dict:
    """The annotation, detection and track files of each split from its rendered videos."""
    from boatbench.dataset.boarient import save_boarient
    from boatbench.dataset.coco_video import save_coco_video
    from boatbench.dataset.motchallenge import save_mot_boxes

    summary: dict = {}
    for ds in datasets:
        root = out / ds
        effects = PRESETS[preset][ds].video_effects if video_effects is None else bool(video_effects)
        for split in splits:
            sel = [r for r, w in zip(results, where) if w == (ds, split)]
            videos = [v for v, _, _ in sel]
            dets = {v.name: d for v, d, _ in sel}
            tracks = {v.name: t for v, _, t in sel}
            _number(videos)
            dset = Dataset(ds, split, {v.name: v for v in videos},
                           info={"description": f"boatbench synthetic {ds}", "version": "1.0",
                                 "generator": "boatbench.synth", "preset": preset, "seed": int(seed),
                                 **({"video_effects": True} if effects else {})})
            if ds == "synth-uav":
                save_coco_video(dset, root / "annotations" / f"instances_{split}.json")
                for name, d in dets.items():
                    save_mot_boxes(root / "detections" / split / f"{name}.txt", d, kind="det")
            else:
                save_boarient(dset, root / split, detections=dets)
            (root / f"synth_tracks_{split}.json").write_text(json.dumps(tracks, indent=1, sort_keys=True) + "\n")
            if effects:             # the BOArienT layout has no dataset info block: a file beside
                gen = {"generator": "boatbench.synth", "preset": preset, "seed": int(seed), "video_effects": True}
                (root / "synth_generator.json").write_text(json.dumps(gen, indent=1, sort_keys=True) + "\n")
            summary.setdefault(ds, {})[split] = {
                "videos": len(videos), "frames": sum(len(v.frames) for v in videos),
                "boxes": dset.num_boxes, "labelled": dset.num_labelled,
                "ignored": int(sum(v.boxes.ignore.sum() for v in videos)),
            }
    return summary
