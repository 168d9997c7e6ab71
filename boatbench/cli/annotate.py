"""`boatbench annotate`: label boxes, tracks and yaws in the browser (serve), or one click-to-box (box).

OpenCV, the web stack and torch (for ``--sam-checkpoint``) are imported inside the commands only.
"""

from __future__ import annotations

import argparse
import sys

from boatbench.cli.groups import command_group

SERVE_EPILOG = """examples:
  boatbench annotate serve frames/ --out labels.json                  # a folder of images
  boatbench annotate serve --video clip.mp4 --pitch 35 --hfov 70 --out labels.json
  boatbench annotate serve seq/img1 --camera seq/camera.csv --out labels.json --to boarient
  boatbench annotate serve images/uav-val-000 --gt instances_val.json --out fixed.json   # correct labels
  boatbench annotate serve frames/ --sam-checkpoint sam_vit_b_01ec64.pth --out labels.json

Open the address it prints; press ? in the page for the keys. Every change is saved to --out
(COCO-video); run it again with the same --out to resume.

exit status: 0 stopped, 2 bad input (one error line), 1 internal fault
"""

BOX_EPILOG = """examples:
  boatbench annotate box frame.jpg --click 412,230
  boatbench annotate box frame.jpg --click 412,230 --sam-checkpoint sam_vit_b_01ec64.pth

prints {"bbox": [x, y, w, h]} (pixels, top-left corner)
exit status: 0 printed, 2 bad input (one error line), 1 internal fault
"""


def register(subparsers) -> None:
    from boatbench.cli.export import add_camera_args

    p, sub = command_group(subparsers, "annotate", dest="annotate_command",
                           help="label boxes, tracks and yaws in the browser",
                           description="Label boats frame by frame: click-to-box, tracks by keyframes, yaw by "
                                       "stern and bow clicks (docs/annotate.md).")
    s = sub.add_parser("serve", help="the annotation tool (a local web page)", epilog=SERVE_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Serve the annotation tool for one video on 127.0.0.1.")
    src = s.add_mutually_exclusive_group(required=True)
    src.add_argument("frames", nargs="?", metavar="FRAMES_DIR",
                     help="folder of images (frame numbers from integer file names)")
    src.add_argument("--video", metavar="FILE", help="a video file (decoded with PyAV, frames from 0)")
    s.add_argument("--out", required=True, metavar="ANN.json", help="COCO-video file written on every change")
    s.add_argument("--gt", metavar="FILE", help="labels to start from (COCO-video, BOArienT folder, MOT gt)")
    s.add_argument("--video-name", metavar="NAME", help="which video of --gt (default: the frames' folder name)")
    s.add_argument("--to", choices=("mot", "boarient"),
                   help="also write this layout on every save, into <ANN>-<format>/ (boatbench data convert)")
    s.add_argument("--pitch", type=float, metavar="DEG",
                   help="camera pitch (positive down, 90 = straight down) of frames without metadata (default 90)")
    s.add_argument("--max-gap", type=int, default=30, metavar="N",
                   help="longest gap between keyframes that is interpolated, frames (default 30)")
    s.add_argument("--step", type=int, default=10, metavar="N",
                   help="frames jumped by PageUp/PageDown, the keyframe spacing (default 10)")
    s.add_argument("--sam-checkpoint", metavar="FILE", help="Segment Anything checkpoint for click-to-box")
    s.add_argument("--port", type=int, default=8765, help="port on 127.0.0.1 (default 8765; 0 = any free port)")
    add_camera_args(s)
    s.set_defaults(func=cmd_serve)

    b = sub.add_parser("box", help="click-to-box on one image: prints {\"bbox\": [x, y, w, h]}", epilog=BOX_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="The box of the boat under a click (GrabCut on CPU, or SAM).")
    b.add_argument("image", metavar="IMAGE")
    b.add_argument("--click", required=True, metavar="X,Y", help="the click in pixels")
    b.add_argument("--sam-checkpoint", metavar="FILE", help="Segment Anything checkpoint (default: GrabCut on CPU)")
    b.set_defaults(func=cmd_box)


def _click(text: str) -> tuple[float, float]:
    from boatbench.errors import InputError

    try:
        x, y = (float(t) for t in text.split(","))
    except ValueError:
        raise InputError(f'expected X,Y in pixels, e.g. 412,230, got "{text[:40]}"', pointer="--click") from None
    return x, y


def cmd_box(args) -> int:
    import orjson

    from boatbench.annotate.images import check_click, read_rgb

    x, y = _click(args.click)
    img = read_rgb(args.image)
    x, y = check_click(x, y, img.shape[1], img.shape[0])
    if args.sam_checkpoint:
        from boatbench.annotate.sam import SamBoxer

        bbox = SamBoxer(args.sam_checkpoint).box(img, x, y)
    else:
        from boatbench.annotate.clickbox import click_to_box

        bbox = click_to_box(img, x, y)
    sys.stdout.write(orjson.dumps({"bbox": [round(v, 2) for v in bbox]}).decode() + "\n")
    return 0


def cmd_serve(args) -> int:
    import tempfile
    from pathlib import Path

    from boatbench.errors import InputError

    for flag, v, lo in (("--max-gap", args.max_gap, 1), ("--step", args.step, 1)):
        if v < lo:
            raise InputError(f"expected at least {lo}, got {v}", pointer=flag)
    if not 0 <= args.port <= 65535:
        raise InputError(f"expected a port in 0..65535, got {args.port}", pointer="--port")
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise InputError("expected a .json output file (COCO-video)", file=str(out), pointer="--out")
    boxer = None
    if args.sam_checkpoint:
        from boatbench.annotate.sam import SamBoxer

        boxer = SamBoxer(args.sam_checkpoint)
    with tempfile.TemporaryDirectory(prefix="boatbench-annotate-") as tmp:
        from boatbench.annotate.sources import frames_from_folder, frames_from_video, open_session

        frames = frames_from_video(args.video, tmp) if args.video else frames_from_folder(args.frames)
        from boatbench.cli.export import intrinsics_from_args

        session, origin = open_session(frames, out, gt=args.gt, video_name=args.video_name, camera_csv=args.camera,
                                       intrinsics=intrinsics_from_args(args, frames.width, frames.height),
                                       pitch=args.pitch, max_gap=args.max_gap)
        if args.to:
            session.also_write = (args.to, out.with_name(f"{out.stem}-{args.to}"))
        session.save()
        from boatbench.annotate.app import Tool, serve

        serve(Tool(session, boxer, origin, args.step), port=args.port,
              announce=lambda line: (sys.stdout.write(line + "\n"), sys.stdout.flush()))
    return 0
