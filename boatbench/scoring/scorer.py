"""Score a submission against a split's ground truth: the results object of docs/evaluation.md.

``evaluate(submission, ...)`` = load + check the submission, load the ground truth, check one
against the other, score every video into sufficient statistics, combine, finalize. The returned
dict is plain JSON data (floats as computed, no rounding; ``None`` where a metric is undefined);
:func:`boatbench.scoring.report.results_json` writes it byte-identically for the same inputs.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

from boatbench import __version__
from boatbench.angles import wrap_deg, yaw_error_deg, yaw_to_heading
from boatbench.camera import gps_to_offset, pixel_to_ground
from boatbench.dataset.model import Dataset, Video
from boatbench.errors import InputError, Problem
from boatbench.hashing import Hasher, file_sha256
from boatbench.records import stable_order
from boatbench.rotations import geodesic_distance_deg, viewpoint_to_rotation
from boatbench.scoring import gt_cache
from boatbench.scoring import yaw_metrics as ym
from boatbench.scoring.engine import fast, reference
from boatbench.scoring.gcpause import gc_paused
from boatbench.scoring.submission import DEFAULT_MAX_BYTES, Submission, load_submission
from boatbench.scoring.tracking_prep import build_sequence, match_boxes
from boatbench.scoring.validation import GtIndex, Resolved, resolve

#: Tracking-metric engines: boatbench's own and the reference (``trackeval``, imported on first use).
_ENGINES = {"fast": fast.compute_tracking, "trackeval": reference.compute_tracking}
ENGINES = tuple(_ENGINES)
#: A track is "moving" when its ground position (camera metadata + flat sea) changes faster than this, m/s.
MOVING_SPEED_MPS = 0.5
#: Without camera metadata: "moving" when its box centre travels more than this many box diagonals
#: per second (image plane, between its first and last labelled box; 30 fps assumed when unknown).
MOVING_DIAGONALS_PER_S = 0.25
#: Ground-truth files hashed for ``gt_sha256`` when the ground truth is a folder.
_GT_SUFFIXES = {".json", ".txt", ".ini", ".csv", ".mat"}


# --- ground truth -----------------------------------------------------------------------------------

def gt_fingerprint(ds: Dataset, gt_file=None) -> str | None:
    """sha256 of the ground-truth file's bytes (for a folder: of its annotation files, by relative path)."""
    src = gt_file if gt_file is not None else ds.source
    if src is None:
        return None
    p = Path(src)
    if p.is_file():
        return file_sha256(p)
    if p.is_dir():
        h = hashlib.sha256()
        for f in sorted(q for q in p.rglob("*") if q.is_file() and q.suffix.lower() in _GT_SUFFIXES):
            h.update(str(f.relative_to(p).as_posix()).encode() + b"\0")
            h.update(bytes.fromhex(file_sha256(f)))
        return h.hexdigest()
    return None


# --- per-video statistics ---------------------------------------------------------------------------

def ground_positions(video: Video) -> tuple[np.ndarray, np.ndarray] | None:
    """World (east, north) metres of each box's bottom centre on the sea plane, relative to the
    video's first GPS fix (NaN where the camera metadata or the ray does not allow it); ``None``
    without intrinsics or GPS."""
    K = video.info.camera
    if K is None or len(video.boxes) == 0:
        return None
    col = video.frame_meta_for_boxes
    lat, lon = col("latitude"), col("longitude")
    ok = np.isfinite(lat) & np.isfinite(lon)
    if not ok.any():
        return None
    roll = np.nan_to_num(col("gimbal_roll"))
    uv = video.boxes.bottom_centers()
    with np.errstate(invalid="ignore"):
        e, n = pixel_to_ground(uv[:, 0], uv[:, 1], K, col("altitude"), col("gimbal_pitch"),
                               col("gimbal_heading"), roll)
    first = int(np.flatnonzero(ok)[0])
    ce, cn = gps_to_offset(lat[first], lon[first], lat, lon)
    return e + ce, n + cn


