"""The speed-ups of evaluation keep every result: ground-truth cache, vectorised motion classes,
packed-key sorting, column fast paths, the paused garbage collector."""

import dataclasses
import gc

import numpy as np
import orjson
import pytest

from boatbench.camera import Intrinsics
from boatbench.dataset.coco_video import save_coco_video
from boatbench.dataset.model import FrameTable
from boatbench.hashing import file_sha256
from boatbench.records import stable_order
from boatbench.scoring import evaluate, gt_cache
from boatbench.scoring.gcpause import paused_gc
from boatbench.scoring.report import results_json
from boatbench.scoring.scorer import MOVING_DIAGONALS_PER_S, MOVING_SPEED_MPS, ground_positions, track_motion
from boatbench.scoring.submission import columns_from_rows
from scoring_helpers import dumps, grid_dataset, make_video, tracking_submission


def _same(a, b, path="ds"):
    """Field-by-field equality, arrays with their dtype."""
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, path
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), path
    elif dataclasses.is_dataclass(a):
        assert type(a) is type(b), path
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, dict):
        assert list(a) == list(b), path
        for k in a:
            _same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    else:
        assert type(a) is type(b) and (a == b or (a != a and b != b)), (path, a, b)


@pytest.fixture
def gt_and_submission(tmp_path):
    ds = grid_dataset(num_videos=2, num_tracks=3, num_frames=6, ignore_every=7)
    ds.videos["video00"].info.camera = Intrinsics(800.0, 800.0, 960.0, 540.0)
    gt = save_coco_video(ds, tmp_path / "gt.json")
    sub = tmp_path / "sub.json"
    sub.write_bytes(dumps(tracking_submission(ds, jitter=2.0, yaw_fn=lambda y: y + 10)))
    return gt, sub


def test_gt_cache_round_trip_and_identical_results(gt_and_submission, tmp_path, monkeypatch):
    gt, sub = gt_and_submission
    monkeypatch.setattr(gt_cache, "RACY_SECONDS", -1.0)       # files here are seconds old at most
    folder = tmp_path / "cache"
    monkeypatch.setenv("BOATBENCH_GT_CACHE", "off")
    want = results_json(evaluate(sub, gt_file=gt))
    assert not folder.exists()
    monkeypatch.setenv("BOATBENCH_GT_CACHE", str(folder))
    first = results_json(evaluate(sub, gt_file=gt))           # parses and stores
    entries = list(folder.glob(f"*{gt_cache.SUFFIX}"))
    assert len(entries) == 1
    second = results_json(evaluate(sub, gt_file=gt))          # from the cache
    assert first == want and second == want
    fresh, digest = gt_cache.load_split_cached("synth-uav", "val", gt_file=gt)
    from boatbench.dataset.registry import load_split

    _same(load_split("synth-uav", "val", gt_file=gt), fresh)
    assert digest == file_sha256(gt)
    # a damaged entry is ignored (and replaced)
    entries[0].write_bytes(b"not a cache entry")
    assert results_json(evaluate(sub, gt_file=gt)) == want
    assert gt_cache.load(entries[0]) is not None
    # another file content -> another entry
    doc = orjson.loads(gt.read_bytes())
    doc["annotations"][0]["yaw"] = 12.5
    gt.write_bytes(orjson.dumps(doc))
    evaluate(sub, gt_file=gt)
    assert len(list(folder.glob(f"*{gt_cache.SUFFIX}"))) == 2


