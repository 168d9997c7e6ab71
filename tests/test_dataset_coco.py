"""COCO-video JSON: SeaDronesSee quirks, round trips, validation messages, speed."""

from __future__ import annotations

import copy
import json
import time

import jsonschema
import numpy as np
import orjson
import pytest

from boatbench.records import load_schema
from boatbench.dataset.coco_video import coco_video_document, load_coco_video, save_coco_video
from boatbench.errors import InputError


def sds_mot_doc() -> dict:
    """A small file of SeaDronesSee-MOT's shape (key names and quirks as in the real release)."""
    meta = lambda i: {"date_time": f"2020-08-27T13:58:3{i}", "gps_latitude": 47.671, "gps_latitude_ref": "N",
                      "gps_longitude": 9.27, "gps_longitude_ref": "E", "altitude": 25.3, "gimbal_pitch": 60.5,
                      "compass_heading": 101.0, "gimbal_heading": 99.5, "speed": -1 if i == 0 else 2.5,
                      "xspeed": 0.1, "yspeed": 0.2, "zspeed": 0.0}
    return {
        "info": {"description": "SeaDronesSee MOT", "version": "1.0"},
        "licenses": [{"id": 1, "name": "CC"}],
        "videos": [{"id": 3, "name:": "DJI_0057.MP4"}, {"id": 4, "name:": "DJI_0063.MP4"}],
        "images": [
            {"id": 10, "file_name": "10.png", "height": 2160, "width": 3840, "video_id": 3, "frame_index": 0,
             "meta": meta(0)},
            {"id": 11, "file_name": "11.png", "height": 2160, "width": 3840, "video_id": 3, "frame_index": 1,
             "meta": meta(1)},
            {"id": 12, "file_name": "12.png", "height": 2160, "width": 3840, "video_id": 4, "frame_index": 0,
             "meta": None},
        ],
        "annotations": [
            {"id": 1, "image_id": 10, "bbox": [100, 200, 30.5, 12], "area": 366.0, "category_id": 2,
             "video_id": 3, "track_id": 7, "yaw": 350.0},
            {"id": 2, "image_id": 11, "bbox": [101, 201, 30.5, 12], "area": 366.0, "category_id": 2,
             "video_id": 3, "track_id": 7, "yaw": None},
            {"id": 3, "image_id": 11, "bbox": [500, 600, 10, 10], "area": 100, "category_id": 1,
             "video_id": 3, "track_id": 8},
            {"id": 4, "image_id": 12, "bbox": [0, 0, 5, 5], "area": 25, "category_id": 2,
             "video_id": 4, "track_id": 1, "yaw": 10, "heading": 200.0, "ignore": True,
             "visibility": 0.5, "distance": 40.0},
        ],
        "categories": [{"id": 1, "name": "swimmer"}, {"id": 2, "name": "boat"}],
    }


def write(tmp_path, doc, name="instances_val.json", raw: bytes | None = None):
    folder = tmp_path / "sds" / "annotations"
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_bytes(raw if raw is not None else orjson.dumps(doc))
    return p


