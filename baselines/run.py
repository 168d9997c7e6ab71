"""Run the bundled baselines on a split and write one submission per method and task.

``run_methods(methods, dataset, split, task, out_dir)`` writes ``out_dir/<task>/<method>.json``
(docs/evaluation.md, Submission formats), valid for ``boatbench evaluate``:

* ``task="yaw"``: the ground-truth boxes (tracks = ground-truth track ids); one prediction per
  labelled box, keyed by ``annotation_id`` (or ``video``/``frame``/``track_id`` in layouts without ids).
* ``task="tracking"``: public detections (or ``det_dir``) -> a tracker of ``tracking.TRACKERS``
  (``tracker``, default ByteTrack) -> the yaw method on every tracked box.

``boxes`` picks what the yaw task crops (``box_noise.YAW_BOXES``): ``gt`` (default), ``jittered``
(ground truth with the detector noise measured on the train split's public detections) or
``detections`` (public detections matched to the ground truth at IoU >= 0.5).

Methods: ``hyperposepdf`` and ``implicitpdf`` (single image; ``hyperposepdf-marginal-mode``: the
yaw marginal's mode instead of the refined SO(3) mode), ``mode-running-mean``,
``distribution-running-mean`` and ``distribution-running-mean-paper`` (HyperPosePDF + temporal
aggregation along each track: the shipped filter, and the paper's equations alone), ``flip-vote``,
``flip-vote-offline``, ``hmm-filter`` and ``hmm-smoother`` (:mod:`boatbench.baselines.aggregate`,
:mod:`boatbench.baselines.hmm`), ``hmm-filter-trajectory`` and ``hmm-smoother-trajectory`` (the HMM
with the heading the track's motion on the sea plane points to as a second cue), and ``trajectory``
(heading from the track's motion on the sea plane alone). Timings of the run go to ``out_dir/run_info.json``, with, on the yaw task, each temporal
method's fixed and broken boxes against ``hyperposepdf`` (:mod:`boatbench.baselines.temporal_gain`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import orjson

from boatbench.errors import InputError
from boatbench.records import TASKS
from boatbench.scoring.per_video import by_video

METHODS = {
    "hyperposepdf": {"model": "hyperposepdf", "description":
                     "HyperPosePDF (Hoefer et al. 2023): a small ResNet hypernetwork predicts an implicit "
                     "network over SO(3); yaw = refined mode, yaw_probs = the grid distribution's yaw marginal."},
    "implicitpdf": {"model": "implicitpdf", "description":
                    "Implicit-PDF (Murphy et al. 2021) with a small ResNet; yaw = refined mode, "
                    "yaw_probs = yaw marginal."},
    "hyperposepdf-marginal-mode": {"model": "hyperposepdf", "description":
                                   "HyperPosePDF, single image, yaw = the mode of its yaw marginal (as the "
                                   "running means report), not the refined SO(3) mode: the single-image "
                                   "reference that isolates what time adds."},
    "mode-running-mean": {"model": "hyperposepdf", "description":
                          "HyperPosePDF modes, circular mean of the last 3 per track."},
    "distribution-running-mean": {"model": "hyperposepdf", "description":
                                  "HyperPosePDF distributions aggregated along each track (Kiefer et al.): "
                                  "prediction P_k + Delta over the last 3 transitions, observations more "
                                  "than 90 deg from the prediction rejected; extensions: product fusion, "
                                  "re-initialisation after 3 rejections, log-linear pooling."},
    "distribution-running-mean-paper": {"model": "hyperposepdf", "description":
                                        "The paper's equations only: prediction P_k + Delta from the last 3 "
                                        "transitions of the network's distributions, an observation more than "
                                        "90 deg from the prediction rejected (the prediction reported instead); "
                                        "no fusion, no re-initialisation, no pooling."},
    "flip-vote": {"model": "hyperposepdf", "description":
                  "HyperPosePDF refined yaw, turned by 180 deg when more than half of the last 5 single-image "
                  "yaws of the track are more than 90 deg away from it (causal)."},
    "flip-vote-offline": {"model": "hyperposepdf", "description":
                          "HyperPosePDF refined yaw, turned by 180 deg when more than half of the track's other "
                          "single-image yaws are more than 90 deg away from it (offline: uses later frames)."},
    "hmm-filter": {"model": "hyperposepdf", "description":
                   "Causal forward filter of an HMM over the 72 yaw bins: emissions the tempered HyperPosePDF "
                   "distributions, transitions drift, turns and rare 180 deg changes."},
    "hmm-smoother": {"model": "hyperposepdf", "description":
                     "Offline forward-backward smoother of the yaw-bin HMM of hmm-filter (uses later frames)."},
    "hmm-filter-trajectory": {"model": "hyperposepdf", "description":
                              "hmm-filter with a second cue in every emission: the heading the box's motion on "
                              "the sea plane points to (over the last 15 frames), its part across the line of "
                              "sight trusted more than its part along it."},
    "hmm-smoother-trajectory": {"model": "hyperposepdf", "description":
                                "hmm-smoother with the sea-plane motion cue of hmm-filter-trajectory (motion "
                                "over the 15 frames before and after; uses later frames)."},
    "trajectory": {"model": None, "description":
                   "Heading from constant-velocity motion of the box bottom centre on the sea plane "
                   "(last 3 positions), converted to camera-relative yaw."},
}


#: Methods that read one image per box (the others aggregate along the track).
SINGLE_IMAGE = ("hyperposepdf", "implicitpdf", "hyperposepdf-marginal-mode")


def _platform_checkpoint(model_name: str, dataset: str) -> Path:
    from boatbench.baselines.checkpoint import default_checkpoint
    from boatbench.dataset.registry import spec

    p = default_checkpoint(model_name, dataset)
    if p.exists():
        return p
    platform = spec(dataset).platform
    alt = default_checkpoint(model_name, "synth-usv" if platform == "usv" else "synth-uav")
    if alt.exists():
        return alt
    raise InputError(f"no checkpoint of {model_name} for dataset {dataset!r}; train one with "
                     f"`boatbench baseline train --method {model_name} --dataset {dataset}` or pass --checkpoint",
                     file=str(p))


class _Models:
    """Loads each model once and caches its predictions per crop set."""

    def __init__(self, dataset: str, checkpoints: dict | None, progress: bool, hmm_choice: str = "accurate"):
        self.dataset = dataset
        self.hmm_choice = hmm_choice
        self.checkpoints = checkpoints or {}
        self.progress = progress
        self.loaded = {}
        self.preds = {}
        self.seconds = {}

    def get(self, name: str):
        if name not in self.loaded:
            from boatbench.baselines.checkpoint import load_checkpoint
            from boatbench.baselines.models import set_threads

            set_threads()
            path = self.checkpoints.get(name) or _platform_checkpoint(name, self.dataset)
            self.loaded[name] = load_checkpoint(path, expect_method=name)
        return self.loaded[name]

    def crop_config(self, name: str) -> dict:
        return self.get(name)[1]["data"]

    def predict(self, name: str, key: str, crops: np.ndarray, views: np.ndarray) -> dict:
        if (name, key) not in self.preds:
            from tqdm import tqdm

            from boatbench.baselines.models import predict

            model, cfg, _ = self.get(name)
            ev = cfg.get("eval", {})
            t = time.time()
            with tqdm(total=len(crops), desc=f"{name}", unit="crop", disable=not self.progress, leave=False) as bar:
                self.preds[(name, key)] = predict(model, crops, views=views, yaw_bins=int(ev.get("yaw_bins", 72)),
                                                  refine_steps=int(ev.get("refine_steps", 10)), progress=bar)
            self.seconds[(name, key)] = time.time() - t
        return self.preds[(name, key)]


def _round_probs(p: np.ndarray) -> list:
    q = np.round(p / p.sum(), 6)
    return q.tolist()


def _method_outputs(method: str, cs, videos: dict, models: _Models, key: str, drm_params=None):
    """Per crop-set row: yaw (N,) degrees and yaw_probs (N, B) or None."""
    from boatbench.baselines import aggregate
    from boatbench.baselines.trajectory import trajectory_yaw

    if method == "trajectory":
        (yaw,) = by_video(cs.video, lambda name, frame, track, bbox: (trajectory_yaw(videos[name], frame, track, bbox),),
                          cs.frame, cs.track_id, cs.bbox, start=(np.zeros(len(cs)),))
        return yaw, None
    pred = models.predict(METHODS[method]["model"], key, cs.crops, cs.view)
    if method in ("hyperposepdf", "implicitpdf"):
        return pred["yaw"], pred["yaw_probs"]
    if method == "hyperposepdf-marginal-mode":
        return aggregate.distribution_mode_deg(pred["yaw_probs"]), pred["yaw_probs"]
    params = drm_params if method.startswith("distribution-running-mean") else temporal_params(method, models)[0]
    motion = (sea_motion(cs.video, cs.frame, cs.track_id, cs.bbox, videos, causal=sea_motion_is_causal(method))
              if method in WITH_SEA_MOTION else None)
    return temporal_outputs(cs.video, cs.frame, cs.track_id, pred["yaw_probs"], pred["yaw"], method, params, motion)


#: The HMM methods that add the sea-plane motion's heading evidence, and the HMM each one runs.
WITH_SEA_MOTION = {"hmm-filter-trajectory": "hmm-filter", "hmm-smoother-trajectory": "hmm-smoother"}
#: Frames of the track on each side (the filter: before only) that a box's sea-plane velocity is fitted on.
SEA_MOTION_WINDOW = 15


def sea_motion(video, frame, track, bbox, videos: dict, causal: bool):
    """Every box's velocity on the sea plane relative to the line of sight
    (:func:`boatbench.baselines.trajectory.line_of_sight_velocity` over ``SEA_MOTION_WINDOW`` frames),
    each video on its own: -> ``trajectory.SeaMotion`` aligned with the input rows."""
    from boatbench.baselines.trajectory import SeaMotion, line_of_sight_velocity

    def one(name, f, t, b):
        m = line_of_sight_velocity(videos[name], f, t, b, window=SEA_MOTION_WINDOW, causal=causal)
        return m.lateral, m.radial, m.bearing, m.camera_heading

    n = len(frame)
    return SeaMotion(*by_video(video, one, frame, track, bbox, start=tuple(np.zeros(n) for _ in range(4))))


def sea_motion_is_causal(method: str) -> bool:
    """Whether a ``WITH_SEA_MOTION`` method's velocities may use only earlier frames (the filter)."""
    return WITH_SEA_MOTION[method] == "hmm-filter"


