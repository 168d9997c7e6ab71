"""Regenerate docs/results.md and its figures from real runs of the bundled baselines.

Every number comes from ``boatbench.baselines.run.run_methods`` (submission files) scored by
``boatbench.scoring.evaluate``, with 95 % bootstrap intervals over videos and paired permutation
tests from ``boatbench.scoring.intervals``. Usage::

    python scripts/make_results.py --data-root DIR [--splits val test] [--runs runs/results] [--resamples N]
        [--datasets D ...] [--store results] [--rerun] [--no-docs]

A regeneration is made of run groups (one dataset, split, task and training seed; all of its
methods). Each group scored is kept in ``--store`` (``results/<group>.json``: metrics, intervals
and paired comparisons; no submissions), and a stored group of the current synthetic generator
is not run again, so the hours a whole regeneration takes on a CPU can be spread over several
runs (``--datasets``, ``--seeds``, ``--splits`` pick what to run; the page takes the rest from
the store and says "not run" for groups nobody has run yet).

Writes ``docs/results.md``, ``docs/img/baselines_polar_<dataset>.png`` (predicted yaw
distributions beside their crops) and ``docs/img/baselines_sequence.png`` (a track on which the
single-image prediction flips and the aggregated one does not, as the paper's Figure 1).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from boatbench.baselines import results_store

REPO = Path(__file__).resolve().parents[1]
DATASETS = ("synth-uav", "synth-usv")
METHODS = ("hyperposepdf", "hyperposepdf-marginal-mode", "implicitpdf", "mode-running-mean",
           "distribution-running-mean-paper", "distribution-running-mean", "flip-vote", "flip-vote-offline",
           "hmm-filter", "hmm-smoother", "hmm-filter-trajectory", "hmm-smoother-trajectory", "trajectory")
LABEL = {"implicitpdf": "ImplicitPDF", "hyperposepdf": "HyperPosePDF",
         "hyperposepdf-marginal-mode": "HyperPosePDF (marginal mode)", "mode-running-mean": "+Mode Running Mean",
         "distribution-running-mean-paper": "+Distribution Running Mean (paper's equations only)",
         "distribution-running-mean": "+Distribution Running Mean (extended: fusion, re-init, pooling)",
         "flip-vote": "+Flip vote (causal)", "flip-vote-offline": "+Flip vote (offline)",
         "hmm-filter": "+HMM filter (causal)", "hmm-smoother": "+HMM smoother (offline)",
         "hmm-filter-trajectory": "+HMM filter + sea-plane motion (causal)",
         "hmm-smoother-trajectory": "+HMM smoother + sea-plane motion (offline)",
         "trajectory": "Trajectory-based"}
#: The primary comparison, declared before any result is read: does the distribution running mean
#: improve the single image's acc30? One test per (dataset, task) cell of a split; the family of
#: those tests is corrected by Holm (boatbench.scoring.intervals.adjust_p_values). Every other row
#: (other pairs, the median error) is exploratory: shown with its raw p, never called significant.
PRIMARY_PAIR = ("hyperposepdf", "distribution-running-mean")
PRIMARY_METRIC = "acc30"
CORRECTION = "holm"
#: Paired comparisons reported (a, b): b - a on the same videos.
PAIRS = (("hyperposepdf", "distribution-running-mean"), ("hyperposepdf-marginal-mode", "distribution-running-mean"),
         ("hyperposepdf-marginal-mode", "distribution-running-mean-paper"), ("hyperposepdf", "implicitpdf"),
         ("hyperposepdf", "hmm-filter"), ("hyperposepdf", "hmm-smoother"), ("distribution-running-mean", "hmm-smoother"),
         ("hyperposepdf", "hmm-filter-trajectory"), ("hyperposepdf", "hmm-smoother-trajectory"),
         ("hmm-smoother", "hmm-smoother-trajectory"))
RESAMPLES = 10_000


#: The result tasks: (name, run_methods task, yaw-task boxes, run folder suffix, methods).
TASKS = (("yaw", "yaw", "gt", "", METHODS),
         ("tracking", "tracking", "gt", "", METHODS),
         ("yaw on detector boxes", "yaw", "detections", "-detector-boxes",
          ("hyperposepdf", "hyperposepdf-marginal-mode", "mode-running-mean", "distribution-running-mean-paper",
           "distribution-running-mean", "hmm-filter", "hmm-smoother", "hmm-filter-trajectory", "hmm-smoother-trajectory")))
TASK_NAMES = tuple(t[0] for t in TASKS)
#: Training seeds reported (0 = the shipped checkpoints; k > 0 from baselines/checkpoints/seeds/).
SEEDS = (0, 1, 2)
#: Methods rerun with the other seeds' checkpoints (on the first split only), and pairs compared per seed.
SEED_METHODS = ("hyperposepdf", "distribution-running-mean", "implicitpdf", "hmm-smoother-trajectory")
SEED_PAIRS = (("hyperposepdf", "distribution-running-mean"), ("hyperposepdf", "implicitpdf"),
              ("hyperposepdf", "hmm-smoother-trajectory"))


def seed_checkpoints(ds: str, seed: int) -> dict | None:
    """``{model: checkpoint}`` of training seed ``seed`` (None for seed 0: the shipped ones); ``{}``
    when that seed's checkpoints are not there (it is then left out)."""
    if seed == 0:
        return None
    from boatbench.baselines.checkpoint import seed_checkpoint

    found = {m: seed_checkpoint(m, ds, seed) for m in ("hyperposepdf", "implicitpdf")}
    return {m: p for m, p in found.items() if p.is_file() and trained_on_this_world(p)}


def trained_on_this_world(checkpoint: Path) -> bool:
    """Whether a checkpoint was trained on the current synthetic generator (its side file's
    ``generator_version``): a seed trained on an older world is no sample of this one's recipe."""
    from boatbench.baselines.checkpoint import read_sidecar
    from boatbench.dataset.root import GENERATOR_VERSION

    return (read_sidecar(checkpoint) or {}).get("generator_version") == GENERATOR_VERSION


def run_folder(runs: Path, ds: str, split: str, task_name: str, seed: int = 0) -> Path:
    suffix = dict((t[0], t[3]) for t in TASKS)[task_name]
    return runs / (f"{ds}-{split}{suffix}" + (f"-seed{seed}" if seed else ""))


def submission_path(runs: Path, ds: str, split: str, task_name: str, method: str, seed: int = 0) -> Path:
    task = dict((t[0], t[1]) for t in TASKS)[task_name]
    return run_folder(runs, ds, split, task_name, seed) / task / f"{method}.json"


def group_name(ds: str, split: str, task_name: str, seed: int = 0) -> str:
    """The name of a run group (one dataset, split, task and training seed), its store file's stem."""
    task = {"yaw": "yaw", "tracking": "tracking", "yaw on detector boxes": "yaw-detector-boxes"}[task_name]
    return f"{ds}-{split}-{task}" + (f"-seed{seed}" if seed else "")


