"""The annotation tool measured on the synthetic benchmark (its boxes and yaws are exact).

1. click-to-box: a click at the centre of each true box (CPU method, GrabCut); the share of boxes
   whose box has IoU >= 0.7 with the true one, by size band (sqrt(w h) in pixels);
2. yaw from clicks: stern and bow of the true hull (boatbench.synth's scene: boat position, heading
   and hull length) projected through boatbench.camera with the true camera, plus Gaussian click
   noise, turned into a yaw with the camera the file records; error against the file's yaw;
3. labels per minute of a scripted session in Chromium: keyframes every 10 frames (click-to-box,
   yaw clicks, interpolation between) against drawing every box (and its yaw) by hand in every
   frame, the same script otherwise. The script is a machine: the figure is the tool's own speed
   (its answers, the page), an upper bound of a person's; the ratio is what the keyframes save.

    python benchmarks/bench_annotate.py --data /tmp/annot-synth [--step 3] [--noise 2] [--browser]

Prints JSON (and the markdown rows of docs/annotate.md with --markdown).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
BANDS = ((0, 8), (8, 16), (16, 32), (32, 64), (64, 1e9))


def iou(a, b) -> float:
    iw = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = iw * ih
    return inter / max(a[2] * a[3] + b[2] * b[3] - inter, 1e-9)


def load_split(data: Path, dataset: str, split: str):
    from boatbench.dataset.registry import load_path

    path = data / dataset / "annotations" / f"instances_{split}.json" if dataset == "synth-uav" else data / dataset / split
    return load_path(path, dataset, split)


# --- truth: the hull's stern and bow in the image ---------------------------------------------

def scenes_of(ds, preset: str = "small", seed: int = 0):
    """The synthetic scenes (camera path, boats) of a split, by video name."""
    from boatbench.dataset.root import PRESET_VIDEO_EFFECTS
    from boatbench.synth.generate import PRESETS, build_scene

    p = PRESETS[preset][ds.dataset]
    out = {}
    for index, name in enumerate(sorted(ds.videos)):
        scene = build_scene(seed, ds.dataset, ds.split, index, p, PRESET_VIDEO_EFFECTS[preset])
        assert scene.name == name, (scene.name, name)
        out[name] = scene
    return out


def stern_bow_pixels(scene, track_id: int, frame_row: int):
    """(stern, bow) pixels of a boat's hull ends at the waterline (true camera), or None when behind."""
    from boatbench.camera import ground_to_pixel

    boat = next(b for b in scene.boats if b.track_id == track_id)
    step = scene.preroll + frame_row
    cam = scene.cam
    h = np.deg2rad(boat.heading[step])
    d = np.array([np.sin(h), np.cos(h)]) * boat.mesh.length / 2.0
    c = np.array([boat.east[step] - cam.east[frame_row], boat.north[step] - cam.north[frame_row]])
    pts = np.stack([c - d, c + d])
    u, v, z = ground_to_pixel(pts[:, 0], pts[:, 1], scene.K, cam.altitude[frame_row], cam.pitch[frame_row],
                              cam.heading[frame_row], cam.roll[frame_row])
    if not (z > 0).all():
        return None
    return (float(u[0]), float(v[0])), (float(u[1]), float(v[1]))


def recorded_camera(video, row: int):
    from boatbench.annotate.stern_bow import FrameCamera

    m = video.frames.meta
    return FrameCamera(video.info.camera, float(m["gimbal_pitch"][row]), float(m["gimbal_roll"][row]),
                       float(m["gimbal_heading"][row]))


# --- 1. click-to-box ----------------------------------------------------------------------------