def temporal_outputs(video, frame, track, probs, yaw, method: str, params=None, motion=None):
    """Any temporal ``method`` over boxes of several videos, as ``run_methods`` computes it:
    :func:`aggregate_per_video`, and for the ``WITH_SEA_MOTION`` methods first the heading evidence
    of ``motion`` (the rows' ``trajectory.SeaMotion``, causal for the filter:
    :func:`sea_motion_is_causal`) multiplied into the emissions (``hmm.with_evidence``)."""
    if method in WITH_SEA_MOTION:
        from boatbench.baselines import hmm
        from boatbench.baselines.trajectory import heading_log_weights

        params = params or hmm.HMMParams()
        w = heading_log_weights(motion, probs.shape[1], params.evidence_lateral, params.evidence_radial,
                                params.evidence_speed)
        probs, method = hmm.with_evidence(probs, w, params), WITH_SEA_MOTION[method]
    return aggregate_per_video(video, frame, track, probs, yaw, method, params)


def aggregate_per_video(video, frame, track, probs, yaw, method: str, params=None):
    """A temporal ``method`` over boxes of several videos, each video on its own
    (``aggregate.aggregate_boxes``), as ``run_methods`` does: -> (yaw (N,) degrees, probs (N, B) or
    None for ``mode-running-mean``), aligned with the input rows."""
    from boatbench.baselines import aggregate

    def aggregated(_name, f, t, p, y):
        p_out, y_out = aggregate.aggregate_boxes(f, t, p, y, method, params=params)
        return y_out, p_out

    out_yaw, out_probs = by_video(video, aggregated, frame, track, probs, yaw, start=(yaw, probs))
    return out_yaw, (None if method == "mode-running-mean" else out_probs)


