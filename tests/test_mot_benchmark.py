"""``evaluate --benchmark MOT15|MOT16|MOT17|MOT20`` equals TrackEval's own file-based MOTChallenge run.

Random MOTChallenge folders (seeded) with every row kind: pedestrians, zero-marked pedestrians and
other classes, distractor classes (2, 7, 8, 12) and MOT20's extra one (6) under tracker boxes,
conf values TrackEval truncates to 0, MOT15's world coordinates in gt columns 8-10, 6 to 10 column
tracker files, empty gt and tracker files, a sequence without a tracker file, empty frames at the
end of a sequence. The reference numbers come from ``trackeval.Evaluator`` +
``trackeval.datasets.MotChallenge2DBox`` reading the same files from disk.
"""

from __future__ import annotations

import contextlib
import io
import zipfile
from pathlib import Path

import numpy as np
import pytest

from boatbench.cli import main
from boatbench.scoring.registry import TRACKING_FIELDS
from boatbench.scoring.engine.fields import tracking_fields
from boatbench.scoring.mot_benchmark import evaluate_benchmark

TRACKER = "rnd"


def _fmt(v: float) -> str:
    return f"{v:.2f}".rstrip("0").rstrip(".") if v != int(v) else str(int(v))


def _sequence(rng, benchmark: str, length: int, n_obj: int):
    """(gt lines, tracker rows as lists of floats) of one random sequence."""
    gt, tracker = [], []
    classes = [1] * 8 + [2, 7, 8, 12, 6, 3, 4, 5, 9, 10, 11, 13]
    for obj in range(1, n_obj + 1):
        cls = (7, 6, 3)[obj - 1] if obj <= 3 else int(rng.choice(classes))     # a distractor, MOT20's, a car
        start = int(rng.integers(1, length + 1))
        stop = int(min(length, start + rng.integers(1, length)))
        x, y = rng.uniform(-20, 600), rng.uniform(0, 400)
        w, h = rng.uniform(15, 80), rng.uniform(40, 160)
        conf = 0.0 if obj == 3 else float(rng.choice([1, 1, 1, 0, 0.4]))   # 0.4 truncates to 0 in TrackEval
        tid = int(rng.integers(1, 6 * n_obj))
        for f in range(start, stop + 1):
            x, y = x + rng.normal(0, 4), y + rng.normal(0, 2)
            if benchmark == "MOT15":
                world = ("-1,-1,-1" if obj % 2 else f"{_fmt(rng.uniform(-3, 20))},{_fmt(rng.uniform(0, 12))},0")
                gt.append(f"{f},{obj},{_fmt(x)},{_fmt(y)},{_fmt(w)},{_fmt(h)},{_fmt(conf)},{world}")
            else:
                vis = _fmt(rng.uniform(0, 1))
                gt.append(f"{f},{obj},{_fmt(x)},{_fmt(y)},{_fmt(w)},{_fmt(h)},{_fmt(conf)},{cls},{vis}")
            if rng.random() < 0.8:                          # the tracker sees it (jittered), sometimes a new id
                if rng.random() < 0.08:
                    tid = int(rng.integers(1, 6 * n_obj))
                j = rng.normal(0, 0.12, 4) * [w, h, w, h]
                tracker.append([f, tid, x + j[0], y + j[1], max(1.0, w + j[2]), max(1.0, h + j[3])])
    for _ in range(int(rng.integers(0, 3 * length))):        # false positives
        tracker.append([int(rng.integers(1, length + 1)), int(rng.integers(1, 6 * n_obj)),
                        rng.uniform(0, 600), rng.uniform(0, 400), rng.uniform(10, 80), rng.uniform(30, 150)])
    order = rng.permutation(len(gt))
    gt = [gt[i] for i in order]
    # one id per frame in the tracker output (TrackEval refuses duplicates): keep the first
    seen, rows = set(), []
    for r in (tracker[i] for i in rng.permutation(len(tracker))):
        if (r[0], r[1]) not in seen:
            seen.add((r[0], r[1]))
            rows.append(r)
    return gt, rows


def _tracker_text(rows, ncols: int, rng) -> str:
    """Tracker lines; half the files in the shape of a real MOT17 result (float32 coordinates at
    full precision, ``-1.0`` columns: ``1,1,447.4200134277344,...,0.63449943,-1.0,-1.0,-1.0``)."""
    real = rng.random() < 0.5
    num = (lambda v: repr(float(np.float32(v)))) if real else _fmt
    minus = "-1.0" if real else "-1"
    lines = []
    for f, tid, x, y, w, h in rows:
        cells = [str(f), str(tid)] + [num(v) for v in (x, y, w, h)]
        extra = [f"{rng.uniform(0, 1):.8f}", minus if real else str(int(rng.choice([-1, 1]))), minus, minus]
        lines.append(",".join(cells + extra[:ncols - 6]))
    end = ",\n" if (ncols > 6 and rng.random() < 0.25) else "\n"      # a trailing comma, which TrackEval drops
    return "".join(line + end for line in lines)