def group_jobs(splits, seeds=SEEDS, datasets=DATASETS) -> list:
    """The run groups ``(dataset, split, task tuple, seed)``: every split with seed 0, the first split
    with the other seeds."""
    jobs = [(ds, split, t, 0) for ds in datasets for split in splits for t in TASKS] if 0 in seeds else []
    for seed in [sd for sd in seeds if sd]:
        jobs += [(ds, splits[0], t, seed) for ds in datasets for t in TASKS]
    return jobs


def group_methods(ds: str, methods, seed: int) -> list:
    """The methods a group runs: all of its task's for seed 0; for another seed those of
    :data:`SEED_METHODS` whose checkpoints that seed has (none: the group is skipped)."""
    if not seed:
        return list(methods)
    from boatbench.baselines.run import METHODS as RUN_METHODS

    ckpts = seed_checkpoints(ds, seed)
    return [m for m in methods if m in SEED_METHODS and RUN_METHODS[m]["model"] in ckpts]


def _slim(result: dict) -> dict:
    """What the page needs of a scored result: metrics, intervals, the number of videos, the gt hash."""
    return {"metrics": result["metrics"], "intervals": result.get("intervals"),
            "videos": len(result.get("per_video") or []), "gt_sha256": result.get("gt_sha256")}


def run_all(data_root, splits, runs: Path, progress: bool, reuse: bool = False, resamples: int = RESAMPLES,
            only=None, score: bool = True, run: bool = True, seeds=SEEDS, datasets=DATASETS,
            store: Path | None = None, rerun: bool = False):
    """Run and score every (dataset, split, task, method) with the shipped checkpoints, and
    :data:`SEED_METHODS` with the other seeds' on the first split. Returns ``(results, comps,
    infos, seeds)``: results keyed ``(dataset, split, task name, method, seed)`` (``metrics``,
    ``intervals``, ``videos``, ``gt_sha256``), comps keyed ``(dataset, split, task name, a, b,
    seed)``, ``seeds`` the seeds run.

    ``store``: a folder of scored groups (one JSON file per group, :func:`group_name`); a group
    there, scored on the current generator with ``resamples``, is taken as it is (not run again
    unless ``rerun``), and every group scored here is written there, so a regeneration can be
    spread over several sessions. ``reuse``: keep the submissions already in ``runs`` and run only
    the missing methods; ``only``: run just these methods (a stage of a long regeneration);
    ``score=False``: run, do not score; ``run=False``: score only the submissions already in
    ``runs`` (the others are reported as not run); ``datasets``: the datasets to run."""
    from boatbench.baselines.run import run_methods
    from boatbench.scoring.intervals import evaluate_with_intervals

    stored = results_store.load_records(store)        # {group name: record} of the current generator
    results, comps, infos, seeds_run = {}, {}, {}, {0}
    for ds, split, (name, task, boxes, _, methods), seed in group_jobs(splits, seeds, datasets):
        methods = group_methods(ds, methods, seed)
        if not methods:
            continue
        whole = set(methods)                          # a group is stored only when all of these are scored
        if seed:
            seeds_run.add(seed)
        gname = group_name(ds, split, name, seed)
        rec = stored.get(gname)
        if (rec is not None and not rerun and only is None and score
                and rec.get("resamples") == resamples and set(methods) <= set(rec["methods"])):
            _take(rec, ds, split, name, seed, results, comps, infos)
            continue
        out = run_folder(runs, ds, split, name, seed)
        info_path = out / f"run_info_{task}.json"          # the yaw and tracking tasks share a folder
        info = json.loads(info_path.read_text()) if reuse and info_path.exists() else {}
        todo = [m for m in methods if not (reuse and (out / task / f"{m}.json").exists())]
        if only is not None:
            todo = [m for m in todo if m in only]
        if not run:
            todo, methods = [], [m for m in methods if (out / task / f"{m}.json").exists()]
        if todo:
            new: dict = {}
            run_methods(todo, ds, split, task, out, data_root=data_root, progress=progress, info=new,
                        boxes=boxes, checkpoints=seed_checkpoints(ds, seed))
            new["methods"] = {**info.get("methods", {}), **new["methods"]}
            new["total_seconds"] = round(info.get("total_seconds", 0) + new["total_seconds"], 2)
            info = new
            info_path.write_text(json.dumps(info, indent=2))
        if not score or not methods:
            continue
        rec = {**results_store.stamp(), "resamples": resamples, "run_info": info, "methods": {}, "comparisons": {}}
        for m in methods:
            p = out / task / f"{m}.json"
            rec["methods"][m] = _slim(evaluate_with_intervals(p, data_root=data_root, resamples=resamples))
        rec["comparisons"] = group_comparisons(out / task, methods, seed, data_root, resamples)
        if store and set(methods) == whole:
            results_store.write_record(store, gname, rec)
        _take(rec, ds, split, name, seed, results, comps, infos)
    return results, comps, infos, sorted(seeds_run)


def _take(rec: dict, ds, split, name, seed, results, comps, infos) -> None:
    """Add one group's record to the keyed results, comparisons and run infos."""
    for m, r in rec["methods"].items():
        results[(ds, split, name, m, seed)] = r
    for pair, c in rec["comparisons"].items():
        a, b = pair.split("|")
        comps[(ds, split, name, a, b, seed)] = c
    infos[(ds, split, name, seed)] = rec.get("run_info") or {}


def check_same_ground_truth(results: dict) -> None:
    """Every result of one (dataset, split) was scored against the same ground-truth file (stored
    groups from an older render would otherwise mix in)."""
    seen: dict = {}
    for (ds, split, name, m, seed), r in results.items():
        sha = r.get("gt_sha256")
        if sha and seen.setdefault((ds, split), (sha, name, m, seed))[0] != sha:
            raise SystemExit(f"make_results: {ds} {split}: {name}/{m}/seed {seed} was scored against another "
                             f"ground truth than {'/'.join(map(str, seen[(ds, split)][1:]))}; rerun it (--rerun)")


def group_comparisons(folder: Path, methods, seed: int, data_root, resamples: int = RESAMPLES) -> dict:
    """``{"a|b": {metric: comparison}}`` of one group: :data:`PAIRS` for seed 0, :data:`SEED_PAIRS`
    for the other seeds (acc30 and median error; pairs with a method not run are left out)."""
    from boatbench.scoring.intervals import compare_submissions

    out = {}
    for a, b in (SEED_PAIRS if seed else PAIRS):
        if a not in methods or b not in methods:
            continue
        rep = compare_submissions([folder / f"{a}.json", folder / f"{b}.json"], names=[a, b],
                                  metrics=["acc30", "median_error"], data_root=data_root, resamples=resamples)
        out[f"{a}|{b}"] = {c["metric"]: c for c in rep["comparisons"]}
    return out


def pooled_name(ds: str, split: str, task_name: str) -> str:
    """The store record of a (dataset, split, task)'s comparisons over all training seeds pooled."""
    return group_name(ds, split, task_name) + "-seeds-pooled"