def track_motion(video: Video, labelled: np.ndarray) -> np.ndarray:
    """Per box: 1 moving, 0 stationary, -1 unknown (a track with one labelled box).

    World rule where the camera metadata gives ground positions of the first and last labelled
    box of a track: moving if it travels more than :data:`MOVING_SPEED_MPS` between them.
    Otherwise the image-plane rule (:data:`MOVING_DIAGONALS_PER_S`).
    """
    b = video.boxes
    out = np.full(len(b), -1, np.int8)
    idx = np.flatnonzero(labelled)
    if idx.size == 0:
        return out
    fps = float(video.info.fps) if video.info.fps else 30.0
    frame = b.frame[idx]
    tracks = b.track_id[idx]
    # groups of one track (rows in input order within a group)
    order = np.argsort(tracks, kind="stable")
    rows = idx[order]
    t_sorted = tracks[order]
    starts = np.flatnonzero(np.r_[True, t_sorted[1:] != t_sorted[:-1]])
    sizes = np.diff(np.r_[starts, rows.size])
    group = np.repeat(np.arange(starts.size), sizes)
    # first = earliest frame, last = latest frame (the first such row when frames repeat)
    f_sorted = frame[order]
    if not ((t_sorted[1:] == t_sorted[:-1]) & (f_sorted[1:] <= f_sorted[:-1])).any():
        # frames increase within every track (boxes sorted by frame): a group's first and last row
        first, last = rows[starts], rows[starts + sizes - 1]
    else:
        by_first = stable_order(group, f_sorted)           # ties: input order (stable)
        by_last = stable_order(group, -f_sorted)
        first, last = rows[by_first[starts]], rows[by_last[starts]]
    dt = (b.frame[last] - b.frame[first]) / fps
    valid = (sizes >= 2) & (dt > 0)
    world = ground_positions(video)
    with np.errstate(divide="ignore", invalid="ignore"):
        if world is not None:
            e, n = world
            use_world = np.isfinite(e[first]) & np.isfinite(e[last]) & np.isfinite(n[first]) & np.isfinite(n[last])
            w_speed = np.hypot(e[last] - e[first], n[last] - n[first]) / dt
        else:
            use_world = np.zeros(starts.size, bool)
            w_speed = np.zeros(starts.size)
        # box centres (as BoxTable.centers computes them) of the first and last rows only
        cf = b.bbox[first, :2] + b.bbox[first, 2:] / 2.0
        cl = b.bbox[last, :2] + b.bbox[last, 2:] / 2.0
        diag = np.hypot(b.bbox[rows, 2], b.bbox[rows, 3])
        mean_diag = np.add.reduceat(diag, starts) / sizes
        i_speed = np.hypot(cl[:, 0] - cf[:, 0], cl[:, 1] - cf[:, 1]) / np.maximum(mean_diag, 1e-9) / dt
    # reduceat sums in another order than np.mean: redo the few tracks that are that close to the threshold
    near = np.flatnonzero(valid & ~use_world & (np.abs(i_speed - MOVING_DIAGONALS_PER_S) <= 1e-9 * MOVING_DIAGONALS_PER_S))
    for k in near:
        d = float(np.mean(diag[starts[k]:starts[k] + sizes[k]]))
        i_speed[k] = np.hypot(*(cl[k] - cf[k])) / max(d, 1e-9) / dt[k]
    moving = np.where(use_world, w_speed > MOVING_SPEED_MPS, i_speed > MOVING_DIAGONALS_PER_S).astype(np.int8)
    label = np.where(valid, moving, -1).astype(np.int8)
    out[rows] = label[group]
    return out


