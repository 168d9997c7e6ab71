"""The paper's Table 2 (tracker rows) and the yaw task on detector boxes, from real runs.

Every number comes from ``boatbench.baselines.run.run_methods`` (submission files) scored by
``boatbench.scoring.evaluate``. Usage::

    python scripts/make_tracker_table.py --data-root DIR [--split val] [--runs runs/trackers]
        [--tables trackers boxes] [--format markdown|latex|csv] [--out FILE] [--docs docs/results.md] [--reuse]
        [--datasets D ...] [--store results] [--rerun]

Each row computed is kept in ``--store`` (``results/trackers/``, ``results/boxes/``) and a stored
row of the current synthetic generator is not run again, so the table can be built a dataset at a
time (``--datasets``); rows nobody has run yet are left out of the table.

* ``trackers``: one row per (dataset, tracker of ``baselines.tracking.TRACKERS``) with HOTA,
  MOTA, IDs, Frag of the tracks on the public detections and, per yaw method, Acc30 / median
  error on the tracked boxes matched to ground truth (``baseline run --task tracking --tracker``).
* ``boxes``: one row per (dataset, yaw-task boxes of ``baselines.box_noise.YAW_BOXES``) with
  Acc30 / median error per method over all labelled boxes (``baseline run --task yaw --boxes``).

``--docs FILE`` replaces the section between this script's markers in FILE (appended if absent)
with the Markdown tables; ``--out`` writes them in ``--format``, else they go to stdout.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
from pathlib import Path

from boatbench import tables
from boatbench.baselines import results_store

REPO = Path(__file__).resolve().parents[1]
DATASETS = ("synth-uav", "synth-usv")
METHODS = ("hyperposepdf", "mode-running-mean", "distribution-running-mean", "implicitpdf", "trajectory")
LABEL = {"implicitpdf": "ImplicitPDF", "hyperposepdf": "HyperPosePDF", "mode-running-mean": "+Mode RM",
         "distribution-running-mean": "+Distr. RM", "trajectory": "Trajectory"}
BOXES_LABEL = {"gt": "ground truth", "jittered": "ground truth + measured detector noise",
               "detections": "public detections matched at IoU ≥ 0.5"}
BEGIN, END = "<!-- make_tracker_table: begin -->", "<!-- make_tracker_table: end -->"


def _run(methods, ds, split, task, out: Path, data_root, reuse: bool, **kw):
    """``run_methods`` into ``out``, or the submissions already there (``reuse``) -> (paths, run info)."""
    import json

    from boatbench.baselines.run import run_methods

    paths = [out / task / f"{m}.json" for m in methods]
    if reuse and all(p.exists() for p in paths) and (out / "run_info.json").exists():
        return paths, json.loads((out / "run_info.json").read_text())
    info: dict = {}
    return run_methods(methods, ds, split, task, out, data_root=data_root, info=info, **kw), info


def _stored(store, kind: str, name: str, methods):
    """The stored row ``name`` of ``kind`` ("trackers" or "boxes") if it has every method asked for."""
    rec = results_store.load_records(Path(store) / kind).get(name) if store else None
    return rec["row"] if rec and set(methods) <= set(rec["row"]["yaw"]) else None


def _keep(store, kind: str, name: str, row: dict) -> None:
    if store:
        results_store.write_record(Path(store) / kind, name, {**results_store.stamp(), "row": row})


def run_trackers(data_root, split, methods, runs: Path, progress: bool, reuse: bool = False,
                 datasets=DATASETS, store=None, rerun: bool = False) -> list[dict]:
    """One row per (dataset, tracker): tracking metrics and per-method yaw metrics.

    ``store``: a folder of rows kept between runs (``<store>/trackers/<split>-<dataset>-<tracker>.json``);
    a stored row of the current generator with every method is taken as it is (unless ``rerun``),
    every row computed is stored. ``datasets``: the datasets to run; the others' rows come only
    from the store (missing rows are left out)."""
    from tqdm import tqdm

    from boatbench.baselines.tracking import TRACKERS
    from boatbench.scoring import evaluate

    rows = []
    jobs = [(ds, t) for ds in DATASETS for t in TRACKERS]
    for ds, trk in tqdm(jobs, desc="trackers", disable=not progress):
        name = f"{split}-{ds}-{trk}"
        row = None if rerun and ds in datasets else _stored(store, "trackers", name, methods)
        if row is not None or ds not in datasets:
            rows += [row] if row is not None else []
            continue
        paths, info = _run(methods, ds, split, "tracking", runs / f"{ds}-{split}-{trk}", data_root, reuse,
                           tracker=trk)
        row = {"dataset": ds, "tracker": TRACKERS[trk].label, "key": trk, "seconds": info.get("total_seconds", 0),
               "tracking_seconds": info["tracking_seconds"]["tracking"], "yaw": {}}
        for p in paths:
            res = evaluate(p, data_root=data_root)["metrics"]
            t, y = res["tracking"], res["yaw"]
            row.update({"HOTA": t["HOTA"], "MOTA": t["MOTA"], "IDs": t["IDSW"], "Frag": t["Frag"]})
            row["yaw"][p.stem] = {"acc30": y["acc30"], "median_error": y["median_error"], "n": y["n"]}
        _keep(store, "trackers", name, row)
        rows.append(row)
    return rows


def run_boxes(data_root, split, methods, runs: Path, progress: bool, reuse: bool = False,
              datasets=DATASETS, store=None, rerun: bool = False) -> list[dict]:
    """One row per (dataset, yaw-task boxes): per-method yaw metrics over all labelled boxes
    (``store``, ``datasets``, ``rerun`` as for :func:`run_trackers`, kind ``boxes``)."""
    from tqdm import tqdm

    from boatbench.baselines.box_noise import YAW_BOXES
    from boatbench.scoring import evaluate

    rows = []
    jobs = [(ds, b) for ds in DATASETS for b in YAW_BOXES]
    for ds, boxes in tqdm(jobs, desc="yaw boxes", disable=not progress):
        name = f"{split}-{ds}-{boxes}"
        row = None if rerun and ds in datasets else _stored(store, "boxes", name, methods)
        if row is not None or ds not in datasets:
            rows += [row] if row is not None else []
            continue
        paths, info = _run(methods, ds, split, "yaw", runs / f"{ds}-{split}-yaw-{boxes}", data_root, reuse,
                           boxes=boxes)
        row = {"dataset": ds, "boxes": boxes, "yaw": {}, "noise": info.get("detector_noise"),
               "seconds": info.get("total_seconds", 0)}
        for p in paths:
            y = evaluate(p, data_root=data_root)["metrics"]["yaw"]
            row["yaw"][p.stem] = {"acc30": y["acc30"], "median_error": y["median_error"], "n": y["n"],
                                  "n_missing": y["n_missing"]}
        _keep(store, "boxes", name, row)
        rows.append(row)
    return rows


def _f(v, nd=1) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def _yaw_cell(y: dict | None) -> str:
    return "-" if y is None else f"{_f(y['acc30'])} / {_f(y['median_error'])}"


def tracker_grid(rows, methods) -> tuple[list[str], list[list[str]]]:
    head = ["Dataset", "Tracker", "HOTA ↑", "MOTA ↑", "IDs ↓", "Frag ↓"] + [LABEL[m] + " Acc30 / ME" for m in methods]
    body = [[r["dataset"], r["tracker"], _f(r["HOTA"]), _f(r["MOTA"]), str(r["IDs"]), str(r["Frag"])]
            + [_yaw_cell(r["yaw"].get(m)) for m in methods] for r in rows]
    return head, body


def boxes_grid(rows, methods) -> tuple[list[str], list[list[str]]]:
    head = ["Dataset", "Boxes", "missing"] + [LABEL[m] + " Acc30 / ME" for m in methods]
    body = []
    for r in rows:
        miss = next(iter(r["yaw"].values()))
        body.append([r["dataset"], r["boxes"], f"{miss['n_missing']} of {miss['n']}"]
                    + [_yaw_cell(r["yaw"].get(m)) for m in methods])
    return head, body


def _align(head, numeric_from: int) -> str:
    return "l" * numeric_from + "r" * (len(head) - numeric_from)


def render(fmt: str, grids) -> str:
    parts = []
    for title, (head, body), nf in grids:
        if fmt == "markdown":
            parts.append(f"### {title}\n\n" + tables.markdown(head, body, _align(head, nf)).rstrip("\n"))
        elif fmt == "latex":
            parts.append(f"% {title}\n" + tables.latex(head, body, _align(head, nf), rule_between_groups=True).rstrip("\n"))
        else:
            parts.append(tables.csv_text(head, body))
    return "\n\n".join(parts) + "\n"


def benchmark_note(data_root, split: str) -> str:
    """``synthetic benchmark, <preset> preset, seed <seed>`` as the data root's split records it."""
    from boatbench.dataset.registry import load_split

    info = load_split(DATASETS[0], split, data_root=data_root).info or {}
    return f"synthetic benchmark, {info.get('preset', 'unknown')} preset, seed {info.get('seed', '?')}"


