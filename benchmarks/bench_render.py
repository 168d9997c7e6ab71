"""Benchmark of the synthetic renderer: frames per second and CPU time, per dataset and setting.

Two measurements, each per dataset (``synth-uav``, ``synth-usv``) and setting (``plain``: the
renderer alone; ``effects``: with the video effects, longer synth-usv videos):

* **in-process** (default): val videos of a preset (``default``: 960 x 540) rendered in the
  calling process (one core), the time of a frame split into the plain frame (sea, wakes,
  boats), the per-frame video effects (waves/spray, flicker, motion blur, exposure, noise), the
  H.264 round trip and the JPEG writing; wall and CPU milliseconds per frame, frames/s.
* **whole-process** (``--whole``): ``write_benchmark`` of the first ``--videos`` val videos in a
  fresh Python process (imports, process pool, labels, files on disk: what ``data synth`` and the
  first-use render do), once per ``--workers`` count; wall seconds, CPU seconds of the process and
  its children, frames/s of wall time.

    python benchmarks/bench_render.py                              # in-process, 2 videos per dataset
    python benchmarks/bench_render.py --videos 1 --settings effects
    python benchmarks/bench_render.py --whole --videos 4 --workers 1 2
    python benchmarks/bench_render.py --preset small --videos 1

Prints JSON. Timings depend on the machine and on its load: the load average before and after is
recorded, and CPU time is the steadier figure on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SETTINGS = ("plain", "effects")

_WHOLE = """
import dataclasses, sys
from pathlib import Path
from boatbench.synth import generate
out, preset, ds, n, workers, effects = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]), sys.argv[6] == "1"
p = generate.PRESETS[preset][ds]
generate.PRESETS[preset][ds] = dataclasses.replace(p, videos={**p.videos, "val": n})
generate.write_benchmark(Path(out), preset=preset, datasets=(ds,), splits=("val",), workers=workers, video_effects=effects)
"""


class _Clock:
    """Wall and CPU seconds accumulated per stage."""

    def __init__(self):
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}

    def add(self, stage: str, t_wall: float, t_cpu: float) -> None:
        self.wall[stage] = self.wall.get(stage, 0.0) + time.perf_counter() - t_wall
        self.cpu[stage] = self.cpu.get(stage, 0.0) + time.process_time() - t_cpu


def bench_video(seed, dataset, index, preset, effects: bool, folder: Path, clock: _Clock) -> int:
    """Render val video ``index`` in this process, timing each stage into ``clock``; its frames."""
    from PIL import Image

    from boatbench.synth.generate import _effects_seed, build_scene, video_seed
    from boatbench.synth.render import SeaTextures, render_frame
    from boatbench.synth.video import apply_frame_effects, draw_look, h264_roundtrip

    t, c = time.perf_counter(), time.process_time()
    scene = build_scene(seed, dataset, "val", index, preset, effects)
    tex = SeaTextures(scene.sea["tex_seed"], scene.sea["wind_dir"])
    r_frames = np.random.default_rng(video_seed(seed, dataset, "val", index).spawn(5)[1])
    r_fx = np.random.default_rng(_effects_seed(seed, dataset, "val", index).spawn(2)[1])
    look = draw_look(r_fx, scene) if effects else None
    clock.add("scene", t, c)
    frames = []
    for f in range(scene.num_frames):
        t, c = time.perf_counter(), time.process_time()
        img, res, _ = render_frame(scene, tex, f, r_frames)
        clock.add("render", t, c)
        if effects:
            t, c = time.perf_counter(), time.process_time()
            frames.append(apply_frame_effects(img, scene, f, res, look, r_fx))
            clock.add("effects", t, c)
        else:
            frames.append(np.asarray(img))
    if effects:
        t, c = time.perf_counter(), time.process_time()
        frames = h264_roundtrip(frames, scene.fps, look.crf)
        clock.add("h264", t, c)
    t, c = time.perf_counter(), time.process_time()
    for f, a in enumerate(frames):
        Image.fromarray(a).save(folder / f"{f:06d}.jpg", quality=90)
    clock.add("jpeg", t, c)
    return scene.num_frames


def in_process(args, ds: str, setting: str) -> dict:
    from boatbench.synth.generate import PRESETS

    preset = PRESETS[args.preset][ds]
    effects = setting == "effects"
    clock, n = _Clock(), 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.videos):
            n += bench_video(args.seed, ds, i, preset, effects, Path(tmp), clock)
    wall, cpu = sum(clock.wall.values()), sum(clock.cpu.values())
    p = preset.with_effects(effects)
    return {"size": f"{p.width}x{p.height}", "videos": args.videos, "frames": n,
            "ms_per_frame": {k: round(1000 * v / n, 1) for k, v in clock.wall.items()},
            "cpu_ms_per_frame": {k: round(1000 * v / n, 1) for k, v in clock.cpu.items()},
            "ms_per_frame_total": round(1000 * wall / n, 1), "cpu_ms_per_frame_total": round(1000 * cpu / n, 1),
            "frames_per_s": round(n / wall, 2), "s_per_video": round(wall / args.videos, 2)}


def whole_process(args, ds: str, setting: str, workers: int) -> dict:
    """``write_benchmark`` of ``args.videos`` val videos in a child process: wall, CPU, frames/s."""
    from boatbench.synth.generate import PRESETS

    p = PRESETS[args.preset][ds].with_effects(setting == "effects")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", _WHOLE, tmp, args.preset, ds, str(args.videos), str(workers),
                        "1" if setting == "effects" else "0"], check=True)
        wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    n = args.videos * p.frames
    return {"workers": workers, "videos": args.videos, "frames": n, "wall_s": round(wall, 1),
            "cpu_s": round(cpu, 1), "frames_per_s": round(n / wall, 2), "cpu_ms_per_frame": round(1000 * cpu / n, 1),
            "load_1min_after": round(os.getloadavg()[0], 2)}


def main(argv=None) -> int:
    from boatbench.synth.generate import DATASETS, PRESETS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="default", choices=tuple(PRESETS))
    ap.add_argument("--videos", type=int, default=2, help="val videos per dataset (0..N-1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--datasets", nargs="+", default=list(DATASETS), choices=DATASETS)
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=SETTINGS)
    ap.add_argument("--whole", action="store_true", help="whole-process renders (write_benchmark in a child)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="with --whole: render processes")
    args = ap.parse_args(argv)
    out = {"machine": {"python": platform.python_version(), "cpu": platform.processor() or platform.machine(),
                       "cores": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2)},
           "preset": args.preset, "mode": "whole-process" if args.whole else "in-process"}
    for ds in args.datasets:
        for setting in args.settings:
            key = f"{ds} {setting}"
            if args.whole:
                out[key] = [whole_process(args, ds, setting, w) for w in args.workers]
            else:
                out[key] = in_process(args, ds, setting)
    out["machine"]["load_1min_after"] = round(os.getloadavg()[0], 2)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
