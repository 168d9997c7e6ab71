"""`boatbench baseline list | run | train | predict | export`: the bundled yaw baselines.

torch is imported only inside the commands that run a model; ``list`` reads the checkpoints' JSON sidecars.
"""

from __future__ import annotations

import json
import sys

from boatbench.cli.groups import command_group
from boatbench.records import TASKS

RUN_EPILOG = """examples:
  boatbench baseline run --dataset synth-uav --split val --out runs
  boatbench baseline run --method distribution-running-mean --task tracking --dataset synth-usv --out runs
  boatbench baseline run --method hyperposepdf --checkpoint my.pt --dataset seadronessee3d --split val
  boatbench baseline run --task tracking --tracker ocsort --dataset synth-uav --out runs/ocsort
  boatbench baseline run --task yaw --boxes jittered --dataset synth-usv --out runs/jittered
  boatbench baseline run --method hmm-smoother-trajectory --hmm-choice bounded --dataset synth-uav --out runs/hmm
"""
#: The keys of ``baselines.tracking.TRACKERS`` (kept here so that the CLI starts without importing it).
TRACKER_CHOICES = ("bytetrack", "sort", "ocsort", "botsort", "cbiou", "mcbyte")
#: ``baselines.hmm.CHOICES`` (kept here for the same reason).
HMM_CHOICES = ("accurate", "bounded")
TRAIN_EPILOG = """examples:
  boatbench baseline train --method hyperposepdf --dataset synth-uav
  boatbench baseline train --config my_config.json --epochs 2 --out /tmp/ckpt
  boatbench baseline train --method hyperposepdf --dataset seadronessee3d --scale paper --out runs/hpp.pt
  boatbench baseline train --resume runs/hpp.train.ckpt
  torchrun --standalone --nproc_per_node 4 -m boatbench baseline train --method implicitpdf \\
      --dataset boarient --scale paper --device cuda --out runs/ipdf.pt
"""


