"""Sample frames of the synthetic benchmark with ground-truth boxes and yaw arrows (docs/img/synth_*.jpg).

Usage: python scripts/make_synth_figures.py [--data-root DIR] [--out docs/img] [--preset default]

Without --data-root a few videos of the chosen preset are rendered into a temporary folder (only
the ones shown). The arrow of a box points where the bow points in the image, computed from the
labels alone: the yaw convention says yaw 0 = bow towards the camera (image bottom for a
downward camera), 90 = bow image-left, so the in-image bow direction is
``(-sin yaw, cos yaw)`` for a top-down view; for a low (USV) camera it is foreshortened to
``(-sin yaw, 0.35 cos yaw)``. Boxes: green = counts, orange = ignore, grey dashed = yaw unlabelled.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

FIGURES = [  # (dataset, split, video index, frame offset, file stem)
    ("synth-uav", "train", 6, 30, "synth_uav_1"),     # kayaks/canoes (near-symmetric), a motorboat
    ("synth-uav", "train", 4, 30, "synth_uav_2"),     # pitch 30-40 deg: distant, tiny boats
    ("synth-uav", "train", 10, 30, "synth_uav_3"),    # sun glint, small boats
    ("synth-usv", "train", 8, 15, "synth_usv_1"),     # USV videos are 30 frames long (generator v5)
    ("synth-usv", "train", 1, 15, "synth_usv_2"),
    ("synth-usv", "train", 7, 15, "synth_usv_3"),
]


def draw(img: Image.Image, boxes, pitch_deg: float, scale: float) -> Image.Image:
    img = img.convert("RGB")
    d = ImageDraw.Draw(img)
    top = np.sin(np.deg2rad(max(pitch_deg, 0.0)))
    for (x, y, w, h), yaw, ign in boxes:
        x, y, w, h = x * scale, y * scale, w * scale, h * scale
        col = (255, 160, 0) if ign else ((170, 170, 170) if yaw != yaw else (60, 255, 90))
        d.rectangle([x, y, x + w, y + h], outline=col, width=1)
        if yaw == yaw and not ign:
            r = np.deg2rad(yaw)
            L = max(8.0, 0.6 * max(w, h))
            dx, dy = -np.sin(r), np.cos(r) * max(top, 0.35)
            cx, cy = x + w / 2, y + h / 2
            ex, ey = cx + L * dx, cy + L * dy
            d.line([cx, cy, ex, ey], fill=(255, 40, 40), width=2)
            a = np.arctan2(dy, dx)
            for s in (2.6, -2.6):
                d.line([ex, ey, ex + 5 * np.cos(a + s), ey + 5 * np.sin(a + s)], fill=(255, 40, 40), width=2)
    return img


def yaw_check(out: Path) -> None:
    """One motorboat rendered by the generator at yaw 0, 90, 180, 270 under a downward camera
    whose gimbal heading is 30 deg; the label arrows must point along the bows."""
    from boatbench.angles import yaw_to_heading
    from boatbench.synth.hulls import make_hull
    from boatbench.synth.render import SeaTextures, render_frame
    from boatbench.synth.scene import Boat, CameraPath, make_scene

    panels = []
    for yaw in (0, 90, 180, 270):
        scene = make_scene(np.random.default_rng(5), "uav", "yaw-check", 1, 240, 240, 10.0, (1, 1))
        one = np.ones(1)
        scene.cam = CameraPath(0 * one, 0 * one, 14 * one, 90 * one, 30 * one, 0 * one, 30 * one, 0 * one, 0 * one)
        heading = float(yaw_to_heading(yaw, 30.0))
        scene.boats = [Boat(1, make_hull("motorboat", np.random.default_rng(1)), "stationary", 0 * one, 0 * one,
                            heading * one, 0 * one, 0 * one, 0 * one)]
        scene.preroll = 0
        img, res, _ = render_frame(scene, SeaTextures(1, 0.0), 0, np.random.default_rng(0))
        x0, y0, x1, y1 = res[0].extent
        im = draw(img, [((x0, y0, x1 - x0, y1 - y0), float(yaw), False)], 90.0, 1.0)
        ImageDraw.Draw(im).text((6, 6), f"yaw {yaw}", fill=(255, 255, 255))
        panels.append(im)
    sheet = Image.new("RGB", (240 * 4, 240))
    for i, p in enumerate(panels):
        sheet.paste(p, (240 * i, 0))
    sheet.save(out / "synth_yaw_check.jpg", quality=85)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-root", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs/img"))
    ap.add_argument("--preset", default="default")
    ap.add_argument("--width", type=int, default=640, help="width of the saved figure (px)")
    args = ap.parse_args(argv)
    from boatbench.synth.generate import PRESETS, render_video

    args.out.mkdir(parents=True, exist_ok=True)
    yaw_check(args.out)
    with tempfile.TemporaryDirectory() as tmp:
        for ds, split, idx, off, stem in FIGURES:
            if args.data_root:
                from boatbench.dataset.registry import load_split

                dset = load_split(ds, split, data_root=args.data_root)
                video = list(dset)[idx]
                root = Path(dset.image_root)
            else:
                img_dir = Path(tmp) / stem
                video, _, _ = render_video(0, ds, split, idx, PRESETS[args.preset][ds], img_dir)
                root = None
            fr = video.frames
            j = min(off, len(fr) - 1)
            fi = int(fr.frame_index[j])
            path = root / fr.file_name[j] if root else Path(tmp) / stem / f"{fi:06d}.jpg"
            img = Image.open(path)
            scale = args.width / img.width
            img = img.resize((args.width, round(img.height * scale)), Image.LANCZOS)
            b = video.boxes.in_frame(fi)
            boxes = [(b.bbox[k], b.yaw[k], bool(b.ignore[k])) for k in range(len(b))]
            out = draw(img, boxes, float(fr.column("gimbal_pitch")[j]), scale)
            out.save(args.out / f"{stem}.jpg", quality=80)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