def docs_section(split, preset_note, grids, boxes_rows, seconds, missing=()) -> str:
    """The Markdown section for docs/results.md; ``seconds``: total run time of the submissions;
    ``missing``: the rows nobody has run yet (named in a line)."""
    from boatbench.dataset.root import generator_version

    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip() or "unknown"
    out = [BEGIN, "", f"## Tracker rows and yaw on detector boxes ({split}; the paper's Table 2, Table 1 vs Table 3)", "",
           f"Generated by `python scripts/make_tracker_table.py --data-root DIR --split {split} --docs docs/results.md` "
           f"(do not edit by hand); {preset_note}; generator {generator_version()}, commit {commit}, "
           f"Python {platform.python_version()}, "
           f"{time.strftime('%Y-%m-%d')}; the runs took {seconds:.0f} s on a shared 2-core CPU. Acc30 % / median error °. "
           "Single runs without intervals: the differences between rows are not tested here, and on a split "
           "of a few hundred labelled boxes a few points are within noise. Tracker rows: the yaw columns "
           "score the tracked boxes matched to ground truth (IoU ≥ 0.5), one aggregation history per track; "
           "trackers whose rows are identical gave identical tracks. Boxes rows: every labelled box, a "
           "missing prediction (no matched detection) counted as 180° (docs/baselines.md, yaw on detector "
           "boxes).", ""]
    if missing:
        out += ["**Rows not run yet** (a later run with `--datasets` adds them): " + ", ".join(missing) + ".", ""]
    for title, (head, body), nf in grids:
        out += [f"### {title}", "", tables.markdown(head, body, _align(head, nf)).rstrip("\n"), ""]
    noise = [r for r in boxes_rows if r.get("noise")]
    if noise:
        out.append("Detector noise measured on the train split's public detections (per x, y, w, h: "
                   "bias and spread as fractions of the box width/height, plus spread in pixels):")
        out.append("")
        for r in noise:
            n = r["noise"]
            out.append(f"* {r['dataset']}: bias {n['bias']}, relative std {n['rel_std']}, "
                       f"absolute std {n['abs_std']} px ({n['n_pairs']} matched pairs)")
        out.append("")
    out.append(END)
    return "\n".join(out) + "\n"