def register(subparsers) -> None:
    import argparse

    p, sub = command_group(subparsers, "baseline", dest="baseline_command",
                           help="bundled yaw baselines: list, run, train, predict, export",
                           description="Bundled yaw baselines (HyperPosePDF, Implicit-PDF, temporal "
                                       "aggregation, trajectory).")

    ls = sub.add_parser("list", help="methods, shipped checkpoints and their recorded val numbers")
    ls.add_argument("--format", choices=("table", "json"), default="table")
    ls.set_defaults(func=cmd_list)

    run = sub.add_parser("run", help="write DIR/<task>/<method>.json submissions",
                         epilog=RUN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("--method", action="append", metavar="M",
                     help="method (repeatable; default all): hyperposepdf, hyperposepdf-marginal-mode, "
                          "implicitpdf, mode-running-mean, distribution-running-mean, "
                          "distribution-running-mean-paper, flip-vote, flip-vote-offline, hmm-filter, "
                          "hmm-smoother, hmm-filter-trajectory, hmm-smoother-trajectory, trajectory")
    run.add_argument("--dataset", default="synth-uav")
    run.add_argument("--hmm-choice", choices=HMM_CHOICES, default="accurate",
                     help="the hmm-* methods' fitted parameters: the most accurate on val (default), or the most "
                          "accurate among those breaking at most 2 %% of the boxes the single image has right")
    run.add_argument("--split", default="val")
    run.add_argument("--task", default="all", choices=(*TASKS, "all"))
    run.add_argument("--out", default="runs", metavar="DIR")
    run.add_argument("--data-root", metavar="DIR")
    run.add_argument("--checkpoint", action="append", metavar="FILE",
                     help="checkpoint to use instead of the shipped one (its method is read from the file; repeatable)")
    run.add_argument("--detections", metavar="DIR",
                     help="MOTChallenge det files (<video>.txt or <video>/det/det.txt) for the tracking task "
                          "(and --boxes detections/jittered)")
    run.add_argument("--tracker", default="bytetrack", choices=TRACKER_CHOICES,
                     help="tracker of the `trackers` package for the tracking task (default bytetrack; "
                          "settings: docs/baselines.md)")
    run.add_argument("--boxes", default="gt", choices=("gt", "jittered", "detections"),
                     help="boxes the yaw task crops: gt (default), jittered (ground truth with measured detector "
                          "noise), detections (public detections matched at IoU >= 0.5)")
    run.add_argument("--no-progress", action="store_true")
    run.set_defaults(func=cmd_run)

    tr = sub.add_parser("train", help="train a single-image model on a dataset's train split",
                        epilog=TRAIN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    tr.add_argument("--config", metavar="FILE")
    tr.add_argument("--method", choices=("hyperposepdf", "implicitpdf"))
    tr.add_argument("--dataset")
    tr.add_argument("--scale", choices=("cpu", "paper"), default="cpu",
                    help="which shipped config of --method/--dataset: cpu (default, the shipped checkpoints) "
                         "or paper (pretrained ResNet at 224 px, long schedule; for GPUs)")
    tr.add_argument("--epochs", type=int)
    tr.add_argument("--steps", type=int, help="train this many steps (overrides the config's epochs/steps)")
    tr.add_argument("--device", choices=("auto", "cpu", "cuda", "mps"), default="auto",
                    help="auto: cuda if available, else mps, else cpu")
    tr.add_argument("--weights", metavar="imagenet|FILE",
                    help="initial backbone weights: torchvision's ImageNet weights, or a local torchvision "
                         "ResNet state_dict file (default: the config's model.pretrained)")
    tr.add_argument("--resume", metavar="STATE",
                    help="continue an interrupted training from its <name>.train.ckpt (config included)")
    tr.add_argument("--save-every", type=int, metavar="STEPS",
                    help="write the resumable <name>.train.ckpt every STEPS steps (default train.save_every)")
    tr.add_argument("--stop-after", type=int, metavar="STEPS", help=argparse.SUPPRESS)
    tr.add_argument("--out", metavar="FILE_OR_DIR",
                    help="checkpoint path (default: the shipped checkpoints folder; with --scale paper "
                         "<method>-<dataset>-paper.pt here; with --resume beside the state)")
    tr.add_argument("--data-root", metavar="DIR")
    tr.add_argument("--subset-root", metavar="DIR", help=argparse.SUPPRESS)
    tr.add_argument("--no-progress", action="store_true")
    tr.set_defaults(func=cmd_train)
    _register_predict(sub)


def _progress(args) -> bool:
    return not getattr(args, "no_progress", False) and sys.stderr.isatty()


def cmd_list(args) -> int:
    from boatbench.baselines.checkpoint import CHECKPOINT_DIR, read_sidecar
    from boatbench.baselines.run import METHODS

    rows = []
    for m, spec in METHODS.items():
        model = spec["model"]
        ckpts = sorted(CHECKPOINT_DIR.glob(f"{model}-*.pt")) if model else []
        if not ckpts:
            rows.append({"method": m, "checkpoint": None, "dataset": None, "val": None})
        for c in ckpts:
            side = read_sidecar(c) or {}
            own = m == model          # aggregation methods reuse the single-image checkpoint
            rows.append({"method": m, "checkpoint": c.name, "dataset": side.get("dataset"),
                         "size_bytes": c.stat().st_size, "val": side.get("val") if own else None,
                         "train_seconds": side.get("train_seconds") if own else None})
    if args.format == "json":
        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
        return 0
    lines = [f"{'method':<32} {'checkpoint':<34} {'size':>8} {'val acc30':>9} {'val median':>10}"]
    for r in rows:
        v = r.get("val") or {}
        size = f"{r['size_bytes'] / 1e6:.1f}MB" if r.get("size_bytes") else "-"
        acc = f"{v['acc30']:.1f}" if "acc30" in v else "-"
        med = f"{v['median_error']:.1f}" if "median_error" in v else "-"
        lines.append(f"{r['method']:<32} {r['checkpoint'] or '(no model)':<34} {size:>8} {acc:>9} {med:>10}")
    lines.append("val: single-image point estimate on the val split's labelled boxes; the aggregation "
                 "methods reuse the hyperposepdf checkpoint (their numbers: docs/results.md).")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def cmd_run(args) -> int:
    from boatbench.baselines.run import run_methods

    checkpoints = {}
    for c in args.checkpoint or []:
        checkpoints[_checkpoint_method(c)] = c
    info: dict = {}
    paths = run_methods(args.method, args.dataset, args.split, args.task, args.out, data_root=args.data_root,
                        progress=_progress(args), checkpoints=checkpoints, det_dir=args.detections,
                        tracker=args.tracker, boxes=args.boxes, info=info, hmm_choice=args.hmm_choice)
    for p in paths:
        sys.stdout.write(f"{p}\n")
    gains = info.get("against_single_image") or {}
    if gains:                 # stderr: stdout lists the written files, one a line
        sys.stderr.write("task yaw, labelled boxes, against hyperposepdf (right = error <= 30 deg):\n")
        for m, g in gains.items():
            share = "-" if g["share_of_ceiling"] is None else f"{g['share_of_ceiling']:.0f} %"
            sys.stderr.write(f"  {m:<32} fixed {g['fixed']:>5}  broken {g['broken']:>5} "
                             f"({g['broken_share']:.1f} % of {g['single_right']} right)  acc30 {g['acc30']:.1f} "
                             f"(single image {g['acc30_single']:.1f}, consensus ceiling {g['ceiling']:.1f}; gain {share} of the ceiling's)\n")
    return 0


def _checkpoint_method(path) -> str:
    from boatbench.baselines.checkpoint import load_checkpoint

    _, _, method = load_checkpoint(path)
    return method


def cmd_train(args) -> int:
    from boatbench.baselines.train import load_config, train
    from boatbench.errors import InputError

    if args.resume is not None:
        if args.config or args.method or args.dataset or args.epochs is not None or args.steps is not None:
            raise InputError("the training state carries its config: give --resume without --config, "
                             "--method, --dataset, --epochs or --steps", pointer="--resume")
        cfg = None
    else:
        cfg = load_config(args.config, method=args.method, dataset=args.dataset, scale=args.scale)
        if args.scale != "cpu" and args.out is None and args.config is None:
            # the default folder holds the shipped CPU-scale checkpoints: never overwrite them
            args.out = f"{cfg['method']}-{cfg['dataset']}-{args.scale}.pt"
    for flag in ("steps", "save_every", "stop_after"):
        if getattr(args, flag) is not None and getattr(args, flag) < 1:
            raise InputError("expected a positive number of steps", pointer="--" + flag.replace("_", "-"))
    rec = train(cfg, data_root=args.data_root, out=args.out, epochs=args.epochs, steps=args.steps,
                progress=_progress(args), subset_root=args.subset_root, device=args.device,
                weights=args.weights, resume=args.resume, save_every=args.save_every,
                stop_after=args.stop_after, log=lambda s: sys.stderr.write(s + "\n"))
    if "stopped_at" in rec:
        sys.stdout.write(f"{rec['state']}: stopped at step {rec['stopped_at']} of {rec['total_steps']}\n")
        return 0
    if "checkpoint" not in rec:                   # a non-zero rank of a torchrun training
        return 0
    v = rec.get("val", {})
    sys.stdout.write(f"{rec['checkpoint']}: {rec['steps']} steps in {rec['train_seconds']} s "
                     f"({rec['train_crops_per_second']} crops/s); val acc30 {v.get('acc30', float('nan')):.1f}, "
                     f"median {v.get('median_error', float('nan')):.1f} deg\n")
    return 0


PREDICT_EPILOG = """examples:
  boatbench baseline predict --video clip.mp4 --detections clip_det.txt --out pred.json --annotated-video out.mp4
  boatbench baseline predict --frames seq/img1 --tracks seq_tracks.txt --camera seq/camera.csv --hfov 70 --out pred.json
  boatbench baseline predict --method hyperposepdf --checkpoint my.pt --frames img1 --detections det.txt --out pred.json
  boatbench baseline export --checkpoint my.pt --onnx my.onnx

exit status: 0 written, 2 bad input (one error line), 1 internal fault
"""


def _register_predict(sub) -> None:
    import argparse

    from boatbench.cli.export import add_camera_args

    pr = sub.add_parser("predict", help="run a baseline on your own frames or video with detections or tracks",
                        epilog=PREDICT_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
                        description="Crop the boxes of a user's video, run a baseline and write a tracking-task "
                                    "submission (and optionally an annotated video).")
    src = pr.add_mutually_exclusive_group(required=True)
    src.add_argument("--frames", metavar="DIR", help="folder of images (frame numbers from integer file names)")
    src.add_argument("--video", metavar="FILE", help="video file (decoded with PyAV)")
    boxes = pr.add_mutually_exclusive_group(required=True)
    boxes.add_argument("--detections", metavar="MOT.txt", help="MOTChallenge detections, tracked with ByteTrack")
    boxes.add_argument("--tracks", metavar="MOT.txt", help="MOTChallenge tracks frame,id,x,y,w,h[,conf], used as given")
    pr.add_argument("--method", default="distribution-running-mean",
                    help="hyperposepdf, implicitpdf, mode-running-mean, distribution-running-mean (default), trajectory")
    pr.add_argument("--checkpoint", metavar="FILE", help="model checkpoint (default: the shipped synth-<platform> one)")
    pr.add_argument("--platform", default="uav", choices=("uav", "usv"), help="which shipped checkpoint (default uav)")
    pr.add_argument("--out", required=True, metavar="SUB.json")
    pr.add_argument("--annotated-video", metavar="OUT.mp4", help="also write the frames with boxes and bow arrows")
    pr.add_argument("--fps", type=float, help="frame rate (default: the video's, else 30)")
    pr.add_argument("--first-frame", type=int, default=1, help="frame number of the first frame (default 1)")
    pr.add_argument("--video-name", help="video name in the submission (default: the folder or file name)")
    pr.add_argument("--dataset", default="custom", help="dataset id written into the submission")
    pr.add_argument("--split", default="test", help="split written into the submission")
    add_camera_args(pr)
    pr.add_argument("--no-progress", action="store_true")
    pr.set_defaults(func=cmd_predict)

    ex = sub.add_parser("export", help="export a trained model to ONNX")
    ex.add_argument("--checkpoint", required=True, metavar="FILE")
    ex.add_argument("--onnx", required=True, metavar="OUT.onnx")
    ex.add_argument("--level", type=int, help="SO(3) grid level baked into the graph (default: the model's eval level)")
    ex.set_defaults(func=cmd_export)


def cmd_predict(args) -> int:
    import tempfile
    from pathlib import Path

    from boatbench.baselines.predict import decode_video, list_frames, predict, write_annotated_video
    from boatbench.cli.export import intrinsics_from_args, write_text_atomic
    from boatbench.errors import InputError

    if args.fps is not None and not (args.fps > 0 and args.fps < 1e4):
        raise InputError(f"expected a positive frame rate, got {args.fps}", pointer="--fps")
    for flag, out in (("--out", args.out), ("--annotated-video", args.annotated_video)):
        if out is not None and Path(out).is_dir():
            raise InputError("expected a file name, got a folder", file=str(out), pointer=flag)
    progress = _progress(args)
    with tempfile.TemporaryDirectory(prefix="boatbench-predict-") as tmp:
        if args.video is not None:
            frames = decode_video(args.video, tmp, first_frame=args.first_frame, progress=progress)
            default_name = Path(args.video).stem
        else:
            frames = list_frames(args.frames, first_frame=args.first_frame)
            p = Path(args.frames).resolve()
            default_name = p.parent.name if p.name == "img1" else p.name
        if args.fps is not None:
            frames.fps = args.fps
        info: dict = {}
        sub, _ = predict(method=args.method, frames=frames, detections=args.detections, tracks=args.tracks,
                         checkpoint=args.checkpoint, platform=args.platform, camera_csv=args.camera,
                         intrinsics=intrinsics_from_args(args, frames.width, frames.height),
                         video_name=args.video_name or default_name, dataset=args.dataset, split=args.split,
                         progress=progress, info=info)
        import orjson

        write_text_atomic(Path(args.out), orjson.dumps(sub).decode())
        sys.stdout.write(f"{args.out}\n")
        if args.annotated_video:
            write_annotated_video(sub, frames, args.annotated_video, progress=progress)
            sys.stdout.write(f"{args.annotated_video}\n")
    sys.stderr.write(f"{info['boxes']} boxes in {len(frames.frame_index)} frames, {info['total_seconds']} s\n")
    return 0


def cmd_export(args) -> int:
    from boatbench.baselines.onnx_export import export_onnx

    path = export_onnx(args.checkpoint, args.onnx, level=args.level)
    sys.stdout.write(f"{path}\n")
    return 0
