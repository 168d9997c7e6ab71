"""Converters between layouts (lossless round trips) and keyframe interpolation."""

from __future__ import annotations

import numpy as np
import pytest

from boatbench.dataset.convert import convert
from boatbench.dataset.interpolate import interpolate_boxes, interpolate_dataset
from boatbench.dataset.model import FRAME_META_COLUMNS, BoxTable, Dataset, FrameTable, Video, VideoInfo
from boatbench.dataset.registry import load_path

BOX_FIELDS = ("frame", "track_id", "bbox", "yaw", "heading", "ignore", "category_id")


def sample_dataset(n_frames=12) -> Dataset:
    rng = np.random.default_rng(3)
    videos = {}
    for k, name in enumerate(("uav-a", "uav-b"), 1):
        fi = np.arange(n_frames)
        meta = {c: rng.uniform(0, 90, n_frames) for c in FRAME_META_COLUMNS}
        meta["speed"][2] = np.nan
        frames = FrameTable(fi, np.arange(n_frames) + 100 * k, [f"{name}/{f:06d}.jpg" for f in fi], meta)
        n = 2 * n_frames
        boxes = BoxTable.from_columns(
            frame=np.repeat(fi, 2), track_id=np.tile([1, 2], n_frames),
            bbox=np.c_[rng.uniform(0, 500, (n, 2)), rng.uniform(1, 50, (n, 2))],
            yaw=np.where(rng.uniform(size=n) < 0.3, np.nan, rng.uniform(0, 360, n)),
            heading=rng.uniform(0, 360, n), ignore=rng.uniform(size=n) < 0.2, category_id=np.ones(n),
            extra={"visibility": rng.uniform(0, 1, n), "distance": rng.uniform(5, 100, n)})
        videos[name] = Video(VideoInfo(k, name, 1920, 1080, fps=10.0), frames, boxes)
    return Dataset("synth-uav", "val", videos)


def assert_boxes_equal(a: Dataset, b: Dataset, meta=True):
    assert list(a.videos) == list(b.videos)
    for name in a.videos:
        va, vb = a.videos[name], b.videos[name]
        for f in BOX_FIELDS:
            np.testing.assert_array_equal(getattr(va.boxes, f), getattr(vb.boxes, f), err_msg=f)
        for k in ("visibility", "distance"):
            np.testing.assert_array_equal(va.boxes.extra[k], vb.boxes.extra[k], err_msg=k)
        if meta:
            for k in FRAME_META_COLUMNS:
                np.testing.assert_array_equal(va.frames.meta[k], vb.frames.meta[k], err_msg=k)


def test_round_trip_coco_boarient_mot(tmp_path):
    from boatbench.dataset.coco_video import save_coco_video

    ds = sample_dataset()
    src = save_coco_video(ds, tmp_path / "instances_val.json")
    convert(src, tmp_path / "bo", "boarient")
    convert(tmp_path / "bo", tmp_path / "back.json", "coco-video")
    convert(tmp_path / "back.json", tmp_path / "mot", "mot")
    convert(tmp_path / "mot", tmp_path / "from_mot.json", "coco-video")
    a = load_path(src)
    assert_boxes_equal(a, load_path(tmp_path / "bo"))
    assert_boxes_equal(a, load_path(tmp_path / "back.json"))
    assert_boxes_equal(a, load_path(tmp_path / "mot"), meta=False)          # MOT text has no metadata
    assert_boxes_equal(a, load_path(tmp_path / "from_mot.json"), meta=False)
    assert sorted(p.name for p in (tmp_path / "mot").iterdir()) == ["uav-a", "uav-b"]      # MOTChallenge folders
    assert (tmp_path / "mot" / "uav-a" / "gt" / "gt.txt").is_file()


def test_convert_single_gt_txt(tmp_path):
    seq = tmp_path / "seq-x" / "gt"
    seq.mkdir(parents=True)
    (seq / "gt.txt").write_text("1,1,1,2,3,4,1,1,1,45\n3,1,1,2,3,4,1,1,1,nan\n")
    convert(seq / "gt.txt", tmp_path / "out.json", "coco-video")
    ds = load_path(tmp_path / "out.json")
    assert list(ds.videos) == ["seq-x"]
    assert ds.videos["seq-x"].frames.frame_index.tolist() == [1, 2, 3]


