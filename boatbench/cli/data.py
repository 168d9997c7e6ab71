"""`boatbench data` commands: synth, info, convert, import, interpolate."""

from __future__ import annotations

import argparse
import json
import sys

from boatbench.cli.groups import command_group

EPILOG = """examples:
  boatbench data synth --preset small --out /tmp/bb
  boatbench data synth --dataset synth-uav --split val   # one split (into the default cache: its marker too)
  boatbench data info                       # the datasets and the splits on disk
  boatbench data info synth-uav --split val
  boatbench data info synth-uav --split test --videos   # the video names, one a line
  boatbench data info --gt instances_val.json
  boatbench data convert instances_val.json val_boarient --to boarient
  boatbench data import seadronessee3d ~/Downloads/SeaDronesSee_MOT
  boatbench data interpolate keyframes.json full.json --every 10
"""


def register(subparsers) -> None:
    p, sub = command_group(subparsers, "data", dest="data_command", metavar="SUBCOMMAND",
                           help="write, inspect and convert datasets", epilog=EPILOG,
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           description="Write the synthetic benchmark, inspect datasets, convert layouts.")

    s = sub.add_parser("synth", help="write the synthetic benchmark (synth-uav, synth-usv)")
    s.add_argument("--out", metavar="DIR", help="data root to write into (default: the resolved data root)")
    s.add_argument("--preset", choices=("small", "default"), default="default")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--dataset", choices=("synth-uav", "synth-usv", "all"), default="all",
                   help="the dataset to write (default: both)")
    s.add_argument("--split", choices=("train", "val", "test", "all"), default="all",
                   help="the split to write (default: every split); the others on disk are kept")
    s.add_argument("--video-effects", action=argparse.BooleanOptionalAction, default=None,
                   help="frames that vary like video: sensor noise, exposure drift, motion blur, H.264, "
                        "waves and spray, flicker; longer synth-usv videos with manoeuvres (default: the "
                        "preset's setting, on for default, off for small; the shipped checkpoints were "
                        "trained with it)")
    s.add_argument("--shard", metavar="I/N",
                   help="render only shard I of N (whole videos; e.g. one job of a cluster's job array); "
                        "then --merge once every shard is done")
    s.add_argument("--merge", action="store_true",
                   help="write the split files from the finished shards in --out (same settings as the shards)")
    s.set_defaults(func=cmd_synth)

    i = sub.add_parser("info", help="summarise a dataset split (videos, frames, boxes, labelled, tracks)")
    i.add_argument("dataset", nargs="?", metavar="DATASET")
    i.add_argument("--split", help="split (default: every split on disk)")
    i.add_argument("--data-root", metavar="DIR")
    i.add_argument("--gt", metavar="FILE", help="a COCO-video .json, a BOArienT split folder or MOT gt .txt")
    i.add_argument("--per-video", action="store_true", help="one row per video")
    i.add_argument("--videos", action="store_true",
                   help="only the video names, one a line (json: a list), for instance for a leaderboard "
                        "phase's --private-videos")
    i.add_argument("--format", choices=("table", "json"), default="table")
    add_loading_flags(i)
    i.set_defaults(func=cmd_info)

    c = sub.add_parser("convert", help="convert ground truth between layouts")
    c.add_argument("src", metavar="SRC")
    c.add_argument("dst", metavar="DST")
    c.add_argument("--to", required=True, choices=("coco-video", "boarient", "mot"))
    c.add_argument("--dataset", help="dataset id to record")
    c.add_argument("--split", help="split name to record")
    add_loading_flags(c, categories="all")
    c.set_defaults(func=cmd_convert)

    m = sub.add_parser("import", help="lay a downloaded dataset into the data root (links or copies, sha256 "
                       "manifest; no renaming)")
    m.add_argument("dataset", metavar="DATASET", help="seadronessee3d (alias seadronessee-mot), boarient, pascal3d "
                   "or mot17")
    m.add_argument("path", metavar="PATH", help="the downloaded folder (or one annotation file)")
    m.add_argument("--data-root", metavar="DIR")
    m.add_argument("--copy", action="store_true", help="copy the files (default: symbolic links)")
    m.set_defaults(func=cmd_import)

    n = sub.add_parser("interpolate", help="fill frames between labelled keyframes (boxes linearly, yaw on the shorter arc)")
    n.add_argument("src", metavar="IN")
    n.add_argument("dst", metavar="OUT")
    n.add_argument("--every", type=int, default=10, help="keyframe spacing in frames (default 10)")
    n.add_argument("--max-gap", type=int, default=None,
                   help="longest gap in frames that is bridged (default: --every)")
    n.add_argument("--to", choices=("coco-video", "boarient", "mot"), help="output format (default: as IN)")
    n.set_defaults(func=cmd_interpolate)