def test_seadronessee_mot_shape_loads_unchanged(tmp_path):
    ds = load_coco_video(write(tmp_path, sds_mot_doc()), categories="all")
    assert ds.dataset == "sds" and ds.split == "val"          # from the folder and file name
    assert list(ds.videos) == ["DJI_0057.MP4", "DJI_0063.MP4"]  # the misspelt "name:" key
    v = ds.videos["DJI_0057.MP4"]
    assert v.frames.frame_index.tolist() == [0, 1]
    assert v.frames.image_id.tolist() == [10, 11]
    assert v.info.width == 3840 and v.info.height == 2160       # taken from the images
    m = v.frames.meta
    assert m["altitude"].tolist() == [25.3, 25.3]
    assert m["gimbal_pitch"].tolist() == [60.5, 60.5]
    assert m["gimbal_heading"].tolist() == [99.5, 99.5]
    assert m["compass_heading"].tolist() == [101.0, 101.0]
    assert m["latitude"].tolist() == [47.671, 47.671]
    assert m["longitude"].tolist() == [9.27, 9.27]
    assert np.isnan(m["speed"][0]) and m["speed"][1] == 2.5    # speed -1 = unknown
    assert m["timestamp"][1] - m["timestamp"][0] == 1.0         # date_time strings, seconds apart
    b = v.boxes
    assert b.frame.tolist() == [0, 1, 1]
    assert b.track_id.tolist() == [7, 7, 8]
    assert b.ann_id.tolist() == [1, 2, 3]
    assert b.category_id.tolist() == [2, 2, 1]
    assert b.bbox[0].tolist() == [100, 200, 30.5, 12]
    assert b.yaw[0] == 350.0 and np.isnan(b.yaw[1]) and np.isnan(b.yaw[2])   # null and absent
    assert b.labelled.tolist() == [True, False, False]
    w = ds.videos["DJI_0063.MP4"]
    assert all(np.isnan(w.frames.meta[k][0]) for k in w.frames.meta)       # meta null
    assert w.boxes.ignore.tolist() == [True] and w.boxes.heading.tolist() == [200.0]
    assert w.boxes.extra["visibility"].tolist() == [0.5] and w.boxes.extra["distance"].tolist() == [40.0]
    assert [c["name"] for c in ds.categories] == ["swimmer", "boat"]
    assert ds.warnings == []
    boats = load_coco_video(write(tmp_path, sds_mot_doc()))    # default: boats only (SeaDronesSee-3D)
    assert boats.videos["DJI_0057.MP4"].boxes.ann_id.tolist() == [1, 2]
    assert boats.warnings == ["instances_val.json: 1 of 4 annotations left out: their categories are not boats "
                              "(swimmer; --categories all keeps them)"]
    assert boats.left_out_by_category == [1, 4] and ds.left_out_by_category == []


def test_detection_v2_key_family_and_derived_ids(tmp_path):
    """The other SeaDronesSee key family; no video_id/frame_index on images (derived)."""
    doc = {
        "images": [
            {"id": 5, "file_name": "5.jpg", "height": 1080, "width": 1920,
             "source": {"drone": "mavic", "folder_name": "f", "video": "DJI_0001.MOV", "frame_no": 30},
             "meta": {"height_above_takeoff(meter)": 40.0, "gimbal_pitch(degrees)": -90.0,
                      "gimbal_heading(degrees)": 15.0, "compass_heading(degrees)": 14.0,
                      "latitude": 47.0, "longitude": 9.0, "speed(m/s)": 1.5, "datetime(utc)": "2020-08-27 10:00:00"}},
            {"id": 6, "file_name": "6.jpg", "height": 1080, "width": 1920,
             "source": {"drone": "mavic", "folder_name": "f", "video": "DJI_0001.MOV", "frame_no": 60},
             "meta": {"height_above_takeoff(meter)": 41.0, "gimbal_pitch(degrees)": -45.0}},
            {"id": 7, "file_name": "7.jpg", "height": 1080, "width": 1920,
             "source": {"drone": "mavic", "folder_name": "g", "video": "DJI_0002.MOV", "frame_no": 1}, "meta": None},
        ],
        "annotations": [{"id": 1, "image_id": 6, "bbox": [1, 2, 3, 4], "category_id": 2}],
        "categories": [{"id": 2, "name": "boat"}],
    }
    ds = load_coco_video(write(tmp_path, doc), dataset_id="x", split="train")
    assert (ds.dataset, ds.split) == ("x", "train")
    assert sorted(ds.videos) == ["DJI_0001.MOV", "DJI_0002.MOV"]
    v = ds.videos["DJI_0001.MOV"]
    assert v.frames.frame_index.tolist() == [30, 60]            # source.frame_no
    # DJI writes pitch negative-down (-90 = nadir); boatbench is positive-down
    assert v.frames.meta["gimbal_pitch"].tolist() == [90.0, 45.0]
    assert v.frames.meta["altitude"].tolist() == [40.0, 41.0]
    assert v.frames.meta["gimbal_heading"][0] == 15.0 and v.frames.meta["speed"][0] == 1.5
    assert v.boxes.frame.tolist() == [60]
    assert v.boxes.track_id.tolist() == [1]                     # no track ids: one track per box


