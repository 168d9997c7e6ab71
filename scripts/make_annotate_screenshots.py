"""Screenshots of the annotation tool for docs/annotate.md (headless Chromium, the small preset).

    python scripts/make_annotate_screenshots.py --data /tmp/annot-synth --out docs/img

1. ``annotate_uav.jpg``: three boats of synth-uav val labelled by the scripted session of
   benchmarks/bench_annotate.py (click-to-box, yaw clicks, keyframes every 10 frames), shown at an
   interpolated frame with the keys listed;
2. ``annotate_usv.jpg``: a synth-usv sequence opened with its labels (``--gt``) to correct them:
   the arrows are the yaws drawn through the camera's pitch (a low camera: foreshortened arrows);
3. ``annotate_proposal.jpg``: a frame after the last keyframe, the tracker's dashed proposals.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    """benchmarks/bench_annotate.py: its page driver and the true hull's stern and bow."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_annotate

    return bench_annotate


def main(argv=None) -> int:
    from playwright.sync_api import sync_playwright

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img")
    args = ap.parse_args(argv)
    bench = _bench()
    ds = bench.load_split(args.data, "synth-uav", "val")
    video = ds.videos[sorted(ds.videos)[0]]
    scene = bench.scenes_of(ds)[video.name]
    b = video.boxes
    span = (b.frame < 20) & ~b.ignore
    tracks = [t for t in np.unique(b.track_id[span]) if (b.track_id[span] == t).sum() == 20][:3]
    K = video.info.camera
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        tmp = Path(tmp)
        browser = p.chromium.launch(executable_path=bench.CHROMIUM, args=bench.CHROMIUM_ARGS)
        cam = bench.write_camera_csv(video, tmp / "camera.csv")
        server = bench.Server([str(Path(ds.image_root) / video.name), "--out", str(tmp / "uav.json"), "--camera",
                               str(cam), "--fx", str(K.fx), "--fy", str(K.fy), "--cx", str(K.cx), "--cy", str(K.cy)])
        try:
            page = bench.Page(browser.new_page(viewport={"width": 1500, "height": 860}), server.base)
            bench.label_video(page, video, scene, tracks, 20, keyframe_every=10)
            page.key("Home")
            for _ in range(5):
                page.key("ArrowRight")
            page.page.locator("#tracks li").first.click()
            page.key("?")
            page.page.screenshot(path=str(args.out / "annotate_uav.jpg"), type="jpeg", quality=88)
            page.key("?")
            for _ in range(15):
                page.key("ArrowRight")
            page.page.screenshot(path=str(args.out / "annotate_proposal.jpg"), type="jpeg", quality=88)
        finally:
            server.stop()
        usv = args.data / "synth-usv" / "val"
        seq = sorted(d for d in usv.iterdir() if (d / "img1").is_dir())[0]
        server = bench.Server([str(seq / "img1"), "--gt", str(usv), "--out", str(tmp / "usv.json")])
        try:
            page = bench.Page(browser.new_page(viewport={"width": 1500, "height": 760}), server.base)
            page.page.keyboard.press("Tab")
            page.idle()
            page.page.screenshot(path=str(args.out / "annotate_usv.jpg"), type="jpeg", quality=88)
        finally:
            server.stop()
        browser.close()
    for name in ("annotate_uav.jpg", "annotate_proposal.jpg", "annotate_usv.jpg"):
        print(args.out / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