def test_gt_cache_skips_a_file_changed_just_now(gt_and_submission, tmp_path, monkeypatch):
    gt, sub = gt_and_submission
    monkeypatch.setenv("BOATBENCH_GT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(gt_cache, "RACY_SECONDS", 3600.0)
    evaluate(sub, gt_file=gt)
    assert not list((tmp_path / "cache").glob(f"*{gt_cache.SUFFIX}"))


def test_gt_cache_keeps_the_newest_entries(tmp_path, monkeypatch):
    monkeypatch.setattr(gt_cache, "MAX_ENTRIES", 2)
    ds = grid_dataset(num_videos=1, num_tracks=1, num_frames=2)
    old_format, unrelated = tmp_path / ("ab" * 20 + ".npz"), tmp_path / "mine.npz"
    old_format.write_bytes(b"PK")
    unrelated.write_bytes(b"PK")
    for i in range(4):
        assert gt_cache.save(tmp_path / f"e{i}{gt_cache.SUFFIX}", ds)
    assert len(list(tmp_path.glob(f"*{gt_cache.SUFFIX}"))) == 2
    assert not old_format.exists() and unrelated.exists()      # an entry of the earlier format is removed
    # a truncated entry is no entry
    entry = tmp_path / f"e3{gt_cache.SUFFIX}"
    _same(gt_cache.load(entry)[0], ds)
    entry.write_bytes(entry.read_bytes()[:-8])
    assert gt_cache.load(entry) is None


def _motion_loop(video, labelled):
    """The per-track loop the vectorised track_motion replaced (its specification)."""
    b = video.boxes
    out = np.full(len(b), -1, np.int8)
    idx = np.flatnonzero(labelled)
    fps = float(video.info.fps) if video.info.fps else 30.0
    c = b.centers()
    diag = np.hypot(b.bbox[:, 2], b.bbox[:, 3])
    world = ground_positions(video)
    tracks = b.track_id[idx]
    for t in np.unique(tracks):
        rows = idx[tracks == t]
        if rows.size < 2:
            continue
        first, last = rows[np.argmin(b.frame[rows])], rows[np.argmax(b.frame[rows])]
        dt = (b.frame[last] - b.frame[first]) / fps
        if dt <= 0:
            continue
        if world is not None and np.isfinite([world[0][first], world[0][last], world[1][first], world[1][last]]).all():
            speed = np.hypot(world[0][last] - world[0][first], world[1][last] - world[1][first]) / dt
            out[rows] = 1 if speed > MOVING_SPEED_MPS else 0
        else:
            speed = np.hypot(*(c[last] - c[first])) / max(float(np.mean(diag[rows])), 1e-9) / dt
            out[rows] = 1 if speed > MOVING_DIAGONALS_PER_S else 0
    return out


@pytest.mark.parametrize("world", [False, True])
def test_track_motion_equals_the_loop(world):
    rng = np.random.default_rng(4)
    for _ in range(15):
        boxes = []
        for track in range(1, int(rng.integers(2, 12))):
            n = int(rng.integers(1, 9))
            frames = np.sort(rng.choice(np.arange(1, 30), n, replace=False))
            x0, vx = rng.uniform(0, 800), rng.choice([0.0, 0.3, 2.0, 8.0])
            for f in frames:
                boxes.append({"frame": int(f), "track": track, "bbox": [x0 + vx * f, 300.0, 40.0, 20.0],
                              "yaw": None if rng.random() < 0.2 else 10.0})
        v = make_video("v", boxes, 30, fps=float(rng.choice([10.0, 30.0])))
        if world:
            v.info.camera = Intrinsics(100.0, 100.0, 400.0, 300.0)
            meta = {"altitude": np.full(30, 100.0), "gimbal_pitch": np.full(30, 90.0),
                    "gimbal_heading": np.zeros(30), "latitude": np.full(30, 47.0), "longitude": np.full(30, 9.0)}
            meta["latitude"][rng.integers(0, 30, 5)] = np.nan      # some frames without a fix
            v.frames = FrameTable(v.frames.frame_index, v.frames.image_id, v.frames.file_name, meta)
        lab = v.boxes.labelled
        assert track_motion(v, lab).tolist() == _motion_loop(v, lab).tolist()


def test_track_motion_equals_the_loop_on_unsorted_rows_and_repeated_frames():
    """Rows out of frame order and a track twice in one frame take the sorting path, not the
    shortcut for frames that increase within every track."""
    rng = np.random.default_rng(5)
    for _ in range(15):
        boxes = []
        for track in range(1, int(rng.integers(2, 12))):
            frames = np.sort(rng.choice(np.arange(1, 30), int(rng.integers(1, 9)), replace=False))
            x0, vx = rng.uniform(0, 800), rng.choice([0.0, 0.3, 2.0, 8.0])
            boxes += [{"frame": int(f), "track": track, "bbox": [x0 + vx * f, 300.0, 40.0, 20.0],
                       "yaw": None if rng.random() < 0.2 else 10.0} for f in frames]
        v = make_video("v", boxes, 30, fps=30.0)
        b = v.boxes
        perm = rng.permutation(len(b))
        for k in ("frame", "track_id", "bbox", "yaw", "heading", "ignore", "ann_id", "category_id"):
            setattr(b, k, getattr(b, k)[perm])
        if len(b) > 2:
            b.frame[rng.integers(0, len(b), 2)] = b.frame[rng.integers(0, len(b), 2)]
        lab = b.labelled
        assert track_motion(v, lab).tolist() == _motion_loop(v, lab).tolist()


def test_stable_order_equals_numpys_lexsort():
    rng = np.random.default_rng(0)
    for hi in (3, 1000, 1 << 40):                        # (1 << 40) ** 3: numpy's lexsort itself
        a, b, c = (rng.integers(-hi, hi, 5000) for _ in range(3))
        assert np.array_equal(stable_order(a, b, c), np.lexsort((c, b, a)))
        assert np.array_equal(stable_order(a, b), np.lexsort((b, a))) and np.array_equal(stable_order(a), np.argsort(a, kind="stable"))
    z = np.zeros(0, np.int64)
    assert stable_order(z, z, z).size == 0
    floats = rng.uniform(0, 1, 50)                        # not integers: numpy's lexsort
    assert np.array_equal(stable_order(floats, np.zeros(50, np.int64)), np.lexsort((np.zeros(50), floats)))


def test_columns_partial_and_unknown_keys():
    rows = [{"video": "a", "frame": 1, "track_id": 2, "bbox": [0, 0, 5, 5], "yaw": 3.0},
            {"video": "a", "frame": 2, "track_id": 2, "bbox": [1, 0, 5, 5], "score": 0.5, "extra": 1}]
    sub = columns_from_rows(rows, task="tracking", name="s.json")
    assert np.isnan(sub.yaw[1]) and sub.yaw[0] == 3.0
    assert np.isnan(sub.score[0]) and sub.score[1] == 0.5
    assert sub.bbox.tolist() == [[0, 0, 5, 5], [1, 0, 5, 5]]
    assert any("unknown prediction keys ignored: extra" in w for w in sub.warnings)
    uniform = columns_from_rows(rows[:1] * 3, task="tracking", name="s.json")
    assert uniform.frame.tolist() == [1, 1, 1] and uniform.video == ["a"] * 3 and not uniform.warnings


def test_paused_gc_nests_and_restores():
    assert gc.isenabled()
    with paused_gc():
        with paused_gc():
            assert not gc.isenabled()
        assert not gc.isenabled()
    assert gc.isenabled()
    gc.disable()
    try:
        with paused_gc():
            pass
        assert not gc.isenabled()          # was off before: stays off
    finally:
        gc.enable()


def _track_row(**kw):
    row = {"video": "v", "frame": 1, "track_id": 2, "bbox": [1, 2.5, 30, 40], "score": 0.9, "yaw": 12.25}
    row.update(kw)
    return {k: v for k, v in row.items() if v is not ...}


def _doc(rows, task="tracking", **top):
    d = {"dataset": "synth-uav", "split": "val", "task": task, "method": {"name": "m", "url": "u"}, "predictions": rows}
    d.update(top)
    return orjson.dumps(d)


TYPED_CASES = {
    "plain": _doc([_track_row(), _track_row(frame=2, yaw=...)]),
    "tricky floats": _doc([_track_row(yaw=y, bbox=[5e-324, 2.2250738585072011e-308, 0.1, 1e300])
                           for y in (0.1, -0.0, 1e-320, 9007199254740993, 359.99999999999994, 123456789012345678)])
    .replace(b"0.1,", b"0.1000000000000000055511151231257827021181583404541015625,"),
    "probs": _doc([_track_row(yaw_probs=[0.25, 0.75]), _track_row(frame=2)], yaw_bins=2),
    "probs without yaw_bins": _doc([_track_row(yaw_probs=[0.25, 0.75])]),
    "probs of another length": _doc([_track_row(yaw_probs=[1.0])], yaw_bins=2),
    "integral float frame": _doc([_track_row(frame=3.0)]),
    "null yaw": _doc([_track_row(yaw=None)]),
    "bool score": _doc([_track_row(score=True)]),
    "missing bbox": _doc([_track_row(bbox=...)]),
    "bbox of 3": _doc([_track_row(bbox=[1, 2, 3])]),
    "unknown row key": _doc([_track_row(extra=1)]),
    "unknown top key": _doc([_track_row()], comment="x"),
    "big track id": _doc([_track_row(track_id=777)]).replace(b"777", str(1 << 64).encode()),
    "track id 2^63": _doc([_track_row(track_id=777)]).replace(b"777", str(1 << 63).encode()),
    "bad envelope": _doc([_track_row()], task="tracking", yaw_bins=1),
    "empty": _doc([]),
    "yaw keyed": _doc([{"annotation_id": 4, "yaw": 10}, {"video": "v", "frame": 1, "track_id": 3, "yaw": 5.5,
                        "elevation": 3, "theta": -2}], task="yaw"),
    "yaw half keyed": _doc([{"video": "v", "frame": 1, "yaw": 5.5}], task="yaw"),
    "yaw with bbox": _doc([{"annotation_id": 4, "yaw": 10, "bbox": [1, 2, 3, 4]}], task="yaw"),
    "duplicate keys": b'{"dataset":"synth-uav","split":"val","task":"tracking","predictions":[{"video":"v","frame":1,'
                      b'"track_id":2,"bbox":[1,2,3,4],"yaw":1,"yaw":2}],"split":"test"}',
    "byte-order mark": b"\xef\xbb\xbf" + _doc([_track_row()]),
    "NaN": _doc([_track_row()]).replace(b"12.25", b"NaN"),
    "out of range": _doc([_track_row()]).replace(b"12.25", b"1e400"),
    "lone surrogate": _doc([_track_row(video="\\ud800")]).replace(b"\\\\ud800", b"\\ud800"),
    "trailing comma": _doc([_track_row()])[:-1] + b",}",
    "not an object": b"[1, 2]",
    "whitespace": b"  \n ",
}


def _outcome(data):
    from boatbench.errors import InputError
    from boatbench.scoring.submission import load_submission

    try:
        sub = load_submission(data, name="s.json")
    except InputError as exc:
        return ("error", str(exc))
    out = {}
    for f in dataclasses.fields(sub):
        v = getattr(sub, f.name)
        out[f.name] = (v.dtype.str, v.shape, v.tobytes()) if isinstance(v, np.ndarray) else v
    return ("ok", out)


@pytest.mark.parametrize("case", sorted(TYPED_CASES))
def test_typed_fast_path_changes_nothing(case, monkeypatch):
    """Every submission reads the same with and without the typed fast path (values bit for bit,
    warnings and error messages included)."""
    from boatbench.scoring import typed_json

    data = TYPED_CASES[case]
    fast = _outcome(data)
    monkeypatch.setattr(typed_json, "decode", lambda data: None)
    assert fast == _outcome(data)


def test_typed_fast_path_takes_well_formed_files():
    pytest.importorskip("msgspec")
    from boatbench.scoring import typed_json

    for case in ("plain", "tricky floats", "probs", "empty", "yaw keyed"):
        assert typed_json.decode(TYPED_CASES[case]) is not None, case
    for case in ("integral float frame", "unknown row key", "byte-order mark", "big track id", "yaw half keyed"):
        assert typed_json.decode(TYPED_CASES[case]) is None, case