def add_loading_flags(p, categories: str = "boats") -> None:
    """``--categories`` and ``--strict``: how COCO-video ground truth is read (docs/formats.md).
    ``categories``: the default (``all`` for ``data convert``: a conversion keeps every row)."""
    p.add_argument("--categories", choices=("boats", "all"), default=categories,
                   help="which annotations count: boats (the SeaDronesSee-3D protocol) or all objects "
                        f"(default: {categories})")
    p.add_argument("--strict", action="store_true",
                   help="make the tolerated quirks of a ground-truth file (warnings) errors")
    p.add_argument("--unlisted-videos", choices=("keep", "drop"), default="keep",
                   help="images whose video id is missing from videos[]: a video of their own (default) or left out")


def print_warnings(datasets) -> None:
    for ds in datasets:
        for w in getattr(ds, "warnings", []):
            sys.stderr.write(f"warning: {w}\n")


def _shard_of(text: str | None):
    """``"I/N"`` -> ``(I - 1, N)`` (0-based shard), or None; an InputError unless 1 <= I <= N."""
    if text is None:
        return None
    from boatbench.errors import InputError

    i, _, n = str(text).partition("/")
    if not (i.isdigit() and n.isdigit()) or not 1 <= int(i) <= int(n):
        raise InputError(f"expected I/N with 1 <= I <= N (e.g. 3/8), got {text[:40]!r}", pointer="--shard")
    return int(i) - 1, int(n)


def cmd_synth(args) -> int:
    from boatbench.dataset.root import (SYNTH_DATASETS, SYNTH_SPLITS, in_default_cache, resolve_data_root,
                                        write_marker, write_split_marker)
    from boatbench.synth import write_benchmark

    out = resolve_data_root(args.out)
    datasets = SYNTH_DATASETS if getattr(args, "dataset", "all") == "all" else (args.dataset,)
    splits = SYNTH_SPLITS if getattr(args, "split", "all") == "all" else (args.split,)
    from boatbench.synth.generate import PRESETS

    chosen = getattr(args, "video_effects", None)
    effects_of = {d: PRESETS[args.preset][d].video_effects if chosen is None else bool(chosen) for d in datasets}
    if any(effects_of.values()):
        try:
            import av  # noqa: F401
        except ImportError:
            from boatbench.errors import InputError

            raise InputError("the video effects need PyAV (pip install 'boatbench[video]')",
                             pointer="--video-effects") from None
    shard = _shard_of(getattr(args, "shard", None))
    if shard is not None and getattr(args, "merge", False):
        from boatbench.errors import InputError

        raise InputError("--shard and --merge are separate steps", pointer="--merge")
    if shard is not None:
        from boatbench.synth.shards import write_shard

        n = write_shard(out, shard[0], shard[1], preset=args.preset, seed=args.seed, datasets=datasets,
                        splits=splits, video_effects=chosen, progress=sys.stderr.isatty())
        sys.stdout.write(f"wrote shard {shard[0] + 1}/{shard[1]} ({n} videos) to {out}; "
                         "`boatbench data synth --merge` with the same settings once every shard is done\n")
        return 0
    if getattr(args, "merge", False):
        from boatbench.errors import InputError
        from boatbench.synth.shards import ShardError, merge_shards

        try:
            summary = merge_shards(out, preset=args.preset, seed=args.seed, datasets=datasets, splits=splits,
                                   video_effects=chosen)
        except ShardError as exc:
            raise InputError(str(exc), pointer="--merge") from None
    else:
        summary = write_benchmark(out, preset=args.preset, seed=args.seed, progress=sys.stderr.isatty(),
                                  video_effects=chosen, datasets=datasets, splits=splits)
    if in_default_cache(out):
        if datasets == SYNTH_DATASETS and splits == SYNTH_SPLITS and len(set(effects_of.values())) == 1:
            write_marker(out, args.preset, args.seed, video_effects=effects_of[datasets[0]])
        else:
            for d in datasets:
                for sp in splits:
                    write_split_marker(out, d, sp, args.preset, args.seed, video_effects=effects_of[d])
    extra = ", video effects" if all(effects_of.values()) else ""
    which = "" if splits == SYNTH_SPLITS else f" {splits[0]}"
    sys.stdout.write(f"wrote {', '.join(datasets)}{which} ({args.preset} preset, seed {args.seed}{extra}) to {out}\n")
    rows = []
    for ds_id, splits in (summary or {}).items():
        if isinstance(splits, dict):
            for split, counts in splits.items():
                if isinstance(counts, dict):
                    rows.append({"dataset": ds_id, "split": split, **counts})
    if rows:
        cols = ["dataset", "split"] + [k for k in rows[0] if k not in ("dataset", "split")]
        sys.stdout.write(_table(rows, cols))
    return 0