def write_case(root: Path, benchmark: str, seed: int):
    """TrackEval's folder layout and boatbench's inputs for one random case.

    Returns (split folder, boatbench tracker folder, trackeval gt root, trackeval trackers root).
    """
    rng = np.random.default_rng(seed)
    split = f"{benchmark}-train"
    gt_root, tr_root = root / "gt", root / "trackers"
    ours = root / "ours"
    ours.mkdir(parents=True)
    names = [f"{benchmark}-{k:02d}" for k in range(1, 7)]
    for k, seq in enumerate(names):
        length = int(rng.integers(8, 30))
        gt, rows = _sequence(rng, benchmark, length - 3, int(rng.integers(4, 12)))   # 3 frames without boxes
        if k == 1:
            gt = []                                           # an empty gt file
        d = gt_root / split / seq
        (d / "gt").mkdir(parents=True)
        (d / "gt" / "gt.txt").write_text("".join(line + "\n" for line in gt))
        (d / "seqinfo.ini").write_text(f"[Sequence]\nname={seq}\nimDir=img1\nframeRate=30\nseqLength={length}\n"
                                       f"imWidth=1920\nimHeight=1080\nimExt=.jpg\n")
        ncols = int(rng.integers(6, 11))
        # k == 2: an empty file; k == 3: no file in boatbench's input = an empty file for TrackEval
        text = "" if k in (2, 3) else _tracker_text(rows, ncols, rng)
        te = tr_root / split / TRACKER / "data"
        te.mkdir(parents=True, exist_ok=True)
        # TrackEval needs the conf column (it indexes column 7); its value changes no metric
        (te / f"{seq}.txt").write_text(text.replace("\n", ",1\n") if ncols == 6 else text)
        if k != 3:
            (ours / f"{seq}.txt").write_text(text)
    (gt_root / "seqmaps").mkdir()
    (gt_root / "seqmaps" / f"{split}.txt").write_text("name\n" + "".join(s + "\n" for s in names))
    return gt_root / split, ours, gt_root, tr_root


def trackeval_run(gt_root: Path, tr_root: Path, benchmark: str, out: Path) -> dict:
    """{sequence or "COMBINED_SEQ": boatbench fields} by TrackEval's own file-based run."""
    import trackeval

    eval_cfg = {"USE_PARALLEL": False, "BREAK_ON_ERROR": True, "LOG_ON_ERROR": None, "PRINT_RESULTS": False,
                "PRINT_ONLY_COMBINED": False, "PRINT_CONFIG": False, "TIME_PROGRESS": False,
                "DISPLAY_LESS_PROGRESS": True, "OUTPUT_SUMMARY": False, "OUTPUT_EMPTY_CLASSES": False,
                "OUTPUT_DETAILED": False, "PLOT_CURVES": False}
    ds_cfg = {"GT_FOLDER": str(gt_root), "TRACKERS_FOLDER": str(tr_root), "OUTPUT_FOLDER": str(out),
              "BENCHMARK": benchmark, "SPLIT_TO_EVAL": "train", "TRACKERS_TO_EVAL": [TRACKER],
              "PRINT_CONFIG": False, "DO_PREPROC": True}
    with contextlib.redirect_stdout(io.StringIO()):
        evaluator = trackeval.Evaluator(eval_cfg)
        metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR({"PRINT_CONFIG": False, "THRESHOLD": 0.5}),
                   trackeval.metrics.Identity({"PRINT_CONFIG": False, "THRESHOLD": 0.5})]
        res, msg = evaluator.evaluate([trackeval.datasets.MotChallenge2DBox(ds_cfg)], metrics)
    assert msg["MotChallenge2DBox"][TRACKER] == "Success"
    per = res["MotChallenge2DBox"][TRACKER]
    return {seq: tracking_fields(r["pedestrian"]["HOTA"], r["pedestrian"]["CLEAR"], r["pedestrian"]["Identity"])
            for seq, r in per.items()}


def assert_same(ours: dict, ref: dict, where: str) -> None:
    assert set(ours) == set(TRACKING_FIELDS), where
    for key in TRACKING_FIELDS:
        assert ours[key] is not None and abs(ours[key] - ref[key]) <= 1e-9, (where, key, ours[key], ref[key])


