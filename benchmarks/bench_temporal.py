"""Time every temporal method of ``baseline run`` on one split, in-process, from the single image's predictions.

    python benchmarks/bench_temporal.py --data-root DIR [--dataset synth-usv] [--split val] [--repeat 5]

The single image's predictions on every box of the yaw task are computed once (the model call is
what ``baseline run`` shares between the temporal methods, and is timed by ``bench_predict.py``);
then each method's aggregation along the tracks (``run.temporal_outputs``, with the sea-plane
velocities of ``run.sea_motion`` for the ``hmm-*-trajectory`` methods) runs ``--repeat`` times.
Prints the median wall and CPU seconds of each, and of ``sea_motion`` alone, as a Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time


def timed(fn, repeat: int) -> tuple[float, float]:
    """Median (wall, CPU) seconds of ``repeat`` calls of ``fn``."""
    walls, cpus = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus)


def main(argv=None) -> int:
    from boatbench.baselines.aggregate import METHODS as AGGREGATIONS
    from boatbench.baselines.crops import cache_folder, crop_dataset
    from boatbench.baselines.run import (WITH_SEA_MOTION, _Models, sea_motion, sea_motion_is_causal,
                                         temporal_outputs, temporal_params)
    from boatbench.dataset.registry import load_split
    from boatbench.dataset.root import data_root_for

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--dataset", default="synth-usv")
    ap.add_argument("--split", default="val")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)

    root = data_root_for(args.dataset, args.data_root)
    ds = load_split(args.dataset, args.split, data_root=root)
    models = _Models(args.dataset, None, progress=False)
    cfg = models.crop_config("hyperposepdf")
    cs = crop_dataset(ds, size=cfg["crop_size"], margin=cfg["margin"], cache_dir=cache_folder(root),
                      default_pitch=cfg["default_pitch"], progress=False)
    pred = models.predict("hyperposepdf", "yaw", cs.crops, cs.view)
    probs, yaw = pred["yaw_probs"], pred["yaw"]

    rows = [("sea_motion (velocities of every box)",
             *timed(lambda: sea_motion(cs.video, cs.frame, cs.track_id, cs.bbox, ds.videos, causal=False), args.repeat))]
    for method in (*AGGREGATIONS, *WITH_SEA_MOTION):
        params = temporal_params(method, models)[0]

        def run(method=method, params=params):
            motion = (sea_motion(cs.video, cs.frame, cs.track_id, cs.bbox, ds.videos, causal=sea_motion_is_causal(method))
                      if method in WITH_SEA_MOTION else None)
            temporal_outputs(cs.video, cs.frame, cs.track_id, probs, yaw, method, params, motion)

        rows.append((method, *timed(run, args.repeat)))
    print(f"{args.dataset} {args.split}: {len(cs)} boxes, median of {args.repeat} runs")
    print("| method | wall s | CPU s |\n|---|--:|--:|")
    for name, w, c in rows:
        print(f"| {name} | {w:.3f} | {c:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