def measure_click(data: Path, splits, step: int) -> dict:
    from boatbench.annotate.clickbox import click_to_box
    from boatbench.annotate.images import read_rgb

    rows = []
    cpu = time.process_time()
    for dataset, split in splits:
        ds = load_split(data, dataset, split)
        for v in ds:
            for r in range(0, len(v.frames), step):
                f = int(v.frames.frame_index[r])
                b = v.boxes.in_frame(f)
                if not len(b):
                    continue
                img = read_rgb(Path(ds.image_root) / v.frames.file_name[r])
                for j in range(len(b)):
                    if b.ignore[j]:
                        continue
                    x, y, w, h = b.bbox[j]
                    got = click_to_box(img, x + w / 2, y + h / 2)
                    rows.append((dataset, float(np.sqrt(w * h)), iou(got, b.bbox[j])))
    cpu = time.process_time() - cpu
    out = {"boxes": len(rows), "cpu_seconds_per_click": round(cpu / max(1, len(rows)), 4), "bands": []}
    for dataset in sorted({r[0] for r in rows}) + ["all"]:
        sel = [r for r in rows if dataset in ("all", r[0])]
        for lo, hi in BANDS:
            ious = np.array([r[2] for r in sel if lo <= r[1] < hi])
            if len(ious):
                out["bands"].append({"dataset": dataset, "band": f"{lo:g}-{hi:g}" if hi < 1e9 else f">={lo:g}",
                                     "boxes": int(len(ious)), "share_iou_ge_0_7": round(float((ious >= 0.7).mean()), 3),
                                     "median_iou": round(float(np.median(ious)), 3)})
        ious = np.array([r[2] for r in sel])
        out["bands"].append({"dataset": dataset, "band": "all", "boxes": int(len(ious)),
                             "share_iou_ge_0_7": round(float((ious >= 0.7).mean()), 3),
                             "median_iou": round(float(np.median(ious)), 3)})
    return out


# --- 2. yaw from stern/bow clicks ---------------------------------------------------------------

def measure_yaw(data: Path, splits, noise_px: float, seed: int = 0) -> dict:
    from boatbench.angles import yaw_error_deg
    from boatbench.annotate.stern_bow import yaw_from_clicks
    from boatbench.errors import InputError

    rng = np.random.default_rng(seed)
    out = {"noise_px": noise_px, "rows": []}
    for dataset, split in splits:
        ds = load_split(data, dataset, split)
        scenes = scenes_of(ds)
        errs, errs0, refused = [], [], 0
        for v in ds:
            scene = scenes[v.name]
            first = int(v.frames.frame_index[0])
            b = v.boxes
            for j in range(len(b)):
                if b.ignore[j] or not np.isfinite(b.yaw[j]):
                    continue
                row = int(b.frame[j]) - first
                sb = stern_bow_pixels(scene, int(b.track_id[j]), row)
                if sb is None:
                    continue
                cam = recorded_camera(v, row)
                try:
                    errs0.append(yaw_error_deg(yaw_from_clicks(sb[0], sb[1], cam), b.yaw[j]))
                    s = np.asarray(sb[0]) + rng.normal(0, noise_px, 2)
                    e = np.asarray(sb[1]) + rng.normal(0, noise_px, 2)
                    errs.append(yaw_error_deg(yaw_from_clicks(s, e, cam), b.yaw[j]))
                except InputError:
                    refused += 1           # a click beyond the horizon (noise on a far boat)
        errs, errs0 = np.array(errs), np.array(errs0)
        out["rows"].append({"dataset": dataset, "split": split, "boxes": int(len(errs)), "refused": refused,
                            "median_error_deg": round(float(np.median(errs)), 2),
                            "p90_error_deg": round(float(np.percentile(errs, 90)), 2),
                            "acc30": round(float((errs <= 30).mean() * 100), 1),
                            "median_error_exact_clicks_deg": round(float(np.median(errs0)), 3)})
    return out


# --- 3. a scripted session in Chromium ----------------------------------------------------------

def write_camera_csv(video, path: Path) -> Path:
    """The video's recorded frame metadata as a BOArienT camera.csv (what a user would give --camera)."""
    cols = ("altitude", "gimbal_pitch", "gimbal_heading", "gimbal_roll")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("frame",) + cols)
        for r, fi in enumerate(video.frames.frame_index.tolist()):
            w.writerow([fi] + [repr(float(video.frames.meta[c][r])) for c in cols])
    return path


