"""Record the counts of the synthetic splits on disk (docs/synthetic.md's counts table).

For every ``synth-uav`` / ``synth-usv`` split found under ``--data-root`` (rendered by this
checkout's generator: the record is stamped with its version), the videos, frames, ground-truth
boxes, labelled boxes (yaw known, not ignored: what the yaw task scores) and ignored boxes,
written to ``results/counts/<preset>-<dataset>-<split>.json``. Usage::

    python scripts/record_counts.py --data-root DIR [--datasets synth-uav] [--splits val] [--preset small]
    python scripts/docs_tables.py          # the table from the records
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DATASETS = ("synth-uav", "synth-usv")
SPLITS = ("train", "val", "test")


def split_counts(ds) -> dict:
    """Counts of one loaded split."""
    return {"videos": len(ds), "frames": int(sum(len(v.frames) for v in ds)), "boxes": int(ds.num_boxes),
            "labelled": int(ds.num_labelled), "ignored": int(sum(int(np.count_nonzero(v.boxes.ignore)) for v in ds))}


def _preset(root: Path, dataset: str, ds) -> str:
    info = getattr(ds, "info", None) or {}
    if "preset" in info:
        return str(info["preset"])
    gen = root / dataset / "synth_generator.json"
    return str(json.loads(gen.read_text()).get("preset", "?")) if gen.exists() else "?"


def main(argv=None) -> int:
    from boatbench.baselines import results_store
    from boatbench.dataset.registry import load_split
    from boatbench.synth.generate import split_paths

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-root", required=True, type=Path)
    ap.add_argument("--datasets", nargs="+", choices=DATASETS, default=list(DATASETS))
    ap.add_argument("--splits", nargs="+", choices=SPLITS, default=list(SPLITS))
    ap.add_argument("--store", default=str(REPO / "results"))
    ap.add_argument("--preset", help="the preset the data was rendered with, where the files do not say "
                                     "(synth-usv without the video effects)")
    args = ap.parse_args(argv)
    found = 0
    for dataset in args.datasets:
        for split in args.splits:
            paths = split_paths(args.data_root / dataset, dataset, split)
            if not paths:
                continue
            ds = load_split(dataset, split, data_root=args.data_root)
            h = hashlib.sha256()
            for p in sorted(paths):
                if p.is_file() and p.suffix == ".json":
                    h.update(p.read_bytes())
            preset = args.preset or _preset(args.data_root, dataset, ds)
            if preset == "?":
                print(f"error: {args.data_root / dataset}: the files do not name their preset; give --preset",
                      file=sys.stderr)
                return 2
            rec = {**results_store.stamp(), "dataset": dataset, "split": split, "preset": preset,
                   **split_counts(ds), "annotations_sha256": h.hexdigest()}
            path = results_store.write_record(Path(args.store) / "counts", f"{preset}-{dataset}-{split}", rec)
            print(f"{path}: {rec['videos']} videos, {rec['boxes']} boxes, {rec['labelled']} labelled")
            found += 1
    if not found:
        print(f"error: {args.data_root}: no synthetic split found", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
