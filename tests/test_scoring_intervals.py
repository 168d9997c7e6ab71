"""Bootstrap intervals over videos and paired comparisons, against an independent bootstrap.

The independent bootstrap here draws the same resampled video lists (the documented draw:
``default_rng(seed).integers(0, V, (R, V))``), builds each resample as a real sub-dataset (a video
drawn twice appears twice, as two renamed copies with their predictions) and scores it with the
public scorer. Its percentile interval must equal the library's, which works on per-video
statistics matrices instead, to 1e-9 (only the order of floating-point sums differs).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from itertools import product

import numpy as np
import pytest

from boatbench.cli import main
from boatbench.scoring import intervals as iv
from boatbench.scoring import statistics
from boatbench.scoring.scorer import evaluate
from scoring_helpers import dumps, make_dataset, make_video

SEED = 7


# --- a small world of videos of different size and difficulty ---------------------------------------

def _world(num_videos: int, seed: int = 0):
    """Videos with 1-4 tracks and 3-9 frames, plus per-box predictions of two methods (noise per video)."""
    rng = np.random.default_rng(seed)
    videos, preds = [], {}
    ann = 1
    for v in range(num_videos):
        name = f"video{v:02d}"
        n_tracks, n_frames = int(rng.integers(1, 5)), int(rng.integers(3, 10))
        noise = rng.uniform(5, 80)
        boxes, p = [], []
        for t in range(n_tracks):
            yaw0 = rng.uniform(0, 360)
            w, h = rng.uniform(20, 150), rng.uniform(20, 120)
            for f in range(1, n_frames + 1):
                yaw = float((yaw0 + 3 * f) % 360)
                boxes.append({"frame": f, "track": t + 1, "bbox": [40 + 300 * t + 2 * f, 80 + f, w, h],
                              "yaw": yaw, "ann": ann})
                ann += 1
                probs = rng.dirichlet(np.full(36, 0.5))
                p.append({"frame": f, "track_id": t + 1, "bbox": [40 + 300 * t + 2 * f + rng.normal(0, 3), 80 + f, w, h],
                          "yaw_a": yaw + rng.normal(0, noise), "yaw_b": yaw + rng.normal(0, noise * 0.6),
                          "probs": probs.tolist(), "skip": bool(rng.random() < 0.05)})
        videos.append(make_video(name, boxes, n_frames, vid=v + 1))
        preds[name] = p
    return videos, preds


def _copies(videos, picks):
    """A dataset holding ``videos[i]`` for each ``i`` in ``picks`` (repeats as renamed copies)."""
    out = []
    for k, i in enumerate(picks):
        v = videos[i]
        boxes = dataclasses.replace(v.boxes, ann_id=v.boxes.ann_id + 100_000 * (k + 1))
        out.append(dataclasses.replace(v, info=dataclasses.replace(v.info, name=f"copy{k:03d}", id=k + 1), boxes=boxes))
    return make_dataset(out)


def _doc(videos, preds, picks, method="a", *, task="yaw", probs=True, swap=None, name=None):
    """The submission for :func:`_copies` (``swap[i]``: video ``i`` takes the other method's predictions)."""
    items = []
    for k, i in enumerate(picks):
        other = "b" if method == "a" else "a"
        m = other if swap is not None and swap[i] else method
        for p in preds[videos[i].name]:
            if task == "yaw":
                if p["skip"]:
                    continue
                row = {"video": f"copy{k:03d}", "frame": p["frame"], "track_id": p["track_id"], "yaw": p[f"yaw_{m}"]}
                if probs:
                    row["yaw_probs"] = p["probs"]
            else:
                row = {"video": f"copy{k:03d}", "frame": p["frame"], "track_id": p["track_id"] + 10,
                       "bbox": p["bbox"], "score": 0.9, "yaw": p[f"yaw_{m}"]}
            items.append(row)
    doc = {"dataset": "synth-uav", "split": "val", "task": task, "method": {"name": name or method},
           "predictions": items}
    if task == "yaw" and probs:
        doc["yaw_bins"] = 36
    return dumps(doc)


def _scores(videos, preds, method="a", **kw):
    picks = list(range(len(videos)))
    details = {}
    result = evaluate(_doc(videos, preds, picks, method, **kw), gt=_copies(videos, picks), details=details)
    return result, iv.video_scores(result, details)


def _metric_values(videos, preds, picks, method="a", **kw) -> dict:
    r = evaluate(_doc(videos, preds, picks, method, **kw), gt=_copies(videos, picks), breakdowns=False)
    return {**r["metrics"]["yaw"], **(r["metrics"].get("tracking") or {})}


def _independent_interval(values: list, level=0.95):
    v = np.array([np.nan if x is None else x for x in values], dtype=float)
    v = v[np.isfinite(v)]
    return list(np.quantile(v, [(1 - level) / 2, (1 + level) / 2]))


# --- the bootstrap of one score ---------------------------------------------------------------------

def test_yaw_intervals_equal_an_independent_bootstrap():
    videos, preds = _world(7)
    resamples = 150
    _, scores = _scores(videos, preds)
    got = iv.bootstrap_intervals(scores, resamples=resamples, seed=SEED)["yaw"]
    # every metric the result reports has one, counts included
    assert set(got) == {"acc30", "acc15", "median_error", "mean_error", "n", "n_missing", "yaw_aos", "loglik",
                        "coverage50", "coverage90", "flip_rate", "jitter", "n_pairs", "persistence",
                        "wrong_in_runs_1_2", "wrong_in_runs_3_4", "wrong_in_runs_5_9", "wrong_in_runs_10_19",
                        "wrong_in_runs_20_plus", "always_wrong_tracks", "mostly_wrong_tracks", "consensus_ceiling"}
    draws = np.random.default_rng(SEED).integers(0, len(videos), size=(resamples, len(videos)))
    reps = [_metric_values(videos, preds, list(row)) for row in draws]
    for key, interval in got.items():
        want = _independent_interval([r[key] for r in reps])
        assert interval == pytest.approx(want, abs=1e-9), key


def test_tracking_intervals_equal_an_independent_bootstrap():
    videos, preds = _world(5, seed=3)
    resamples = 60
    _, scores = _scores(videos, preds, task="tracking")
    got = iv.bootstrap_intervals(scores, resamples=resamples, seed=SEED)
    assert set(got["tracking"]) == set(iv.TRACKING_INTERVAL_KEYS)
    draws = np.random.default_rng(SEED).integers(0, len(videos), size=(resamples, len(videos)))
    reps = [_metric_values(videos, preds, list(row), task="tracking") for row in draws]
    for fam in ("tracking", "yaw"):
        for key, interval in got[fam].items():
            want = _independent_interval([r[key] for r in reps])
            assert interval == pytest.approx(want, abs=1e-9), key


def test_all_videos_once_reproduces_the_metrics():
    videos, preds = _world(6, seed=5)
    for task in ("yaw", "tracking"):
        result, scores = _scores(videos, preds, task=task)
        keys = iv._keys(scores)
        values = iv._values(scores, np.ones((1, len(videos))), keys)
        for fam, vals in values.items():
            for key, v in vals.items():
                assert v[0] == pytest.approx(result["metrics"][fam][key], abs=1e-9), (task, key)


def test_one_video_gives_a_degenerate_interval():
    videos, preds = _world(1, seed=2)
    result, scores = _scores(videos, preds)
    got = iv.bootstrap_intervals(scores, resamples=50, seed=1)["yaw"]
    for key, (lo, hi) in got.items():
        assert lo == pytest.approx(result["metrics"]["yaw"][key], abs=1e-9) and hi == pytest.approx(lo, abs=1e-12)


def test_same_seed_same_intervals_other_seed_other_intervals():
    videos, preds = _world(8, seed=4)
    _, scores = _scores(videos, preds)
    a = iv.bootstrap_intervals(scores, resamples=300, seed=11)
    assert a == iv.bootstrap_intervals(scores, resamples=300, seed=11)
    assert a != iv.bootstrap_intervals(scores, resamples=300, seed=12)


@pytest.mark.parametrize("table_cells", [statistics.COUNT_TABLE_CELLS, 0])   # with the count table, and without
def test_weighted_median_equals_numpy_median_of_the_expanded_sample(monkeypatch, table_cells):
    monkeypatch.setattr(statistics, "COUNT_TABLE_CELLS", table_cells)
    rng = np.random.default_rng(0)
    for _ in range(30):
        samples = [np.sort(rng.integers(0, 20, size=int(rng.integers(0, 6))).astype(float)) for _ in range(5)]
        weights = rng.integers(0, 4, size=(40, 5)).astype(float)
        got = statistics.weighted_median(samples, weights)
        for r in range(40):
            expanded = np.concatenate([np.repeat(s, int(w)) for s, w in zip(samples, weights[r])])
            if expanded.size:
                assert got[r] == np.median(expanded)
            else:
                assert np.isnan(got[r])


@pytest.mark.parametrize("bad", [0, -3, iv.MAX_RESAMPLES + 1, 2.5, True])
def test_resample_count_out_of_range_is_an_input_error(bad):
    videos, preds = _world(2)
    _, scores = _scores(videos, preds)
    with pytest.raises(iv.InputError, match="--resamples"):
        iv.bootstrap_intervals(scores, resamples=bad)


# --- paired comparisons -----------------------------------------------------------------------------

def test_paired_interval_and_exact_permutation_test_equal_independent_loops():
    videos, preds = _world(6, seed=9)
    resamples = 80   # >= 2^6: the permutation test enumerates all swap patterns
    _, a = _scores(videos, preds, "a")
    _, b = _scores(videos, preds, "b")
    keys = ["acc30", "median_error", "loglik", "jitter"]
    rows = iv.paired_comparison(a, b, metrics=keys, resamples=resamples, seed=SEED)
    picks = list(range(len(videos)))
    full_a, full_b = _metric_values(videos, preds, picks, "a"), _metric_values(videos, preds, picks, "b")
    draws = np.random.default_rng(SEED).integers(0, len(videos), size=(resamples, len(videos)))
    boot = [(_metric_values(videos, preds, list(r), "a"), _metric_values(videos, preds, list(r), "b")) for r in draws]
    perms = []
    for pattern in product((False, True), repeat=len(videos)):
        perms.append((_metric_values(videos, preds, picks, "a", swap=pattern),
                      _metric_values(videos, preds, picks, "b", swap=pattern)))
    for row in rows:
        k = row["metric"]
        d = full_b[k] - full_a[k]
        assert row["difference"] == pytest.approx(d, abs=1e-9)
        assert row["interval"] == pytest.approx(_independent_interval([rb[k] - ra[k] for ra, rb in boot]), abs=1e-9)
        dstar = np.array([pb[k] - pa[k] for pa, pb in perms])
        p = np.mean(np.abs(dstar) >= abs(d) - 1e-9)
        assert row["p_permutation"] == pytest.approx(p, abs=1e-12), k
        independent = np.array([rb[k] - ra[k] for ra, rb in boot], dtype=float)
        assert row["p_value"] == pytest.approx(max(1 / (resamples + 1), iv.bootstrap_p_value(independent)), abs=1e-9)
        assert (row["a"], row["b"]) == ("a", "b")


def test_identical_submissions_differ_by_zero_with_p_one():
    videos, preds = _world(12, seed=1)
    _, a = _scores(videos, preds, "a")
    _, a2 = _scores(videos, preds, "a")
    for resamples in (200, 5000):   # random patterns, then all 2^12
        for row in iv.paired_comparison(a, a2, metrics=["acc30", "median_error", "yaw_aos"], resamples=resamples):
            assert row["difference"] == 0.0 and row["interval"] == [0.0, 0.0] and row["p_value"] == 1.0


def test_a_clearly_better_method_has_a_small_p_value():
    videos, preds = _world(12, seed=1)
    # b = the truth plus a tenth of a's error: better on every video
    for v in videos:
        truth = {(int(f), int(t)): float(y) for f, t, y in zip(v.boxes.frame, v.boxes.track_id, v.boxes.yaw)}
        for q in preds[v.name]:
            g = truth[(q["frame"], q["track_id"])]
            q["yaw_b"] = g + 0.1 * (((q["yaw_a"] - g) + 180) % 360 - 180)
    _, a = _scores(videos, preds, "a")
    _, b = _scores(videos, preds, "b")
    for resamples in (999, 5000):   # Monte Carlo, then exact
        acc, med = iv.paired_comparison(a, b, metrics=["acc30", "median_error"], resamples=resamples)
        assert acc["difference"] > 0 and acc["interval"][0] > 0 and acc["p_value"] < 0.01
        assert med["difference"] < 0 and med["interval"][1] < 0 and med["p_value"] < 0.01


def test_one_video_comparison_is_never_significant():
    videos, preds = _world(1, seed=2)
    _, a = _scores(videos, preds, "a")
    _, b = _scores(videos, preds, "b")
    row = iv.paired_comparison(a, b, metrics=["acc30"], resamples=100)[0]
    assert row["interval"][0] == row["interval"][1] == pytest.approx(row["difference"])
    # every resample is the one video: the bootstrap sees no spread (its p sits at the floor,
    # docs/metrics.md), the permutation test sees no evidence
    assert row["p_permutation"] == 1.0 and row["p_value"] == row["p_floor"] == 1 / 101


# --- command line -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from boatbench.dataset.coco_video import save_coco_video

    d = tmp_path_factory.mktemp("iv")
    videos, preds = _world(8, seed=6)
    picks = list(range(len(videos)))
    gt = d / "instances_val.json"
    save_coco_video(_copies(videos, picks), gt)
    (d / "a.json").write_bytes(_doc(videos, preds, picks, "a"))
    (d / "b.json").write_bytes(_doc(videos, preds, picks, "b"))
    (d / "evil.json").write_bytes(_doc(videos, preds, picks, "b", name="=HYPERLINK(1)"))
    (d / "ta.json").write_bytes(_doc(videos, preds, picks, "a", task="tracking"))
    (d / "tb.json").write_bytes(_doc(videos, preds, picks, "b", task="tracking"))
    return d, gt


def test_evaluate_ci_json(files, capsys):
    d, gt = files
    assert main(["evaluate", str(d / "ta.json"), "--gt", str(gt), "--ci", "--resamples", "400", "--seed", "3",
                 "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    details = {}
    result = evaluate(d / "ta.json", gt_file=gt, details=details)
    want = iv.bootstrap_intervals(iv.video_scores(result, details), resamples=400, seed=3)
    assert out["intervals"] == json.loads(json.dumps(want))
    assert out["interval_settings"] == {"method": "percentile bootstrap over videos", "resamples": 400, "seed": 3,
                                        "level": 0.95}
    lo, hi = out["intervals"]["tracking"]["HOTA"]
    assert lo <= out["metrics"]["tracking"]["HOTA"] <= hi
    lo, hi = out["intervals"]["tracking"]["IDSW"]              # counts too: a split of as many videos
    assert lo <= out["metrics"]["tracking"]["IDSW"] <= hi
    assert main(["evaluate", str(d / "ta.json"), "--gt", str(gt), "--format", "json"]) == 0
    assert "intervals" not in json.loads(capsys.readouterr().out)


def test_evaluate_ci_results_match_the_schema(files, capsys):
    import jsonschema

    from boatbench.records import load_schema

    d, gt = files
    assert main(["evaluate", str(d / "a.json"), "--gt", str(gt), "--ci", "--resamples", "50", "--format", "json"]) == 0
    jsonschema.Draft202012Validator(load_schema("results")).validate(json.loads(capsys.readouterr().out))


def test_evaluate_ci_bad_settings_are_input_errors(files, capsys):
    d, gt = files
    for extra in (["--resamples", "0"], ["--seed", "-5"]):
        assert main(["evaluate", str(d / "a.json"), "--gt", str(gt), "--ci"] + extra) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {extra[0]}: expected an integer") and err.count("\n") == 1


def test_evaluate_ci_every_format(files, capsys):
    d, gt = files
    result = iv.evaluate_with_intervals(d / "a.json", gt_file=gt, resamples=100)
    lo, hi = result["intervals"]["yaw"]["acc30"]
    for fmt in ("table", "markdown", "latex", "csv"):
        assert main(["evaluate", str(d / "a.json"), "--gt", str(gt), "--ci", "--resamples", "100", "--format", fmt]) == 0
        out = capsys.readouterr().out
        if fmt == "csv":
            rows = list(csv.DictReader(io.StringIO(out)))
            assert [r["video"] for r in rows] == ["all", "95% CI"]
            assert rows[1]["yaw.acc30"] == f"{lo!r};{hi!r}"
        elif fmt == "latex":
            assert rf"{{\scriptsize [{lo:.1f}, {hi:.1f}]}}" in out
        else:
            assert f"{lo:.1f}–{hi:.1f}" in out and "95% CI" in out


def test_cli_defaults_are_the_library_defaults():
    from boatbench.cli import evaluate as cli_evaluate

    assert (cli_evaluate.DEFAULT_RESAMPLES, cli_evaluate.DEFAULT_SEED) == (iv.DEFAULT_RESAMPLES, iv.DEFAULT_SEED)


def test_compare_json_and_formats(files, capsys):
    d, gt = files
    args = ["compare", str(d / "ta.json"), str(d / "tb.json"), "--gt", str(gt), "--resamples", "300"]
    assert main(args + ["--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(c["a"], c["b"], c["metric"]) for c in out["comparisons"]] == [
        ("a", "b", k) for k in ("HOTA", "MOTA", "acc30", "median_error")]
    for c in out["comparisons"]:
        assert set(c) == {"a", "b", "metric", "difference", "interval", "p_value", "p_floor", "p_permutation",
                          "p_adjusted"}
        assert 0 < c["p_value"] <= 1
    for fmt in ("table", "markdown", "latex", "csv"):
        assert main(args + ["--format", fmt]) == 0
        text = capsys.readouterr().out
        first = out["comparisons"][2]
        assert f"{first['interval'][0]:.1f}" in text or repr(first["interval"][0]) in text, fmt


def test_compare_all_pairs_and_csv_formula_names(files, capsys):
    d, gt = files
    assert main(["compare", str(d / "a.json"), str(d / "b.json"), str(d / "evil.json"), "--gt", str(gt),
                 "--all-pairs", "--metrics", "acc30", "--resamples", "200", "--format", "csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [(r["a"], r["b"]) for r in rows] == [("a", "b"), ("a", "'=HYPERLINK(1)"), ("b", "'=HYPERLINK(1)")]


@pytest.mark.parametrize("extra, message", [
    (["--resamples", "0"], "error: --resamples: expected an integer"),
    (["--resamples", "99999999999"], "error: --resamples: expected an integer"),
    (["--metrics", "HOTA"], 'error: --metrics: metric "HOTA" has no value in both results'),
    (["--metrics", " , "], "error: --metrics: expected comma-separated metric keys"),
    (["--seed", "-1"], "error: --seed: expected an integer 0.."),
    (["--seed", str(2 ** 70)], "error: --seed: expected an integer 0.."),
])
def test_compare_usage_errors(files, capsys, extra, message):
    d, gt = files
    assert main(["compare", str(d / "a.json"), str(d / "b.json"), "--gt", str(gt)] + extra) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and "Traceback" not in err and err.count("\n") == 1


def test_compare_needs_two_submissions_of_one_task(files, capsys):
    d, gt = files
    assert main(["compare", str(d / "a.json"), "--gt", str(gt)]) == 2
    assert capsys.readouterr().err == "error: SUB: expected at least two submissions\n"
    assert main(["compare", str(d / "a.json"), str(d / "ta.json"), "--gt", str(gt)]) == 2
    assert capsys.readouterr().err.startswith(f"error: {d / 'ta.json'}: is tracking on synth-uav val")
    assert main(["compare", str(d / "a.json"), str(d / "../nope/../x.json"), "--gt", str(gt)]) == 2
    assert "x.json" in capsys.readouterr().err


def test_both_tracking_engines_give_the_same_intervals(files):
    d, gt = files
    fast = iv.evaluate_with_intervals(d / "ta.json", gt_file=gt, resamples=300, engine="fast")["intervals"]
    ref = iv.evaluate_with_intervals(d / "ta.json", gt_file=gt, resamples=300, engine="trackeval")["intervals"]
    assert fast.keys() == ref.keys()
    for fam in fast:
        for key, interval in ref[fam].items():
            assert fast[fam][key] == pytest.approx(interval, abs=1e-9), key


# --- runs pooled (training seeds) ------------------------------------------------------------------

def _pooled_values(videos, preds, picks, runs, swap=None) -> dict:
    """The yaw metrics of every run's predictions of the picked videos in one submission: each pick
    becomes one copy per run (``runs``: the prediction key per run; ``swap[i]``: video ``i`` takes
    the other method's key in every run)."""
    expanded = [i for i in picks for _ in runs]
    items = []
    for k, i in enumerate(expanded):
        key = runs[k % len(runs)]
        if swap is not None and swap[i]:
            key = {"a": "b", "b": "a", "a2": "b2", "b2": "a2"}[key]
        items += [{"video": f"copy{k:03d}", "frame": p["frame"], "track_id": p["track_id"], "yaw": p[f"yaw_{key}"]}
                  for p in preds[videos[i].name] if not p["skip"]]
    doc = dumps({"dataset": "synth-uav", "split": "val", "task": "yaw", "method": {"name": "pooled"},
                 "predictions": items})
    return evaluate(doc, gt=_copies(videos, expanded), breakdowns=False)["metrics"]["yaw"]


def test_pooled_runs_comparison_equals_independent_loops():
    """Two training runs per method pooled: the observed difference, the paired bootstrap interval
    and the exact permutation p-value equal loops that score each resample's videos, once per run,
    as one submission."""
    videos, preds = _world(5, seed=4)
    rng = np.random.default_rng(2)
    for plist in preds.values():
        for p in plist:          # a second run of each method: other noise
            p["yaw_a2"] = p["yaw_a"] + rng.normal(0, 25)
            p["yaw_b2"] = p["yaw_b"] + rng.normal(0, 10)
    picks = list(range(len(videos)))
    runs = {}
    for key in ("a", "a2", "b", "b2"):
        items = [{"video": f"copy{k:03d}", "frame": p["frame"], "track_id": p["track_id"], "yaw": p[f"yaw_{key}"]}
                 for k, i in enumerate(picks) for p in preds[videos[i].name] if not p["skip"]]
        doc = dumps({"dataset": "synth-uav", "split": "val", "task": "yaw", "method": {"name": key},
                     "predictions": items})
        details = {}
        res = evaluate(doc, gt=_copies(videos, picks), details=details)
        runs[key] = iv.video_scores(res, details)
    a, b = iv.pool_runs([runs["a"], runs["a2"]], "A"), iv.pool_runs([runs["b"], runs["b2"]], "B")
    resamples = 40       # >= 2^5: every swap pattern
    rows = iv.paired_comparison(a, b, metrics=["acc30", "median_error", "mean_error"], resamples=resamples, seed=SEED)
    full_a, full_b = _pooled_values(videos, preds, picks, ["a", "a2"]), _pooled_values(videos, preds, picks, ["b", "b2"])
    draws = np.random.default_rng(SEED).integers(0, len(videos), size=(resamples, len(videos)))
    boot = [(_pooled_values(videos, preds, list(r), ["a", "a2"]), _pooled_values(videos, preds, list(r), ["b", "b2"]))
            for r in draws]
    perms = [(_pooled_values(videos, preds, picks, ["a", "a2"], swap=pat),
              _pooled_values(videos, preds, picks, ["b", "b2"], swap=pat))
             for pat in product((False, True), repeat=len(videos))]
    for row in rows:
        k = row["metric"]
        d = full_b[k] - full_a[k]
        assert (row["a"], row["b"]) == ("A", "B")
        assert row["difference"] == pytest.approx(d, abs=1e-9)
        assert row["interval"] == pytest.approx(_independent_interval([rb[k] - ra[k] for ra, rb in boot]), abs=1e-9)
        dstar = np.array([pb[k] - pa[k] for pa, pb in perms])
        assert row["p_permutation"] == pytest.approx(np.mean(np.abs(dstar) >= abs(d) - 1e-9), abs=1e-12), k
    # with the same boxes in both runs, the pooled acc30 is the mean of the runs' acc30
    assert full_a["acc30"] == pytest.approx((runs["a"].metrics["yaw"]["acc30"] + runs["a2"].metrics["yaw"]["acc30"]) / 2)


def test_pooling_runs_of_other_videos_is_an_input_error():
    videos, preds = _world(4, seed=3)
    _, a = _scores(videos, preds, "a")
    _, small = _scores(videos[:3], preds, "a")
    with pytest.raises(iv.InputError, match="same task and videos"):
        iv.pool_runs([a, small])
    with pytest.raises(iv.InputError):
        iv.pool_runs([])


# --- p-values that agree with the intervals, and multiplicity ---------------------------------------

def test_the_p_value_inverts_the_interval_at_every_level():
    """p < alpha exactly when numpy's percentile interval at level 1 - alpha excludes 0."""
    rng = np.random.default_rng(3)
    for trial in range(300):
        n = int(rng.integers(1, 60))
        x = rng.normal(rng.normal(0, 1.5), 1, n)
        if trial % 5 == 0:
            x = np.round(x)                       # ties and exact zeros
        p = iv.bootstrap_p_value(x)
        for alpha in (0.01, 0.05, 0.1, 0.2, 0.5, p * 0.999, p * 1.001):
            if not 0 < alpha < 1:
                continue
            lo, hi = np.quantile(x, [alpha / 2, 1 - alpha / 2])
            excludes = lo > 0 or hi < 0
            assert excludes == (p < alpha), (x, alpha, p, lo, hi)


def test_holm_and_benjamini_hochberg_by_hand():
    p = [0.01, 0.04, None, 0.03, 0.2]
    # Holm, m = 4: sorted 0.01, 0.03, 0.04, 0.2 -> 4*0.01, 3*0.03, 2*0.04, 1*0.2 = 0.04, 0.09, 0.08 -> 0.09, 0.2
    assert iv.adjust_p_values(p, "holm") == pytest.approx([0.04, 0.09, None, 0.09, 0.2])
    # BH: 0.2*4/4 = 0.2, 0.04*4/3 = 0.0533, 0.03*4/2 = 0.06 -> min from the top: 0.0533, 0.0533 ... 0.01*4 = 0.04
    assert iv.adjust_p_values(p, "bh") == pytest.approx([0.04, 0.04 * 4 / 3, None, 0.04 * 4 / 3, 0.2])
    assert iv.adjust_p_values(p, "none") == p
    from scipy.stats import false_discovery_control
    rng = np.random.default_rng(0)
    q = rng.uniform(0, 0.2, 17)
    assert iv.adjust_p_values(list(q), "bh") == pytest.approx(false_discovery_control(q, method="bh"))


def test_compare_corrects_for_several_comparisons(files, capsys):
    d, gt = files
    args = ["compare", str(d / "a.json"), str(d / "b.json"), "--gt", str(gt), "--resamples", "300", "--format", "json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["correction"] == "holm" and len(out["comparisons"]) == 2     # acc30 and median_error
    want = iv.adjust_p_values([c["p_value"] for c in out["comparisons"]], "holm")
    assert [c["p_adjusted"] for c in out["comparisons"]] == want
    assert main(args + ["--correction", "none"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["correction"] == "none" and all(c["p_adjusted"] == c["p_value"] for c in out["comparisons"])
    assert main(args[:-2] + ["--metrics", "acc30"]) == 0
    assert "(none)" in capsys.readouterr().out                                # one comparison: no correction
    assert main(args + ["--correction", "sidak"]) == 2
    err = capsys.readouterr().err
    assert err == 'error: --correction: unknown correction "sidak" (expected one of holm, bh, none)\n'



def test_p_below_the_resolution_is_shown_as_below_the_floor():
    from boatbench.scoring.comparison_report import format_p

    assert format_p(1 / 10001, 1 / 10001) == "< 0.001"
    assert format_p(1 / 301, 1 / 301) == "< 0.004"
    assert format_p(0.0004, 1 / 10001) == "< 0.001"
    assert format_p(0.0123, 1 / 10001) == "0.012" and format_p(None) == "-"