class Server:
    """``boatbench annotate serve`` in a subprocess on 127.0.0.1 (any free port)."""

    def __init__(self, args: list[str]):
        self.proc = subprocess.Popen([sys.executable, "-m", "boatbench", "annotate", "serve", *args, "--port", "0"],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        end = time.monotonic() + 120
        self.base = None
        while time.monotonic() < end and self.base is None:
            line = self.proc.stdout.readline()
            if not line and self.proc.poll() is not None:
                break
            self.lines.append(line)
            m = re.search(r"serving at (http://127\.0\.0\.1:\d+)/", line)
            if m:
                self.base = m.group(1)
        if self.base is None:
            self.stop()
            raise RuntimeError("annotate serve did not start:\n" + "".join(self.lines))
        threading.Thread(target=lambda: [self.lines.append(ln) for ln in self.proc.stdout], daemon=True).start()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class Page:
    """The tool's page driven by playwright: clicks and drags in frame pixels, keys, waits."""

    def __init__(self, page, base: str):
        self.page = page
        self.errors: list[str] = []
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.goto(base + "/")
        page.wait_for_selector("body[data-ready='1']", state="attached")
        self._measure()

    def _measure(self):
        c = self.page.locator("#view")
        self.box = c.bounding_box()
        self.scale = float(c.get_attribute("data-scale"))

    def at(self, x: float, y: float):
        """Page pixels of frame pixel (x, y), measured anew: the canvas moves when the panels above
        it change height (a longer status or file line), and a person aims where it is now."""
        self._measure()
        return self.box["x"] + x * self.scale, self.box["y"] + y * self.scale

    def idle(self):
        self.page.wait_for_selector("body[data-idle='1']", state="attached")

    def click(self, x, y):
        self.page.mouse.click(*self.at(x, y))
        self.idle()

    def drag(self, p0, p1):
        m = self.page.mouse
        m.move(*self.at(*p0))
        m.down()
        m.move(*self.at((p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2), steps=2)
        m.move(*self.at(*p1), steps=2)
        m.up()
        self.idle()

    def key(self, k):
        self.page.keyboard.press(k)
        self.idle()

    def yaw(self, stern, bow):
        self.page.keyboard.press("y")
        self.page.mouse.click(*self.at(*stern))
        self.page.mouse.click(*self.at(*bow))
        self.idle()

    def status(self) -> str:
        return self.page.locator("#status").inner_text()

    def api(self, path: str):
        return self.page.evaluate(f"fetch({json.dumps(path)}).then(r => r.json())")


def label_video(page: Page, video, scene, tracks, frames: int, keyframe_every: int | None) -> int:
    """Label ``tracks`` over the first ``frames`` frames. ``keyframe_every``: click-to-box and yaw at
    every k-th frame (and the last), proposals accepted, interpolation between; None: every box drawn
    by hand in every frame. The number of user actions."""
    first = int(video.frames.frame_index[0])
    rows = list(range(frames))
    keyrows = rows if keyframe_every is None else sorted(set(rows[::keyframe_every]) | {rows[-1]})
    actions = 0
    ids: dict[int, int] = {}
    for r in rows:
        if r > 0:
            page.key("ArrowRight")
            actions += 1
        if r not in keyrows:
            continue
        b = video.boxes.in_frame(first + r)
        for t in tracks:
            m = b.track_id == t
            if not m.any():
                continue
            x, y, w, h = truth = b.bbox[m][0]
            if t in ids:
                page.page.locator(f"#tracks li[data-track='{ids[t]}']").click()
                shown = {o["track"]: o for o in page.api(f"/api/frame/{r}")["boxes"]}.get(ids[t])
                if shown is not None and shown["kind"] == "proposal":
                    if keyframe_every is not None and iou(shown["bbox"], truth) >= 0.7:
                        page.key("k")                   # the tracker's box is good: keep it
                        actions += 2
                        shown = "kept"
                    else:
                        page.key("Delete")              # the proposal goes, the box is made anew
                        actions += 2
            else:
                page.key("n")
                shown = None
            if shown == "kept":
                pass
            elif keyframe_every is None:
                page.drag((x, y), (x + w, y + h))
                actions += 2
            else:
                page.click(x + w / 2, y + h / 2)
                actions += 1
            sel = page.page.locator("#selected").inner_text()
            ids[t] = int(re.search(r"#(\d+)", sel).group(1))
            sb = stern_bow_pixels(scene, int(t), r)
            if sb is not None:
                page.yaw(*sb)
                actions += 3
    return actions


def measure_session(data: Path, out_dir: Path, frames: int = 20, n_tracks: int = 2) -> dict:
    from playwright.sync_api import sync_playwright

    ds = load_split(data, "synth-uav", "val")
    video = ds.videos[sorted(ds.videos)[0]]
    scene = scenes_of(ds)[video.name]
    b = video.boxes
    first = int(video.frames.frame_index[0])
    span = (b.frame >= first) & (b.frame < first + frames) & ~b.ignore
    counts = {int(t): int((b.track_id[span] == t).sum()) for t in np.unique(b.track_id[span])}
    tracks = sorted(counts, key=lambda t: -counts[t])[:n_tracks]
    K = video.info.camera
    cam_csv = write_camera_csv(video, out_dir / "camera.csv")
    frames_dir = Path(ds.image_root) / video.name
    result = {"video": video.name, "frames": frames, "tracks": len(tracks),
              "true_boxes": int(sum(min(counts[t], frames) for t in tracks)), "load": open("/proc/loadavg").read().split()[:3]}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            for mode, every in (("keyframes every 10", 10), ("every box by hand", None)):
                out = out_dir / f"session-{every or 'hand'}.json"
                if out.exists():
                    out.unlink()
                server = Server([str(frames_dir), "--out", str(out), "--camera", str(cam_csv), "--fx", str(K.fx),
                                 "--fy", str(K.fy), "--cx", str(K.cx), "--cy", str(K.cy)])
                try:
                    page = Page(browser.new_page(viewport={"width": 1400, "height": 900}), server.base)
                    t0 = time.perf_counter()
                    actions = label_video(page, video, scene, tracks, frames, every)
                    seconds = time.perf_counter() - t0
                finally:
                    server.stop()
                labels = _saved_labels(out)
                result[mode] = {"seconds": round(seconds, 1), "actions": actions, "saved_boxes": labels["boxes"],
                                "saved_yaws": labels["yaws"], "labels_per_minute": round(labels["boxes"] / seconds * 60, 1),
                                "mean_iou": labels_iou(out, video)}
        finally:
            browser.close()
    a, h = result["keyframes every 10"], result["every box by hand"]
    result["speedup"] = round(a["labels_per_minute"] / h["labels_per_minute"], 2)
    return result


def _saved_labels(path: Path) -> dict:
    from boatbench.dataset.coco_video import load_coco_video

    v = next(iter(load_coco_video(path)))
    return {"boxes": int(len(v.boxes)), "yaws": int(np.isfinite(v.boxes.yaw).sum())}


def labels_iou(path: Path, truth_video) -> float:
    """Mean IoU of each saved box with the true box of the best-overlapping true track."""
    from boatbench.dataset.coco_video import load_coco_video

    v = next(iter(load_coco_video(path)))
    vals = []
    for j in range(len(v.boxes)):
        tb = truth_video.boxes.in_frame(int(v.boxes.frame[j]))
        vals.append(max((iou(v.boxes.bbox[j], tb.bbox[k]) for k in range(len(tb))), default=0.0))
    return round(float(np.mean(vals)), 3) if vals else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="a data root of the small preset (boatbench data synth)")
    ap.add_argument("--step", type=int, default=3, help="every step-th frame for click-to-box (default 3)")
    ap.add_argument("--noise", type=float, default=2.0, help="click noise, pixels (std of each coordinate)")
    ap.add_argument("--browser", action="store_true", help="also the scripted session in Chromium")
    ap.add_argument("--out", type=Path, default=Path("/tmp/bench-annotate"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    splits = [("synth-uav", "val"), ("synth-uav", "test"), ("synth-usv", "val"), ("synth-usv", "test")]
    res = {"load_before": open("/proc/loadavg").read().split()[:3], "cpus": os.cpu_count()}
    res["yaw"] = measure_yaw(args.data, splits, args.noise)
    res["click"] = measure_click(args.data, splits, args.step)
    if args.browser:
        res["session"] = measure_session(args.data, args.out)
    res["load_after"] = open("/proc/loadavg").read().split()[:3]
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