def pooled_seed_comparisons(runs: Path, data_root, split: str, seeds, datasets=DATASETS, store=None,
                            resamples: int = RESAMPLES, rerun: bool = False) -> dict:
    """``{(dataset, task name, a, b): {"seeds": [...], "acc30": comparison, "median_error": ...}}``:
    each pair of :data:`SEED_PAIRS` compared with every seed's run of each method pooled per video
    (``boatbench.scoring.intervals.pool_runs``: one bootstrap draw of videos for all seeds, the
    methods swapped within a video for all seeds at once), so the training seed's noise is
    averaged out and the video stays the unit. Per dataset over the ``seeds`` whose HyperPosePDF
    checkpoint was trained on this world (at least two). Computed for ``datasets`` where every
    seed's submissions are in ``runs`` (and stored), else taken from ``store``."""
    stored = results_store.load_records(store)
    out = {}
    for ds in DATASETS:
        have = [sd for sd in seeds if sd == 0 or "hyperposepdf" in seed_checkpoints(ds, sd)]  # this world's seeds
        if len(have) < 2:
            continue
        for name, _, _, _, _ in TASKS:
            rec = stored.get(pooled_name(ds, split, name))
            runnable = {f"{a}|{b}" for a, b in SEED_PAIRS         # pairs whose every seed's submissions are here
                        if all(submission_path(runs, ds, split, name, m, sd).is_file() for m in (a, b) for sd in have)}
            kept = (rec is not None and rec.get("resamples") == resamples and rec.get("seeds") == have
                    and runnable <= set(rec["comparisons"])
                    and not (rerun and ds in datasets))
            if not kept:
                rec = _pool_seeds(runs, data_root, ds, split, name, have, resamples) if ds in datasets else None
                if rec is None:
                    continue
                if store:
                    results_store.write_record(store, pooled_name(ds, split, name), rec)
            for pair, c in rec["comparisons"].items():
                a, b = pair.split("|")
                out[(ds, name, a, b)] = {"seeds": rec["seeds"], **c}
    return out


def _pool_seeds(runs: Path, data_root, ds: str, split: str, name: str, seeds, resamples: int) -> dict | None:
    """The store record of :func:`pooled_seed_comparisons` for one (dataset, task), or None where
    some seed's submission of every pair is missing from ``runs``."""
    from boatbench.scoring.intervals import paired_comparison, pool_runs, video_scores
    from boatbench.scoring.scorer import evaluate

    rec = {**results_store.stamp(), "resamples": resamples, "seeds": list(seeds), "comparisons": {}}
    pooled: dict = {}
    for a, b in SEED_PAIRS:
        paths = {m: [submission_path(runs, ds, split, name, m, sd) for sd in seeds] for m in (a, b)}
        if not all(p.is_file() for ps in paths.values() for p in ps):
            continue
        for m, ps in paths.items():
            if m not in pooled:
                scored = []
                for p in ps:
                    details: dict = {}
                    res = evaluate(p, data_root=data_root, details=details, breakdowns=False)
                    scored.append(video_scores(res, details, name=m))
                pooled[m] = pool_runs(scored, m)
        rows = paired_comparison(pooled[a], pooled[b], metrics=["acc30", "median_error"], resamples=resamples)
        rec["comparisons"][f"{a}|{b}"] = {r["metric"]: r for r in rows}
    return rec if rec["comparisons"] else None


def pooled_table(pooled: dict, comps: dict | None = None, split: str | None = None) -> str:
    """The paired differences over all seeds pooled (:func:`pooled_seed_comparisons`), the primary
    rows Holm-corrected together, and beside each row the per-seed acc30 gains (``comps``: the
    per-seed comparisons ``(ds, split, task, a, b, seed)`` of ``split``) with a t-test over seeds."""
    adjusted = corrected(pooled)
    lines = ["| Dataset | Task | b − a | seeds | Δacc30 [95% CI] | p | ΔME ° [95% CI] | p | verdict (acc30) "
             "| Δacc30 per seed | test over seeds |",
             "|---|---|---|---|--:|--:|--:|--:|---|---|--:|"]
    for ds in DATASETS:
        for task in TASK_NAMES:
            for a, b in SEED_PAIRS:
                c = pooled.get((ds, task, a, b))
                if c is None:
                    continue
                gains = [((comps or {}).get((ds, split, task, a, b, sd)) or {}).get("acc30", {}).get("difference")
                         for sd in c["seeds"]]
                mean, p = seed_test(gains)
                cell = (", ".join("-" if g is None else f"{g:+.2f}" for g in gains) + " | "
                        + ("-" if p is None else f"mean {mean:+.2f}, t-test {_p_eq(p)}"))
                lines.append(comparison_row(ds, task, a, b, ", ".join(map(str, c["seeds"])), c,
                                            adjusted.get((ds, task, a, b)), seeds_cell=cell))
    return "\n".join(lines)


def pooled_statement(pooled: dict, split: str) -> str:
    """The plain sentence over all seeds: is the DRM's gain over the single image significant?"""
    adjusted = corrected(pooled)
    parts = _gain_parts(lambda ds, task: pooled.get((ds, task) + PRIMARY_PAIR), "not every seed run",
                        lambda ds, task: adjusted.get((ds, task) + PRIMARY_PAIR))
    return ("Over all training seeds pooled (" + split + "; each video's boxes of every seed's run together, "
            "videos resampled and the two methods swapped within a video for all seeds at once; "
            "docs/metrics.md), the distribution running mean's acc30 gain over the single image: "
            + "; ".join(parts) + ".")


def summary(comps, pooled, splits, all_results) -> str:
    """Where the DRM's gain over the single image (the primary comparison) is significant after
    Holm's correction over its cells and where not, in one paragraph: per split with the shipped
    checkpoints, and over all seeds pooled."""
    def listed(cells, adjusted):
        significant = {k: adjusted.get(k, 1.0) < 0.05 for k, _ in cells}
        yes = [f"{k[0]} {k[-3]} ({c['acc30']['difference']:+.1f})" for k, c in cells if significant[k]]
        no = [f"{k[0]} {k[-3]} ({c['acc30']['difference']:+.1f} [{c['acc30']['interval'][0]:+.1f}, "
              f"{c['acc30']['interval'][1]:+.1f}])" for k, c in cells if not significant[k]]
        return ("significant on " + (", ".join(yes) or "none")
                + ("; **not significant** on " + ", ".join(no) if no else ""))

    pair = PRIMARY_PAIR
    parts = []
    for split in splits:
        cells = [((ds, split, t) + pair, comps[(ds, split, t) + pair]) for ds in DATASETS for t in TASK_NAMES
                 if (ds, split, t) + pair in comps]
        if cells:
            parts.append(f"with the shipped checkpoints on {split}, {listed(cells, corrected(dict(cells)))}")
    cells = [((ds, t) + pair, pooled[(ds, t) + pair]) for ds in DATASETS for t in TASK_NAMES if (ds, t) + pair in pooled]
    if cells:
        n_seeds = {key[0]: len(c["seeds"]) for key, c in cells}
        parts.append("over the training seeds pooled (" + ", ".join(f"{ds} {n}" for ds, n in n_seeds.items())
                     + f" seeds; {splits[0]}), {listed(cells, corrected(dict(cells)))}")
    by_cell: dict = {}          # (dataset, task) -> HyperPosePDF's acc30 per seed on the first split
    for (ds, split, task, m, _), r in all_results.items():
        if split == splits[0] and m == "hyperposepdf":
            by_cell.setdefault((ds, task), []).append(r["metrics"]["yaw"]["acc30"])
    spread = [max(v) - min(v) for v in by_cell.values() if len(v) > 1]
    seeds_note = (f" (HyperPosePDF's seeds differ by up to {max(spread):.1f} acc30 points on {splits[0]})"
                  if spread else "")
    return ("**Summary.** The distribution running mean's acc30 gain over the single image (HyperPosePDF, "
            "paired over videos; the primary comparison, declared up front, Holm-corrected over its "
            "dataset x task cells, adjusted p < 0.05): " + "; ".join(parts) + ". One training run is a "
            f"noisy sample of a method{seeds_note}; the pooled comparison averages that out, and the test "
            "split checks the shipped models once.")


