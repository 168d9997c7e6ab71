"""What each lever of the synthetic world does to the single-image errors along a track.

Renders a val sample of ``--videos`` videos of one dataset (default preset, seed 0) once with the
whole world and once per lever with that lever switched off, predicts every sample with the
shipped HyperPosePDF checkpoint (trained on the whole world), and reports per sample the
single-image acc30, median error, persistence of its errors (P(wrong at t+1 | wrong at t)) and
the consensus ceiling (``scripts/world_report.py``), plus the distribution running mean's acc30.
The samples share their scenes but for the lever, so the differences are the lever's, as the
shipped model sees it (the model is not retrained per lever).

Levers (generator 12; ``docs/synthetic.md``):

* ``labels``: annotated keyframes + interpolation -> exact labels on every frame;
* ``glints-wash``: per-frame hull glints and wash -> none;
* ``pans``: gimbal pans of the drone -> none (synth-uav only);
* ``shake``: per-frame camera shake -> none;
* ``manoeuvres``: 60 % of the moving boats manoeuvre -> 40 % (generator 11's share);
* ``flicker``: small-object flicker below 32 px -> below 24 px (generator 11's threshold).

Usage::

    python scripts/ablate_world.py --dataset synth-uav --videos 10 --work /tmp/ablate [--levers ...]
        [--out results/world-ablation]   # then: python scripts/docs_tables.py
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

def here_store() -> Path:
    return Path(__file__).resolve().parents[1] / "results" / "world-ablation"


LEVERS = ("labels", "glints-wash", "pans", "shake", "manoeuvres", "flicker")


def switch_off(lever: str | None) -> None:
    """Switch one lever of the generator off in this process (None: the whole world)."""
    import numpy as np

    from boatbench.synth import generate, labels, scene, video

    if lever == "labels":
        labels.annotate = lambda frame, track_id, bbox, yaw, rng, width, height, annotator=None: (
            np.array(bbox, dtype=np.float64), np.array(yaw, dtype=np.float64))
    elif lever == "glints-wash":
        video.hull_glints_and_wash = lambda *a, **k: None
    elif lever == "pans":
        scene.add_gimbal_pans = lambda *a, **k: None
    elif lever == "shake":
        scene.add_camera_shake = lambda *a, **k: None
    elif lever == "manoeuvres":
        generate.MANOEUVRE_SHARE = 0.4
    elif lever == "flicker":
        video.FLICKER_PX = 24.0
    elif lever is not None:
        raise SystemExit(f"error: --levers: unknown lever {lever!r} (expected one of {', '.join(LEVERS)})")


def render(job) -> str:
    dataset, videos, lever, root = job
    import dataclasses

    switch_off(lever)
    from boatbench.synth.generate import PRESETS, write_benchmark

    PRESETS["sample"] = {ds: dataclasses.replace(p, videos={"train": 0, "val": videos, "test": 0})
                         for ds, p in PRESETS["default"].items()}
    write_benchmark(root, preset="sample", seed=0, datasets=(dataset,), splits=("val",), workers=1,
                    video_effects=True)
    return root


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", default="synth-uav")
    ap.add_argument("--videos", type=int, default=10)
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--levers", nargs="+", default=list(LEVERS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=here_store(),
                    help="store folder (default: the repository's results/world-ablation)")
    args = ap.parse_args(argv)
    here = Path(__file__).resolve().parent
    names = ["world"] + [lv for lv in args.levers if not (lv == "pans" and args.dataset != "synth-uav")]
    jobs = [(args.dataset, args.videos, None if n == "world" else n, str(args.work / n)) for n in names]
    todo = [j for j in jobs if not (Path(j[3]) / args.dataset / "synth_tracks_val.json").exists()]
    # one fresh process per sample: a lever switched off stays off in a reused worker process
    with ProcessPoolExecutor(max_workers=max(1, args.workers), max_tasks_per_child=1) as ex:
        list(ex.map(render, todo))
    from boatbench.dataset.root import generator_version

    record = {"generator": generator_version(), "dataset": args.dataset, "split": "val", "videos": args.videos,
              "samples": {}}
    for name, (_, _, _, root) in zip(names, jobs):
        runs = args.work / f"runs-{name}"
        sub = runs / f"{args.dataset}-val" / "yaw"
        if not (sub / "distribution-running-mean.json").exists():
            subprocess.run([sys.executable, "-m", "boatbench", "baseline", "run", "--dataset", args.dataset,
                            "--split", "val", "--task", "yaw", "--data-root", root, "--out",
                            str(runs / f"{args.dataset}-val"), "--method", "hyperposepdf", "--method",
                            "distribution-running-mean", "--no-progress"], check=True)
        subprocess.run([sys.executable, str(here / "world_report.py"), "--data-root", root, "--runs", str(runs),
                        "--datasets", args.dataset, "--splits", "val", "--resamples", "1000",
                        "--out", str(args.work / f"report-{name}")], check=True, stdout=subprocess.DEVNULL)
        rec = json.loads((args.work / f"report-{name}" / f"{args.dataset}-val.json").read_text())
        single, drm = rec["methods"]["hyperposepdf"], rec["methods"]["distribution-running-mean"]
        record["samples"][name] = {"world": rec["world"], "single": single, "drm_acc30": drm["acc30"],
                                   "drm_gain": round(drm["acc30"] - single["acc30"], 2)}
    print("| sample | acc30 | median error | persistence | consensus ceiling | DRM gain |\n|---|--:|--:|--:|--:|--:|")
    for name, s in record["samples"].items():
        label = "whole world" if name == "world" else f"without {name}"
        m = s["single"]
        print(f"| {label} | {m['acc30']:.1f} | {m['median_error']:.1f}° | {m['persistence']:.1f} % | "
              f"{m['consensus_ceiling']:.1f} | {s['drm_gain']:+.1f} |")
    from boatbench.baselines.results_store import write_record

    write_record(args.out, args.dataset, record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
