"""Fit the temporal baselines (motion on train, the grid on val), measure them against the single image, store both.

Per dataset, on exactly what ``baseline run``'s temporal methods see (the shipped HyperPosePDF
checkpoint's predictions on every ground-truth box of the yaw task, unlabelled frames of a track
included: ``boatbench.baselines.run.yaw_task_inputs``), so that a measured row equals the
``against_single_image`` of ``baseline run``'s ``run_info.json``:

1. **fit**: the HMM's motion (``drift_deg``, ``turn_prob``, ``turn_deg``) by maximum likelihood
   on the ground-truth yaw changes of consecutive labelled train frames
   (:func:`boatbench.baselines.hmm.fit_motion`); a ``motion_scale`` of both standard deviations
   (the motion of the ground truth is far tighter than what a model's errors need: the best
   scales are 4-16), the emission ``temperature``, ``floor``, ``flip_prob`` and the decision's
   ``switch_mass`` by a grid (:data:`GRID`) on the ``--grid-split`` (default val: the shipped
   checkpoints learn their train split by heart, so train predictions say nothing about the
   errors time must fix), separately for ``hmm-smoother`` and ``hmm-filter``: the point of highest
   acc30 (``--max-broken PCT``: among the points that break at most PCT % of the boxes the single
   image has right). Beside it, a **2-fold cross-validation over the grid split's videos** (the
   grid chosen on one half of the videos, scored on the other, both ways, pooled): the honest
   figure for that split, since the chosen point's own figure there is in-sample. Written to
   ``baselines/checkpoints/temporal-hyperposepdf-<dataset>.json`` with the whole grid, the data
   and the checkpoint it was fitted on. ``hmm-smoother-trajectory`` and ``hmm-filter-trajectory``
   (the HMM with the sea-plane motion's heading evidence) take the :data:`TOP_POINTS` best
   posteriors of their HMM and choose ``evidence_lateral``, ``evidence_radial``
   (:data:`EVIDENCE_GRID`) and ``switch_mass`` by the same rule;
2. **measure** (``--splits``, default val and test): every temporal method of ``baseline run``
   against ``hyperposepdf`` (:mod:`boatbench.baselines.temporal_gain`: fixed / broken boxes,
   consensus ceiling, share of it reached), and where the distribution running mean breaks boxes
   (:func:`drm_lag`), stored as ``results/temporal/<split>-<dataset>.json`` (stamped with the
   generator version; ``results_store``);
3. **docs**: with ``--docs``, every stored-record table of the docs regenerated
   (``scripts/docs_tables.py``; this script's is ``temporal`` in docs/baselines.md).

Usage (the whole thing, both datasets; train, val and test must be on disk)::

    python scripts/fit_temporal.py --data-root DIR --docs
    python scripts/fit_temporal.py --data-root DIR --datasets synth-uav --splits val --docs
    python scripts/fit_temporal.py --no-fit --no-measure --docs       # the tables from the store

Test is never used for fitting.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))

DATASETS = ("synth-uav", "synth-usv")
MODEL = "hyperposepdf"
#: The temporal methods measured, in table order; ``hyperposepdf`` is the reference.
METHODS = ("mode-running-mean", "distribution-running-mean-paper", "distribution-running-mean", "flip-vote",
           "hmm-filter", "hmm-filter-trajectory", "flip-vote-offline", "hmm-smoother", "hmm-smoother-trajectory")
#: Motion scale, emission, flip and decision grid of the fit (180 posteriors a method, 4 decisions each).
GRID = {"motion_scale": (1.0, 4.0, 8.0, 16.0, 32.0), "temperature": (0.02, 0.05, 0.1, 0.25, 0.5, 1.0),
        "floor": (0.01, 0.1), "flip_prob": (1e-3, 1e-2, 3e-2), "switch_mass": (0.1, 0.2, 0.4, 1.0)}
#: Weights of the sea-plane motion's heading evidence (``hmm-*-trajectory``), on top of the
#: :data:`TOP_POINTS` best posteriors of the HMM without it.
EVIDENCE_GRID = {"evidence_lateral": (0.0, 0.01, 0.02, 0.05, 0.1, 0.2),
                 "evidence_radial": (0.0, 0.01, 0.02, 0.05, 0.1, 0.2)}
TOP_POINTS = 2
#: The bound (% of the single image's right boxes) of the second choice stored beside the shipped
#: one: the most accurate grid point that breaks at most this many (``bounded`` in the fitted file).
BROKEN_BOUND = 2.0
#: Folds of the cross-validation over the grid split's videos.
CV_FOLDS = 2
LAG_FRAMES = 4


def single_image_split(dataset: str, split: str, data_root, runs: Path) -> dict:
    """What ``baseline run``'s temporal methods see on the split's yaw task
    (:func:`boatbench.baselines.run.yaw_task_inputs`: every box, the unlabelled and ignored ones
    too, with the single image's predictions), sorted by (video, track, frame), plus
    ``predictions_sha256``. Kept in ``runs/<dataset>-<split>/single-image-inputs.npz`` once computed."""
    from boatbench.baselines.run import cached_yaw_task_inputs

    d = cached_yaw_task_inputs(runs / f"{dataset}-{split}" / "single-image-inputs.npz", dataset, split,
                               data_root=data_root, model=MODEL)
    h = hashlib.sha256()
    for k in ("yaw", "probs"):
        h.update(np.ascontiguousarray(d[k]).tobytes())
    return {**d, "predictions_sha256": h.hexdigest()}


def labelled_tracks(dataset: str, split: str, data_root) -> dict:
    """The split's labelled boxes (no predictions): arrays ``video``, ``track``, ``frame``, ``truth``
    (degrees), sorted by (video, track, frame); what the motion is fitted on."""
    from boatbench.dataset.registry import load_split

    rows = []
    for v in load_split(dataset, split, data_root=data_root):
        b = v.boxes
        lab = b.labelled
        rows += [(v.name, int(t), int(f), float(y)) for t, f, y in zip(b.track_id[lab], b.frame[lab], b.yaw[lab])]
    rows.sort()
    return {"video": np.array([r[0] for r in rows]), "track": np.array([r[1] for r in rows], dtype=np.int64),
            "frame": np.array([r[2] for r in rows], dtype=np.int64), "truth": np.array([r[3] for r in rows])}


def _track_key(d: dict) -> np.ndarray:
    return np.char.add(d["video"].astype(str), np.char.add("/", d["track"].astype(str)))


def aggregated(d: dict, method: str, params=None, probs: bool = False):
    """The method's yaw (degrees) on every box of ``d``, as ``baseline run`` computes it
    (``run.aggregate_per_video``; the ``hmm-*-trajectory`` methods with ``d``'s sea-plane motion);
    with ``probs`` its distributions (N, B) instead."""
    from boatbench.baselines.run import WITH_SEA_MOTION, sea_motion_is_causal, temporal_outputs
    from boatbench.baselines.trajectory import SeaMotion

    motion = None
    if method in WITH_SEA_MOTION:
        tail = "_causal" if sea_motion_is_causal(method) else ""
        motion = SeaMotion(d["lateral" + tail], d["radial" + tail], d["bearing"], d["camera_heading"])
    yaw, p = temporal_outputs(d["video"], d["frame"], d["track"], d["probs"], d["yaw"], method, params, motion)
    return p if probs else yaw


def gain(d: dict, yaw: np.ndarray) -> dict:
    from boatbench.baselines.temporal_gain import gain_against_single_image

    lab = d["labelled"]
    return gain_against_single_image(d["truth"][lab], d["yaw"][lab], np.asarray(yaw)[lab], _track_key(d)[lab])


def motion_steps(d: dict) -> np.ndarray:
    """Ground-truth yaw changes (degrees) between labelled frames one apart in the same track."""
    from boatbench.angles import wrap_deg_signed

    same = (d["video"][1:] == d["video"][:-1]) & (d["track"][1:] == d["track"][:-1]) & (np.diff(d["frame"]) == 1)
    same &= np.isfinite(d["truth"][1:]) & np.isfinite(d["truth"][:-1])
    return wrap_deg_signed(d["truth"][1:] - d["truth"][:-1])[same]


def choose(grid: list[dict], max_broken: float | None = None) -> dict:
    """The grid point of highest acc30 (ties: the one breaking fewer boxes); with ``max_broken``,
    among the points breaking at most that share (%) of the single image's right boxes (the least
    breaking point if none does)."""
    ok = [r for r in grid if max_broken is None or r["broken_share"] <= max_broken]
    if not ok:
        return min(grid, key=lambda r: (r["broken_share"], -r["acc30"]))
    return max(ok, key=lambda r: (r["acc30"], -r["broken_share"]))


def video_folds(videos: np.ndarray, k: int = CV_FOLDS) -> np.ndarray:
    """Fold number (N,) of every box: the split's videos in name order dealt to ``k`` folds in turn."""
    names = np.unique(videos)
    fold_of = {v: i % k for i, v in enumerate(names)}
    return np.array([fold_of[v] for v in videos], dtype=np.int64)


def cross_validated(d: dict, points: list[dict], yaws: list[np.ndarray], max_broken: float | None) -> dict:
    """k-fold cross-validation over videos of a grid: per fold, the point chosen (:func:`choose`) on
    the other folds' boxes, its yaw on this fold's; the gain of the pooled yaw, with the points chosen."""
    fold = video_folds(d["video"])
    yaw = np.empty_like(d["yaw"])
    chosen = []
    for k in range(int(fold.max()) + 1):
        rest, here = fold != k, fold == k
        if not rest.any():                      # one video: nothing to choose on
            return {}
        sub = {key: d[key][rest] for key in ("video", "track", "truth", "yaw", "labelled")}
        scored = [{**pt, **{f: gain(sub, y[rest])[f] for f in ("acc30", "broken_share")}} for pt, y in zip(points, yaws)]
        best = choose(scored, max_broken)
        chosen.append({key: best[key] for key in points[0]})
        yaw[here] = yaws[scored.index(best)][here]
    return {**gain(d, yaw), "folds": int(fold.max()) + 1, "chosen_per_fold": chosen}


def fit(dataset: str, d: dict, grid_split: str = "train", g: dict | None = None,
        max_broken: float | None = None) -> dict:
    """The record of the fit: the motion by maximum likelihood on train ``d`` (labelled boxes,
    :func:`labelled_tracks`), the grid per method on ``g`` (the ``grid_split``'s
    :func:`single_image_split`; default ``d``, which then needs its predictions), the chosen
    point and a cross-validation of the choice over ``g``'s videos."""
    from boatbench.baselines import hmm
    from boatbench.baselines.checkpoint import default_checkpoint
    from boatbench.baselines.results_store import stamp

    motion = hmm.fit_motion(motion_steps(d))
    train, d = d, (d if g is None else g)
    base = {k: motion[k] for k in ("drift_deg", "turn_prob", "turn_deg")}

    def params_of(point: dict) -> "hmm.HMMParams":
        ms = point["motion_scale"]
        return hmm.HMMParams(drift_deg=ms * base["drift_deg"], turn_prob=base["turn_prob"], turn_deg=ms * base["turn_deg"],
                             **{k: v for k, v in point.items() if k != "motion_scale"})

    methods = {}
    hmm_points = [dict(zip(("motion_scale", "temperature", "floor", "flip_prob"), x)) for x in itertools.product(
        GRID["motion_scale"], GRID["temperature"], GRID["floor"], GRID["flip_prob"])]
    for method in ("hmm-smoother", "hmm-filter", "hmm-smoother-trajectory", "hmm-filter-trajectory"):
        rules = {"shipped": max_broken, "bounded": BROKEN_BOUND}
        candidates, base_of = hmm_points, {name: None for name in rules}     # None: every posterior
        if method.endswith("-trajectory"):          # the evidence weights over the best posteriors without them
            plain = methods[method.removesuffix("-trajectory")]["grid"]
            for name, bound in rules.items():       # each choice over the best plain posteriors of its own rule
                ranked = sorted(plain, key=lambda r: (bound is not None and r["broken_share"] > bound, -r["acc30"]))
                mine: list = []
                for r in ranked:
                    pt = {k: r[k] for k in hmm_points[0]}
                    if pt not in mine:
                        mine.append(pt)
                    if len(mine) == TOP_POINTS:
                        break
                base_of[name] = mine
            top = base_of["shipped"] + [pt for pt in base_of["bounded"] if pt not in base_of["shipped"]]
            candidates = [{**pt, **dict(zip(EVIDENCE_GRID, w))} for pt in top
                          for w in itertools.product(*EVIDENCE_GRID.values())]
        grid, yaws = [], []
        for point in candidates:
            params = params_of(point)
            post = aggregated(d, method, params, probs=True)     # the decision rule reuses one run's posteriors
            for sm in GRID["switch_mass"]:
                yaw = hmm.decide(post, d["yaw"], dataclasses.replace(params, switch_mass=sm))
                r = gain(d, yaw)
                grid.append({**point, "switch_mass": sm, "acc30": r["acc30"], "broken_share": r["broken_share"],
                             "fixed": r["fixed"], "broken": r["broken"]})
                yaws.append(yaw)
        keys = [*candidates[0], "switch_mass"]
        choice = {}
        for name, bound in rules.items():
            rows = [i for i, r in enumerate(grid) if base_of[name] is None
                    or {k: r[k] for k in hmm_points[0]} in base_of[name]]
            best = choose([grid[i] for i in rows], bound)
            choice[name] = {"params": params_of({k: best[k] for k in keys}).as_dict(), "chosen": best,
                            "cross_validated": cross_validated(d, [{k: grid[i][k] for k in keys} for i in rows],
                                                               [yaws[i] for i in rows], bound)}
        methods[method] = {**choice["shipped"], "bounded": {"max_broken": BROKEN_BOUND, **choice["bounded"]},
                           "grid": grid}
    ckpt = default_checkpoint(MODEL, dataset)
    rule = ("highest acc30" if max_broken is None else
            f"highest acc30 among the points that break at most {max_broken:g} % of the boxes the single image has right")
    return {"format": hmm.FITTED_FORMAT, "model": MODEL, "dataset": dataset, **stamp(),
            "checkpoint": ckpt.name, "checkpoint_sha256": hashlib.sha256(ckpt.read_bytes()).hexdigest(),
            "fitted_on": {"split": grid_split, "videos": int(len(np.unique(d["video"]))), "boxes": int(d["labelled"].sum()),
                          "predictions_sha256": d["predictions_sha256"], "max_broken": max_broken,
                          "motion": {"split": "train", "videos": int(len(np.unique(train["video"]))),
                                     "boxes": int(np.isfinite(train["truth"]).sum())}},
            "how": (f"motion: maximum likelihood on {motion['steps']} ground-truth yaw changes of consecutive "
                    "labelled train frames (hmm.fit_motion), both standard deviations then scaled by motion_scale; "
                    f"motion_scale, temperature, floor, flip_prob, switch_mass: the grid point of {rule} on "
                    f"{grid_split}; hmm-*-trajectory: evidence_lateral and evidence_radial (speed scale 1 m/s) by "
                    f"the same rule over the {TOP_POINTS} best posteriors of the HMM without them; cross_validated: "
                    f"the same choice made on {CV_FOLDS - 1} of {CV_FOLDS} folds of the {grid_split} videos and scored "
                    "on the last, pooled (for hmm-*-trajectory only the evidence weights and the switch mass are "
                    "chosen again per fold) (scripts/fit_temporal.py)"),
            "motion": motion, "methods": methods}


def drm_lag(d: dict) -> dict:
    """Where the distribution running mean breaks boxes: how many of its broken boxes lie within
    :data:`LAG_FRAMES` frames after a single-image error of the track (the lag of a filter that
    followed a run of wrong images and then rejects the right ones), for the shipped parameters
    (``return_after`` 0) and without the return (-1) or with it after one rejection (1)."""
    from boatbench.angles import yaw_error_deg
    from boatbench.baselines.aggregate import DRMParams

    lab = d["labelled"]                          # the scored boxes, still sorted by (video, track, frame)
    truth, frame = d["truth"][lab], d["frame"][lab]
    ok1 = yaw_error_deg(d["yaw"][lab], truth) <= 30.0
    key = _track_key(d)[lab]
    after_error = np.zeros(ok1.size, bool)
    for lag in range(1, LAG_FRAMES + 1):
        same = (key[lag:] == key[:-lag]) & (frame[lag:] - frame[:-lag] <= LAG_FRAMES)
        after_error[lag:] |= same & ~ok1[:-lag]
    out = {}
    for name, params in (("shipped (return after 0)", DRMParams()), ("no return", DRMParams(return_after=-1)),
                         ("return after 1", DRMParams(return_after=1))):
        yaw = aggregated(d, "distribution-running-mean", params)
        g = gain(d, yaw)
        broken = ok1 & ~(yaw_error_deg(yaw[lab], truth) <= 30.0)
        out[name] = {"acc30": g["acc30"], "fixed": g["fixed"], "broken": g["broken"],
                     "broken_after_image_error": int((broken & after_error).sum()),
                     "share_after_image_error": round(100.0 * int((broken & after_error).sum()) / max(g["broken"], 1), 1)}
    return out


def hmm_path(dataset: str) -> Path:
    from boatbench.baselines.hmm import fitted_path

    return fitted_path(MODEL, dataset)


def measure(dataset: str, split: str, d: dict) -> dict:
    """The record of one split: each method's gain against the single image, and the DRM's lag."""
    from boatbench.baselines.hmm import load_fitted
    from boatbench.baselines.results_store import stamp

    rows = {}
    fitted = json.loads(hmm_path(dataset).read_text()) if hmm_path(dataset).is_file() else None
    for m in METHODS:
        params, source = load_fitted(MODEL, dataset, m) if m.startswith("hmm-") else (None, "")
        rows[m] = {**gain(d, aggregated(d, m, params)), **({"parameters": source} if source else {})}
        if source.startswith("fitted on") and fitted is not None:
            rows[m]["fitted_on"] = fitted["fitted_on"]["split"]
            cv = fitted["methods"].get(m, {}).get("cross_validated")
            in_sample = rows[m]["fitted_on"] == split and fitted["fitted_on"].get("predictions_sha256") == d[
                "predictions_sha256"]
            if in_sample and cv:
                rows[m]["cross_validated"] = cv
            bounded = fitted["methods"].get(m, {}).get("bounded")
            if bounded:                              # the most accurate point within the bound on broken boxes
                from boatbench.baselines.hmm import HMMParams

                rows[m]["bounded"] = {**gain(d, aggregated(d, m, HMMParams(**bounded["params"]))),
                                      "max_broken": bounded["max_broken"],
                                      **({"cross_validated": bounded["cross_validated"]} if in_sample else {})}
    return {**stamp(), "dataset": dataset, "split": split, "reference": MODEL,
            "videos": int(len(np.unique(d["video"]))), "predictions_sha256": d["predictions_sha256"],
            "methods": rows, "drm_lag": drm_lag(d)}


# --- docs ----------------------------------------------------------------------------------------

LABELS = {"mode-running-mean": "`mode-running-mean`", "distribution-running-mean-paper":
          "`distribution-running-mean-paper`", "distribution-running-mean": "`distribution-running-mean`",
          "flip-vote": "`flip-vote` (causal)", "hmm-filter": "`hmm-filter` (causal)",
          "flip-vote-offline": "`flip-vote-offline`", "hmm-smoother": "`hmm-smoother`",
          "hmm-filter-trajectory": "`hmm-filter-trajectory` (causal)", "hmm-smoother-trajectory": "`hmm-smoother-trajectory`"}


def docs_block(store) -> str:
    """The Markdown between the markers: one table per stored split and dataset, then the fits."""
    from boatbench.baselines import results_store

    recs = results_store.load_records(Path(store) / "temporal")
    if not recs:
        from docs_tables import _missing

        return _missing("temporal", "python scripts/fit_temporal.py --data-root DIR --docs")
    parts = []
    for name in sorted(recs, key=lambda n: (recs[n]["dataset"], ("val", "test").index(recs[n]["split"])
                                              if recs[n]["split"] in ("val", "test") else 9, n)):
        r = recs[name]
        first = next(iter(r["methods"].values()))
        parts.append(f"{r['dataset']} {r['split']} (generator {r['generator']}, {r['videos']} videos, "
                     f"{first['boxes']} labelled boxes; `results/temporal/{name}.json`): single image "
                     f"{first['acc30_single']:.1f}, consensus ceiling {first['ceiling']:.1f} acc30 %"
                     + (f"; {first['right_in_mostly_wrong']} of the single image's right boxes "
                        f"({first['right_in_mostly_wrong_share']:.1f} %) lie in tracks it has mostly wrong, "
                        "which a per-track majority would break" if "right_in_mostly_wrong" in first else "")
                     + ".\n")
        parts.append("| method | acc30 % | fixed | broken (% of the single image's right boxes) | "
                     "share of the ceiling's gain |")
        parts.append("|---|--:|--:|--:|--:|")
        for m, g in sorted(r["methods"].items(), key=lambda kv: METHODS.index(kv[0]) if kv[0] in METHODS else 99):
            inside = f" (fitted on {r['split']}: in-sample)" if g.get("fitted_on") == r["split"] else ""
            rows = [(f"{LABELS.get(m, m)}{inside}", g)]
            if g.get("cross_validated"):
                cv = g["cross_validated"]
                rows.append((f"{LABELS.get(m, m)} ({cv['folds']}-fold cross-validated over the videos)", cv))
            if g.get("bounded"):
                b = g["bounded"]
                bound = f"chosen within {b['max_broken']:g} % broken on {g['fitted_on']}"
                rows.append((f"{LABELS.get(m, m)}, {bound}{inside}", b))
                if b.get("cross_validated"):
                    rows.append((f"{LABELS.get(m, m)}, {bound} ({b['cross_validated']['folds']}-fold "
                                 "cross-validated over the videos)", b["cross_validated"]))
            for label, x in rows:
                share = "–" if x["share_of_ceiling"] is None else f"{x['share_of_ceiling']:.0f} %"
                parts.append(f"| {label} | {x['acc30']:.1f} | {x['fixed']} | {x['broken']} "
                             f"({x['broken_share']:.1f} %) | {share} |")
        parts.append("")
        parts.append("Distribution running mean, its broken boxes within " f"{LAG_FRAMES} frames after a "
                     "single-image error of the track: " + "; ".join(
                         f"{k}: {v['broken_after_image_error']} of {v['broken']} "
                         f"({v['share_after_image_error']:.0f} %; fixed {v['fixed']}, acc30 {v['acc30']:.1f})"
                         for k, v in r["drm_lag"].items()) + ".\n")
    from boatbench.baselines.checkpoint import CHECKPOINT_DIR

    from boatbench.baselines.hmm import FITTED_FORMAT
    from boatbench.dataset.root import generator_version

    for f in sorted(CHECKPOINT_DIR.glob(f"temporal-{MODEL}-*.json")):
        rec = json.loads(f.read_text())
        if rec.get("format") != FITTED_FORMAT or rec.get("generator") != generator_version():
            continue
        mo, on = rec["motion"], rec["fitted_on"]
        parts.append(f"`{f.name}` (generator {rec['generator']}; motion fitted on "
                     f"{on['motion']['videos']} train videos, the grid chosen on {on['videos']} "
                     f"{on['split']} videos, {on['boxes']} boxes): motion drift "
                     f"{mo['drift_deg']:.2f}°, turns {100 * mo['turn_prob']:.1f} % of steps at {mo['turn_deg']:.1f}°; "
                     + "; ".join(f"`{m}` temperature {v['params']['temperature']:g}, floor {v['params']['floor']:g}, "
                                 f"flip {v['params']['flip_prob']:g}, "
                                 + (f"evidence lateral {v['params']['evidence_lateral']:g} / radial "
                                    f"{v['params']['evidence_radial']:g}, " if m.endswith("-trajectory") else "")
                                 + f"switch mass "
                                 f"{v['params']['switch_mass']:g} ({on['split']} acc30 "
                                 f"{v['chosen']['acc30']:.1f}, broken "
                                 f"{v['chosen']['broken_share']:.1f} %)"
                                 for m, v in rec["methods"].items()) + ".\n")
    return "\n".join(parts).rstrip() + "\n"


def main(argv=None) -> int:
    from boatbench.baselines import hmm, results_store

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-root")
    ap.add_argument("--datasets", nargs="+", choices=DATASETS, default=list(DATASETS))
    ap.add_argument("--splits", nargs="+", choices=("val", "test"), default=["val", "test"])
    ap.add_argument("--runs", type=Path, default=Path("runs/temporal"),
                    help="the single image's predictions on every box of a split (computed once, kept here)")
    ap.add_argument("--store", default=str(REPO / "results"))
    ap.add_argument("--no-fit", action="store_true", help="keep the fitted files as they are")
    ap.add_argument("--grid-split", choices=("train", "val"), default="val",
                    help="the split the grid is chosen on (default val: the shipped checkpoints learn their train "
                         "split by heart; val's own rows are then in-sample, beside their cross-validation)")
    ap.add_argument("--max-broken", type=float, default=None, metavar="PCT",
                    help="choose among the grid points that break at most PCT %% of the single image's right boxes")
    ap.add_argument("--no-measure", action="store_true")
    ap.add_argument("--docs", action="store_true", help="regenerate the docs tables from the store (docs_tables.py)")
    args = ap.parse_args(argv)
    if (not args.no_fit or not args.no_measure) and not args.data_root:
        print("error: --data-root: needed to fit or measure", file=sys.stderr)
        return 2
    for ds in args.datasets:
        if not args.no_fit:
            grid = single_image_split(ds, args.grid_split, args.data_root, args.runs)
            rec = fit(ds, labelled_tracks(ds, "train", args.data_root), args.grid_split, grid, args.max_broken)
            # the grid, one row a line
            text = json.dumps({k: v for k, v in rec.items() if k != "methods"}, indent=1, sort_keys=True)
            methods = ",\n".join(
                f' "{m}": {{"params": {json.dumps(v["params"], sort_keys=True)}, '
                f'"chosen": {json.dumps(v["chosen"], sort_keys=True)}, '
                f'"cross_validated": {json.dumps(v["cross_validated"], sort_keys=True)}, '
                f'"bounded": {json.dumps(v["bounded"], sort_keys=True)}, "grid": [\n  '
                + ",\n  ".join(json.dumps(r, sort_keys=True) for r in v["grid"]) + "]}"
                for m, v in rec["methods"].items())
            hmm.fitted_path(MODEL, ds).write_text(text[:-2] + ',\n "methods": {\n' + methods + "\n }\n}\n")
            print(f"{hmm.fitted_path(MODEL, ds)}: " + ", ".join(
                f"{m} {v['params']}" for m, v in rec["methods"].items()), flush=True)
        if not args.no_measure:
            for split in args.splits:
                rec = measure(ds, split, single_image_split(ds, split, args.data_root, args.runs))
                path = results_store.write_record(Path(args.store) / "temporal", f"{split}-{ds}", rec)
                print(f"{path}: " + ", ".join(f"{m} {g['acc30']:.1f} (+{g['fixed']}/-{g['broken']})"
                                             for m, g in rec["methods"].items()), flush=True)
    if args.docs:
        import docs_tables

        docs_tables.regenerate(args.store)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
