"""The record specifications: schemas, typed decoder and the one column checker come from one description."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import orjson
import pytest

from boatbench import records
from boatbench.errors import InputError
from boatbench.records import ABSENT, Int, Key, Real, Record, Str, Vector
from boatbench.scoring import typed_json
from boatbench.scoring.submission import columns_from_rows, load_submission


def _lines(exc: InputError) -> list[str]:
    return exc.lines()


def _doc(rows, task="tracking", **top):
    d = {"dataset": "synth-uav", "split": "val", "task": task, "predictions": rows}
    d.update(top)
    return orjson.dumps(d)


def test_shipped_submission_schema_is_the_generated_one():
    assert records.load_schema("submission") == records.submission_schema()
    jsonschema.Draft202012Validator.check_schema(records.submission_schema())


def test_schema_and_checker_come_from_the_same_keys():
    schema = records.submission_schema()
    for task, rec in records.PREDICTION.items():
        props = schema["$defs"][f"{task}_prediction"]["properties"]
        assert list(props) == [k.name for k in rec.keys]
        assert [f for f in rec.struct.__struct_fields__] == [k.name for k in rec.keys]
    assert schema["properties"]["task"]["enum"] == list(records.TASKS)


def test_envelope_problems_one_line_each():
    data = orjson.dumps({"task": "detection", "method": {"name": 5}, "yaw_bins": 1, "predictions": {}})
    with pytest.raises(InputError) as exc:
        load_submission(data, name="s.json")
    assert _lines(exc.value) == [
        's.json: missing required key "dataset"',
        's.json: missing required key "split"',
        's.json: /method/name: expected a string, got 5',
        's.json: /predictions: expected an array, got an object',
        's.json: /task: expected one of "yaw", "tracking", got "detection"',
        's.json: /yaw_bins: expected a value >= 2, got 1',
    ]


def test_integral_float_is_an_integer_on_the_general_path_only():
    data = _doc([{"video": "v", "frame": 3.0, "track_id": 2, "bbox": [0, 0, 4, 4]}])
    assert typed_json.decode(data) is None
    sub = load_submission(data, name="s.json")
    assert sub.frame.dtype == np.int64 and sub.frame.tolist() == [3]


def test_typed_and_general_path_give_the_same_columns():
    rng = np.random.default_rng(1)
    rows = [{"video": f"v{i % 3}", "frame": int(i), "track_id": int(rng.integers(0, 9)),
             "bbox": rng.uniform(1, 50, 4).tolist(), **({"yaw": float(rng.uniform(-400, 400))} if i % 2 else {}),
             **({"yaw_probs": [0.5, 0.5]} if i % 3 == 0 else {})} for i in range(200)]
    data = _doc(rows, yaw_bins=2)
    envelope, typed = typed_json.decode(data)
    _same_columns(typed, _general(data, yaw_bins=2))


def _general(data: bytes, **context):
    return records.TRACKING_PREDICTION.check_rows(json.loads(data)["predictions"], file="s", pointer="predictions",
                                                  context=context)


def _same_columns(typed, general):
    assert set(typed.columns) == set(general.columns)
    for k, v in typed.columns.items():
        g = general.columns[k]
        if isinstance(v, np.ndarray):
            assert v.dtype == g.dtype and v.tobytes() == g.tobytes(), k
        else:
            assert v == g, k
        assert typed.present[k].tolist() == general.present[k].tolist(), k


def test_typed_decoder_reads_a_key_first_seen_late_and_the_64_bit_edges():
    # the structs are built for the keys of the first rows; a key that only a later row has is read
    # by a second decoding with every key
    rows = [{"video": "v", "frame": i, "track_id": 1, "bbox": [0, 0, 4, 4]} for i in range(400)]
    rows[-1]["score"] = 0.5
    rows[-2]["track_id"] = 2 ** 63 - 1
    rows[-3]["frame"] = -(2 ** 62)
    data = _doc(rows)
    assert len(data) > records.FIRST_ROWS_BYTES and b'"score"' not in data[:records.FIRST_ROWS_BYTES]
    envelope, typed = typed_json.decode(data)
    _same_columns(typed, _general(data))
    assert np.isnan(typed.columns["score"][:-1]).all() and typed.columns["score"][-1] == 0.5
    # -2**63 (the typed decoder's mark of an absent integer) and 2**63 go the general way, which reads or reports them
    rows[-2]["track_id"] = -(2 ** 63)
    data = _doc(rows)
    assert typed_json.decode(data) is None
    assert load_submission(data, name="s.json").track_id[-2] == -(2 ** 63)
    rows[-2]["track_id"] = 2 ** 63
    with pytest.raises(InputError) as exc:
        load_submission(_doc(rows), name="s.json")
    assert _lines(exc.value) == ["s.json: /predictions/398/track_id: expected an integer (within 64 bits), "
                                 "got 9223372036854775808"]


def test_one_checker_names_every_bad_row_and_key():
    rows = [{"annotation_id": "7", "yaw": 1}, {"video": "v", "frame": 1, "yaw": None},
            {"annotation_id": 2 ** 64, "yaw": 3, "yaw_probs": [0.5]}, "row"]
    with pytest.raises(InputError) as exc:
        columns_from_rows(rows, task="yaw", name="s.json", yaw_bins=2)
    assert _lines(exc.value) == ['s.json: /predictions/3: expected an object, got "row"']
    with pytest.raises(InputError) as exc:
        columns_from_rows(rows[:3], task="yaw", name="s.json", yaw_bins=2)
    assert _lines(exc.value) == [
        's.json: /predictions/0/annotation_id: expected an integer (within 64 bits), got "7"',
        's.json: /predictions/1: missing required key "annotation_id" (or all of "video", "frame" and "track_id")',
        's.json: /predictions/1/yaw: expected a number, got null',
        's.json: /predictions/2/annotation_id: expected an integer (within 64 bits), got 18446744073709551616',
        's.json: /predictions/2/yaw_probs: expected an array of yaw_bins = 2 numbers, got an array of 1',
    ]


def test_hostile_strings_are_only_strings():
    rows = [{"video": v, "frame": 1, "track_id": 1, "bbox": [0, 0, 1, 1]}
            for v in ("../../etc/passwd", "/abs/path", '=HYPERLINK("http://x")', "\u202egnp.exe", "a" * 100_000)]
    sub = columns_from_rows(rows, task="tracking", name="s.json")
    assert sub.video == [r["video"] for r in rows]


def test_a_quirk_is_one_more_entry():
    # a record of one's own: ranges, nullable numbers and defaults come from the keys alone
    rec = Record("camera row", (Key("frame", Int(min=0), required=True), Key("speed", Real(nullable=True, min=0)),
                                Key("name", Str(min_length=1)), Key("box", Vector(2, "[w, h]"))), noun="camera")
    cols = rec.check_rows([{"frame": 0, "speed": None}, {"frame": 2, "speed": 1.5, "name": "a", "box": [1, 2]}],
                          file="c.json", pointer="rows")
    assert cols.columns["speed"][1] == 1.5 and np.isnan(cols.columns["speed"][0])
    assert cols.columns["name"] == [None, "a"] and np.isnan(cols.columns["box"][0]).all()
    with pytest.raises(InputError) as exc:
        rec.check_rows([{"frame": -1, "speed": -2, "name": "", "extra": 1}], file="c.json", pointer="rows")
    assert _lines(exc.value) == ["c.json: /rows/0/frame: expected a value >= 0, got -1",
                                 'c.json: /rows/0/name: expected a non-empty string, got ""',
                                 "c.json: /rows/0/speed: expected a value >= 0, got -2"]
    schema = rec.json_schema()
    assert schema["properties"]["speed"] == {"type": ["number", "null"], "minimum": 0}
    assert schema["required"] == ["frame"]
    assert rec.struct(frame=1).speed is ABSENT


def test_many_bad_rows_are_counted_not_listed():
    rows = [{"video": "v", "frame": "x", "track_id": 1, "bbox": [0, 0, 1, 1]}] * 1000
    with pytest.raises(InputError) as exc:
        columns_from_rows(rows, task="tracking", name="s.json")
    lines = _lines(exc.value)
    assert len(lines) == 21 and lines[-1] == "... and 980 more problems"


# --- the COCO-video rows: the same description serves the ground truth -------------------------------

def _sds_rows():
    from test_dataset_coco import sds_mot_doc

    return sds_mot_doc()


_MUTANTS = [None, "x", -1, 0, 1, 1.5, 3.0, True, [1, 2, 3], [1, 2, -3, 4], {}, ...]


def _resolved(defs, name):
    """A shipped ``$defs`` entry with its local references resolved (for a standalone validator)."""
    return {"$defs": defs, **defs[name]}


def test_coco_row_schemas_agree_with_the_shipped_annotations_schema():
    shipped = records.load_schema("annotations")["$defs"]
    doc = _sds_rows()
    for array, rec in records.COCO_ROWS.items():
        old = jsonschema.Draft202012Validator(_resolved(shipped, array[:-1] if array != "categories" else "category"))
        new = jsonschema.Draft202012Validator(rec.json_schema())
        for row in doc[array]:
            for key in [k.name for k in rec.keys]:
                for value in _MUTANTS:
                    mutant = dict(row)
                    if value is ...:
                        mutant.pop(key, None)
                    else:
                        mutant[key] = value
                    if array == "videos" and "name" not in mutant and "name:" not in mutant:
                        # the shipped schema leaves this to the loader; the record says it
                        assert not new.is_valid(mutant)
                        continue
                    assert old.is_valid(mutant) == new.is_valid(mutant), (array, key, value)


def test_coco_rows_through_the_one_checker():
    doc = _sds_rows()
    videos = records.COCO_VIDEO.check_rows(doc["videos"], file="gt.json", pointer="videos")
    assert videos.columns["name"] == ["DJI_0057.MP4", "DJI_0063.MP4"]
    assert any('spell "name" as "name:"' in w for w in videos.warnings)
    ann = records.COCO_ANNOTATION.check_rows(doc["annotations"], file="gt.json", pointer="annotations")
    assert ann.columns["ignore"].tolist() == [False, False, False, True]
    assert np.isnan(ann.columns["yaw"][1:3]).all() and ann.columns["yaw"][0] == 350.0
    bad = [dict(doc["annotations"][0], bbox=[1, 2, -3, 4], ignore=2), {k: v for k, v in doc["videos"][0].items()
                                                                        if k != "name:"}]
    with pytest.raises(InputError) as exc:
        records.COCO_ANNOTATION.check_rows(bad[:1], file="gt.json", pointer="annotations")
    assert _lines(exc.value) == [
        "gt.json: /annotations/0/bbox/2: expected a non-negative number, got -3",
        "gt.json: /annotations/0/ignore: expected true or false, got 2"]
    with pytest.raises(InputError) as exc:
        records.COCO_VIDEO.check_rows(bad[1:], file="gt.json", pointer="videos")
    assert _lines(exc.value) == ["gt.json: /videos/0: missing required key \"name\" (SeaDronesSee's misspelling \"name:\" is accepted too)"]


def test_unknown_sentinel_is_data_in_the_key():
    rec = Record("meta", (Key("speed", Real(unit="m/s", unknown=-1, nullable=True)),))
    cols = rec.check_rows([{"speed": -1}, {"speed": 2.5}, {"speed": None}, {}], file="m", pointer="meta")
    assert np.isnan(cols.columns["speed"][[0, 2, 3]]).all() and cols.columns["speed"][1] == 2.5