def tbl(frames, tracks, bbox, yaw, **kw):
    return BoxTable.from_columns(frame=frames, track_id=tracks, bbox=bbox, yaw=yaw, **kw)


def test_interpolate_hand_case():
    # track 1 labelled at frames 0 and 10: yaw 350 -> 10 along the shorter arc (through 0),
    # box x 0 -> 100; at frame 5: t = 5/10 = 0.5, x = 50, yaw = 350 + 0.5 * 20 = 0
    b = tbl([0, 10], [1, 1], [[0, 0, 10, 10], [100, 0, 10, 20]], [350.0, 10.0], heading=[90.0, 110.0])
    out = interpolate_boxes(b, max_gap=10)
    assert out.frame.tolist() == list(range(11))
    assert out.bbox[5].tolist() == [50.0, 0.0, 10.0, 15.0]
    assert out.yaw[5] == pytest.approx(0.0, abs=1e-9)
    assert out.yaw[1] == pytest.approx(352.0)                 # 350 + 0.1 * 20
    assert out.heading[5] == pytest.approx(100.0)
    assert out.ann_id[1:10].tolist() == [-1] * 9


def test_interpolation_never_bridges_long_gaps():
    # frames 0 -> 10 (gap 10, bridged) and 10 -> 25 (gap 15 > 10, not bridged)
    b = tbl([0, 10, 25], [1, 1, 1], [[0, 0, 1, 1]] * 3, [0.0, 20.0, 40.0])
    out = interpolate_boxes(b, max_gap=10)
    assert out.frame.tolist() == list(range(11)) + [25]
    # two tracks never mix
    b = tbl([0, 4, 0, 4], [1, 1, 2, 2], [[0, 0, 1, 1], [4, 0, 1, 1], [100, 0, 1, 1], [104, 0, 1, 1]],
            [0.0, 40.0, 180.0, 100.0])
    out = interpolate_boxes(b, max_gap=10)
    two = out.of_track(2)
    assert two.bbox[:, 0].tolist() == [100, 101, 102, 103, 104]
    np.testing.assert_allclose(two.yaw, [180, 160, 140, 120, 100])


def test_interpolate_fills_unlabelled_existing_boxes():
    # boxes on every frame, yaw only on keyframes 0 and 4; unlabelled end of track stays NaN
    b = tbl(range(6), [1] * 6, [[0, 0, 1, 1]] * 6, [10.0, np.nan, np.nan, np.nan, 50.0, np.nan])
    out = interpolate_boxes(b, max_gap=10)
    np.testing.assert_allclose(out.yaw[:5], [10, 20, 30, 40, 50])
    assert np.isnan(out.yaw[5])
    # an unlabelled end yields unlabelled inserted boxes
    b = tbl([0, 2], [1, 1], [[0, 0, 1, 1]] * 2, [10.0, np.nan])
    assert np.isnan(interpolate_boxes(b, 10).yaw[1])


def test_interpolate_dataset_adds_frames(tmp_path):
    frames = FrameTable(np.array([0, 10]), np.array([1, 2]), ["v/000000.jpg", "v/000010.jpg"],
                        {k: np.array([1.0, 2.0]) for k in FRAME_META_COLUMNS})
    ds = Dataset("x", "val", {"v": Video(VideoInfo(1, "v", 10, 10), frames,
                                          tbl([0, 10], [1, 1], [[0, 0, 1, 1]] * 2, [0.0, 90.0]))})
    out = interpolate_dataset(ds, 10)
    v = out.videos["v"]
    assert v.frames.frame_index.tolist() == list(range(11))
    assert v.frames.file_name[3] == "v/000003.jpg"
    assert len(v.boxes) == 11 and v.boxes.yaw[1] == pytest.approx(9.0)


