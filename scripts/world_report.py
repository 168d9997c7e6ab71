"""How the synthetic world behaves along a track: the record behind docs/synthetic.md's calibration.

For each dataset and split, from the ground truth and the submissions of ``boatbench baseline run``
(yaw task, ground-truth boxes) in ``--runs``:

* the world: videos, labelled boxes, tracks (5 or more labelled boxes), median labelled track
  length (frames and seconds), median sweep of the ground-truth yaw along a track (sum of the
  absolute frame-to-frame changes), share of boxes on near-symmetric hulls;
* per method (single image, running means, ...): acc30 and median error (``boatbench evaluate``),
  and the temporal diagnostics of its errors (``wrong`` = error > 30 deg, on consecutive labelled
  frames of a track): ``persistence`` = P(wrong at t+1 | wrong at t) in %, the share of wrong boxes
  in wrong runs of 1-2, 3-9 and 10+ frames, the share of boxes in tracks wrong on every frame and
  on most frames (not more than half right), and the ``consensus_ceiling``: acc30 if every box of a track whose labelled
  boxes are mostly (more than half) right were right, other tracks as they are;
* the paired comparisons of every temporal method against the single image (``boatbench
  compare``'s paired bootstrap interval over videos and permutation p-value).

Usage::

    python scripts/world_report.py --data-root DIR --runs RUNS [--datasets synth-uav synth-usv]
        [--splits val test] [--out results/world]   # then: python scripts/docs_tables.py

``RUNS/<dataset>-<split>/yaw/<method>.json`` are the submissions (``boatbench baseline run --out
RUNS/<dataset>-<split>``). Writes ``<out>/<dataset>-<split>.json`` and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

SINGLE = "hyperposepdf"
TEMPORAL = ("mode-running-mean", "distribution-running-mean", "distribution-running-mean-paper")
WRONG_DEG = 30.0


def _circ(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


def box_table(ds, submission: dict) -> dict:
    """Labelled boxes of ``ds`` with the submission's error: arrays ``video``, ``track``, ``frame``,
    ``yaw``, ``err`` (deg; 180 where the submission has no yaw for the box), ``symmetric``."""
    pred = {}
    for p in submission["predictions"]:
        if p.get("yaw") is not None:
            pred[int(p["annotation_id"])] = float(p["yaw"])
    cols = {k: [] for k in ("video", "track", "frame", "yaw", "err")}
    for v in ds:
        b = v.boxes
        m = b.labelled
        ann = b.ann_id[m]
        py = np.array([pred.get(int(a), np.nan) for a in ann])
        err = np.where(np.isfinite(py), _circ(py, b.yaw[m]), 180.0)
        cols["video"].append(np.full(int(m.sum()), v.name, dtype=object))
        cols["track"].append(b.track_id[m])
        cols["frame"].append(b.frame[m])
        cols["yaw"].append(b.yaw[m])
        cols["err"].append(err)
    return {k: np.concatenate(x) if x else np.zeros(0) for k, x in cols.items()}


def _tracks(t: dict):
    """Row indices of each track, frames in order."""
    order = np.lexsort((t["frame"], t["track"], t["video"].astype(str)))
    vid, tid = t["video"][order].astype(str), t["track"][order]
    starts = np.flatnonzero(np.r_[True, (vid[1:] != vid[:-1]) | (tid[1:] != tid[:-1])])
    ends = np.r_[starts[1:], len(order)]
    return [order[s:e] for s, e in zip(starts, ends)]


def temporal_diagnostics(t: dict) -> dict:
    """The error diagnostics of one method's boxes (see the module docstring)."""
    wrong = t["err"] > WRONG_DEG
    n = len(wrong)
    pairs_w = pairs_ww = 0
    runs = []
    every = most = 0
    ceiling_right = 0
    for rows in _tracks(t):
        w = wrong[rows]
        f = t["frame"][rows]
        c = np.flatnonzero(np.diff(f) == 1)
        pairs_w += int(w[c].sum())
        pairs_ww += int((w[c] & w[c + 1]).sum())
        # maximal runs of wrong boxes on consecutive labelled frames
        run = 0
        for i in range(len(w)):
            if w[i] and i > 0 and w[i - 1] and f[i] - f[i - 1] == 1:
                run += 1
            else:
                if run:
                    runs.append(run)
                run = 1 if w[i] else 0
        if run:
            runs.append(run)
        if len(w) >= 5 and w.all():
            every += len(w)
        if int((~w).sum()) > len(w) / 2.0:          # mostly (more than half) right
            ceiling_right += len(w)
        else:
            most += len(w)
            ceiling_right += int((~w).sum())
    runs = np.array(runs, dtype=np.int64)
    nw = max(int(runs.sum()), 1)
    return {
        "acc30": round(100.0 * float((~wrong).mean()), 2) if n else None,
        "persistence": round(100.0 * pairs_ww / max(pairs_w, 1), 2),
        "wrong_runs_1_2": round(100.0 * runs[runs <= 2].sum() / nw, 1),
        "wrong_runs_3_9": round(100.0 * runs[(runs >= 3) & (runs <= 9)].sum() / nw, 1),
        "wrong_runs_10_plus": round(100.0 * runs[runs >= 10].sum() / nw, 1),
        "boxes_in_tracks_wrong_every_frame": round(100.0 * every / max(n, 1), 1),
        "boxes_in_tracks_mostly_wrong": round(100.0 * most / max(n, 1), 1),
        "consensus_ceiling": round(100.0 * ceiling_right / max(n, 1), 2),
    }


