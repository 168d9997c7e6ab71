"""The docs tables made from stored records (``results/<kind>/*.json``), and a check that the docs match.

Each table lives in a docs page between ``<!-- record:<name> -->`` and ``<!-- /record:<name> -->``;
:data:`TABLES` says which page, which store folder and which renderer. A renderer reads only
records of the current synthetic generator (``baselines.results_store.load_records``); with none it
writes the one line that says which command makes them. Usage::

    python scripts/docs_tables.py            # rewrite the tables in docs/ from results/
    python scripts/docs_tables.py --check    # exit 1 and name the tables that differ

Records are written by: ``scripts/fit_temporal.py`` (``temporal/``), ``scripts/ablate_drm.py``
(``ablation/``), ``scripts/sweep_drm.py`` (``sweep/``), ``scripts/power_splits.py`` (``power/``),
``scripts/measure_temporal.py`` (``frame_to_frame/``), ``scripts/record_counts.py`` (``counts/``),
``scripts/world_report.py`` (``world/``) and ``scripts/ablate_world.py`` (``world-ablation/``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STORE = REPO / "results"
SPLIT_ORDER = {"train": 0, "val": 1, "test": 2}


def _records(store, kind: str) -> dict:
    from boatbench.baselines import results_store

    return results_store.load_records(Path(store) / kind)


def _missing(kind: str, command: str) -> str:
    from boatbench.dataset.root import generator_version

    return f"No stored `results/{kind}/` record of generator {generator_version()} yet: run `{command}`.\n"


def _by_split(recs: dict):
    return sorted(recs.items(), key=lambda kv: (kv[1].get("dataset", ""), SPLIT_ORDER.get(kv[1].get("split"), 9),
                                                kv[1].get("task", ""), kv[0]))


def _pm(x: float, nd: int = 1) -> str:
    return f"{x:+.{nd}f}".replace("-", "−")


def _ci(iv, nd: int = 1) -> str:
    return f"[{_pm(iv[0], nd)}, {_pm(iv[1], nd)}]"


def _p_eq(p) -> str:
    from boatbench.scoring.comparison_report import format_p_phrase

    return format_p_phrase(p)


# --- renderers -----------------------------------------------------------------------------------

def counts_table(store) -> str:
    recs = _records(store, "counts")
    if not recs:
        return _missing("counts", "python scripts/record_counts.py --data-root DIR")
    lines = ["| dataset | split | preset | videos | frames | boxes | labelled | ignored |",
             "|---|---|---|--:|--:|--:|--:|--:|"]
    for _, r in sorted(_by_split(recs), key=lambda kv: kv[1]["preset"] != "default"):
        lines.append(f"| {r['dataset']} | {r['split']} | {r['preset']} | {r['videos']} | {r['frames']:,} | "
                     f"{r['boxes']:,} | {r['labelled']:,} | {r['ignored']:,} |")
    return "\n".join(lines) + "\n"


def temporal_table(store) -> str:
    from fit_temporal import docs_block

    return docs_block(store)


def ablation_table(store) -> str:
    recs = _records(store, "ablation")
    if not recs:
        return _missing("ablation", "python scripts/ablate_drm.py --data-root DIR runs/uav runs/usv")
    out = []
    for name, r in _by_split(recs):
        out.append(f"{r['dataset']} {r['split']}, task {r['task']} (`results/ablation/{name}.json`; "
                   f"{r['videos']} videos, {r['boxes']} scored boxes, {r['resamples']} resamples):\n")
        out.append("| step | acc30 % [95 % CI] | median ° | loglik | cov90 % | Δacc30 to the row above [95 % CI], p |")
        out.append("|---|--:|--:|--:|--:|--:|")
        for s in r["steps"]:
            c = s.get("acc30_vs_above")
            diff = "" if c is None else f"{_pm(c['difference'])} {_ci(c['interval'])}, {_p_eq(c['p_value'])}"
            out.append(f"| {s['step']} | {s['acc30']:.1f} {_ci(s['acc30_interval']).replace('+', '')} | "
                       f"{s['median_error']:.1f} | {s['loglik']:.2f} | {s['coverage90']:.1f} | {diff} |")
        out.append("")
    return "\n".join(out)


def sweep_table(store) -> str:
    recs = _records(store, "sweep")
    if not recs:
        return _missing("sweep", "python scripts/sweep_drm.py --data-root DIR runs/uav runs/usv")
    out = []
    for name, r in _by_split(recs):
        out.append(f"{r['dataset']} {r['split']}, task {r['task']} (`results/sweep/{name}.json`), "
                   "acc30 % / median error °:\n")
        out.append("| variant | acc30 / median |")
        out.append("|---|--:|")
        for row in r["rows"]:
            out.append(f"| {row['variant']} | {row['acc30']:.1f} / {row['median_error']:.1f} |")
        out.append("")
    return "\n".join(out)


def power_table(store) -> str:
    recs = _records(store, "power")
    if not recs:
        return _missing("power", "python scripts/power_splits.py --data-root DIR")
    lines = ["| dataset / split | B − A | videos | D (points) | per-video d_v, min / max | s | N, normal approx. | "
             "simulated power at that N | N, simulated t test | power now |",
             "|---|---|--:|--:|--:|--:|--:|--:|--:|--:|"]
    for _, r in _by_split(recs):
        for pair, a in r["pairs"].items():
            sim = a["videos_for_80pct_power_simulated"]
            lines.append(f"| {r['dataset']} {r['split']} | {pair} | {a['videos']} | {_pm(a['difference'], 2)} | "
                         f"{_pm(a['spread_of_d'][0])} / {_pm(a['spread_of_d'][1])} | {a['per_video_sd']:.2f} | "
                         f"{a['videos_for_80pct_power']} | {a['simulated_power_at_that_n']:.2f} | "
                         f"{'> 200' if sim is None else sim} | {a['power_at_current_n']:.2f} |")
    d = next(iter(recs.values()))
    return "\n".join(lines) + (f"\n\n(δ = {d['delta']:g} acc30 points, level {d['alpha']:g}, power "
                               f"{d['power']:g}.)\n")


def frame_to_frame_table(store) -> str:
    recs = _records(store, "frame_to_frame")
    if not recs:
        return _missing("frame_to_frame", "python scripts/measure_temporal.py --data-root DIR")
    lines = ["| dataset / split | videos | tracks | crop diff | 1 px shift | P(wrong) | P(wrong at t+1 \\| wrong at t) | "
             "always wrong | pred. step (median) | GT yaw over a track (net) | track length |",
             "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|"]
    for _, r in _by_split(recs):
        m = r["measured"]
        lines.append(f"| {r['dataset']} {r['split']} | {m['videos']} | {m['tracks']} | {m['crop_diff']:.2f} | "
                     f"{m['shift_1px']:.2f} | {100 * m['p_wrong']:.1f} % | {100 * m['p_wrong_given_wrong']:.1f} % | "
                     f"{100 * m['always_wrong']:.1f} % | {m['pred_step_median_deg']:.2f}° | "
                     f"{m['gt_track_net_deg']:.1f}° | {m['track_s']:.2f} s |")
    return "\n".join(lines) + "\n"


def world_table(store) -> str:
    recs = _records(store, "world")
    if not recs:
        return _missing("world", "python scripts/world_report.py --data-root DIR --runs RUNS --splits val test")
    return world_rows(recs)


def world_rows(recs: dict) -> str:
    """The world records' two tables: methods with their temporal diagnostics, then the comparisons."""
    lines = ["| dataset / split | videos | labelled boxes | tracks (5+) | track length, median | GT yaw sweep per "
             "track, median | method | acc30 % | median error | persistence | wrong boxes in runs of 1-2 / 3-9 / "
             "10+ frames | boxes in tracks wrong on every / most frames | consensus ceiling |",
             "|---|--:|--:|--:|--:|--:|---|--:|--:|--:|--:|--:|--:|"]
    for _, r in _by_split(recs):
        w = r["world"]
        for name in sorted(r["methods"], key=lambda n: (n != "hyperposepdf", n)):
            m = r["methods"][name]
            runs = (m["wrong_in_runs_1_2"], m["wrong_in_runs_3_4"] + m["wrong_in_runs_5_9"],
                    m["wrong_in_runs_10_19"] + m["wrong_in_runs_20_plus"])
            lines.append(f"| {r['dataset']} {r['split']} | {w['videos']} | {w['labelled_boxes']:,} | {w['tracks_5plus']} | "
                         f"{w['track_frames_median']:.0f} frames ({w['track_seconds_median']:.1f} s) | "
                         f"{w['gt_yaw_sweep_median_deg']:.0f}° | {name} | {m['acc30']:.1f} | {m['median_error']:.1f}° | "
                         f"{m['persistence']:.1f} % | {runs[0]:.0f} / {runs[1]:.0f} / {runs[2]:.0f} % | "
                         f"{m['always_wrong_tracks']:.1f} / {m['mostly_wrong_tracks']:.1f} % | "
                         f"{m['consensus_ceiling']:.1f} |")
    lines += ["", "| dataset / split | B − A | Δ acc30 [95 % CI], p (Holm-adjusted over the split's comparisons) | "
              "Δ median error [95 % CI], p (Holm) |", "|---|---|--:|--:|"]
    for _, r in _by_split(recs):
        pairs: dict = {}
        for c in r["comparisons"]:
            pairs.setdefault(f"{c['b']} − {c['a']}", {})[c["metric"]] = c
        for pair, cs in pairs.items():
            cells = [f"{_pm(c['difference'])} {_ci(c['interval'])}, {_p_eq(c.get('p_adjusted', c['p_value']))}"
                     if c else "" for c in (cs.get("acc30"), cs.get("median_error"))]
            lines.append(f"| {r['dataset']} {r['split']} | {pair} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


#: The paper's single-image HyperPosePDF (its Table 1) and issue targets for the synthetic world:
#: dataset -> (acc30 %, allowed acc30 distance, median error deg, allowed median distance).
WORLD_TARGETS = {"synth-uav": (65.6, 5.0, 20.1, 5.0), "synth-usv": (42.5, 5.0, 41.8, 8.0)}
PERSISTENCE_TARGET = 70.0
DRM_GAIN_TARGET = 4.0


def world_targets_table(store) -> str:
    recs = _records(store, "world")
    if not recs:
        return _missing("world", "python scripts/world_report.py --data-root DIR --runs RUNS --splits val test")
    mark = {True: "met", False: "**not met**"}
    lines = ["| dataset / split | single-image acc30 (paper ± allowed) | median error (paper ± allowed) | "
             f"persistence (≤ {PERSISTENCE_TARGET:g} %) | DRM − single acc30 (≥ +{DRM_GAIN_TARGET:g}, interval above 0) | "
             "DRM − single median error (below 0) |", "|---|--:|--:|--:|--:|--:|"]
    for _, r in _by_split(recs):
        acc, da, med, dm = WORLD_TARGETS[r["dataset"]]
        m = r["methods"]["hyperposepdf"]
        cs = {c["metric"]: c for c in r["comparisons"]
              if c["a"] == "hyperposepdf" and c["b"] == "distribution-running-mean"}
        ga, gm = cs.get("acc30"), cs.get("median_error")
        gain = (f"{_pm(ga['difference'])} {_ci(ga['interval'])}: "
                f"{mark[ga['difference'] >= DRM_GAIN_TARGET and ga['interval'][0] > 0]}") if ga else ""
        med_gain = f"{_pm(gm['difference'])}° {_ci(gm['interval'])}: {mark[gm['difference'] < 0]}" if gm else ""
        lines.append(f"| {r['dataset']} {r['split']} | {m['acc30']:.1f} ({acc:g} ± {da:g}): {mark[abs(m['acc30'] - acc) <= da]} | "
                     f"{m['median_error']:.1f}° ({med:g} ± {dm:g}): {mark[abs(m['median_error'] - med) <= dm]} | "
                     f"{m['persistence']:.1f} %: {mark[m['persistence'] <= PERSISTENCE_TARGET]} | {gain} | {med_gain} |")
    return "\n".join(lines) + "\n"


def world_ablation_table(store) -> str:
    recs = _records(store, "world-ablation")
    if not recs:
        return _missing("world-ablation", "python scripts/ablate_world.py --dataset synth-uav --work DIR")
    out = []
    for name, r in _by_split(recs):
        out.append(f"{r['dataset']} val sample of {r['videos']} videos (`results/world-ablation/{name}.json`), the "
                   "shipped HyperPosePDF:\n")
        out.append("| sample | labelled boxes | acc30 % | median error | persistence | consensus ceiling | "
                   "DRM − single acc30 |")
        out.append("|---|--:|--:|--:|--:|--:|--:|")
        for sample, s in sorted(r["samples"].items(), key=lambda kv: kv[0] != "world"):
            m = s["single"]
            label = "the whole world" if sample == "world" else f"without {sample}"
            out.append(f"| {label} | {s['world']['labelled_boxes']:,} | {m['acc30']:.1f} | {m['median_error']:.1f}° | "
                       f"{m['persistence']:.1f} % | {m['consensus_ceiling']:.1f} | {_pm(s['drm_gain'])} |")
        out.append("")
    return "\n".join(out)


#: name -> (docs page, renderer)
TABLES = {
    "world": ("docs/synthetic.md", world_table),
    "world-targets": ("docs/synthetic.md", world_targets_table),
    "world-ablation": ("docs/synthetic.md", world_ablation_table),
    "counts": ("docs/synthetic.md", counts_table),
    "frame-to-frame": ("docs/synthetic.md", frame_to_frame_table),
    "power": ("docs/synthetic.md", power_table),
    "temporal": ("docs/baselines.md", temporal_table),
    "ablation": ("docs/baselines.md", ablation_table),
    "sweep": ("docs/baselines.md", sweep_table),
}


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- record:{re.escape(name)} -->\n)(.*?)(<!-- /record:{re.escape(name)} -->)", re.S)