def _mot17_split(root):
    """A MOT17 train split of the released shape: seqinfo.ini as MOTChallenge writes it (no
    gtColumns), 9-column gt lines with every class (zero-marked rows too), 10-column det lines."""
    split = root / "MOT17" / "train"
    for seq, shift in (("MOT17-02-DPM", 0), ("MOT17-04-DPM", 7)):
        (split / seq / "gt").mkdir(parents=True)
        (split / seq / "det").mkdir()
        (split / seq / "seqinfo.ini").write_text(
            f"[Sequence]\r\nname={seq}\r\nimDir=img1\r\nframeRate=30\r\nseqLength=4\r\nimWidth=1920\r\n"
            "imHeight=1080\r\nimExt=.jpg\r\n\r\n")
        lines = []
        for obj, (cls, conf) in enumerate([(1, 1), (1, 0), (2, 0), (7, 1), (8, 0), (12, 0)], 1):
            for f in range(1, 5):
                lines.append(f"{f},{obj + shift},{912 + 40 * obj},{484 + f},{97},{109},{conf},{cls},{0.16 * (f % 5):g}")
        (split / seq / "gt" / "gt.txt").write_text("\n".join(lines) + "\n")
        (split / seq / "det" / "det.txt").write_text("1,-1,1338.2,418,167.1,379.1,1.61,-1,-1,-1\n")
    return split


def test_mot_split_round_trip_keeps_every_class_and_row(tmp_path, capsys):
    """MOT -> coco-video -> mot keeps every class and row by default; the coco-video file declares
    every class with MOTChallenge's names and records the dataset as MOT."""
    import json

    from boatbench.cli import main

    split = _mot17_split(tmp_path)
    assert main(["data", "convert", str(split), str(tmp_path / "mot17.json"), "--to", "coco-video"]) == 0
    doc = json.loads((tmp_path / "mot17.json").read_text())
    assert doc["info"]["dataset"] == "mot"
    assert doc["categories"] == [{"id": 1, "name": "pedestrian"}, {"id": 2, "name": "person_on_vehicle"},
                                 {"id": 7, "name": "static_person"}, {"id": 8, "name": "distractor"},
                                 {"id": 12, "name": "reflection"}]
    assert len(doc["annotations"]) == 2 * 24
    assert main(["data", "convert", str(tmp_path / "mot17.json"), str(tmp_path / "back"), "--to", "mot"]) == 0
    assert "warning" not in capsys.readouterr().err
    for seq in ("MOT17-02-DPM", "MOT17-04-DPM"):
        want = sorted((split / seq / "gt" / "gt.txt").read_text().splitlines())
        got = sorted((tmp_path / "back" / seq / "gt" / "gt.txt").read_text().splitlines())
        assert len(got) == len(want) == 24
        assert [line.split(",")[:2] + line.split(",")[6:8] for line in got] == \
            [line.split(",")[:2] + line.split(",")[6:8] for line in want]          # frame, id, conf, class
    assert main(["data", "info", "--gt", str(split)]) == 0
    assert capsys.readouterr().out.splitlines()[2].split()[:2] == ["mot", "train"]


def test_lossy_category_filter_only_when_asked_with_a_count(tmp_path, capsys):
    """SeaDronesSee-MOT's boats and swimmers: data convert keeps both; --categories boats leaves the
    swimmers out with one warning that counts them."""
    import json

    from boatbench.cli import main

    from test_dataset_coco import sds_mot_doc

    src = tmp_path / "instances_val.json"
    src.write_text(json.dumps(sds_mot_doc()))
    assert main(["data", "convert", str(src), str(tmp_path / "all"), "--to", "mot"]) == 0
    assert "warning" not in capsys.readouterr().err
    assert load_path(tmp_path / "all").num_boxes == 4
    assert main(["data", "convert", str(src), str(tmp_path / "boats"), "--to", "mot", "--categories", "boats"]) == 0
    assert capsys.readouterr().err == ("warning: instances_val.json: 1 of 4 annotations left out: their categories "
                                       "are not boats (swimmer; --categories all keeps them)\n")
    assert load_path(tmp_path / "boats").num_boxes == 3