def _so3_errors(video: Video, lab: np.ndarray, pred_yaw, pred_el, pred_th) -> np.ndarray | None:
    """Geodesic errors (deg) where the ground truth has a full viewpoint (extra elevation/theta)."""
    el = video.boxes.extra.get("elevation")
    th = video.boxes.extra.get("theta")
    if el is None or th is None:
        return None
    g_el, g_th, g_az = el[lab], th[lab], video.boxes.yaw[lab]
    ok = ~np.isnan(g_el) & ~np.isnan(g_th) & ~np.isnan(pred_yaw)
    out = np.full(lab.sum(), np.nan)
    if ok.any():
        p_el = np.where(np.isnan(pred_el), g_el, pred_el)[ok]
        p_th = np.where(np.isnan(pred_th), g_th, pred_th)[ok]
        out[ok] = geodesic_distance_deg(viewpoint_to_rotation(pred_yaw[ok], p_el, p_th),
                                        viewpoint_to_rotation(g_az[ok], g_el[ok], g_th[ok]))
    return out


def heading_errors(video: Video, pred_yaw: np.ndarray, count_missing: bool) -> np.ndarray:
    """Absolute-heading error (deg) per labelled box: err(yaw_to_heading(pred, camera heading), gt heading).

    NaN where the box has no labelled ``heading`` or its frame no ``gimbal_heading`` (and, unless
    ``count_missing``, where there is no prediction; with it a missing prediction is 180, as for yaw).
    """
    lab = video.boxes.labelled
    gt = video.boxes.heading[lab]
    if np.isnan(gt).all():
        return np.full(gt.shape, np.nan)         # no labelled heading: NaN everywhere, as below
    cam = video.frame_meta_for_boxes("gimbal_heading")[lab]
    err = yaw_error_deg(yaw_to_heading(np.nan_to_num(pred_yaw), np.nan_to_num(cam)), np.nan_to_num(gt))
    err = np.where(np.isnan(pred_yaw), ym.MISSING_ERROR if count_missing else np.nan, err)
    return np.where(np.isnan(gt) | np.isnan(cam), np.nan, err).reshape(-1)


def frame_values(video: Video, frame_index: np.ndarray, key: str) -> np.ndarray | None:
    """The per-frame metadata column ``key`` at each of ``frame_index`` (NaN where the frame or the
    value is unknown); None where the video has no such column."""
    fr = video.frames
    col = fr.meta.get(key) if len(fr) else None
    if col is None or np.isnan(col).all():
        return None
    at = np.minimum(np.searchsorted(fr.frame_index, frame_index), len(fr) - 1)
    return np.where(fr.frame_index[at] == frame_index, col[at], np.nan)


def hull_symmetry(ds: Dataset, data_root=None, gt_file=None) -> dict | None:
    """``{video: {track id: near-symmetric hull}}`` from the synthetic benchmark's
    ``synth_tracks_<split>.json`` beside the ground truth (None where there is none, or it is not
    readable as such: the breakdown by hull is then left out)."""
    import json

    if not str(ds.dataset).startswith("synth-"):
        return None
    name = f"synth_tracks_{ds.split}.json"
    if gt_file is not None:
        where = [Path(gt_file).parent / name, Path(gt_file).parent.parent / name]
    else:
        from boatbench.dataset.root import data_root_for

        try:
            root = Path(data_root_for(ds.dataset, data_root))
            where = [root / ds.dataset / name, root / name]
        except (InputError, OSError):
            return None
    for path in where:
        if not path.is_file():
            continue
        try:
            doc = json.loads(path.read_text("utf-8"))
            return {str(v): {int(t): bool(info["symmetric"]) for t, info in tracks.items() if "symmetric" in info}
                    for v, tracks in doc.items()}
        except (OSError, ValueError, TypeError, AttributeError, KeyError):
            continue
    return None