def render(text: str, name: str, store) -> str:
    """``text`` with table ``name`` regenerated (the page must hold its markers once)."""
    pat = _pattern(name)
    if len(pat.findall(text)) != 1:
        raise ValueError(f"expected the markers of table {name!r} once")
    body = TABLES[name][1](store)
    return pat.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n" + m.group(3), text)


def regenerate(store=STORE, repo=REPO, write: bool = True) -> list[str]:
    """Regenerate every table; returns the names of the tables that changed (written if ``write``)."""
    changed = []
    pages: dict[str, str] = {}
    for name, (page, _) in TABLES.items():
        text = pages.setdefault(page, (Path(repo) / page).read_text())
        new = render(text, name, store)
        if new != text:
            changed.append(name)
        pages[page] = new
    if write:
        for page, text in pages.items():
            if (Path(repo) / page).read_text() != text:
                (Path(repo) / page).write_text(text)
    return changed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default=str(STORE))
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a table differs from the store")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO / "scripts"))
    changed = regenerate(args.store, write=not args.check)
    if args.check and changed:
        print(f"error: docs tables differ from the stored records: {', '.join(changed)} "
              "(run python scripts/docs_tables.py)", file=sys.stderr)
        return 1
    for name in changed:
        print(f"{TABLES[name][0]}: table {name} regenerated")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(REPO / "scripts"))
    raise SystemExit(main())
