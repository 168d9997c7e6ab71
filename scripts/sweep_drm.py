"""Choose the distribution-running-mean parameters on a val split: a grid over ``DRMParams``.

Re-aggregates the single-image HyperPosePDF predictions of a ``boatbench baseline run`` folder
(:class:`TrackInputs`: on the yaw task every box of the split, the unlabelled frames of a track
too, as the run's temporal methods see them; on tracking the submission's boxes) with every
parameter combination and scores each with
``boatbench.scoring.evaluate``. No network runs here, so a grid of a few dozen takes a minute.
Usage::

    boatbench baseline run --method hyperposepdf --dataset synth-uav --split val --task all --out runs/uav
    python scripts/sweep_drm.py --data-root DIR runs/uav runs/usv [--reject 90 150] [--memory 0.7 0.85]

Stores one record per run and task, ``results/sweep/<split>-<dataset>-<task>.json`` (``--store``;
stamped with the generator version): acc30 % and median error of every combination, the
single-image row first (docs/baselines.md's sweep table, ``scripts/docs_tables.py``). Never run it
on a test split: that is choosing on the test data.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from boatbench.errors import InputError, exit_code_of


def read_hyperposepdf_runs(runs, tasks) -> list[tuple[Path, str, dict]]:
    """``(path, task, submission)`` of each run's ``<task>/hyperposepdf.json``; a missing one
    raises ``FileNotFoundError`` with the line to print."""
    out = []
    for run in runs:
        for task in tasks:
            path = Path(run) / task / "hyperposepdf.json"
            if not path.exists():
                raise FileNotFoundError(f"{path}: not found (run `boatbench baseline run --method hyperposepdf`)")
            out.append((path, task, json.loads(path.read_text())))
    return out


def _track_keys(sub: dict, data_root) -> list[tuple[str, int, int]]:
    """(video, frame, track_id) of every prediction (yaw-task rows may be keyed by annotation id)."""
    preds = sub["predictions"]
    if all("video" in p for p in preds):
        return [(p["video"], int(p["frame"]), int(p["track_id"])) for p in preds]
    from boatbench.dataset.registry import load_split

    where = {}
    for v in load_split(sub["dataset"], sub["split"], data_root=data_root):
        b = v.boxes
        for a, f, t in zip(b.ann_id, b.frame, b.track_id):
            where[int(a)] = (v.name, int(f), int(t))
    for i, p in enumerate(preds):
        if int(p["annotation_id"]) not in where:
            raise InputError(f"annotation_id {p['annotation_id']} is not a box of {sub['dataset']} {sub['split']} "
                             "in this data root", pointer=f"predictions[{i}]")
    return [where[int(p["annotation_id"])] for p in preds]


class TrackInputs:
    """What ``baseline run``'s temporal methods see for one single-image submission, and where its
    predictions lie among those boxes.

    Task ``tracking``: the submission's own boxes (every tracked box is a prediction). Task ``yaw``:
    every box of the split (``run.yaw_task_inputs``: the unlabelled frames of a track too, which the
    submission leaves out but a running mean walks through), kept as ``single-image-inputs.npz`` in
    the run folder; ``rows`` picks the submission's labelled boxes out of them."""

    def __init__(self, path: Path, task: str, sub: dict, data_root):
        keys = _track_keys(sub, data_root)
        preds = sub["predictions"]
        if task == "yaw":
            from boatbench.baselines.run import cached_yaw_task_inputs

            d = cached_yaw_task_inputs(Path(path).parent.parent / "single-image-inputs.npz", sub["dataset"],
                                       sub["split"], data_root=data_root)
            self.video, self.frame, self.track = d["video"], d["frame"], d["track"]
            self.probs, self.modes = d["probs"], d["yaw"]
            where: dict = {}
            for i in np.flatnonzero(d["labelled"]):
                where.setdefault((str(self.video[i]), int(self.frame[i]), int(self.track[i])), i)
            missing = [i for i, k in enumerate(keys) if (k[0], int(k[1]), int(k[2])) not in where]
            if missing:
                raise InputError(f"{len(missing)} predictions are not labelled boxes of {sub['dataset']} "
                                 f"{sub['split']} in this data root", pointer=f"predictions[{missing[0]}]",
                                 file=str(path))
            self.rows = np.array([where[(k[0], int(k[1]), int(k[2]))] for k in keys], dtype=np.int64)
        else:
            self.video = np.array([k[0] for k in keys])
            self.frame = np.array([k[1] for k in keys])
            self.track = np.array([k[2] for k in keys])
            self.probs = np.array([p["yaw_probs"] for p in preds], dtype=np.float64)
            self.modes = np.array([p["yaw"] for p in preds], dtype=np.float64)
            self.rows = np.arange(len(preds))

    def aggregated(self, method: str, params=None) -> tuple[np.ndarray, np.ndarray]:
        """(yaw (N,) degrees, probs (N, B)) of ``method`` on the submission's predictions, as
        ``baseline run`` computes them (``run.aggregate_per_video``)."""
        from boatbench.baselines.run import aggregate_per_video

        yaw, probs = aggregate_per_video(self.video, self.frame, self.track, self.probs, self.modes, method, params)
        return yaw[self.rows], (self.probs if probs is None else probs)[self.rows]