def split_summary(ds) -> dict:
    import numpy as np

    frames = sum(len(v.frames) for v in ds)
    tracks = sum(len(np.unique(v.boxes.track_id[v.boxes.track_id >= 0])) for v in ds)
    return {"dataset": ds.dataset, "split": ds.split, "videos": len(ds), "frames": frames,
            "boxes": ds.num_boxes, "labelled": ds.num_labelled, "tracks": tracks}


def _table(rows: list[dict], cols: list[str]) -> str:
    widths = {c: max(len(c), *(len(str(r.get(c, ""))) for r in rows)) for c in cols}
    num = {c: all(isinstance(r.get(c), (int, float)) for r in rows) for c in cols}
    fmt = lambda r, c: str(r.get(c, "")).rjust(widths[c]) if num[c] else str(r.get(c, "")).ljust(widths[c])
    lines = ["  ".join(c.rjust(widths[c]) if num[c] else c.ljust(widths[c]) for c in cols)]
    lines.append("  ".join("-" * widths[c] for c in cols))
    lines += ["  ".join(fmt(r, c) for c in cols) for r in rows]
    return "\n".join(line.rstrip() for line in lines) + "\n"


def _print(rows, cols, fmt):
    if fmt == "json":
        import json

        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
    else:
        sys.stdout.write(_table(rows, cols))