def temporal_params(method: str, models: "_Models"):
    """(parameters, where they come from) of a flip vote or HMM method; (None, "") for the others."""
    if method.startswith("hmm-"):
        from boatbench.baselines.hmm import load_fitted

        return load_fitted(METHODS[method]["model"], models.dataset, method, models.hmm_choice)
    return None, ""


def _gains(cs, outputs: dict, models: "_Models", key: str) -> dict:
    """Fixed / broken labelled boxes of each temporal method against ``hyperposepdf`` (the yaw task)."""
    from boatbench.baselines.temporal_gain import gain_against_single_image

    lab = np.flatnonzero(cs.labelled)
    temporal = [m for m in outputs if METHODS[m]["model"] == "hyperposepdf" and m not in SINGLE_IMAGE]
    if not temporal or not len(lab):
        return {}
    single = models.predict("hyperposepdf", key, cs.crops, cs.view)["yaw"]
    track = np.char.add(cs.video[lab].astype(str), np.char.add("/", cs.track_id[lab].astype(str)))
    return {m: gain_against_single_image(cs.yaw[lab], single[lab], outputs[m][lab], track) for m in temporal}


def _submission(ds, task: str, method: str, cs, yaw, probs, yaw_bins: int, scores=None, note: str = "") -> dict:
    preds = []
    rows = np.flatnonzero(cs.labelled) if task == "yaw" else np.arange(len(cs))
    for r in rows:
        if task == "yaw":
            e = ({"annotation_id": int(cs.ann_id[r])} if cs.ann_id[r] >= 0 else
                 {"video": str(cs.video[r]), "frame": int(cs.frame[r]), "track_id": int(cs.track_id[r])})
        else:
            e = {"video": str(cs.video[r]), "frame": int(cs.frame[r]), "track_id": int(cs.track_id[r]),
                 "bbox": [round(float(v), 2) for v in cs.bbox[r]]}
            if scores is not None:
                e["score"] = round(float(scores[r]), 4)
        e["yaw"] = round(float(yaw[r]), 3)
        if probs is not None:
            e["yaw_probs"] = _round_probs(probs[r])
        preds.append(e)
    sub = {"dataset": ds.dataset, "split": ds.split, "task": task,
           "method": {"name": method, "description": METHODS[method]["description"] + note},
           "predictions": preds}
    if probs is not None:
        sub["yaw_bins"] = int(yaw_bins)
    return sub