def fmt_ci(result, key, family="yaw"):
    """``value [lo, hi]`` with the 95 % interval over videos."""
    v = result["metrics"][family].get(key)
    iv = (result.get("intervals") or {}).get(family, {}).get(key)
    return fmt(v) + ("" if not iv else f" [{iv[0]:.1f}, {iv[1]:.1f}]")


def significance_table(comps, results, split):
    """The split's paired comparisons; the primary ones Holm-corrected together (:func:`corrected`)."""
    adjusted = corrected({k: v for k, v in comps.items() if k[1] == split and k[3:5] in PAIRS})
    lines = ["| Dataset | Task | b − a | videos | Δacc30 [95% CI] | p | ΔME ° [95% CI] | p | verdict (acc30) |",
             "|---|---|---|--:|--:|--:|--:|--:|---|"]
    for ds in DATASETS:
        for task in TASK_NAMES:
            for a, b in PAIRS:
                if (ds, split, task, a, b) not in comps:
                    continue
                lines.append(comparison_row(ds, task, a, b, results[(ds, split, task, a)]["videos"],
                                            comps[(ds, split, task, a, b)], adjusted.get((ds, split, task, a, b))))
    return "\n".join(lines)


def is_primary(a, b, metric: str = PRIMARY_METRIC) -> bool:
    """Whether ``b - a`` on ``metric`` is the declared primary comparison."""
    return (a, b) == PRIMARY_PAIR and metric == PRIMARY_METRIC


def corrected(cells: dict) -> dict:
    """``{key: adjusted p}`` of the primary comparisons among ``cells`` (``key -> comparison``, the
    keys ending in ``(a, b)``), corrected together by :data:`CORRECTION`."""
    from boatbench.scoring.intervals import adjust_p_values

    keys = [k for k in cells if is_primary(*k[-2:]) and cells[k][PRIMARY_METRIC].get("p_value") is not None]
    return dict(zip(keys, adjust_p_values([cells[k][PRIMARY_METRIC]["p_value"] for k in keys], CORRECTION)))


def _p(p) -> str:
    from boatbench.scoring.comparison_report import format_p

    return format_p(p)


def _p_eq(p) -> str:
    """``p = 0.012`` or ``p < 0.001`` (the Monte-Carlo floor), for prose."""
    from boatbench.scoring.comparison_report import format_p_phrase

    return format_p_phrase(p)


def comparison_row(ds, task, a, b, column, c, p_adjusted=None, seeds_cell: str | None = None) -> str:
    """One Markdown row: dataset, task, ``b − a``, ``column`` (videos or seeds), Δacc30 and ΔME with
    intervals and p-values (acc30's Holm-adjusted too where the row is primary), the acc30 verdict;
    ``seeds_cell``: the per-seed gains and the test over seeds (rows of seeds pooled)."""
    acc, me = c["acc30"], c["median_error"]
    primary = is_primary(a, b)
    p_acc = _p(acc["p_value"]) + (f" (Holm {_p(p_adjusted)})" if primary and p_adjusted is not None else "")
    extra = "" if seeds_cell is None else f" {seeds_cell} |"
    return (f"| {ds} | {task} | {LABEL[b].lstrip('+')} − {LABEL[a].lstrip('+')} | {column} | "
            f"{acc['difference']:+.1f} [{acc['interval'][0]:+.1f}, {acc['interval'][1]:+.1f}] | "
            f"{p_acc} | {me['difference']:+.1f} [{me['interval'][0]:+.1f}, "
            f"{me['interval'][1]:+.1f}] | {_p(me['p_value'])} | {verdict(acc, p_adjusted, primary)} |" + extra)


def verdict(comparison, p_adjusted=None, primary: bool = True) -> str:
    """The acc30 verdict: a primary row by its Holm-adjusted p; the others are exploratory."""
    if not primary:
        return "exploratory"
    p = comparison["p_value"] if p_adjusted is None else p_adjusted
    return "significant (Holm p < 0.05)" if p is not None and p < 0.05 else "not significant"


def seed_test(gains) -> tuple:
    """``(mean, p)``: the mean per-seed gain and the two-sided one-sample t-test p-value of "the
    mean gain over training seeds is 0" (the seed as the unit, so training variance counts);
    ``p`` None below 2 seeds."""
    from scipy.stats import ttest_1samp

    gains = np.asarray([g for g in gains if g is not None], dtype=float)
    if gains.size < 2:
        return (float(gains.mean()) if gains.size else None), None
    if np.all(gains == gains[0]):
        return float(gains[0]), (1.0 if gains[0] == 0 else 0.0)
    return float(gains.mean()), float(ttest_1samp(gains, 0.0).pvalue)


def drm_statement(comps, split) -> str:
    """The plain sentence: is the DRM's gain over the single image significant, per dataset and task?"""
    cells = {(ds, split, task) + PRIMARY_PAIR: comps[(ds, split, task) + PRIMARY_PAIR] for ds in DATASETS
             for task in TASK_NAMES if (ds, split, task) + PRIMARY_PAIR in comps}
    adjusted = corrected(cells)
    parts = _gain_parts(lambda ds, task: comps.get((ds, split, task) + PRIMARY_PAIR), "not run",
                        lambda ds, task: adjusted.get((ds, split, task) + PRIMARY_PAIR))
    return ("On " + split + ", the distribution running mean's gain over the single image (HyperPosePDF), "
            "shipped checkpoints: " + "; ".join(parts) + ".")