def _coverage(split_dir: Path, ours_dir: Path, benchmark: str) -> dict:
    """How many rows of each kind the case holds (so that every rule is exercised)."""
    from boatbench.scoring.mot_benchmark import load_benchmark_gt, load_tracker
    from boatbench.scoring.tracking_prep import build_motchallenge_sequence

    gt = load_benchmark_gt(split_dir, benchmark)
    tracker, _, _, _ = load_tracker(ours_dir, gt, max_bytes=1 << 30)
    removed = sum(len(tracker[s]) - len(build_motchallenge_sequence(s, n, g, tracker[s], benchmark).tr_t)
                  for s, (n, g) in gt.items())
    rows = np.concatenate([g[:, :8] for _, g in gt.values()])
    zero = rows[:, 6].astype(int) == 0
    return {"removed": removed, "zero_marked_pedestrians": int((zero & (rows[:, 7] == 1)).sum()),
            "zero_marked_others": int((zero & ~np.isin(rows[:, 7], [1, 2, 7, 8, 12])).sum()),
            "class_6": int((rows[:, 7] == 6).sum())}


@pytest.mark.parametrize("benchmark", ["MOT15", "MOT16", "MOT17", "MOT20"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_equals_trackeval_file_based(tmp_path, benchmark, seed):
    split_dir, ours_dir, gt_root, tr_root = write_case(tmp_path, benchmark, seed * 10 + len(benchmark))
    ref = trackeval_run(gt_root, tr_root, benchmark, tmp_path / "te-out")
    engine = "trackeval" if seed == 0 else "fast"
    res = evaluate_benchmark(ours_dir, split_dir, benchmark, engine=engine)
    assert set(res["per_video"]) == set(ref) - {"COMBINED_SEQ"}
    for seq, fields in res["per_video"].items():
        assert_same(fields["tracking"], ref[seq], seq)
    assert_same(res["metrics"]["tracking"], ref["COMBINED_SEQ"], "combined")
    assert any("scored as empty" in w for w in res["warnings"])
    if benchmark != "MOT15":
        cov = _coverage(split_dir, ours_dir, benchmark)
        assert cov["removed"] > 0 and cov["zero_marked_others"] > 0, cov
        assert benchmark != "MOT20" or cov["class_6"] > 0, cov


def _case(tmp_path, gt_lines, tracker_lines, benchmark="MOT17", length=3):
    split = tmp_path / f"{benchmark}-train"
    seq = split / "S-01"
    (seq / "gt").mkdir(parents=True)
    (seq / "gt" / "gt.txt").write_text("".join(line + "\n" for line in gt_lines))
    (seq / "seqinfo.ini").write_text(f"[Sequence]\nname=S-01\nseqLength={length}\n")
    tr = tmp_path / "tr"
    tr.mkdir()
    (tr / "S-01.txt").write_text("".join(line + "\n" for line in tracker_lines))
    return split, tr


def test_distractor_rules_one_by_one(tmp_path):
    """The rules of the issue's MOT17 and MOT15 reports, on MOT17 devkit rows."""
    gt = ["1,1,100,100,50,100,1,1,1",          # pedestrian, counted
          "1,2,300,100,50,100,0,7,1",          # static person (distractor), zero-marked
          "1,3,500,100,50,100,0,3,1",          # car (not a distractor), zero-marked
          "1,4,700,100,50,100,1,6,1"]          # non_mot_vehicle: a distractor in MOT20 only
    tr = ["1,11,100,100,50,100,1,-1,-1,-1", "1,12,300,100,50,100,1,-1,-1,-1",
          "1,13,500,100,50,100,1,-1,-1,-1", "1,14,700,100,50,100,1,-1,-1,-1"]
    (tmp_path / "a").mkdir()
    split, trk = _case(tmp_path / "a", gt, tr)
    m17 = evaluate_benchmark(trk, split, "MOT17")["metrics"]["tracking"]
    # the box on the static person is removed; the car's box and the vehicle's box stay as FP
    assert (m17["FP"], m17["FN"], m17["MOTA"]) == (2, 0, -100.0)
    m20 = evaluate_benchmark(trk, split, "MOT20")["metrics"]["tracking"]
    assert (m20["FP"], m20["FN"]) == (1, 0)
    m15 = evaluate_benchmark(trk, split, "MOT15")["metrics"]["tracking"]
    # MOT15: no distractor matching; class column ignored, only zero-marked rows dropped
    assert (m15["FP"], m15["FN"]) == (2, 0)


def test_cli_benchmark_zip_and_errors(tmp_path, capsys):
    gt = ["1,1,100,100,50,100,1,1,1", "2,1,104,100,50,100,1,1,1"]
    split, trk = _case(tmp_path, gt, ["1,5,100,100,50,100,0.9,-1,-1,-1", "2,5,104,100,50,100,0.8,-1,-1,-1"])
    zpath = tmp_path / "tracker.zip"
    with zipfile.ZipFile(zpath, "w") as zf:
        zf.write(trk / "S-01.txt", "data/S-01.txt")
    assert main(["evaluate", str(zpath), "--gt", str(split), "--benchmark", "MOT17", "--format", "json"]) == 0
    import json

    res = json.loads(capsys.readouterr().out)
    assert res["protocol"] == "MOT17" and res["metrics"]["tracking"]["MOTA"] == 100.0
    import jsonschema

    from boatbench.records import load_schema

    jsonschema.Draft202012Validator(load_schema("results")).validate(res)
    bad = dict(res, protocol="MOT99")
    assert not jsonschema.Draft202012Validator(load_schema("results")).is_valid(bad)
    assert main(["evaluate", str(zpath), "--benchmark", "MOT17"]) == 2
    assert "error: --benchmark: --benchmark needs --gt SPLIT_DIR" in capsys.readouterr().err
    (trk / "S-01.txt").write_text("0,5,100,100,50,100,1,-1,-1,-1\n")            # frame 0
    assert main(["evaluate", str(trk), "--gt", str(split), "--benchmark", "MOT17"]) == 2
    assert "error: tr/S-01.txt: line 1: frame 0 is outside the sequence (1..3" in capsys.readouterr().err
    (trk / "S-01.txt").write_text("1,5,100,100,50,100,1,2,-1,-1\n")             # a non-pedestrian class
    assert main(["evaluate", str(trk), "--gt", str(split), "--benchmark", "MOT17"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: tr/S-01.txt: line 1: TrackEval's MOTChallenge evaluation takes pedestrians only")
    assert "Traceback" not in err


def test_mot15_tracker_copying_gt_pays_for_zero_marked_rows(tmp_path):
    """MOT15 (KITTI-17 style): a tracker that copies the gt, zero-marked rows included, gets those as FP."""
    rng = np.random.default_rng(5)
    gt = []
    for f in range(1, 21):
        for obj in range(1, 5):
            conf = 0 if obj == 4 else 1
            gt.append(f"{f},{obj},{100 * obj + f},{50 + f},{40},{90},{conf},-1,-1,-1")
    gt = [gt[i] for i in rng.permutation(len(gt))]
    split = tmp_path / "gt" / "MOT15-train"
    seq = split / "KITTI-17"
    (seq / "gt").mkdir(parents=True)
    (seq / "gt" / "gt.txt").write_text("".join(line + "\n" for line in gt))
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=KITTI-17\nseqLength=22\n")
    (tmp_path / "gt" / "seqmaps").mkdir()
    (tmp_path / "gt" / "seqmaps" / "MOT15-train.txt").write_text("name\nKITTI-17\n")
    data = tmp_path / "trackers" / "MOT15-train" / TRACKER / "data"
    data.mkdir(parents=True)
    (data / "KITTI-17.txt").write_text((seq / "gt" / "gt.txt").read_text())
    ref = trackeval_run(tmp_path / "gt", tmp_path / "trackers", "MOT15", tmp_path / "out")
    res = evaluate_benchmark(data.parent, split, "MOT15")           # TrackEval's <tracker>/data/<seq>.txt
    assert_same(res["metrics"]["tracking"], ref["COMBINED_SEQ"], "combined")
    assert res["metrics"]["tracking"]["FP"] == 20 and res["metrics"]["tracking"]["FN"] == 0


HOSTILE = [
    ("zip traversal", lambda t: _zip(t, {"../S-01.txt": "1,5,100,100,50,100,1\n"}), "unsafe member name"),
    ("zip absolute", lambda t: _zip(t, {"/etc/S-01.txt": "1,5,100,100,50,100,1\n"}), "unsafe member name"),
    ("formula cell", lambda t: _file(t, '1,5,=HYPERLINK("x"),100,50,100,1\n'),
     'tr/S-01.txt: line 1: column 3 (x): expected a number, got "=HYPERLINK("x")"'),
    ("9 columns too many ids", lambda t: _file(t, "1,5,100,100,50,100,1,-1,-1\n1,5,1,1,5,5,1,-1,-1\n"),
     "tr/S-01.txt: line 2: tracker id 5 appears twice in frame 1"),
    ("11 columns", lambda t: _file(t, "1,5,100,100,50,100,1,-1,-1,-1,7\n"), "expected 6 to 10 comma-separated columns"),
    ("missing tracks", lambda t: t / "nope.zip", "no such file"),
    ("huge seqLength", lambda t: _seqinfo(t, "[Sequence]\nseqLength=99999999999\n"),
     "S-01/seqinfo.ini: [Sequence] seqLength: expected an integer in 0..1000000"),
    ("no seqLength", lambda t: _seqinfo(t, "[Sequence]\nname=S-01\n"),
     'S-01/seqinfo.ini: [Sequence]: missing key "seqLength"'),
    ("gt class 14", lambda t: _gt(t, "1,1,100,100,50,100,1,14,1\n"),
     "S-01/gt/gt.txt: line 1: column 8 (class): expected a MOTChallenge class 1..13, got 14"),
    # a published tracker's 10-column lines with CRLF, one track id negative (TrackEval merges it with another)
    ("negative track id", lambda t: _file(t, "1,40,100,100,50,100,0.9,-1,-1,-1\r\n2,-12,100,100,50,100,0.8,-1,-1,-1\r\n"),
     "error: tr/S-01.txt: line 2: column 2 (id): expected a track id >= 0, got -12 (a negative id is no track)"),
    ("negative track id in a zip", lambda t: _zip(t, {"S-01.txt": "1,-3,100,100,50,100,1,-1,-1,-1\r\n"}),
     "error: h.zip:S-01.txt: line 1: column 2 (id): expected a track id >= 0, got -3"),
]


def _hostile_case(tmp_path):
    return _case(tmp_path, ["1,1,100,100,50,100,1,1,1"], ["1,5,100,100,50,100,1,-1,-1,-1"])


def _zip(t, members):
    p = t / "h.zip"
    with zipfile.ZipFile(p, "w") as zf:
        for name, text in members.items():
            zf.writestr(name, text)
    return p


def _file(t, text):
    (t / "tr" / "S-01.txt").write_text(text)
    return t / "tr"


def _seqinfo(t, text):
    (t / "MOT17-train" / "S-01" / "seqinfo.ini").write_text(text)
    return t / "tr"


def _gt(t, text):
    (t / "MOT17-train" / "S-01" / "gt" / "gt.txt").write_text(text)
    return t / "tr"


@pytest.mark.parametrize("what, make, expect", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_inputs_are_one_error_line(tmp_path, capsys, what, make, expect):
    split, _ = _hostile_case(tmp_path)
    tracks = make(tmp_path)
    assert main(["evaluate", str(tracks), "--gt", str(split), "--benchmark", "MOT17"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and expect in err and "Traceback" not in err, err


def test_empty_lines_are_skipped_with_a_warning(tmp_path, capsys):
    """TrackEval refuses a MOT file with an empty line; boatbench skips it and says so (CRLF lines)."""
    split, trk = _hostile_case(tmp_path)
    (trk / "S-01.txt").write_bytes(b"1,5,100,100,50,100,1,-1,-1,-1\r\n\r\n2,5,100,100,50,100,1,-1,-1,-1\r\n\r\n")
    out = tmp_path / "r.json"
    assert main(["evaluate", str(trk), "--gt", str(split), "--benchmark", "MOT17", "--format", "json",
                 "-o", str(out)]) == 0
    import json

    res = json.loads(out.read_text())
    assert res["warnings"] == ["tr/S-01.txt: 1 empty line(s) skipped (line 2); TrackEval refuses such a file"]
    assert res["metrics"]["tracking"]["FP"] == 1     # frame 2 has no gt box
    assert main(["validate", str(trk), "--gt", str(split), "--benchmark", "MOT17"]) == 0
    assert "warning: tr/S-01.txt: 1 empty line(s) skipped (line 2)" in capsys.readouterr().err


def test_validate_benchmark_runs_the_checks(tmp_path, capsys):
    split, trk = _hostile_case(tmp_path)
    assert main(["validate", str(trk), "--gt", str(split), "--benchmark", "MOT17"]) == 0
    assert capsys.readouterr().out == f"ok: {trk}\n"
    (trk / "extra.txt").write_text("1,1,1,1,1,1,1\n")
    assert main(["validate", str(trk), "--gt", str(split), "--benchmark", "MOT17"]) == 0
    assert 'warning: tr/extra.txt: no sequence "extra" in the ground truth: ignored' in capsys.readouterr().err
    (trk / "S-01.txt").write_text("4,5,100,100,50,100,1,-1,-1,-1\n")
    assert main(["validate", str(trk), "--gt", str(split), "--benchmark", "MOT17"]) == 2
    assert "error: tr/S-01.txt: line 1: frame 4 is outside the sequence (1..3" in capsys.readouterr().err