def reaggregate(sub: dict, inputs: TrackInputs, params) -> dict:
    """A copy of a single-image submission with yaw from the distribution running mean."""
    preds = sub["predictions"]
    yaw, _ = inputs.aggregated("distribution-running-mean", params)
    out = {k: v for k, v in sub.items() if k not in ("predictions", "yaw_bins")}
    out["predictions"] = [{**{k: v for k, v in p.items() if k != "yaw_probs"}, "yaw": float(y)}
                          for p, y in zip(preds, yaw)]
    return out


def score(sub: dict, data_root) -> tuple[float, float]:
    from boatbench.scoring import evaluate

    fd, path = tempfile.mkstemp(suffix=".json")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(sub, f)
        y = evaluate(path, data_root=data_root)["metrics"]["yaw"]
    finally:
        os.unlink(path)
    return y["acc30"], y["median_error"]


def main(argv=None) -> int:
    from boatbench.baselines.aggregate import DRMParams

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="folders written by `boatbench baseline run`")
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--tasks", nargs="+", default=["yaw", "tracking"])
    ap.add_argument("--reject", nargs="+", type=float, default=[90.0, 150.0])
    ap.add_argument("--max-rejections", nargs="+", type=int, default=[1, 3])
    ap.add_argument("--memory", nargs="+", type=float, default=[0.7, 0.85])
    ap.add_argument("--store", default=str(Path(__file__).resolve().parents[1] / "results"),
                    help="folder of stored records (this script's go to <store>/sweep/)")
    args = ap.parse_args(argv)

    subs = []
    try:
        found = read_hyperposepdf_runs(args.runs, args.tasks)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for path, task, sub in found:
        if sub.get("split") == "test":
            print(f"error: {path}: a test split; choose parameters on val", file=sys.stderr)
            return 2
        subs.append((f"{sub['dataset']} {task}", sub, TrackInputs(path, task, sub, args.data_root)))
    from boatbench.baselines import results_store

    grid = [DRMParams(reject_deg=rej, max_rejections=mr, memory=mem)
            for rej, mr, mem in itertools.product(args.reject, args.max_rejections, args.memory)]
    for (_name, s, inputs), (_, task, _) in zip(subs, found):
        rows = []
        acc, med = score(s, args.data_root)
        rows.append({"variant": "single image", "params": None, "acc30": acc, "median_error": med})
        for params in grid:
            acc, med = score(reaggregate(s, inputs, params), args.data_root)
            rows.append({"variant": f"reject {params.reject_deg:g}°, re-init after {params.max_rejections}, "
                                    f"memory {params.memory:g}", "params": dataclasses.asdict(params),
                         "acc30": acc, "median_error": med})
        rec = {**results_store.stamp(), "dataset": s["dataset"], "split": s["split"], "task": task, "rows": rows}
        out = results_store.write_record(Path(args.store) / "sweep", f"{s['split']}-{s['dataset']}-{task}", rec)
        print(f"{out}: {len(rows)} rows", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(exit_code_of(main))