def test_round_trip_is_lossless(tmp_path):
    a = load_coco_video(write(tmp_path, sds_mot_doc()))
    out = save_coco_video(a, tmp_path / "out" / "instances_val.json")
    b = load_coco_video(out)
    assert list(a.videos) == list(b.videos)
    for name in a.videos:
        va, vb = a.videos[name], b.videos[name]
        for f in ("frame", "track_id", "bbox", "yaw", "heading", "ignore", "ann_id", "category_id"):
            np.testing.assert_array_equal(getattr(va.boxes, f), getattr(vb.boxes, f))
        assert set(va.boxes.extra) <= set(vb.boxes.extra)
        for k in va.frames.meta:
            np.testing.assert_array_equal(va.frames.meta[k], vb.frames.meta[k])
        assert va.frames.file_name == vb.frames.file_name
        np.testing.assert_array_equal(va.frames.image_id, vb.frames.image_id)
    # what we write validates against the full published schema
    jsonschema.Draft202012Validator(load_schema("annotations")).validate(json.loads(out.read_text()))


def test_schema_is_valid_draft_2020_12():
    jsonschema.Draft202012Validator.check_schema(load_schema("annotations"))
    assert load_schema("annotations")["$schema"].endswith("2020-12/schema")
    # the real-shape file is valid under the full schema too
    jsonschema.Draft202012Validator(load_schema("annotations")).validate(sds_mot_doc())


def test_writer_assigns_missing_ids(tmp_path):
    ds = load_coco_video(write(tmp_path, sds_mot_doc()))
    v = ds.videos["DJI_0057.MP4"]
    v.boxes.ann_id[:] = -1
    v.frames.image_id[:] = -1
    doc = coco_video_document(ds)
    ids = [a["id"] for a in doc["annotations"]]
    assert len(set(ids)) == len(ids)
    img_ids = [im["id"] for im in doc["images"]]
    assert len(set(img_ids)) == len(img_ids)


def mutate(path_fn):
    doc = sds_mot_doc()
    path_fn(doc)
    return doc


BAD = [
    (lambda d: d["annotations"][1]["bbox"].__setitem__(2, -3),
     "instances_val.json: /annotations/1/bbox/2: expected a non-negative number, got -3"),
    (lambda d: d["annotations"][2].__setitem__("id", 1),
     "instances_val.json: /annotations/2/id: duplicate annotation id 1"),
    (lambda d: d["annotations"][0].__setitem__("image_id", 99),
     "instances_val.json: /annotations/0/image_id: unknown image id 99 (not in images[])"),
    (lambda d: d["annotations"][0].__setitem__("yaw", "abc"),
     'instances_val.json: /annotations/0/yaw: expected a number or null, got "abc"'),
    (lambda d: d["annotations"][0].__setitem__("bbox", [1, 2, 3]),
     "instances_val.json: /annotations/0/bbox: expected an array of 4 numbers [x, y, w, h], got an array of 3"),
    (lambda d: d.pop("images"), 'instances_val.json: missing required key "images"'),
    (lambda d: d["videos"][0].pop("name:"),
     "instances_val.json: /videos/0: missing required key \"name\" (SeaDronesSee's misspelling \"name:\" is accepted too)"),
    (lambda d: d["images"][1].__setitem__("frame_index", 0),
     "instances_val.json: /images/1/frame_index: duplicate frame_index 0 in video 3"),
    (lambda d: d["images"][0]["meta"].__setitem__("altitude", "high"),
     'instances_val.json: /images/0/meta/altitude: expected a number or null, got "high"'),
    (lambda d: d["images"][1].__setitem__("meta", {"height_above_takeoff(meter)": True}),   # named as the row spells it
     "instances_val.json: /images/1/meta/height_above_takeoff(meter): expected a number or null, got true"),
    (lambda d: d["annotations"][3].__setitem__("visibility", 2),
     "instances_val.json: /annotations/3/visibility: expected a value <= 1, got 2"),
    (lambda d: d["annotations"][0].__setitem__("video_id", 4),
     "instances_val.json: /annotations/0/video_id: video id 4 disagrees with its image's video id 3"),
    (lambda d: d["videos"].__setitem__(0, {"id": "a", "name": "x"}),
     'instances_val.json: /videos/0/id: expected an integer (within 64 bits), got "a"'),
    (lambda d: d["annotations"][0].__setitem__("ignore", "yes"),
     'instances_val.json: /annotations/0/ignore: expected true or false, got "yes"'),
]


@pytest.mark.parametrize("change, message", BAD)
def test_bad_rows_name_file_and_pointer(tmp_path, change, message):
    p = write(tmp_path, mutate(change))
    with pytest.raises(InputError) as ei:
        load_coco_video(p)
    assert ei.value.lines()[0] == message