def write_docs(path: Path, section: str) -> None:
    text = path.read_text() if path.exists() else ""
    if BEGIN in text and END in text:
        a, b = text.index(BEGIN), text.index(END) + len(END)
        text = text[:a] + section.rstrip("\n") + text[b:]
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--runs", default="runs/trackers", help="folder for the submissions")
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--tables", nargs="+", default=["trackers", "boxes"], choices=("trackers", "boxes"))
    ap.add_argument("--format", default="markdown", choices=("markdown", "latex", "csv"))
    ap.add_argument("--out", help="write the tables here (default: stdout)")
    ap.add_argument("--docs", help="replace this script's section of a Markdown file (e.g. docs/results.md)")
    ap.add_argument("--reuse", action="store_true", help="score the submissions already in --runs")
    results_store.add_store_arguments(ap, DATASETS, "row")
    ap.add_argument("--preset-note", default=None,
                    help="which benchmark the data root holds, for the docs line (default: read from the "
                         "data root's split)")
    args = ap.parse_args(argv)
    progress = sys.stderr.isatty()
    runs = Path(args.runs)
    grids, boxes_rows, rows = [], [], []
    if "trackers" in args.tables:
        rows = run_trackers(args.data_root, args.split, args.methods, runs, progress, args.reuse,
                            args.datasets, args.store or None, args.rerun)
        grids.append(("Trackers on the public detections (the paper's Table 2)", tracker_grid(rows, args.methods), 2))
    if "boxes" in args.tables:
        boxes_rows = run_boxes(args.data_root, args.split, args.methods, runs, progress, args.reuse,
                               args.datasets, args.store or None, args.rerun)
        grids.append(("Yaw task by the boxes it crops", boxes_grid(boxes_rows, args.methods), 2))
    text = render(args.format, grids)
    if args.out:
        Path(args.out).write_text(text)
    elif not args.docs:
        sys.stdout.write(text)
    if args.docs:
        from boatbench.baselines.box_noise import YAW_BOXES
        from boatbench.baselines.tracking import TRACKERS

        have = {(r["dataset"], r.get("key", r.get("boxes"))) for r in rows + boxes_rows}
        missing = [f"{ds} {TRACKERS[t].label}" for ds in DATASETS for t in TRACKERS
                   if "trackers" in args.tables and (ds, t) not in have]
        missing += [f"{ds} {b} boxes" for ds in DATASETS for b in YAW_BOXES
                    if "boxes" in args.tables and (ds, b) not in have]
        write_docs(Path(args.docs), docs_section(args.split, args.preset_note or benchmark_note(args.data_root, args.split),
                                                grids, boxes_rows,
                                                sum(r["seconds"] for r in rows + boxes_rows), missing))
    return 0


if __name__ == "__main__":
    from boatbench.errors import exit_code_of

    sys.exit(exit_code_of(main))
