"""How many val/test videos a synthetic split needs to resolve a 2-point acc30 difference.

Runs the shipped single-image checkpoints and the temporal aggregations on the yaw task
(ground-truth boxes) of a split, scores each with ``boatbench.scoring.evaluate`` and takes the
per-video acc30 of every method. For a pair of methods (A, B) the split's difference is the
box-weighted mean of the per-video differences ``d_v = acc30_B(v) - acc30_A(v)`` (what the scorer
reports: acc30 pools the boxes of all videos). With videos as the sampling unit, its variance
over splits of N videos is ``s^2 / N`` with the ratio-estimator variance

    s^2 = mean_v(n_v^2 (d_v - D)^2) / mean_v(n_v)^2      (n_v: labelled boxes of video v)

A paired two-sided test at level 0.05 detects a true difference of ``delta`` points with power
0.8 when ``N >= (z_0.975 + z_0.8)^2 s^2 / delta^2`` (normal approximation). The script also
checks that by simulation: it draws N videos with replacement from the measured ones, with the
differences shifted to mean ``delta``, and counts how often ``|D*| / (s* / sqrt(N - 1))`` exceeds
Student's t quantile (0.975, N - 1 degrees of freedom).

Usage::

    python scripts/power_splits.py --data-root DIR [--split val] [--runs runs/power] [--delta 2]

Prints a JSON summary (per dataset and pair: D, s, N for 80 % power, simulated power at N) and
stores it per dataset as ``results/power/<split>-<dataset>.json`` (``--store``; stamped with the
generator version), from which docs/synthetic.md's table is made (``scripts/docs_tables.py``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

DATASETS = ("synth-uav", "synth-usv")
METHODS = ("hyperposepdf", "implicitpdf", "mode-running-mean", "distribution-running-mean")
PAIRS = (("hyperposepdf", "distribution-running-mean"), ("hyperposepdf", "mode-running-mean"),
         ("hyperposepdf", "implicitpdf"))
Z_ALPHA, Z_POWER = 1.959964, 0.841621


def per_video_acc30(data_root, dataset: str, split: str, runs: Path, progress: bool) -> dict:
    """``{method: {video: (acc30 in %, labelled boxes)}}`` from real runs of the baselines."""
    from boatbench.baselines.run import run_methods
    from boatbench.dataset.registry import load_split
    from boatbench.scoring import evaluate

    out = runs / f"{dataset}-{split}"
    paths = [out / "yaw" / f"{m}.json" for m in METHODS]
    if not all(p.exists() for p in paths):
        paths = run_methods(METHODS, dataset, split, "yaw", out, data_root=data_root, progress=progress)
    ds = load_split(dataset, split, data_root=data_root)
    n = {v.name: int((np.isfinite(v.boxes.yaw) & ~v.boxes.ignore).sum()) for v in ds}
    res = {}
    for p in paths:
        r = evaluate(p, data_root=data_root)
        res[p.stem] = {name: (float(pv["yaw"]["acc30"]), n[name]) for name, pv in r["per_video"].items()
                       if n.get(name, 0) > 0}
    return res


def ratio_variance(d: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """(box-weighted mean D, per-video standard deviation s of the ratio estimator)."""
    D = float(np.sum(n * d) / np.sum(n))
    s2 = float(np.mean(n ** 2 * (d - D) ** 2) / np.mean(n) ** 2)
    return D, float(np.sqrt(s2))


def videos_needed(s: float, delta: float) -> int:
    return int(np.ceil((Z_ALPHA + Z_POWER) ** 2 * s ** 2 / delta ** 2))


def simulated_power(d, n, delta: float, n_videos: int, reps: int = 4000, seed: int = 0) -> float:
    """Share of simulated splits of ``n_videos`` videos (resampled, differences shifted to mean
    ``delta``) on which the paired test rejects at level 0.05 (the ratio statistic against
    Student's t with ``n_videos - 1`` degrees of freedom)."""
    from scipy.stats import t as student_t

    rng = np.random.default_rng(seed)
    D, _ = ratio_variance(d, n)
    d = d - D + delta
    idx = rng.integers(0, len(d), (reps, n_videos))
    dd, nn = d[idx], n[idx].astype(np.float64)
    Ds = (nn * dd).sum(1) / nn.sum(1)
    s2 = (nn ** 2 * (dd - Ds[:, None]) ** 2).mean(1) / nn.mean(1) ** 2
    se = np.sqrt(s2 / n_videos * n_videos / max(n_videos - 1, 1))
    crit = float(student_t.ppf(0.975, max(n_videos - 1, 1)))
    return float(np.mean(np.abs(Ds) / np.maximum(se, 1e-12) > crit))


def simulated_videos_needed(d, n, delta: float, start: int, limit: int = 200):
    """The smallest N (from ``start``, at least 3) at which :func:`simulated_power` reaches 0.8;
    None above ``limit``."""
    for N in range(max(int(start), 3), limit + 1):
        if simulated_power(d, n, delta, N) >= 0.8:
            return N
    return None


def analyse(acc: dict, delta: float) -> dict:
    out = {}
    for a, b in PAIRS:
        vids = sorted(set(acc[a]) & set(acc[b]))
        d = np.array([acc[b][v][0] - acc[a][v][0] for v in vids])
        n = np.array([acc[a][v][1] for v in vids], dtype=np.float64)
        D, s = ratio_variance(d, n)
        need = videos_needed(s, delta)
        out[f"{b} - {a}"] = {"videos": len(vids), "difference": round(D, 2), "per_video_sd": round(s, 2),
                             "spread_of_d": [round(float(d.min()), 1), round(float(d.max()), 1)],
                             "videos_for_80pct_power": need,
                             "simulated_power_at_that_n": round(simulated_power(d, n, delta, max(need, 2)), 3),
                             "videos_for_80pct_power_simulated": simulated_videos_needed(d, n, delta, need),
                             "power_at_current_n": round(simulated_power(d, n, delta, len(vids)), 3)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--runs", default="runs/power")
    ap.add_argument("--delta", type=float, default=2.0, help="acc30 difference to detect, points")
    ap.add_argument("--datasets", nargs="+", default=list(DATASETS))
    ap.add_argument("--store", default=str(Path(__file__).resolve().parents[1] / "results"),
                    help="folder of stored records (this script's go to <store>/power/; '' for none)")
    args = ap.parse_args(argv)
    from boatbench.baselines import results_store

    summary = {"delta": args.delta, "alpha": 0.05, "power": 0.8, "split": args.split}
    for ds in args.datasets:
        acc = per_video_acc30(args.data_root, ds, args.split, Path(args.runs), sys.stderr.isatty())
        summary[ds] = analyse(acc, args.delta)
        if args.store:
            results_store.write_record(Path(args.store) / "power", f"{args.split}-{ds}",
                                       {**results_store.stamp(), "dataset": ds, "split": args.split,
                                        "delta": args.delta, "alpha": 0.05, "power": 0.8, "pairs": summary[ds]})
    sys.stdout.write(json.dumps(summary, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
