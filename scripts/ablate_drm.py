"""What each part of the distribution running mean adds, with paired intervals over videos.

Re-aggregates the single-image HyperPosePDF predictions of a ``boatbench baseline run`` folder
(``sweep_drm.TrackInputs``: on the yaw task every box of the split, the unlabelled frames of a
track too, as the run's temporal methods see them; on tracking the submission's boxes) step by step, from the single image to the shipped
filter, and compares each step with the one before on the same videos
(:func:`boatbench.scoring.intervals.compare_submissions`: 95 % paired bootstrap interval, paired
permutation p-value). No network runs here. Usage::

    boatbench baseline run --method hyperposepdf --dataset synth-uav --split val --task all --out runs/uav
    python scripts/ablate_drm.py --data-root DIR runs/uav runs/usv [--resamples 10000]

Steps (each adds one thing to the row above):

1. ``hyperposepdf``: the refined SO(3) mode of the single image;
2. ``marginal mode``: the same image's yaw-marginal mode (what every running mean reports);
3. ``paper``: the paper's equations, prediction + rejection (``distribution-running-mean-paper``);
4. ``+ fusion``: the product fusion with memory 0.7 on a history of posteriors, no re-init, no pool;
5. ``+ re-initialisation and return``: after 3 rejections in a row, and back to the left hypothesis;
6. ``+ pooling``: the reported log-linear pool = the shipped ``distribution-running-mean``.

Stores one record per run and task, ``results/ablation/<split>-<dataset>-<task>.json`` (``--store``;
stamped with the generator version): acc30 with its interval, median error, loglik and coverage90
of each step, and the paired differences to the step above (acc30, loglik) and to the single
image. docs/baselines.md's ablation table is made from them (``scripts/docs_tables.py``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import orjson

sys.path.insert(0, str(Path(__file__).resolve().parent))

STEPS = ("hyperposepdf", "marginal mode", "paper (prediction + rejection)", "+ fusion",
         "+ re-initialisation and return", "+ pooling (shipped)")


def variants(sub: dict, inputs) -> list[dict]:
    """The six submissions of :data:`STEPS`, from one single-image HyperPosePDF submission and what
    ``baseline run``'s temporal methods see around it (``sweep_drm.TrackInputs``)."""
    from boatbench.baselines.aggregate import DRMParams, distribution_mode_deg

    preds = sub["predictions"]
    probs, modes = inputs.probs[inputs.rows], inputs.modes[inputs.rows]
    rows = [(modes, probs), (distribution_mode_deg(probs), probs), inputs.aggregated("distribution-running-mean-paper"),
            inputs.aggregated("distribution-running-mean", DRMParams(max_rejections=0, pool=False)),
            inputs.aggregated("distribution-running-mean", DRMParams(pool=False)),
            inputs.aggregated("distribution-running-mean", DRMParams())]
    out = []
    for step, (yaw, p) in zip(STEPS, rows):
        doc = {k: v for k, v in sub.items() if k != "predictions"}
        doc["method"] = {"name": step}
        doc["predictions"] = [{**e, "yaw": float(y), "yaw_probs": (q / q.sum()).tolist()}
                              for e, y, q in zip(preds, yaw, p)]
        out.append(doc)
    return out


def ablation_record(path: Path, sub: dict, task: str, data_root, resamples: int, seed: int) -> dict:
    """The stored record of one single-image submission's ablation (see the module docstring)."""
    from sweep_drm import TrackInputs

    from boatbench.baselines.results_store import stamp
    from boatbench.scoring.intervals import compare_submissions, evaluate_with_intervals

    docs = [orjson.dumps(d) for d in variants(sub, TrackInputs(path, task, sub, data_root))]
    res = [evaluate_with_intervals(d, data_root=data_root, resamples=resamples, seed=seed) for d in docs]
    report = compare_submissions(docs, names=list(STEPS), metrics=["acc30", "loglik"], all_pairs=True,
                                 data_root=data_root, resamples=resamples, seed=seed)
    pairs = {(c["a"], c["b"], c["metric"]): {k: c[k] for k in ("difference", "interval", "p_value")}
             for c in report["comparisons"]}
    steps = []
    for i, (step, r) in enumerate(zip(STEPS, res)):
        y, ci = r["metrics"]["yaw"], r["intervals"]["yaw"]
        row = {"step": step, "acc30": y["acc30"], "acc30_interval": list(ci["acc30"]),
               "median_error": y["median_error"], "loglik": y["loglik"], "coverage90": y["coverage90"]}
        if i:
            row["acc30_vs_above"] = pairs[(STEPS[i - 1], step, "acc30")]
            row["loglik_vs_above"] = pairs[(STEPS[i - 1], step, "loglik")]
            row["acc30_vs_single_image"] = pairs[(STEPS[0], step, "acc30")]
            if i > 1:
                row["acc30_vs_marginal_mode"] = pairs[(STEPS[1], step, "acc30")]
        steps.append(row)
    return {**stamp(), "dataset": sub["dataset"], "split": sub["split"], "task": task,
            "videos": len(res[0]["per_video"]), "boxes": res[0]["metrics"]["yaw"]["n"], "resamples": resamples,
            "seed": seed, "gt_sha256": res[0].get("gt_sha256"), "steps": steps}


def main(argv=None) -> int:
    from sweep_drm import read_hyperposepdf_runs

    from boatbench.baselines import results_store

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="folders written by `boatbench baseline run`")
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--tasks", nargs="+", default=["yaw", "tracking"])
    ap.add_argument("--resamples", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--store", default=str(Path(__file__).resolve().parents[1] / "results"),
                    help="folder of stored records (this script's go to <store>/ablation/)")
    args = ap.parse_args(argv)
    try:
        found = read_hyperposepdf_runs(args.runs, args.tasks)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for path, task, sub in found:
        rec = ablation_record(path, sub, task, args.data_root, args.resamples, args.seed)
        out = results_store.write_record(Path(args.store) / "ablation", f"{sub['split']}-{sub['dataset']}-{task}", rec)
        print(f"{out}: " + ", ".join(f"{s['step']} {s['acc30']:.1f}" for s in rec["steps"]), flush=True)
    return 0


if __name__ == "__main__":
    from boatbench.errors import exit_code_of

    sys.exit(exit_code_of(main))