def _stats_for(video: Video, rows: np.ndarray, sub: Submission, hulls: dict | None = None) -> ym.YawStats:
    """Statistics over the labelled boxes of ``video``; ``rows[k]`` = prediction row of labelled box k (-1 none)."""
    b = video.boxes
    lab = b.labelled
    have = rows >= 0
    r = np.where(have, rows, 0)
    pred = np.where(have, sub.yaw[r] if sub.n else np.nan, np.nan)
    pred = np.where(np.isnan(pred), np.nan, wrap_deg(np.nan_to_num(pred)))
    probs = None
    if sub.yaw_probs is not None and rows.size:
        probs = np.where(have[:, None], sub.yaw_probs[r], np.nan)
    so3 = None
    if sub.task == "yaw":
        so3 = _so3_errors(video, lab, pred, np.where(have, sub.elevation[r], np.nan) if sub.n else pred,
                          np.where(have, sub.theta[r], np.nan) if sub.n else pred)
    dist = b.extra.get("distance")
    heading = heading_errors(video, pred, count_missing=sub.task == "yaw") if b.heading is not None else None
    symmetric = None
    if hulls and video.name in hulls:
        known = hulls[video.name]
        symmetric = np.array([int(known[t]) if t in known else -1 for t in b.track_id[lab].tolist()], np.int8)
    return ym.video_stats(
        gt_yaw=b.yaw[lab], pred_yaw=pred, track_id=b.track_id[lab], frame=b.frame[lab], bbox=b.bbox[lab],
        yaw_probs=probs, has_probs=sub.yaw_probs is not None, so3_err=so3,
        distance=None if dist is None else dist[lab], moving=track_motion(video, lab)[lab],
        video_name=video.name, yaw_bins=sub.yaw_bins, heading_err=heading,
        pitch=frame_values(video, b.frame[lab], "gimbal_pitch"), altitude=frame_values(video, b.frame[lab], "altitude"),
        symmetric=symmetric)