def run_methods(methods, dataset: str, split: str, task: str, out_dir, data_root=None, progress: bool = False,
                checkpoints: dict | None = None, det_dir=None, drm_params=None, info: dict | None = None,
                tracker: str = "bytetrack", boxes: str = "gt", hmm_choice: str = "accurate") -> list[Path]:
    """Write ``out_dir/<task>/<method>.json`` for every method and task ("yaw", "tracking" or "all").

    ``checkpoints``: optional {model name: checkpoint path} overriding the shipped ones;
    ``det_dir``: MOTChallenge detection files to track instead of the public detections;
    ``info``: a dict that receives timings (also written to ``out_dir/run_info.json``);
    ``tracker``: a key of ``tracking.TRACKERS`` for the tracking task;
    ``boxes``: the yaw task's boxes, one of ``box_noise.YAW_BOXES``.
    """
    from boatbench.baselines.box_noise import YAW_BOXES
    from boatbench.baselines.crops import cache_folder, crop_dataset
    from boatbench.baselines.tracking import TRACKERS, check_tracker, load_detections, track_dataset
    from boatbench.dataset.registry import load_split
    from boatbench.dataset.root import data_root_for

    methods = list(methods or METHODS)
    for m in methods:
        if m not in METHODS:
            raise InputError(f'unknown method "{m}" (expected one of {", ".join(METHODS)})', pointer="method")
    tasks = list(TASKS) if task == "all" else [task]
    for t in tasks:
        if t not in TASKS:
            raise InputError(f'unknown task "{t}" (expected yaw, tracking or all)', pointer="task")
    tracker = check_tracker(tracker)
    if boxes not in YAW_BOXES:
        raise InputError(f'unknown boxes "{boxes}" (expected one of {", ".join(YAW_BOXES)})', pointer="boxes")
    from boatbench.baselines.hmm import CHOICES

    if hmm_choice not in CHOICES:
        raise InputError(f'unknown HMM choice "{hmm_choice}" (expected {" or ".join(CHOICES)})', pointer="hmm_choice")
    root = data_root_for(dataset, data_root)
    t0 = time.time()
    ds = load_split(dataset, split, data_root=root)
    models = _Models(dataset, checkpoints, progress, hmm_choice)
    needs_model = [METHODS[m]["model"] for m in methods if METHODS[m]["model"]]
    crop_cfg = models.crop_config(needs_model[0]) if needs_model else {"crop_size": 64, "margin": 0.25,
                                                                       "default_pitch": 30.0}
    out_dir = Path(out_dir)
    written = []
    info = {} if info is None else info
    info.update({"dataset": dataset, "split": split, "methods": {}, "boxes": {}, "tracker": tracker,
                 "yaw_boxes": boxes})
    for t in tasks:
        ts = time.time()
        if t == "yaw":
            boxes_of, scores, note = None, None, ""
            if boxes != "gt":
                chosen = _yaw_task_boxes(ds, boxes, split, root, det_dir, info)
                boxes_of = lambda v, ch=chosen: ch[v.name]  # noqa: E731
                note = f" Boxes: {boxes} (docs/baselines.md, yaw on detector boxes)."
        else:
            tracked = track_dataset(ds, load_detections(ds, split, root, det_dir), progress=progress,
                                    tracker=tracker)
            boxes_of = lambda v, tr=tracked: tr[v.name]  # noqa: E731
            note = f" Tracks: {TRACKERS[tracker].label} on the {'given' if det_dir else 'public'} detections."
        info.setdefault("tracking_seconds", {})[t] = round(time.time() - ts, 2)
        tc = time.time()
        cs = crop_dataset(ds, boxes_of=boxes_of, size=crop_cfg["crop_size"], margin=crop_cfg["margin"],
                          cache_dir=cache_folder(root), default_pitch=crop_cfg["default_pitch"],
                          progress=progress)
        info.setdefault("crop_seconds", {})[t] = round(time.time() - tc, 2)
        info["boxes"][t] = len(cs)
        if t == "tracking":
            # Track boxes are unlabelled; every one is an output box.
            scores = np.concatenate([tracked[n].extra.get("score", np.ones(len(tracked[n])))
                                     for n in ds.videos if len(tracked[n])]) if len(cs) else np.zeros(0)
        (out_dir / t).mkdir(parents=True, exist_ok=True)
        yaws = {}
        for m in methods:
            tm = time.time()
            yaw, probs = _method_outputs(m, cs, ds.videos, models, t, drm_params)
            yaws[m] = yaw
            source = temporal_params(m, models)[1]
            if source:
                note_m = f" Parameters: {source}."
                info.setdefault("parameters", {})[m] = source
            bins = probs.shape[1] if probs is not None else 72
            sub = _submission(ds, t, m, cs, yaw, probs, bins, scores, note + (note_m if source else ""))
            path = out_dir / t / f"{m}.json"
            path.write_bytes(orjson.dumps(sub))
            written.append(path)
            info["methods"][f"{t}/{m}"] = round(time.time() - tm, 2)
        if t == "yaw":
            info.setdefault("against_single_image", {}).update(_gains(cs, yaws, models, t))
    info["model_seconds"] = {f"{k[1]}/{k[0]}": round(v, 2) for k, v in models.seconds.items()}
    info["total_seconds"] = round(time.time() - t0, 2)
    (out_dir / "run_info.json").write_text(orjson.dumps(info, option=orjson.OPT_INDENT_2).decode())
    return written