def _gain_parts(comparison_of, absent: str, adjusted_of) -> list:
    """``"<dataset>, <task>: +x acc30 points [lo, hi], p = ... (Holm ...), significant"`` per dataset
    and task; ``comparison_of(ds, task)`` gives the comparison or None (then ``absent`` is said),
    ``adjusted_of(ds, task)`` its Holm-adjusted p, which decides."""
    parts = []
    for ds in DATASETS:
        for task in TASK_NAMES:
            c = comparison_of(ds, task)
            if c is None:
                parts.append(f"{ds}, {task}: {absent}")
                continue
            acc = c["acc30"]
            parts.append(f"{ds}, {task}: {acc['difference']:+.1f} acc30 points "
                         f"[{acc['interval'][0]:+.1f}, {acc['interval'][1]:+.1f}], {_p_eq(acc['p_value'])} "
                         f"(Holm {_p(adjusted_of(ds, task))}), "
                         + ("significant" if (adjusted_of(ds, task) or 1.0) < 0.05 else "**not significant**"))
    return parts


def seed_summary(results, comps, split, seeds) -> str:
    """Which seeds each model has, and the range of the DRM's gain over the seeds (a plain sentence)."""
    parts = []
    for m in ("hyperposepdf", "implicitpdf"):
        for ds in DATASETS:
            sd = sorted({k[4] for k in results if k[3] == m and k[0] == ds and k[1] == split})
            parts.append(f"{LABEL[m]} {ds}: seed{'s' if len(sd) > 1 else ''} {', '.join(map(str, sd))}")
    gains = []
    for ds in DATASETS:
        d = [c["acc30"]["difference"] for k, c in comps.items() if k[0] == ds and k[1] == split
             and k[3:5] == ("hyperposepdf", "distribution-running-mean")]
        if d:
            gains.append(f"{ds} {min(d):+.1f} to {max(d):+.1f} over {len(d)} (task, seed) pairs")
    return ("Trained models (the same config, only `seed` changed; `scripts/train_seeds.py`; seed 0 is shipped): "
            + "; ".join(parts) + ". Mean ± sample standard deviation over the seeds, and each seed's paired "
            "difference with its 95 % interval over videos. The distribution running mean's acc30 gain over "
            "the single image ranges " + "; ".join(gains) + ": a gain that holds for every seed is a property of "
            "the method, not of one training run.")


def seed_table(results, comps, split, seeds):
    """Mean ± standard deviation over training seeds (and each seed's paired DRM − single-image difference)."""
    lines = ["| Dataset | Task | Method | seeds | Acc30 mean ± sd | Acc30 per seed | ME ° mean ± sd |",
             "|---|---|---|--:|--:|---|--:|"]
    for ds in DATASETS:
        for task in TASK_NAMES:
            for m in SEED_METHODS:
                got = [(sd, results[(ds, split, task, m, sd)]["metrics"]["yaw"]) for sd in seeds
                       if (ds, split, task, m, sd) in results]
                if not got:
                    continue
                acc = np.array([y["acc30"] for _, y in got], float)
                me = np.array([y["median_error"] for _, y in got], float)
                sd_acc = f" ± {acc.std(ddof=1):.1f}" if len(acc) > 1 else ""
                sd_me = f" ± {me.std(ddof=1):.1f}" if len(me) > 1 else ""
                lines.append(f"| {ds} | {task} | {LABEL[m].lstrip('+')} | {len(got)} | {acc.mean():.1f}{sd_acc} | "
                             + ", ".join(f"{sd}: {y['acc30']:.1f}" for sd, y in got)
                             + f" | {me.mean():.1f}{sd_me} |")
    lines += ["", "| Dataset | Task | b − a | seed | Δacc30 [95% CI] | p | verdict (acc30) |", "|---|---|---|--:|--:|--:|---|"]
    for ds in DATASETS:
        for task in TASK_NAMES:
            for a, b in SEED_PAIRS:
                for sd in seeds:
                    c = comps.get((ds, split, task, a, b, sd))
                    if c is None:
                        continue
                    acc = c["acc30"]
                    lines.append(f"| {ds} | {task} | {LABEL[b].lstrip('+')} − {LABEL[a].lstrip('+')} | {sd} | "
                                 f"{acc['difference']:+.1f} [{acc['interval'][0]:+.1f}, {acc['interval'][1]:+.1f}] | "
                                 f"{_p(acc['p_value'])} | {verdict(acc, primary=False)} |")
    return "\n".join(lines)


def fmt(v, nd=1):
    return "-" if v is None else f"{v:.{nd}f}"


def table1(results, split):
    lines = ["| Method | Dataset | Acc30 ↑ | ME ↓ | Acc15 ↑ | flip rate ↓ | loglik ↑ |", "|---|---|--:|--:|--:|--:|--:|"]
    for ds in DATASETS:
        for m in ("implicitpdf", "hyperposepdf", "distribution-running-mean-paper", "distribution-running-mean",
                  "hmm-filter", "hmm-smoother", "hmm-filter-trajectory", "hmm-smoother-trajectory"):
            r = results.get((ds, split, "yaw", m))
            if r is None:
                lines.append(f"| {LABEL[m]} | {ds} | not run | | | | |")
                continue
            y = r["metrics"]["yaw"]
            lines.append(f"| {LABEL[m]} | {ds} | {fmt_ci(r, 'acc30')} | {fmt_ci(r, 'median_error')} | {fmt(y['acc15'])} | "
                         f"{fmt(y.get('flip_rate'))} | {fmt(y.get('loglik'), 2)} |")
    return "\n".join(lines)


def table_detector_boxes(results, split):
    lines = ["| Method | Dataset | Acc30 ↑ | ME ↓ | Acc15 ↑ | boxes | flip rate ↓ |", "|---|---|--:|--:|--:|--:|--:|"]
    for ds in DATASETS:
        for m in TASKS[2][4]:
            r = results.get((ds, split, "yaw on detector boxes", m))
            if r is None:
                lines.append(f"| {LABEL[m]} | {ds} | not run | | | | |")
                continue
            y = r["metrics"]["yaw"]
            lines.append(f"| {LABEL[m]} | {ds} | {fmt_ci(r, 'acc30')} | {fmt_ci(r, 'median_error')} | {fmt(y['acc15'])} | "
                         f"{y['n']} | {fmt(y.get('flip_rate'))} |")
    return "\n".join(lines)


def table3(results, split):
    lines = ["| | Method+Tracking | Acc30 ↑ | ME ↓ | matched boxes | flip rate ↓ |", "|---|---|--:|--:|--:|--:|"]
    for ds in DATASETS:
        for m in ("trajectory", "hyperposepdf", "hyperposepdf-marginal-mode", "mode-running-mean",
                  "distribution-running-mean-paper", "distribution-running-mean", "hmm-filter", "hmm-smoother",
                  "hmm-filter-trajectory", "hmm-smoother-trajectory", "implicitpdf"):
            r = results.get((ds, split, "tracking", m))
            if r is None:
                lines.append(f"| {ds} | {LABEL[m].lstrip('+')} | not run | | | |")
                continue
            y = r["metrics"]["yaw"]
            lines.append(f"| {ds} | {LABEL[m].lstrip('+') if m == 'implicitpdf' else LABEL[m]} | {fmt_ci(r, 'acc30')} | "
                         f"{fmt_ci(r, 'median_error')} | {y['n']} | {fmt(y.get('flip_rate'))} |")
    return "\n".join(lines)


