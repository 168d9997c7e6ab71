"""Benchmark of tracking scoring: wall time and peak memory, each measured in a fresh process.

Measures, on a generated case (default 20 videos x 1500 frames x ~15 boats, ~420k gt boxes):

  (a) ``boatbench evaluate`` end to end on a tracking submission JSON against a COCO-video
      ground-truth file: the CLI as a whole process, and ``boatbench.scoring.evaluate`` in process,
      each as a first run (an empty ground-truth cache: the file is parsed and stored) and with
      the ground truth cached by an earlier run (``boatbench.scoring.gt_cache``; the cache folders
      live in the benchmark's temporary folder, never the user's);
  (b) the reference engine (trackeval's HOTA, CLEAR, Identity in memory);
  (c) TrackEval's own file-based evaluation (``Evaluator`` + ``MotChallenge2DBox`` on MOT files);
  (d) the fast engine alone (and with a process pool);

and the hostile case of many distinct track ids (default 200,000 tracker ids), fast engine and
evaluate only (TrackEval's dense id matrices would need hundreds of GB there).

    python benchmarks/bench_scoring.py                     # the full case
    python benchmarks/bench_scoring.py --videos 4 --frames 300 --hostile-ids 20000
    python benchmarks/bench_scoring.py --json out.json     # figures as JSON too
    python benchmarks/bench_scoring.py --case-dir /tmp/case  # keep the inputs, reuse them next time

Each row gives wall seconds and CPU seconds (user + system of the process, all its threads: less
sensitive to other jobs on a shared machine than the wall time), each also as a ratio to (b).
Peak memory is the process's maximum resident set size (``getrusage``), interpreter included;
"before" is the resident size after imports and loading the inputs, just before the timed part.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from boatbench.scoring.engine.base import TrackingSequence
from boatbench.scoring.registry import TRACKING_FIELDS
from boatbench.scoring.engine.synthetic_cases import large_sequences

_COLUMNS = ("gt_t", "gt_id", "gt_bbox", "tr_t", "tr_id", "tr_bbox")


# --- inputs ---------------------------------------------------------------------------------------

def save_sequences(seqs: list[TrackingSequence], path: Path) -> None:
    arrays = {"names": np.array([s.name for s in seqs]), "frames": np.array([s.num_frames for s in seqs])}
    for i, s in enumerate(seqs):
        for c in _COLUMNS:
            arrays[f"{i}_{c}"] = getattr(s, c)
    np.savez(path, **arrays)


def load_sequences(path: Path) -> list[TrackingSequence]:
    z = np.load(path)
    return [TrackingSequence(str(n), int(f), *(z[f"{i}_{c}"] for c in _COLUMNS))
            for i, (n, f) in enumerate(zip(z["names"], z["frames"]))]


def write_coco_and_submission(seqs: list[TrackingSequence], gt_path: Path, sub_path: Path, seed: int = 0) -> None:
    """Ground truth as a COCO-video file and the tracker output as a tracking submission."""
    import orjson

    rng = np.random.default_rng(seed)
    videos, images, annotations, predictions = [], [], [], []
    image_id = ann_id = 0
    for v, s in enumerate(seqs):
        videos.append({"id": v + 1, "name": s.name, "width": 3840, "height": 2160, "fps": 30})
        first_image = image_id + 1
        for t in range(s.num_frames):
            image_id += 1
            images.append({"id": image_id, "video_id": v + 1, "frame_index": t,
                           "file_name": f"{s.name}/{t:06d}.jpg", "width": 3840, "height": 2160})
        gt_yaw = rng.uniform(0, 360, len(s.gt_t))
        for t, i, box, yaw in zip(s.gt_t.tolist(), s.gt_id.tolist(), s.gt_bbox.tolist(), gt_yaw.tolist()):
            ann_id += 1
            annotations.append({"id": ann_id, "image_id": first_image + t, "video_id": v + 1, "track_id": i,
                                "category_id": 1, "bbox": box, "yaw": yaw})
        pred_yaw = rng.uniform(0, 360, len(s.tr_t))
        for t, i, box, yaw in zip(s.tr_t.tolist(), s.tr_id.tolist(), s.tr_bbox.tolist(), pred_yaw.tolist()):
            predictions.append({"video": s.name, "frame": t, "track_id": i, "bbox": box, "score": 0.9, "yaw": yaw})
    gt = {"info": {"dataset": "synth-uav", "split": "test", "version": "bench"}, "videos": videos,
          "images": images, "annotations": annotations, "categories": [{"id": 1, "name": "boat"}]}
    sub = {"dataset": "synth-uav", "split": "test", "task": "tracking",
           "method": {"name": "bench", "description": "generated tracker output"}, "predictions": predictions}
    gt_path.write_bytes(orjson.dumps(gt))
    sub_path.write_bytes(orjson.dumps(sub))


def write_mot(seqs: list[TrackingSequence], root: Path) -> None:
    """MOTChallenge files for TrackEval's file-based evaluation (frames 1-based)."""
    for s in seqs:
        gt_dir = root / "gt" / s.name / "gt"
        gt_dir.mkdir(parents=True, exist_ok=True)
        (root / "gt" / s.name / "seqinfo.ini").write_text(
            f"[Sequence]\nname={s.name}\nseqLength={s.num_frames}\n")
        rows = np.c_[s.gt_t + 1, s.gt_id, s.gt_bbox, np.ones((len(s.gt_t), 3))]
        np.savetxt(gt_dir / "gt.txt", rows, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g", "%d", "%d", "%d"],
                   delimiter=",")
        tr_dir = root / "trackers" / "bench" / "data"
        tr_dir.mkdir(parents=True, exist_ok=True)
        rows = np.c_[s.tr_t + 1, s.tr_id, s.tr_bbox, np.ones(len(s.tr_t)), -np.ones((len(s.tr_t), 3))]
        np.savetxt(tr_dir / f"{s.name}.txt", rows,
                   fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g", "%d", "%d", "%d", "%d"], delimiter=",")


# --- measurements (each runs in its own process) ----------------------------------------------------

def _status_mb(key: str) -> float:
    """``VmRSS`` (now) or ``VmHWM`` (peak) of this process from /proc, in MiB."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _rss_mb() -> float:
    return _status_mb("VmRSS")


def _fields(combined) -> dict:
    return {k: combined[k] for k in TRACKING_FIELDS}


def measure(kind: str, work: Path, workers: int) -> dict:
    """Run one measurement here; returns seconds, memory and the combined fields."""
    if kind in ("reference", "fast", "fast_pool", "hostile_fast"):
        from boatbench.scoring.engine import fast, reference
        seqs = load_sequences(work / ("hostile.npz" if kind.startswith("hostile") else "large.npz"))
        before = _rss_mb()
        start, cpu_start = time.perf_counter(), time.process_time()
        if kind == "reference":
            combined = reference.compute_tracking(seqs).combined
        else:
            combined = fast.compute_tracking(seqs, workers=workers if kind == "fast_pool" else 1).combined
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    elif kind == "file":
        with contextlib.redirect_stdout(io.StringIO()):
            import trackeval
        from boatbench.scoring.engine.fields import tracking_fields
        seqs = load_sequences(work / "large.npz")
        before = _rss_mb()
        start, cpu_start = time.perf_counter(), time.process_time()
        eval_config = {"USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False,
                       "TIME_PROGRESS": False, "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False,
                       "PLOT_CURVES": False, "LOG_ON_ERROR": None, "DISPLAY_LESS_PROGRESS": True}
        data_config = {"GT_FOLDER": str(work / "mot" / "gt"), "TRACKERS_FOLDER": str(work / "mot" / "trackers"),
                       "SKIP_SPLIT_FOL": True, "TRACKERS_TO_EVAL": ["bench"], "PRINT_CONFIG": False,
                       "SEQ_INFO": {s.name: s.num_frames for s in seqs}, "OUTPUT_FOLDER": str(work / "mot" / "out")}
        metric_config = {"PRINT_CONFIG": False, "THRESHOLD": 0.5}
        with contextlib.redirect_stdout(io.StringIO()):
            evaluator = trackeval.Evaluator(eval_config)
            dataset = trackeval.datasets.MotChallenge2DBox(data_config)
            metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR(dict(metric_config)),
                       trackeval.metrics.Identity(dict(metric_config))]
            res, _ = evaluator.evaluate([dataset], metrics)
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        comb = res["MotChallenge2DBox"]["bench"]["COMBINED_SEQ"]["pedestrian"]
        combined = tracking_fields(comb["HOTA"], comb["CLEAR"], comb["Identity"])
    elif kind in ("evaluate", "evaluate_cached", "hostile_evaluate", "hostile_evaluate_cached"):
        import boatbench.scoring as scoring
        stem = "hostile" if kind.startswith("hostile") else "large"
        before = _rss_mb()
        start, cpu_start = time.perf_counter(), time.process_time()
        result = scoring.evaluate(str(work / f"{stem}_sub.json"), gt_file=str(work / f"{stem}_gt.json"))
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        combined = result["metrics"]["tracking"]
    else:
        raise SystemExit(f"unknown measurement {kind}")
    peak = _status_mb("VmHWM")
    return {"seconds": seconds, "cpu_seconds": cpu, "peak_rss_mb": peak, "rss_before_mb": before,
            "fields": _fields(combined)}


def _cache_env(work: Path, cached: bool) -> dict:
    """Environment of a measured process: its ground-truth cache folder (boatbench.scoring.gt_cache)
    and a bytecode cache in the work folder (``PYTHONPYCACHEPREFIX``), so that no measured run
    compiles modules from source.

    ``cached``: the shared folder, filled by an earlier run; else a new empty one (a first run,
    which parses the ground truth and stores it).
    """
    if cached:
        folder = work / "gt-cache-warm"
    else:
        folder = Path(tempfile.mkdtemp(prefix="gt-cache-cold-", dir=work))
    env = dict(os.environ, BOATBENCH_GT_CACHE=str(folder), PYTHONPYCACHEPREFIX=str(work / "pycache"))
    env.pop("PYTHONDONTWRITEBYTECODE", None)    # compiled once by the first run, as an installed package is
    return env


def _drop_cold_cache(env: dict) -> None:
    """Remove a first run's cache folder (tens of MB; a kept ``--case-dir`` would collect them)."""
    folder = Path(env["BOATBENCH_GT_CACHE"])
    if folder.name.startswith("gt-cache-cold-"):
        shutil.rmtree(folder, ignore_errors=True)


def _settle(path: Path) -> None:
    """Wait until a just-written file is old enough for the gt cache to keep it."""
    from boatbench.scoring.gt_cache import RACY_SECONDS

    age = time.time() - path.stat().st_ctime
    if age <= RACY_SECONDS:
        time.sleep(RACY_SECONDS - age + 0.1)


def run_child(kind: str, work: Path, workers: int, cached: bool = False) -> dict:
    env = _cache_env(work, cached)
    out = subprocess.run([sys.executable, __file__, "--measure", kind, "--work", str(work), "--workers", str(workers)],
                         capture_output=True, text=True, env=env)
    _drop_cold_cache(env)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_cli(stem: str, work: Path, cached: bool = False) -> dict:
    """``boatbench evaluate`` as a whole process: wall time and its own peak RSS (wait4)."""
    script = Path(sys.executable).parent / "boatbench"
    launcher = [str(script)] if script.exists() else [sys.executable, "-c", "from boatbench.cli import main; main()"]
    cmd = launcher + ["evaluate", str(work / f"{stem}_sub.json"), "--gt", str(work / f"{stem}_gt.json"),
                      "--format", "json", "-o", str(work / f"{stem}_result.json")]
    start = time.perf_counter()
    env = _cache_env(work, cached)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    _drop_cold_cache(env)
    seconds = time.perf_counter() - start
    stderr = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        return {"error": stderr.strip().splitlines()[-1] if stderr.strip() else f"exit {code}"}
    fields = json.loads((work / f"{stem}_result.json").read_text())["metrics"]["tracking"]
    return {"seconds": seconds, "cpu_seconds": usage.ru_utime + usage.ru_stime, "peak_rss_mb": usage.ru_maxrss / 1024,
            "fields": _fields(fields)}


# --- driver ---------------------------------------------------------------------------------------

def _max_diff(a: dict, b: dict) -> float:
    return max(abs(float(a[k]) - float(b[k])) for k in TRACKING_FIELDS)


def _median_of(repeat: int, run) -> dict:
    """``repeat`` runs (the machine may be shared): median wall and CPU seconds (each its own median),
    the largest peak memory; every run's figures kept."""
    runs = [run() for _ in range(max(1, repeat))]
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return runs[0]
    out = dict(ok[0])
    for key in ("seconds", "cpu_seconds"):
        out[key] = float(np.median([r[key] for r in ok]))
        out["all_" + key] = [r[key] for r in ok]
    out["peak_rss_mb"] = max(r["peak_rss_mb"] for r in ok)
    return out


def _size_args(args) -> list[str]:
    out = ["--videos", str(args.videos), "--frames", str(args.frames), "--objects", str(args.objects),
           "--hostile-ids", str(args.hostile_ids), "--skip", *args.skip]
    return out


def prepare(args, work: Path) -> dict:
    """Generate and write every input; returns their sizes."""
    sizes = {}
    seqs = large_sequences(args.videos, args.frames, args.objects, seed=0)
    save_sequences(seqs, work / "large.npz")
    sizes["case"] = {"videos": args.videos, "frames": args.frames, "gt_boxes": sum(len(s.gt_t) for s in seqs),
                     "tracker_boxes": sum(len(s.tr_t) for s in seqs)}
    if not {"cli", "evaluate"} <= set(args.skip):
        write_coco_and_submission(seqs, work / "large_gt.json", work / "large_sub.json")
    if "file" not in args.skip:
        write_mot(seqs, work / "mot")
    if args.hostile_ids and "hostile" not in args.skip:
        frames = max(1, int(round(args.hostile_ids / args.objects)))
        hostile = large_sequences(1, frames, args.objects, seed=1, distinct_ids=True)
        save_sequences(hostile, work / "hostile.npz")
        sizes["hostile"] = {"frames": frames, "gt_boxes": len(hostile[0].gt_t),
                            "gt_ids": int(len(np.unique(hostile[0].gt_id))),
                            "tracker_ids": int(len(np.unique(hostile[0].tr_id)))}
        if not {"cli", "evaluate"} <= set(args.skip):
            write_coco_and_submission(hostile, work / "hostile_gt.json", work / "hostile_sub.json")
    return sizes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--videos", type=int, default=20)
    ap.add_argument("--frames", type=int, default=1500)
    ap.add_argument("--objects", type=int, default=15, help="boats per frame (about)")
    ap.add_argument("--hostile-ids", type=int, default=200_000, help="distinct tracker ids of the hostile case (0: skip)")
    ap.add_argument("--workers", type=int, default=2, help="processes for the fast engine's pool run")
    ap.add_argument("--skip", nargs="*", default=[], choices=("cli", "evaluate", "reference", "file", "fast", "hostile"))
    ap.add_argument("--repeat", type=int, default=1, help="run each measurement N times, report the medians")
    ap.add_argument("--json", metavar="FILE", help="also write the figures there")
    ap.add_argument("--case-dir", metavar="DIR",
                    help="keep the generated inputs in DIR and reuse them when DIR already holds this case")
    ap.add_argument("--measure", help=argparse.SUPPRESS)
    ap.add_argument("--work", help=argparse.SUPPRESS)
    ap.add_argument("--prepare", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(args.measure, Path(args.work), args.workers)))
        return 0
    if args.prepare:
        print(json.dumps(prepare(args, Path(args.work))))
        return 0

    report: dict = {"case": {}, "hostile": {}, "cpus": len(os.sched_getaffinity(0)), "repeat": args.repeat,
                    "load_average_start": os.getloadavg()[0]}
    with contextlib.ExitStack() as stack:
        if args.case_dir:
            work = Path(args.case_dir)
            work.mkdir(parents=True, exist_ok=True)
        else:
            work = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="boatbench-bench-")))
        t0 = time.perf_counter()
        marker = work / "case.json"
        key = _size_args(args)
        kept = json.loads(marker.read_text()) if marker.exists() else {}
        if kept.get("args") == key:
            sizes = kept["sizes"]
        else:
            cmd = [sys.executable, __file__, "--prepare", "--work", str(work)] + key
            sizes = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1])
            if args.case_dir:
                marker.write_text(json.dumps({"args": key, "sizes": sizes}))
        report["case"]["size"] = sizes["case"]
        size = sizes["case"]
        print(f"case: {size['videos']} videos x {size['frames']} frames, {size['gt_boxes']} gt boxes, "
              f"{size['tracker_boxes']} tracker boxes (inputs written in {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        plan = [("reference", "(b) trackeval in memory (reference engine)"),
                ("file", "(c) TrackEval file-based (Evaluator + MotChallenge2DBox)"),
                ("fast", "(d) fast engine"),
                ("fast_pool", f"(d) fast engine, {args.workers} processes"),
                ("evaluate", "(a) boatbench.scoring.evaluate in process, first run"),
                ("evaluate_cached", "(a) boatbench.scoring.evaluate in process, gt cached"),
                ("cli", "(a) boatbench evaluate CLI, whole process, first run"),
                ("cli_cached", "(a) boatbench evaluate CLI, whole process, gt cached")]
        skip_map = {"fast_pool": "fast", "evaluate_cached": "evaluate", "cli_cached": "cli"}
        if not {"evaluate", "cli"} <= set(args.skip):
            _settle(work / "large_gt.json")
            run_child("evaluate", work, args.workers, cached=True)      # fills the shared gt cache
            if "cli" not in args.skip:
                run_cli("large", work, cached=True)                      # and the CLI's bytecode
        for kind, label in plan:
            if skip_map.get(kind, kind) in args.skip:
                continue
            print(f"  running {label} ...", file=sys.stderr)
            cached = kind.endswith("_cached")
            r = _median_of(args.repeat, lambda: run_cli("large", work, cached) if kind.startswith("cli")
                      else run_child(kind, work, args.workers, cached))
            r["label"] = label
            report["case"][kind] = r
        if args.hostile_ids and "hostile" not in args.skip:
            report["hostile"]["size"] = sizes["hostile"]
            if not {"evaluate", "cli"} <= set(args.skip):
                _settle(work / "hostile_gt.json")
                run_child("hostile_evaluate", work, args.workers, cached=True)
            for kind, label in [("hostile_fast", "fast engine"),
                                ("hostile_evaluate", "boatbench.scoring.evaluate in process, first run"),
                                ("hostile_evaluate_cached", "boatbench.scoring.evaluate in process, gt cached"),
                                ("hostile_cli", "boatbench evaluate CLI, whole process, first run"),
                                ("hostile_cli_cached", "boatbench evaluate CLI, whole process, gt cached")]:
                base = kind.split("_")[1]
                if base in args.skip:
                    continue
                print(f"  running hostile {label} ...", file=sys.stderr)
                cached = kind.endswith("_cached")
                r = _median_of(args.repeat, lambda: run_cli("hostile", work, cached) if base == "cli"
                          else run_child(kind, work, args.workers, cached))
                r["label"] = label
                report["hostile"][kind] = r
    _print_report(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    return 0


def _print_report(report: dict) -> None:
    case = report["case"]
    size = case["size"]
    print(f"Tracking scoring benchmark ({report['cpus']} CPUs visible, median of {report['repeat']}, "
          f"load average {report['load_average_start']:.1f} at start, {os.getloadavg()[0]:.1f} at end)")
    print(f"case: {size['videos']} videos x {size['frames']} frames, {size['gt_boxes']} gt boxes, "
          f"{size['tracker_boxes']} tracker boxes")
    ref = case.get("reference", {})
    print(f"{'measurement':58s} {'seconds':>8s} {'x ref':>7s} {'cpu s':>7s} {'cpu x ref':>9s} {'peak MB':>8s} "
          f"{'before':>7s} {'max |diff| vs ref':>18s}")
    for kind, r in case.items():
        if kind == "size":
            continue
        if "error" in r:
            print(f"{r['label']:58s} failed: {r['error']}")
            continue
        ratio = r["seconds"] / ref["seconds"] if "seconds" in ref else float("nan")
        cpu_ratio = r["cpu_seconds"] / ref["cpu_seconds"] if "cpu_seconds" in ref else float("nan")
        diff = _max_diff(r["fields"], ref["fields"]) if "fields" in ref else float("nan")
        before = f"{r['rss_before_mb']:7.0f}" if "rss_before_mb" in r else f"{'-':>7s}"
        print(f"{r['label']:58s} {r['seconds']:8.2f} {ratio:7.3f} {r['cpu_seconds']:7.2f} {cpu_ratio:9.3f} "
              f"{r['peak_rss_mb']:8.0f} {before} {diff:18.2e}")
    hostile = report.get("hostile", {})
    if hostile:
        s = hostile["size"]
        print(f"hostile: 1 video x {s['frames']} frames, {s['gt_boxes']} gt boxes, {s['gt_ids']} gt ids, "
              f"{s['tracker_ids']} tracker ids")
        fast = hostile.get("hostile_fast", {})
        for kind, r in hostile.items():
            if kind == "size":
                continue
            if "error" in r:
                print(f"  {r['label']:56s} failed: {r['error']}")
                continue
            diff = _max_diff(r["fields"], fast["fields"]) if "fields" in fast else float("nan")
            print(f"  {r['label']:56s} {r['seconds']:8.2f} s  peak {r['peak_rss_mb']:6.0f} MB (before {r.get('rss_before_mb', float('nan')):4.0f})  "
                  f"max |diff| vs fast {diff:.2e}")
    if "fields" in ref:
        print("reference combined fields:", json.dumps({k: round(v, 4) for k, v in ref["fields"].items()}))


if __name__ == "__main__":
    raise SystemExit(main())