def yaw_task_inputs(dataset: str, split: str, data_root=None, model: str = "hyperposepdf",
                    checkpoints: dict | None = None, progress: bool = False) -> dict:
    """What the temporal methods of ``run_methods``' yaw task (ground-truth boxes) start from, for
    every box of the split (unlabelled and ignored boxes too: they are frames of the tracks):
    arrays ``video``, ``frame``, ``track`` (ground-truth track id), ``labelled`` (the boxes the yaw
    task scores), ``truth`` (degrees; NaN where not labelled), the single image's ``yaw``
    (refined mode, degrees) and ``probs`` (N, B) of ``model``, and the sea-plane motion of
    :func:`sea_motion` (``lateral``, ``radial`` m/s over the frames before and after,
    ``lateral_causal``, ``radial_causal`` over the frames before, ``bearing``, ``camera_heading``
    degrees), in the crop set's order."""
    from boatbench.baselines.crops import cache_folder, crop_dataset
    from boatbench.dataset.registry import load_split
    from boatbench.dataset.root import data_root_for

    root = data_root_for(dataset, data_root)
    ds = load_split(dataset, split, data_root=root)
    models = _Models(dataset, checkpoints, progress)
    cfg = models.crop_config(model)
    cs = crop_dataset(ds, size=cfg["crop_size"], margin=cfg["margin"], cache_dir=cache_folder(root),
                      default_pitch=cfg["default_pitch"], progress=progress)
    pred = models.predict(model, "yaw", cs.crops, cs.view)
    labelled = np.asarray(cs.labelled, dtype=bool)
    offline = sea_motion(cs.video, cs.frame, cs.track_id, cs.bbox, ds.videos, causal=False)
    causal = sea_motion(cs.video, cs.frame, cs.track_id, cs.bbox, ds.videos, causal=True)
    return {"video": np.asarray(cs.video).astype(str), "frame": np.asarray(cs.frame, dtype=np.int64),
            "track": np.asarray(cs.track_id, dtype=np.int64), "labelled": labelled,
            "truth": np.where(labelled, np.asarray(cs.yaw, dtype=np.float64), np.nan),
            "yaw": np.asarray(pred["yaw"], dtype=np.float64), "probs": np.asarray(pred["yaw_probs"], dtype=np.float64),
            "lateral": offline.lateral, "radial": offline.radial, "lateral_causal": causal.lateral,
            "radial_causal": causal.radial, "bearing": offline.bearing, "camera_heading": offline.camera_heading}


