"""How the synthetic world behaves along a track: the record behind docs/synthetic.md's calibration.

For each dataset and split, from the ground truth and the submissions of ``boatbench baseline run``
(yaw task, ground-truth boxes) in ``--runs``:

* the world: videos, labelled boxes, tracks (5 or more labelled boxes), median labelled track
  length (frames and seconds), median sweep of the ground-truth yaw along a track (sum of the
  absolute frame-to-frame changes), share of boxes on near-symmetric hulls;
* per method (single image, running means, ...): acc30, median error and the temporal
  diagnostics of its errors as ``boatbench evaluate`` reports them (``persistence``, the
  ``wrong_in_runs_*`` histogram, ``always_wrong_tracks``, ``mostly_wrong_tracks``,
  ``consensus_ceiling``; defined in docs/metrics.md);
* the paired comparisons of every temporal method against the single image (``boatbench
  compare``'s paired bootstrap interval over videos and permutation p-value, Holm-adjusted over
  the record's comparisons as ``compare`` does by default).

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

from boatbench.angles import yaw_error_deg

SINGLE = "hyperposepdf"
TEMPORAL = ("mode-running-mean", "distribution-running-mean", "distribution-running-mean-paper")


#: The registry's temporal diagnostics reported per method (``boatbench.scoring.registry``).
DIAGNOSTICS = ("acc30", "median_error", "persistence", "wrong_in_runs_1_2", "wrong_in_runs_3_4", "wrong_in_runs_5_9",
               "wrong_in_runs_10_19", "wrong_in_runs_20_plus", "always_wrong_tracks", "mostly_wrong_tracks",
               "consensus_ceiling")


def label_table(ds) -> dict:
    """Labelled boxes of ``ds``: arrays ``video``, ``track``, ``frame``, ``yaw`` (degrees)."""
    cols = {k: [] for k in ("video", "track", "frame", "yaw")}
    for v in ds:
        b = v.boxes
        m = b.labelled
        cols["video"].append(np.full(int(m.sum()), v.name, dtype=object))
        cols["track"].append(b.track_id[m])
        cols["frame"].append(b.frame[m])
        cols["yaw"].append(b.yaw[m])
    return {k: np.concatenate(x) if x else np.zeros(0) for k, x in cols.items()}


def _tracks(t: dict):
    """Row indices of each track, frames in order."""
    order = np.lexsort((t["frame"], t["track"], t["video"].astype(str)))
    vid, tid = t["video"][order].astype(str), t["track"][order]
    starts = np.flatnonzero(np.r_[True, (vid[1:] != vid[:-1]) | (tid[1:] != tid[:-1])])
    ends = np.r_[starts[1:], len(order)]
    return [order[s:e] for s, e in zip(starts, ends)]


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
        sweep.append(float(yaw_error_deg(t["yaw"][rows][1:], t["yaw"][rows][:-1]).sum()))
    sym = None
    if tracks_file.exists():
        meta = json.loads(tracks_file.read_text())
        flag = np.array([bool(meta.get(str(v), {}).get(str(int(k)), {}).get("symmetric", False))
                         for v, k in zip(t["video"], t["track"])])
        sym = round(100.0 * float(flag.mean()), 1) if len(flag) else None
    return {"videos": len(ds), "labelled_boxes": int(len(t["yaw"])), "tracks_5plus": len(lengths),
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
    out["world"] = world_facts(ds, label_table(ds), tracks_file)
    for name, path in subs.items():
        yaw = evaluate(path, data_root=data_root, breakdowns=False)["metrics"]["yaw"]
        out["methods"][name] = {k: round(float(yaw[k]), 2) for k in DIAGNOSTICS}
    others = [m for m in subs if m != SINGLE]
    if others:
        cmp = compare_submissions([subs[SINGLE]] + [subs[m] for m in others], names=[SINGLE] + others,
                                  metrics=["acc30", "median_error"], resamples=resamples, data_root=data_root)
        out["correction"] = cmp.get("correction", "none")
        for c in cmp["comparisons"]:
            out["comparisons"].append({k: c[k] for k in ("a", "b", "metric", "difference", "interval", "p_value",
                                                         "p_adjusted") if k in c})
    return out


def markdown(records: list) -> str:
    """The records as the docs show them (``scripts/docs_tables.py``'s ``world`` table)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from docs_tables import world_rows

    return world_rows({f"{r['dataset']}-{r['split']}": r for r in records})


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