def test_non_finite_numbers_are_refused_as_in_submissions(tmp_path):
    """NaN / Infinity tokens (what Python's json.dump writes) are not JSON: ground truth and
    submissions refuse them by the same rule and message, with line and column."""
    from boatbench.scoring.submission import load_submission

    doc = sds_mot_doc()
    text = json.dumps(doc).replace('"yaw": 350.0', '"yaw": NaN')
    column = text.index("NaN") + 1
    with pytest.raises(InputError) as ei:
        load_coco_video(write(tmp_path, None, raw=text.encode()))
    assert ei.value.lines()[0] == (f"instances_val.json: not valid JSON: unexpected character, expected a JSON value: "
                                   f"line 1 column {column} (char {column - 1}) (NaN, Infinity and trailing commas "
                                   f"are not JSON)")
    sub = b'{"dataset": "d", "split": "val", "task": "yaw", "predictions": [{"annotation_id": 1, "yaw": NaN}]}'
    with pytest.raises(InputError) as ei:
        load_submission(sub, name="sub.json")
    column = sub.index(b"NaN") + 1
    assert ei.value.lines()[0] == (f"sub.json: not valid JSON: unexpected character, expected a JSON value: "
                                   f"line 1 column {column} (char {column - 1}) (NaN, Infinity and trailing commas "
                                   f"are not JSON)")


def test_invalid_json_and_top_level(tmp_path):
    with pytest.raises(InputError) as ei:
        load_coco_video(write(tmp_path, None, raw=b'{"images": [}'))
    assert ei.value.lines()[0].startswith("instances_val.json: not valid JSON: unexpected character, expected a "
                                          "JSON value: line 1 column 13")
    with pytest.raises(InputError) as ei:
        load_coco_video(write(tmp_path, None, raw=b"[1, 2]"))
    assert ei.value.lines()[0] == "instances_val.json: expected a JSON object at the top level, got an array of 2"
    with pytest.raises(InputError) as ei:
        load_coco_video(tmp_path / "nope.json")
    assert "no such file" in ei.value.lines()[0]
    with pytest.raises(InputError) as ei:
        load_coco_video(tmp_path)
    assert ei.value.lines()[0] == f"{tmp_path}: is a folder, expected a JSON file"


def test_many_problems_are_reported_together(tmp_path):
    doc = sds_mot_doc()
    for a in doc["annotations"]:
        a["bbox"][3] = -1
    with pytest.raises(InputError) as ei:
        load_coco_video(write(tmp_path, doc))
    assert len(ei.value.lines()) == 4
    assert ei.value.lines()[3] == "instances_val.json: /annotations/3/bbox/3: expected a non-negative number, got -1"


def test_load_speed_50k_annotations(tmp_path):
    """50k annotations in 5k frames; the 500k figure is in docs/formats.md."""
    rng = np.random.default_rng(0)
    images, anns = [], []
    for f in range(5000):
        images.append({"id": f + 1, "file_name": f"v/{f:06d}.jpg", "width": 1920, "height": 1080, "video_id": 1,
                       "frame_index": f, "meta": {"altitude": 30.0, "gimbal_pitch": 60.0, "gimbal_heading": 5.0}})
        for t in range(10):
            anns.append({"id": f * 10 + t + 1, "image_id": f + 1, "video_id": 1, "track_id": t, "category_id": 1,
                         "bbox": [float(rng.uniform(0, 1800)), 10.0, 20.5, 9.0], "yaw": None if f % 10 else 12.5})
    p = write(tmp_path, {"videos": [{"id": 1, "name": "v", "width": 1920, "height": 1080}], "images": images,
                         "annotations": anns, "categories": [{"id": 1, "name": "boat"}]})
    t0 = time.perf_counter()
    ds = load_coco_video(p)
    elapsed = time.perf_counter() - t0
    assert ds.num_boxes == 50_000 and ds.num_labelled == 5_000
    assert elapsed < 10.0, elapsed      # about 0.35 s here; generous for a loaded CI machine


def test_deep_copy_safe_documents():
    # mutate() must not leak between cases
    a = sds_mot_doc()
    b = copy.deepcopy(a)
    a["annotations"][0]["bbox"][0] = -5
    assert b["annotations"][0]["bbox"][0] == 100