def table2(results, split):
    lines = ["| Dataset | Tracker | HOTA ↑ | MOTA ↑ | IDF1 ↑ | IDs ↓ | Frag ↓ |", "|---|---|--:|--:|--:|--:|--:|"]
    for ds in DATASETS:
        r = results.get((ds, split, "tracking", "hyperposepdf"))
        if r is None:
            lines.append(f"| {ds} | ByteTrack (public detections) | not run | | | | |")
            continue
        t = r["metrics"]["tracking"]
        lines.append(f"| {ds} | ByteTrack (public detections) | {fmt_ci(r, 'HOTA', 'tracking')} | "
                     f"{fmt_ci(r, 'MOTA', 'tracking')} | {fmt_ci(r, 'IDF1', 'tracking')} | {t['IDSW']} | {t['Frag']} |")
    return "\n".join(lines)


def yaw_table_all(results, split, task):
    keys = ("acc30", "acc15", "median_error", "mean_error", "loglik", "flip_rate", "jitter", "n")
    lines = ["| Dataset | Method | " + " | ".join(keys) + " |", "|---|---|" + "--:|" * len(keys)]
    for ds in DATASETS:
        for m in dict((t[0], t[4]) for t in TASKS)[task]:
            if (ds, split, task, m) not in results:
                continue
            y = results[(ds, split, task, m)]["metrics"]["yaw"]
            cells = [str(y[k]) if isinstance(y.get(k), int) else fmt(y.get(k), 2) for k in keys]
            lines.append(f"| {ds} | {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --- figures -------------------------------------------------------------------------------------

def _load(runs: Path, ds: str, split: str, method: str, task: str = "yaw") -> dict:
    return json.loads((runs / f"{ds}-{split}" / task / f"{method}.json").read_text())


def _crops_and_truth(ds: str, split: str, data_root):
    from boatbench.baselines.train import DEFAULT_CONFIG, load_crops

    _, cs = load_crops(ds, split, DEFAULT_CONFIG, data_root)
    return cs


def _pkey(e):
    return e["annotation_id"] if "annotation_id" in e else (e["video"], e["frame"], e["track_id"])


def _ckey(cs, r):
    return int(cs.ann_id[r]) if cs.ann_id[r] >= 0 else (str(cs.video[r]), int(cs.frame[r]), int(cs.track_id[r]))


def polar_figure(runs: Path, ds: str, split: str, data_root, path: Path, n: int = 4):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cs = _crops_and_truth(ds, split, data_root)
    sub = _load(runs, ds, split, "hyperposepdf")
    by_key = {_pkey(e): e for e in sub["predictions"]}
    rows = [r for r in np.flatnonzero(cs.labelled) if _ckey(cs, r) in by_key]
    # A spread of cases: the most confident right, an uncertain one, a flip (if any).
    from boatbench.angles import yaw_error_deg

    err = np.array([yaw_error_deg(by_key[_ckey(cs, r)]["yaw"], cs.yaw[r]) for r in rows])
    peak = np.array([max(by_key[_ckey(cs, r)]["yaw_probs"]) for r in rows])
    big = np.array([max(cs.bbox[r][2], cs.bbox[r][3]) for r in rows])
    ok = big >= 20
    pick = []
    good = np.flatnonzero(ok & (err < 15))
    if good.size:
        pick += [good[np.argmax(peak[good])], good[np.argmin(peak[good])]]
    flips = np.flatnonzero(ok & (err > 150))
    if flips.size:
        pick.append(flips[np.argmax(peak[flips])])
    mid = np.flatnonzero(ok & (err >= 15) & (err <= 150))
    if mid.size:
        pick.append(mid[len(mid) // 2])
    for i in np.argsort(-big):                 # fill up with the largest boxes
        if len(pick) >= n:
            break
        if i not in pick:
            pick.append(int(i))
    pick = pick[:n]
    fig = plt.figure(figsize=(3.0 * len(pick), 5.6))
    B = len(sub["predictions"][0]["yaw_probs"])
    theta = np.deg2rad(np.arange(B) * 360.0 / B)
    for j, i in enumerate(pick):
        r = rows[i]
        e = by_key[_ckey(cs, r)]
        ax = fig.add_subplot(2, len(pick), j + 1)
        ax.imshow(cs.crops[r])
        ax.set_axis_off()
        ax.set_title(f"truth {cs.yaw[r]:.0f}°, mode {e['yaw']:.0f}°", fontsize=9)
        ax = fig.add_subplot(2, len(pick), len(pick) + j + 1, projection="polar")
        p = np.asarray(e["yaw_probs"])
        ax.bar(theta, p, width=2 * np.pi / B, color="tab:blue", alpha=0.8)
        ax.plot([np.deg2rad(cs.yaw[r])] * 2, [0, p.max() * 1.1], color="tab:green", lw=2, label="truth")
        ax.plot([np.deg2rad(e["yaw"])] * 2, [0, p.max() * 1.1], color="tab:red", lw=1.5, ls="--", label="mode")
        ax.set_theta_zero_location("S")        # yaw 0 = bow towards the camera: drawn pointing down,
        ax.set_theta_direction(-1)             # yaw 90 = bow image-left: drawn pointing left
        ax.set_yticklabels([])
        ax.tick_params(labelsize=7)
        if j == 0:
            ax.legend(loc="upper left", bbox_to_anchor=(-0.25, 1.25), fontsize=7)
    fig.suptitle(f"HyperPosePDF yaw distributions, {ds} {split}", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def sequence_figure(runs: Path, data_root, split: str, path: Path):
    """A track where HyperPosePDF flips (> 90 deg) and the distribution running mean does not."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from boatbench.angles import yaw_error_deg

    best = None
    for ds in DATASETS:
        cs = _crops_and_truth(ds, split, data_root)
        single = {_pkey(e): e["yaw"] for e in _load(runs, ds, split, "hyperposepdf")["predictions"]}
        drm = {_pkey(e): e["yaw"] for e in _load(runs, ds, split, "distribution-running-mean")["predictions"]}
        lab = np.flatnonzero(cs.labelled)
        keys = sorted({(str(cs.video[r]), int(cs.track_id[r])) for r in lab})
        for v, t in keys:
            rows = lab[(cs.video[lab] == v) & (cs.track_id[lab] == t)]
            rows = rows[np.argsort(cs.frame[rows])]
            if rows.size < 12:
                continue
            es = yaw_error_deg([single[_ckey(cs, r)] for r in rows], cs.yaw[rows])
            ed = yaw_error_deg([drm[_ckey(cs, r)] for r in rows], cs.yaw[rows])
            fixed = np.sum((es > 120) & (ed < 30))        # single-image flips the aggregation avoids
            if fixed == 0 or np.mean(es < 30) < 0.5 or np.mean(ed < 30) < 0.8:
                continue
            size = np.median(np.maximum(cs.bbox[rows, 2], cs.bbox[rows, 3]))
            if best is None or (fixed, size) > best[0]:
                best = ((fixed, size), ds, v, t, rows, cs, single, drm)
    if best is None:
        return None
    _, ds, v, t, rows, cs, single, drm = best
    es = yaw_error_deg([single[_ckey(cs, r)] for r in rows], cs.yaw[rows])
    ed = yaw_error_deg([drm[_ckey(cs, r)] for r in rows], cs.yaw[rows])
    flip_at = int(np.argmax(np.where(ed < 30, es, -1)))
    lo = max(0, flip_at - 4)
    show = rows[lo:lo + 8]
    fig = plt.figure(figsize=(12, 5))
    for j, r in enumerate(show):
        ax = fig.add_subplot(2, len(show), j + 1)
        ax.imshow(cs.crops[r])
        ax.set_axis_off()
        s, d = single[_ckey(cs, r)], drm[_ckey(cs, r)]
        ax.set_title(f"f{cs.frame[r]}\ngt {cs.yaw[r]:.0f} single {s:.0f}\nagg {d:.0f}", fontsize=8,
                     color="red" if yaw_error_deg(s, cs.yaw[r]) > 90 else "black")
    ax = fig.add_subplot(2, 1, 2)
    f = cs.frame[rows]
    ax.plot(f, cs.yaw[rows], "g-", lw=2, label="ground truth")
    ax.plot(f, [single[_ckey(cs, r)] for r in rows], "r.", label="HyperPosePDF (single image)")
    ax.plot(f, [drm[_ckey(cs, r)] for r in rows], "b-", lw=1, label="distribution running mean")
    ax.set_xlabel("frame")
    ax.set_ylabel("yaw (deg)")
    ax.set_ylim(0, 360)
    ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"{ds} {split}, video {v}, track {t}: a single-image flip that aggregation rejects", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return ds, v, t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--splits", nargs="+", default=["val", "test"])
    ap.add_argument("--runs", default=str(REPO / "runs" / "results"))
    ap.add_argument("--out", default=str(REPO / "docs" / "results.md"))
    ap.add_argument("--progress", action="store_true")
    ap.add_argument("--reuse", action="store_true",
                    help="keep the submissions already in --runs, run only the missing ones")
    ap.add_argument("--resamples", type=int, default=RESAMPLES, help="bootstrap resamples over videos")
    ap.add_argument("--seeds", nargs="+", type=int, default=list(SEEDS), help="training seeds to report (0 = shipped)")
    ap.add_argument("--score-only", action="store_true",
                    help="run nothing: score the submissions in --runs; the missing ones are reported as not run")
    ap.add_argument("--stage", nargs="+", metavar="METHOD",
                    help="only run these methods into --runs (missing ones; no scoring, no docs): a stage of a "
                         "long regeneration, finished later with --reuse")
    results_store.add_store_arguments(ap, DATASETS, "group")
    ap.add_argument("--no-docs", action="store_true", help="run and store the groups; do not write the page")
    args = ap.parse_args(argv)
    runs = Path(args.runs)
    store = Path(args.store) if args.store else None
    t0 = time.time()
    if args.stage:
        run_all(args.data_root, args.splits, runs, args.progress, reuse=True, only=set(args.stage), score=False,
                seeds=args.seeds, datasets=args.datasets)
        return 0
    all_results, all_comps, infos, seeds = run_all(
        args.data_root, args.splits, runs, args.progress, args.reuse or args.score_only, args.resamples,
        run=not args.score_only, seeds=args.seeds, datasets=args.datasets, store=store, rerun=args.rerun)
    if store:          # the groups of the datasets not run now come from the store
        stored_results, stored_comps, stored_infos, stored_seeds = run_all(
            args.data_root, args.splits, runs, False, resamples=args.resamples, run=False, seeds=args.seeds,
            datasets=[d for d in DATASETS if d not in args.datasets], store=store, score=True)
        all_results, all_comps = {**stored_results, **all_results}, {**stored_comps, **all_comps}
        infos, seeds = {**stored_infos, **infos}, sorted(set(seeds) | set(stored_seeds))
    pooled = {}
    if len(seeds) > 1:
        pooled = pooled_seed_comparisons(runs, args.data_root, args.splits[0], seeds, args.datasets, store,
                                         args.resamples, args.rerun)
    if args.no_docs:
        return 0
    check_same_ground_truth(all_results)
    results = {k[:4]: v for k, v in all_results.items() if k[4] == 0}      # the shipped checkpoints
    comps = {k[:5]: v for k, v in all_comps.items() if k[5] == 0}
    img = REPO / "docs" / "img"
    for ds in DATASETS:
        if (runs / f"{ds}-{args.splits[0]}" / "yaw" / "hyperposepdf.json").is_file():
            polar_figure(runs, ds, args.splits[0], args.data_root, img / f"baselines_polar_{ds}.png")
    seq = None
    seq_record = (store / "figures.json") if store else None
    if all((runs / f"{ds}-{args.splits[0]}" / "yaw" / f"{m}.json").is_file() for ds in DATASETS
           for m in ("hyperposepdf", "distribution-running-mean")):
        seq = sequence_figure(runs, args.data_root, args.splits[0], img / "baselines_sequence.png")
        if seq_record and seq:
            seq_record.write_text(json.dumps({"sequence": list(seq)}) + "\n")
    elif seq_record and seq_record.is_file():
        seq = tuple(json.loads(seq_record.read_text())["sequence"])       # the figure drawn when it was run
    commit = results_store.commit()
    import torch

    from boatbench.baselines.checkpoint import CHECKPOINT_DIR, read_sidecar

    gt = {ds: (results[(ds, args.splits[0], "yaw", "hyperposepdf")]["gt_sha256"] or "?")[:12]
          if (ds, args.splits[0], "yaw", "hyperposepdf") in results else "not run" for ds in DATASETS}
    from boatbench.dataset.registry import load_split

    own = load_split(DATASETS[0], args.splits[0], data_root=args.data_root).info or {}
    preset, seed = own.get("preset", "unknown"), own.get("seed", "?")
    md = [
        "# Results of the bundled baselines on the synthetic benchmark",
        "",
        "Generated by `python scripts/make_results.py --data-root DIR` (do not edit by hand). Every number is "
        "a real run: `boatbench.baselines.run.run_methods` wrote the submissions, `boatbench.scoring.evaluate` "
        f"scored them. The synthetic benchmark is the {preset} preset, seed {seed} "
        f"(ground-truth sha256 {', '.join(f'{k} {v}…' for k, v in gt.items())}); commit {commit}, "
        f"torch {torch.__version__}, Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}. "
        "The scored groups are kept in `results/` (one JSON file per dataset, split, task and training seed, "
        "with the commit and date of its run), so the page can be regenerated a group at a time.",
        "",
        "Methods were chosen and tuned on **val** only; **test** was scored once at the end. The HMM "
        "filter's and smoother's parameters (with and without the sea-plane motion) were chosen by a grid on "
        "val (docs/baselines.md, \"Fitted parameters\"), so their val rows are in-sample: read their test "
        "rows, or the cross-validated val rows of docs/baselines.md. The HMMs with the sea-plane motion were "
        "added after the test rows of the others had been read; their own parameters were fitted on val "
        "and their test rows scored once. "
        "Acc30 = % of boxes with yaw error ≤ 30°, ME = median error in degrees (the paper's Acc and ME); "
        "see docs/metrics.md for the others and docs/baselines.md for the methods.",
        "",
        f"Values in brackets are 95 % bootstrap intervals over videos ({args.resamples} resamples, seed 0); "
        "differences between methods are paired (same videos), with the p-value stored with each group "
        "(docs/metrics.md, \"Intervals and paired tests\"). **Primary comparison, declared before the "
        "results were read:** the distribution running mean minus the single image (HyperPosePDF) on acc30, "
        "one test per dataset and task of a split, Holm-corrected over those cells (\"Holm p\"); only it "
        "is called significant or not. Every other row (other pairs, the median error, single seeds) is "
        "**exploratory**: its raw p is shown, and it is not corrected. Beside every seeds-pooled row stand "
        "the per-seed gains and a t-test over the seeds (the seed as the unit, so the training variance "
        "counts, which the pooled test leaves out).",
        "",
        "Three tasks: **yaw** on the ground-truth boxes (the paper's Table 1 regime), **yaw on detector "
        "boxes** (each labelled box crops the public detection matched to it, IoU ≥ 0.5; a box without "
        "one gets no prediction and counts as a 180° error; the paper's detected-box regime), and **tracking** (ByteTrack on the "
        "public detections, yaw scored on the tracked boxes matched to ground truth; Table 3). The "
        "shipped models were trained with one jittered copy of every training box "
        "(`data.box_jitter_copies`, noise measured on the train split's public detections), so they "
        "have seen the box noise of the last two tasks.",
        "",
    ]
    missing = [f"{LABEL[m].lstrip('+')} on {ds} {split} ({task})" for ds in DATASETS for split in args.splits
               for task, _, _, _, methods in TASKS for m in methods if (ds, split, task, m) not in results]
    if missing:
        md += ["**Not run yet** (shown as \"not run\"; a later `make_results.py` run of their group adds them to "
               "`results/`): "
               + "; ".join(missing) + ".", ""]
    md += [summary(comps, pooled, args.splits, all_results), ""]
    for split in args.splits:
        md += [f"## Does time help? Paired differences ({split})", "", drm_statement(comps, split), "",
               significance_table(comps, results, split), ""]
    md += [f"## Training seeds ({args.splits[0]})", "", seed_summary(all_results, all_comps, args.splits[0], seeds), "",
           seed_table(all_results, all_comps, args.splits[0], seeds), ""]
    if pooled:
        md += [f"### All seeds pooled ({args.splits[0]})", "", pooled_statement(pooled, args.splits[0]), "",
               pooled_table(pooled, all_comps, args.splits[0]), ""]
    for split in args.splits:
        md += [f"## Yaw from detector boxes ({split})", "", table_detector_boxes(results, split), ""]
    for split in args.splits:
        md += [f"## Yaw from ground-truth boxes ({split}; the paper's Table 1 layout)", "", table1(results, split), ""]
        md += [f"## Tracking + yaw ({split}; the paper's Table 3 layout)", "",
               "Yaw scored on the tracked boxes matched to ground truth (IoU ≥ 0.5); ByteTrack on the public "
               "detections, one history per track (reset when a track starts).", "", table3(results, split), ""]
        md += [f"Tracker alone ({split}; the paper's Table 2 columns):", "", table2(results, split), ""]
    md += ["## All yaw metrics", ""]
    for split in args.splits:
        for task in TASK_NAMES:
            md += [f"### {split}, task {task}", "", yaw_table_all(results, split, task), ""]
    md += ["## Figures", ""]
    for ds in DATASETS:
        md += [f"![yaw distributions {ds}](img/baselines_polar_{ds}.png)", "",
               f"HyperPosePDF's yaw marginals on {ds} ({args.splits[0]}): crop above, distribution below "
               "(green: truth, red dashed: refined mode; 0° = bow towards the camera drawn downwards, "
               "90° = bow image-left drawn to the left, as the boat appears from above).", ""]
    if seq:
        md += ["![sequence](img/baselines_sequence.png)", "",
               f"{seq[0]} video {seq[1]}, track {seq[2]}: the single-image prediction flips by about 180° "
               "(red titles) while the distribution running mean keeps the right heading (the paper's Figure 1).", ""]
    md += ["## Cost", "", "Run records of this regeneration (`run_info_<task>.json` in the runs folder; a run made in "
           "stages lists the methods of the stages that recorded it; shared 2-core CPU, load 3-6).", "",
           "| dataset | split | task | seed | boxes | methods | run time (s) |",
           "|---|---|---|--:|--:|--:|--:|"]
    for (ds, split, task, seed), info in infos.items():
        if info.get("methods"):
            md.append(f"| {ds} | {split} | {task} | {seed} | {max(info.get('boxes', {0: 0}).values())} | "
                      f"{len(info['methods'])} | {info.get('total_seconds', 0):.0f} |")
    md += ["", "| checkpoint | size | train boxes | epochs | train time (s) | train crops/s | val acc30 | val ME |",
           "|---|--:|--:|--:|--:|--:|--:|--:|"]
    for c in sorted(CHECKPOINT_DIR.glob("*.pt")) + sorted((CHECKPOINT_DIR / "seeds").glob("*.pt")):
        s = read_sidecar(c) or {}
        v = s.get("val", {})
        md.append(f"| {c.name} | {c.stat().st_size / 1e6:.2f} MB | {s.get('train_boxes')} | {s.get('epochs')} | "
                  f"{s.get('train_seconds')} | {s.get('train_crops_per_second')} | {fmt(v.get('acc30'))} | "
                  f"{fmt(v.get('median_error'))} |")
    md += ["", f"make_results took {time.time() - t0:.0f} s on a shared 2-core CPU.", ""]
    out = Path(args.out)
    # keep the section scripts/make_tracker_table.py maintains (between its markers) when regenerating
    kept = ""
    if out.is_file():
        old = out.read_text()
        begin, end = "<!-- make_tracker_table: begin -->", "<!-- make_tracker_table: end -->"
        if begin in old and end in old:
            kept = "\n" + old[old.index(begin):old.index(end) + len(end)] + "\n"
            from boatbench.dataset.root import generator_version

            if f"generator {generator_version()}" not in kept:
                kept = ("\n**The section below is older than this benchmark** (it names the data it was measured "
                        "on; this page's tables above are generator " + generator_version() + "): rerun "
                        "`scripts/make_tracker_table.py --docs docs/results.md` to refresh it.\n" + kept)
    out.write_text("\n".join(md) + kept)
    runs.mkdir(parents=True, exist_ok=True)
    (runs / "results.json").write_text(json.dumps(
        {"|".join(map(str, k)): v["metrics"] for k, v in all_results.items()}, indent=1))
    print(args.out)
    return 0


if __name__ == "__main__":
    from boatbench.errors import exit_code_of

    sys.exit(exit_code_of(main))
