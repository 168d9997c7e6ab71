"""How much synthetic frames vary from frame to frame, and how persistent a model's errors are.

On the yaw task (ground-truth boxes) of a split, per dataset:

* ``crop_diff``: mean absolute grey-level difference (0-255) of consecutive crops of the same
  track (the 64 px crops the shipped models see, ``boatbench.baselines.crops``), and, for scale,
  ``shift_1px``: the same between a crop and itself shifted by one crop pixel;
* with the shipped HyperPosePDF checkpoint (``boatbench.baselines.run``, method
  ``hyperposepdf``): ``p_wrong_given_wrong`` = P(error > 30 deg at t+1 | error > 30 deg at t)
  over consecutive labelled frames of a track, ``p_wrong`` (the base rate), ``always_wrong`` =
  share of tracks (5 or more labelled frames) wrong on every labelled frame,
  ``pred_step_deg`` / ``pred_step_median_deg`` = mean / median absolute change of the predicted
  yaw between consecutive frames (the mean is dominated by the flips);
* ``gt_track_deg``: mean over tracks of the ground-truth yaw's total movement along the track
  (sum of the absolute frame-to-frame changes), ``gt_track_net_deg``: of the difference between
  its last and first labelled yaw, ``track_s``: mean labelled track duration.

Usage::

    python scripts/measure_temporal.py --data-root DIR [--split val] [--runs runs/temporal]
    # first render a sample: val only, 6 synth-uav and 8 synth-usv videos of the default preset
    python scripts/measure_temporal.py --data-root DIR --render 6 8 [--video-effects]

Prints JSON and stores it per dataset as ``results/frame_to_frame/<split>-<dataset>.json``
(``--store``; stamped with the generator version; docs/synthetic.md's table, ``scripts/docs_tables.py``).
Reuses ``<runs>/<dataset>-<split>/yaw/hyperposepdf.json`` when present.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

DATASETS = ("synth-uav", "synth-usv")
WRONG_DEG = 30.0


def _grey(c: np.ndarray) -> np.ndarray:
    return c[..., :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)


def _circ(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


def measure(data_root, dataset: str, split: str, runs: Path, progress: bool = False) -> dict:
    from boatbench.baselines.crops import cache_folder, crop_dataset
    from boatbench.baselines.run import run_methods
    from boatbench.dataset.registry import load_split

    ds = load_split(dataset, split, data_root=data_root)
    ckpt = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints" / f"hyperposepdf-{dataset}.json"
    cfg = json.loads(ckpt.read_text())["config"]["data"]        # the crops the model was trained on
    cs = crop_dataset(ds, size=cfg["crop_size"], margin=cfg["margin"], cache_dir=cache_folder(Path(data_root)),
                      default_pitch=cfg["default_pitch"], progress=progress)
    sub_path = runs / f"{dataset}-{split}" / "yaw" / "hyperposepdf.json"
    if not sub_path.exists():
        run_methods(["hyperposepdf"], dataset, split, "yaw", sub_path.parent.parent, data_root=data_root,
                    progress=progress)
    sub = json.loads(sub_path.read_text())
    pred = np.full(len(cs), np.nan)
    by_ann = {int(a): i for i, a in enumerate(cs.ann_id) if a >= 0}
    by_key = {(str(v), int(f), int(t)): i for i, (v, f, t) in enumerate(zip(cs.video, cs.frame, cs.track_id))}
    for p in sub["predictions"]:
        i = by_ann.get(int(p["annotation_id"])) if "annotation_id" in p else by_key.get(
            (str(p["video"]), int(p["frame"]), int(p["track_id"])))
        if i is not None:
            pred[i] = float(p["yaw"])
    fps = {v.name: float(v.info.fps) for v in ds}
    grey = _grey(cs.crops)
    diffs, shifts, pairs_ww, pairs_w, steps = [], [], 0, 0, []
    wrong_all, wrong_rate, gt_moves, gt_net, durations = [], [], [], [], []
    order = np.lexsort((cs.frame, cs.track_id, cs.video.astype(str)))
    vid, tid, fr = cs.video.astype(str)[order], cs.track_id[order], cs.frame[order]
    starts = np.flatnonzero(np.r_[True, (vid[1:] != vid[:-1]) | (tid[1:] != tid[:-1])])
    ends = np.r_[starts[1:], len(order)]
    for s, e in zip(starts, ends):
        rows = order[s:e]
        f = fr[s:e]
        cons = np.flatnonzero(np.diff(f) == 1)
        if len(cons):
            diffs.append(np.abs(grey[rows[cons + 1]] - grey[rows[cons]]).mean((1, 2)))
        shifts.append(np.abs(grey[rows][:, :, 1:] - grey[rows][:, :, :-1]).mean((1, 2)))
        lab = rows[cs.labelled[rows] & np.isfinite(pred[rows])]
        if len(lab) < 2:
            continue
        lf = cs.frame[lab]
        err = _circ(pred[lab], cs.yaw[lab])
        w = err > WRONG_DEG
        c = np.flatnonzero(np.diff(lf) == 1)
        pairs_w += int(w[c].sum())
        pairs_ww += int((w[c] & w[c + 1]).sum())
        steps.append(_circ(pred[lab][c + 1], pred[lab][c]))
        wrong_rate.append(w)
        if len(lab) >= 5:
            wrong_all.append(bool(w.all()))
            gt_moves.append(float(_circ(cs.yaw[lab][1:], cs.yaw[lab][:-1]).sum()))
            gt_net.append(float(_circ(cs.yaw[lab][-1], cs.yaw[lab][0])))
            durations.append(float((lf.max() - lf.min() + 1) / fps[vid[s]]))
    cat = np.concatenate
    return {
        "videos": len(ds), "boxes": int(len(cs)), "tracks": len(wrong_all),
        "crop_diff": round(float(cat(diffs).mean()), 2), "shift_1px": round(float(cat(shifts).mean()), 2),
        "p_wrong": round(float(cat(wrong_rate).mean()), 3),
        "p_wrong_given_wrong": round(pairs_ww / max(pairs_w, 1), 3),
        "always_wrong": round(float(np.mean(wrong_all)), 3) if wrong_all else None,
        "pred_step_deg": round(float(cat(steps).mean()), 2),
        "pred_step_median_deg": round(float(np.median(cat(steps))), 2),
        "gt_track_deg": round(float(np.mean(gt_moves)), 2) if gt_moves else None,
        "gt_track_net_deg": round(float(np.mean(gt_net)), 2) if gt_net else None,
        "track_s": round(float(np.mean(durations)), 2) if durations else None,
    }


def render_sample(data_root, videos: dict, video_effects: bool) -> None:
    """A val split of ``videos[dataset]`` videos per dataset with the default preset's settings
    (the stratification of the camera draws follows the split size, so these are not the first
    videos of the default val split)."""
    import dataclasses

    from boatbench.synth.generate import PRESETS, write_benchmark

    PRESETS["sample"] = {ds: dataclasses.replace(p, videos={"train": 0, "val": videos[ds], "test": 0})
                         for ds, p in PRESETS["default"].items()}
    write_benchmark(data_root, preset="sample", seed=0, workers=1, progress=sys.stderr.isatty(),
                    video_effects=video_effects)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--runs", default="runs/temporal")
    ap.add_argument("--datasets", nargs="+", default=list(DATASETS))
    ap.add_argument("--render", nargs=2, type=int, metavar=("UAV", "USV"),
                    help="first write a val split of that many videos per dataset (default preset) to --data-root")
    ap.add_argument("--video-effects", action="store_true", help="with --render: the video effects on")
    ap.add_argument("--store", default=str(Path(__file__).resolve().parents[1] / "results"),
                    help="folder of stored records (this script's go to <store>/frame_to_frame/; '' for none; "
                         "a --render sample is never stored)")
    args = ap.parse_args(argv)
    from boatbench.baselines import results_store

    if args.render:
        render_sample(args.data_root, dict(zip(DATASETS, args.render)), args.video_effects)
    out = {ds: measure(args.data_root, ds, args.split, Path(args.runs), sys.stderr.isatty()) for ds in args.datasets}
    for ds, m in out.items():
        if args.store and not args.render:
            results_store.write_record(Path(args.store) / "frame_to_frame", f"{args.split}-{ds}",
                                       {**results_store.stamp(), "dataset": ds, "split": args.split, "measured": m})
    sys.stdout.write(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