def cmd_info(args) -> int:
    from boatbench.dataset import registry
    from boatbench.dataset.root import resolve_data_root
    from boatbench.errors import InputError

    cols = ["dataset", "split", "videos", "frames", "boxes", "labelled", "tracks"]
    opts = {"categories": args.categories, "strict": args.strict, "unlisted_videos": args.unlisted_videos}
    if args.gt:
        dss = [registry.load_split(args.dataset, args.split, gt_file=args.gt, **opts)] if args.dataset else \
              [registry.load_path(args.gt, None, args.split, **opts)]
    elif not args.dataset:
        root = resolve_data_root(args.data_root)
        rows = []
        for sid, spec in registry.DATASETS.items():
            try:
                splits = registry.splits_on_disk(spec, root / sid)
            except OSError:
                splits = []
            rows.append({"dataset": sid, "layout": spec.layout, "splits": ",".join(splits) or "-",
                         "description": spec.description})
        from boatbench.dataset.importer import MOT_IMPORTS

        for sid, description in MOT_IMPORTS.items():         # imported MOTChallenge data, where present
            folder = root / sid
            if folder.is_dir():
                splits = sorted(p.name for p in folder.iterdir() if p.is_dir() and any(p.glob("*/seqinfo.ini")))
                rows.append({"dataset": sid, "layout": "mot", "splits": ",".join(splits) or "-",
                             "description": description})
        if args.format == "table":
            sys.stdout.write(f"data root: {root}\n")
        _print(rows, ["dataset", "layout", "splits", "description"], args.format)
        return 0
    else:
        registry.spec(args.dataset)
        splits = [args.split] if args.split else registry.list_splits(args.dataset, args.data_root)
        if not splits:
            raise InputError(f'no splits of "{args.dataset}" under the data root '
                             f"{resolve_data_root(args.data_root)}", pointer="DATASET")
        dss = [registry.load_split(args.dataset, s, args.data_root, **opts) for s in splits]
    print_warnings(dss)
    if args.videos:
        names = [v.name for ds in dss for v in ds]
        sys.stdout.write(json.dumps(names) + "\n" if args.format == "json" else "".join(f"{n}\n" for n in names))
        return 0
    if args.per_video:
        rows = []
        for ds in dss:
            for v in ds:
                sub = split_summary(ds.subset([v.name]))
                rows.append({"dataset": ds.dataset, "split": ds.split, "video": v.name,
                             **{k: sub[k] for k in cols[3:]}})
        _print(rows, ["dataset", "split", "video"] + cols[3:], args.format)
    else:
        _print([split_summary(ds) for ds in dss], cols, args.format)
    return 0


def cmd_convert(args) -> int:
    from boatbench.dataset.convert import convert

    out = convert(args.src, args.dst, args.to, args.dataset, args.split, categories=args.categories,
                  strict=args.strict, unlisted_videos=args.unlisted_videos, on_load=lambda ds: print_warnings([ds]))
    sys.stdout.write(f"wrote {out}\n")
    return 0


def cmd_import(args) -> int:
    from boatbench.dataset import registry
    from boatbench.dataset.importer import import_dataset
    from boatbench.dataset.root import resolve_data_root

    root = resolve_data_root(args.data_root)
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = lambda it, total: tqdm(it, total=total, desc="import", unit="file")  # noqa: E731
    s = import_dataset(args.dataset, args.path, root, copy=args.copy, progress=bar)
    sys.stdout.write(f"imported {s.files} files of {s.dataset} into {s.folder} ({'copied' if args.copy else 'linked'}"
                     f"; {s.unchanged} were there already); sha256 in {s.folder / 'import-manifest.json'}\n")
    if s.skipped:
        sys.stderr.write(f"warning: {len(s.skipped)} files are not part of the {s.dataset} layout and were left "
                         f"out, e.g. {s.skipped[0]}\n")
    if s.dataset in registry.DATASETS:
        splits = registry.splits_on_disk(registry.DATASETS[s.dataset], s.folder)
        sys.stdout.write(f"splits on disk: {', '.join(splits) or '-'}\n")
    return 0


def cmd_interpolate(args) -> int:
    from boatbench.dataset.convert import write
    from boatbench.dataset.interpolate import interpolate_dataset
    from boatbench.dataset.registry import detect_layout, load_path
    from boatbench.errors import InputError
    from pathlib import Path

    if args.every < 1:
        raise InputError(f"expected a positive integer, got {args.every}", pointer="--every")
    max_gap = args.max_gap if args.max_gap is not None else args.every
    if max_gap < 1:
        raise InputError(f"expected a positive integer, got {max_gap}", pointer="--max-gap")
    layout = detect_layout(Path(args.src))
    to = args.to or ("coco-video" if Path(args.dst).suffix.lower() == ".json" else
                     (layout if layout in ("coco-video", "boarient", "mot") else "coco-video"))
    ds = load_path(args.src)
    before = ds.num_boxes, ds.num_labelled
    out = write(interpolate_dataset(ds, max_gap), args.dst, to)
    ds2 = load_path(out) if to != "mot" else None
    after = (ds2.num_boxes, ds2.num_labelled) if ds2 is not None else ("?", "?")
    sys.stdout.write(f"wrote {out}: boxes {before[0]} -> {after[0]}, labelled {before[1]} -> {after[1]}\n")
    return 0