def world_facts(ds, t: dict, tracks_file: Path) -> dict:
    """Counts and track dynamics of a split's labelled boxes."""
    fps = {v.name: float(v.info.fps) for v in ds}
    lengths, secs, sweep = [], [], []
    for rows in _tracks(t):
        if len(rows) < 5:
            continue
        f = t["frame"][rows]
        lengths.append(len(rows))
        secs.append((f.max() - f.min() + 1) / fps[str(t["video"][rows[0]])])
        sweep.append(float(_circ(t["yaw"][rows][1:], t["yaw"][rows][:-1]).sum()))
    sym = None
    if tracks_file.exists():
        meta = json.loads(tracks_file.read_text())
        flag = np.array([bool(meta.get(str(v), {}).get(str(int(k)), {}).get("symmetric", False))
                         for v, k in zip(t["video"], t["track"])])
        sym = round(100.0 * float(flag.mean()), 1) if len(flag) else None
    return {"videos": len(ds), "labelled_boxes": int(len(t["err"])), "tracks_5plus": len(lengths),
            "track_frames_median": float(np.median(lengths)) if lengths else None,
            "track_seconds_median": round(float(np.median(secs)), 2) if secs else None,
            "gt_yaw_sweep_median_deg": round(float(np.median(sweep)), 1) if sweep else None,
            "symmetric_box_share": sym}


def report(data_root: Path, runs: Path, dataset: str, split: str, resamples: int) -> dict:
    from boatbench.dataset.registry import load_split
    from boatbench.dataset.root import generator_version
    from boatbench.scoring.intervals import compare_submissions
    from boatbench.scoring.scorer import evaluate

    ds = load_split(dataset, split, data_root=data_root)
    folder = runs / f"{dataset}-{split}" / "yaw"
    subs = {p.stem: p for p in sorted(folder.glob("*.json"))}
    if SINGLE not in subs:
        raise SystemExit(f"error: {folder}: no {SINGLE}.json (run boatbench baseline run first)")
    tracks_file = Path(data_root) / dataset / f"synth_tracks_{split}.json"
    out = {"generator": generator_version(), "dataset": dataset, "split": split, "methods": {}, "comparisons": []}
    for name, path in subs.items():
        sub = json.loads(path.read_text())
        t = box_table(ds, sub)
        if name == SINGLE:
            out["world"] = world_facts(ds, t, tracks_file)
        res = evaluate(path, data_root=data_root, breakdowns=False)
        diag = temporal_diagnostics(t)
        diag["acc30"] = round(float(res["metrics"]["yaw"]["acc30"]), 2)
        diag["median_error"] = round(float(res["metrics"]["yaw"]["median_error"]), 2)
        out["methods"][name] = diag
    others = [m for m in subs if m != SINGLE]
    if others:
        cmp = compare_submissions([subs[SINGLE]] + [subs[m] for m in others], names=[SINGLE] + others,
                                  metrics=["acc30", "median_error"], resamples=resamples, data_root=data_root)
        for c in cmp["comparisons"]:
            out["comparisons"].append({k: c[k] for k in ("a", "b", "metric", "difference", "interval", "p_value")})
    return out


def markdown(records: list) -> str:
    head = ("| dataset | split | method | acc30 | median error | persistence | runs 1-2 / 3-9 / 10+ | "
            "tracks wrong on every / most frames | consensus ceiling |\n|---|---|---|--:|--:|--:|--:|--:|--:|")
    rows = [head]
    for r in records:
        for name, m in r["methods"].items():
            rows.append(f"| {r['dataset']} | {r['split']} | {name} | {m['acc30']:.1f} | {m['median_error']:.1f}° | "
                        f"{m['persistence']:.1f} % | {m['wrong_runs_1_2']:.0f} / {m['wrong_runs_3_9']:.0f} / "
                        f"{m['wrong_runs_10_plus']:.0f} % | {m['boxes_in_tracks_wrong_every_frame']:.1f} / "
                        f"{m['boxes_in_tracks_mostly_wrong']:.1f} % | {m['consensus_ceiling']:.1f} |")
    rows.append("")
    rows.append("| dataset | split | comparison | metric | difference [95 % interval] | p |\n|---|---|---|---|--:|--:|")
    for r in records:
        for c in r["comparisons"]:
            lo, hi = c["interval"]
            rows.append(f"| {r['dataset']} | {r['split']} | {c['b']} − {c['a']} | {c['metric']} | "
                        f"{c['difference']:+.2f} [{lo:+.2f}, {hi:+.2f}] | {c['p_value']:.4f} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data-root", required=True, type=Path)
    ap.add_argument("--runs", required=True, type=Path)
    ap.add_argument("--datasets", nargs="+", default=["synth-uav", "synth-usv"])
    ap.add_argument("--splits", nargs="+", default=["val"])
    ap.add_argument("--resamples", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "results" / "world",
                    help="store folder of the records (default: the repository's results/world)")
    args = ap.parse_args(argv)
    records = []
    for ds in args.datasets:
        for sp in args.splits:
            if not (args.runs / f"{ds}-{sp}" / "yaw").is_dir():
                print(f"skip {ds} {sp}: no runs", file=sys.stderr)
                continue
            rec = report(args.data_root, args.runs, ds, sp, args.resamples)
            from boatbench.baselines.results_store import write_record

            write_record(args.out, f"{ds}-{sp}", rec)
            records.append(rec)
    print(markdown(records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