def _plain(v):
    """numpy scalars -> Python; NaN/inf -> None."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if np.isfinite(f) else None
    return v


def _progress(items, enabled: bool, desc: str):
    if enabled and sys.stderr.isatty():
        from tqdm import tqdm      # lazy: 20 ms of start-up (importlib.metadata) for a bar only a terminal shows

        return tqdm(items, desc=desc, file=sys.stderr, leave=False)
    return items


def _tracking_engine(engine: str):
    if engine not in _ENGINES:
        raise InputError(f'unknown engine "{engine}" (expected one of {", ".join(ENGINES)})', pointer="--engine")
    return _ENGINES[engine]


def score(sub: Submission, ds: Dataset, *, engine: str = "fast", progress: bool = False,
          resolved: Resolved | None = None, breakdowns: bool = True, details: dict | None = None,
          gt: GtIndex | None = None, hulls: dict | None = None) -> dict:
    """Metrics of a checked submission: ``{"metrics", "per_video", "breakdowns", "warnings"}``
    (``hulls``: :func:`hull_symmetry`'s map, for the breakdown by hull)."""
    warnings: list[str] = []
    gt = gt or GtIndex.build(ds)
    if resolved is None:
        resolved, warnings = resolve(sub, ds, gt)
    per_video: dict[str, dict] = {}
    parts: list[ym.YawStats] = []
    count_missing = sub.task == "yaw"
    seqs = []
    videos = list(ds.videos.values())
    compute = _tracking_engine(engine) if sub.task == "tracking" else None
    for v, video in enumerate(_progress(videos, progress, "scoring")):
        lab = video.boxes.labelled
        if sub.task == "yaw":
            lo, hi = gt.offsets[v], gt.offsets[v + 1]
            rows = resolved.box_row[lo:hi][lab]
        else:
            pr = resolved.video_rows[video.name]
            seq, keep = build_sequence(video, sub.frame[pr], sub.track_id[pr], sub.bbox[pr], pairs=engine == "fast")
            seqs.append(seq)
            m = match_boxes(video, sub.frame[pr], sub.bbox[pr], keep, seq)
            rows = np.where(m >= 0, pr[np.maximum(m, 0)] if pr.size else -1, -1)[lab]
            if rows.size and sub.n:
                rows = np.where((rows >= 0) & ~np.isnan(sub.yaw[np.maximum(rows, 0)]), rows, -1)
        st = _stats_for(video, rows, sub, hulls)
        parts.append(st)
        per_video[video.name] = {"yaw": ym.finalize(st, count_missing=count_missing)}
    pooled = ym.combine(parts)
    if details is not None:
        details["yaw_stats"] = pooled
        details["count_missing"] = count_missing
        details["video_yaw_stats"] = dict(zip((v.name for v in videos), parts))
    metrics = {"yaw": ym.finalize(pooled, count_missing=count_missing)}
    if sub.task == "tracking":
        statistics: dict = {}
        tracked = compute(seqs, statistics=statistics)
        metrics["tracking"] = tracked.combined
        for name, fields in tracked.per_sequence.items():
            per_video[name]["tracking"] = fields
        if details is not None:
            details["video_tracking_stats"] = statistics
    out = {"metrics": metrics, "per_video": per_video, "warnings": warnings}
    if breakdowns:
        out["breakdowns"] = ym.breakdowns(pooled, count_missing=count_missing)
    return _plain(out)


# --- the entry points -------------------------------------------------------------------------------

def _agree(sub: Submission, dataset, split) -> tuple[str, str]:
    for key, given in (("dataset", dataset), ("split", split)):
        have = getattr(sub, key)
        if given is not None and have is not None and given != have:
            raise InputError(f'expected "{given}" (--{key}), got "{have}"', file=sub.name, pointer=f"/{key}")
        if have is None and given is None:
            raise InputError(f"a MOTChallenge zip names no {key}: pass --{key}", file=sub.name)
    return (dataset or sub.dataset), (split or sub.split)


def _prepare(submission, *, dataset, split, data_root, gt_file, max_bytes, gt, strict=False, categories="boats"):
    """The checked submission, the ground truth and the sha256 of its file (None if not from one file)."""
    # an explicit ground-truth file not cached yet is hashed (gt_sha256) while the submission is read
    hasher = None
    if gt is None and gt_file is not None and Path(gt_file).is_file() and gt_cache.cached_entry(gt_file) is None:
        hasher = Hasher(Path(gt_file))
    sub = load_submission(submission, max_bytes=max_bytes, dataset=dataset, split=split)
    digest = None
    if gt is None and gt_file is not None and None in (dataset or sub.dataset, split or sub.split):
        # a zip names no dataset or split: an explicit ground truth supplies them
        gt, digest = gt_cache.load_split_cached(None, None, gt_file=gt_file, hasher=hasher, categories=categories)
        dataset, split = dataset or sub.dataset or gt.dataset, split or sub.split or gt.split
    ds_id, split_id = _agree(sub, dataset, split)
    if gt is None:
        ds, digest = gt_cache.load_split_cached(ds_id, split_id, data_root=data_root, gt_file=gt_file, hasher=hasher,
                                                categories=categories)
        if gt_file is not None:
            # an explicit file names its own dataset and split (COCO-video ``info``): they must agree too
            for key, want in (("dataset", ds_id), ("split", split_id)):
                own = (ds.info or {}).get(key)
                if isinstance(own, str) and own and own != want:
                    raise InputError(f'expected "{own}" (the ground truth {Path(str(gt_file)).name} is {key} '
                                     f'"{own}"), got "{want}"', file=sub.name, pointer=f"/{key}")
    else:
        ds = gt
    if ds.dataset != ds_id or ds.split != split_id:
        if gt is not None or gt_file is not None:
            raise InputError(f'the ground truth is {ds.dataset} {ds.split}, the submission is for {ds_id} {split_id}',
                             file=sub.name, pointer="/dataset" if ds.dataset != ds_id else "/split")
    from boatbench.scoring.mot_zip import match_members_to_videos

    match_members_to_videos(sub, ds)
    if sub.kind == "mot-zip" and ds.left_out_by_category:
        left, total = ds.left_out_by_category
        sub.warnings.append(f"{sub.name}: MOTChallenge lines carry no class, but the ground truth is read with "
                            f"boats only ({left} of {total} annotations of other categories left out): predictions "
                            f"of those objects count as false positives (--benchmark seadronessee-mot or "
                            f"--categories all scores every object, as the SeaDronesSee server does)")
    if strict and ds.warnings:
        raise InputError(problems=[Problem(f"{w} (--strict)") for w in ds.warnings])
    return sub, ds, digest


@gc_paused
def validate(submission, *, dataset: str | None = None, split: str | None = None, data_root=None,
             gt_file=None, max_bytes: int = DEFAULT_MAX_BYTES, gt: Dataset | None = None, strict: bool = False,
             categories: str = "boats") -> list[str]:
    """All checks, no scoring. Returns the warnings; raises :class:`InputError` with all problems."""
    sub, ds, _ = _prepare(submission, dataset=dataset, split=split, data_root=data_root, gt_file=gt_file,
                          max_bytes=max_bytes, gt=gt, strict=strict, categories=categories)
    _, warnings = resolve(sub, ds)
    return list(ds.warnings) + list(sub.warnings) + warnings


@gc_paused
def evaluate(submission, *, dataset: str | None = None, split: str | None = None, data_root=None,
             gt_file=None, engine: str = "fast", progress: bool = False, max_bytes: int = DEFAULT_MAX_BYTES,
             gt: Dataset | None = None, breakdowns: bool = True, details: dict | None = None,
             strict: bool = False, categories: str = "boats") -> dict:
    """Score ``submission`` (a path, or the file's bytes) -> the results object (docs/evaluation.md).

    ``dataset``/``split`` default to the submission's own and must agree with it; the ground truth
    comes from ``gt`` (an already loaded :class:`Dataset`), ``gt_file``, or the data root.
    ``engine``: tracking metrics by ``"fast"`` (boatbench's) or ``"trackeval"`` (the reference).
    ``details``: a dict that receives the pooled per-box :class:`~boatbench.scoring.yaw_metrics.YawStats`
    (key ``yaw_stats``) and ``count_missing``, for plots, and the per-video statistics
    (``video_yaw_stats``: name -> YawStats; task tracking also ``video_tracking_stats``: name ->
    TrackEval-style (HOTA, CLEAR, Identity) dicts), for :mod:`boatbench.scoring.intervals`
    (``None``: not kept).
    """
    if engine not in ENGINES:
        raise InputError(f'unknown engine "{engine}" (expected one of {", ".join(ENGINES)})', pointer="--engine")
    sub, ds, digest = _prepare(submission, dataset=dataset, split=split, data_root=data_root, gt_file=gt_file,
                               max_bytes=max_bytes, gt=gt, strict=strict, categories=categories)
    gt_index = GtIndex.build(ds)
    resolved, warnings = resolve(sub, ds, gt_index)
    hulls = hull_symmetry(ds, data_root, gt_file) if breakdowns and gt is None else None
    scored = score(sub, ds, engine=engine, progress=progress, resolved=resolved, breakdowns=breakdowns,
                   details=details, gt=gt_index, hulls=hulls)
    result = {
        "boatbench": __version__,
        "dataset": ds.dataset,
        "split": ds.split,
        "task": sub.task,
        "method": _plain(sub.method) if sub.method else {},
        "gt_sha256": digest or gt_fingerprint(ds, gt_file) or _dataset_digest(ds),
        "submission_sha256": sub.sha256,
        "metrics": scored["metrics"],
        "per_video": scored["per_video"],
        "warnings": list(ds.warnings) + list(sub.warnings) + warnings,
    }
    if "breakdowns" in scored:
        result["breakdowns"] = scored["breakdowns"]
    if sub.task == "tracking":
        result["engine"] = engine
    return result


def _dataset_digest(ds: Dataset) -> str:
    """sha256 over the arrays of an in-memory ground truth (when it came from no file)."""
    h = hashlib.sha256()
    for name in sorted(ds.videos):
        b = ds.videos[name].boxes
        h.update(name.encode() + b"\0")
        for a in (ds.videos[name].frames.frame_index, b.frame, b.track_id, b.bbox, b.yaw, b.ignore, b.ann_id):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()