def _dataset_arrays(ds) -> dict:
    out = {}
    for name, v in ds.videos.items():
        out[name, "info"] = (v.info.id, v.info.width, v.info.height, v.info.fps, v.info.camera)
        for attr in ("frame_index", "image_id", "file_name"):
            out[name, attr] = list(getattr(v.frames, attr))
        for key, col in v.frames.meta.items():
            out[name, "meta", key] = col.tolist()
        b = v.boxes
        for attr in ("frame", "track_id", "bbox", "yaw", "heading", "ignore", "ann_id", "category_id"):
            out[name, attr] = np.asarray(getattr(b, attr)).tolist()
        for key, col in b.extra.items():
            out[name, "extra", key] = col.tolist()
    return out


def test_typed_and_general_path_read_the_same_dataset(tmp_path):
    from boatbench.dataset.coco_video import _decode_typed

    doc = sds_mot_doc()
    doc["annotations"][0]["elevation"] = 12.5            # a PASCAL3D+ number on one box only
    p = write(tmp_path, doc)
    assert _decode_typed(p.read_bytes(), p.name) is not None        # every row key is a record key
    typed = load_coco_video(p, categories="all")
    general = load_coco_video(p, categories="all", carry=True)      # carrying reads the rows as JSON objects
    a, b = _dataset_arrays(typed), _dataset_arrays(general)
    assert a.keys() == b.keys()
    for k in a:
        assert repr(a[k]) == repr(b[k]), k                          # NaN-safe, type-exact
    assert typed.warnings == general.warnings and typed.info == general.info
    assert typed.categories == general.categories


def test_meta_spellings_first_present_wins_and_numbers_as_text(tmp_path):
    doc = sds_mot_doc()
    doc["images"][0]["meta"] = {"altitude": 10, "height": 20, "pitch": "-45.5", "time": 12}
    doc["images"][1]["meta"] = {"altitude": None, "height": 20, "gps_longitude": 9.5, "longitude_ref": "W"}
    ds = load_coco_video(write(tmp_path, doc), categories="all")
    m = next(iter(ds)).frames.meta
    assert m["altitude"][0] == 10 and np.isnan(m["altitude"][1])        # a key written null still wins
    assert m["gimbal_pitch"][0] == 45.5                                  # "-45.5", all pitches <= -10: negative-down
    assert m["timestamp"][0] == 12 and m["longitude"][1] == -9.5
    assert ds.warnings == load_coco_video(write(tmp_path, sds_mot_doc()), categories="all").warnings


def test_a_box_key_only_a_late_row_carries_is_read_the_typed_way(tmp_path):
    from boatbench.dataset.coco_video import _decode_typed
    from boatbench.records import FIRST_ROWS_BYTES

    doc = sds_mot_doc()
    doc["annotations"][-1]["elevation"] = 12.5           # not among the first rows' keys
    raw = orjson.dumps(doc)
    at = raw.index(b'"annotations":[')
    cut = raw.index(b"},{", at) + 2                      # whitespace between the first two rows
    p = write(tmp_path, doc, raw=raw[:cut] + b" " * FIRST_ROWS_BYTES + raw[cut:])
    assert _decode_typed(p.read_bytes(), p.name) is not None
    typed = load_coco_video(p, categories="all")
    general = load_coco_video(p, categories="all", carry=True)
    a, b = _dataset_arrays(typed), _dataset_arrays(general)
    assert a.keys() == b.keys() and any("elevation" in k for k in a)
    for k in a:
        assert repr(a[k]) == repr(b[k]), k


@pytest.mark.parametrize("change", [
    lambda d: d["images"][0].__setitem__("source", {"video": "x"}),    # a key the records do not know
    lambda d: d["images"][0].pop("frame_index"),                      # a rule that needs the rows as objects
    lambda d: d["annotations"][0].__setitem__("track_id", 7.0),       # an integral float: general path only
])
def test_files_the_typed_decoder_does_not_take_go_the_general_way(tmp_path, change):
    from boatbench.dataset.coco_video import _decode_typed

    doc = sds_mot_doc()
    change(doc)
    p = write(tmp_path, doc)
    assert _decode_typed(p.read_bytes(), p.name) is None
    if "frame_index" in doc["images"][0]:
        ds = load_coco_video(p, categories="all")
        assert ds.num_boxes == 4
    else:
        with pytest.raises(InputError) as ei:
            load_coco_video(p)
        assert ei.value.lines() == ['instances_val.json: /images/0: missing key "frame_index" in 1 of 3 images (the other images '
                                      'have it: give it to every image or to none)']