def cached_yaw_task_inputs(cache, dataset: str, split: str, data_root=None, model: str = "hyperposepdf") -> dict:
    """:func:`yaw_task_inputs` sorted by (video, track, frame), kept in the ``.npz`` file ``cache``
    once computed (computed again when the file predates a key this function now returns)."""
    cache = Path(cache)
    d: dict = {}
    if cache.is_file():
        with np.load(cache) as z:
            d = {k: z[k] for k in z.files}
    if "lateral" not in d:                      # absent, or kept before the sea-plane motion was
        d = yaw_task_inputs(dataset, split, data_root=data_root, model=model)
        order = np.lexsort((d["frame"], d["track"], d["video"]))
        d = {k: v[order] for k, v in d.items()}
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(cache, **d)
    return d


def _yaw_task_boxes(ds, boxes: str, split: str, root, det_dir, info: dict) -> dict:
    """The yaw task's boxes per video for protocol ``boxes`` != "gt" (``box_noise``); the noise
    model (``jittered``) is measured on the train split's public detections, or on ``det_dir``'s
    detections of this split when given."""
    from boatbench.baselines.box_noise import measure_detector_noise, yaw_task_boxes
    from boatbench.baselines.tracking import load_detections
    from boatbench.dataset.registry import load_split

    if boxes == "detections":
        chosen = yaw_task_boxes(ds, boxes, detections=load_detections(ds, split, root, det_dir))
    else:
        if det_dir is None:
            ref = load_split(ds.dataset, "train", data_root=root)
            noise = measure_detector_noise(ref, load_detections(ref, "train", root))
        else:
            noise = measure_detector_noise(ds, load_detections(ds, split, root, det_dir))
        info["detector_noise"] = noise.as_dict()
        chosen = yaw_task_boxes(ds, boxes, noise=noise)
    n_lab = sum(int(v.boxes.labelled.sum()) for v in ds.videos.values())
    n_kept = sum(int(b.labelled.sum()) for b in chosen.values())
    info["yaw_boxes_labelled"] = {"predicted": n_kept, "labelled": n_lab}
    return chosen
