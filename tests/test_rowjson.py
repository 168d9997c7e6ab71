"""The compiled row decoder (``boatbench._rowjson``) is a fast path only: on any input it either
declines or gives exactly what the msgspec / general path gives (numbers bit for bit, strings,
envelope, warnings and messages), and it survives hostile bytes."""

from __future__ import annotations

import random
import struct

import msgspec
import numpy as np
import orjson
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boatbench.records import ABSENT, TRACKING_PREDICTION, YAW_PREDICTION
from boatbench.scoring import typed_json
from scoring_helpers import dumps, grid_dataset, tracking_submission, yaw_submission
from test_scoring_fastpaths import TYPED_CASES, _outcome

rowjson = pytest.importorskip("boatbench._rowjson")
_ENVELOPE = ("dataset", "split", "task", "method", "yaw_bins")


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def _same_number(text: bytes):
    """The compiled reader's value of ``text`` equals msgspec's float bit for bit, or it declines."""
    got = rowjson.parse_number(text)
    if got is None:
        return
    want = msgspec.json.decode(text, type=float)
    assert _bits(float(got)) == _bits(want), (text, got, want)


@settings(max_examples=3000, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_shortest_float_text_reads_back_exactly(x):
    _same_number(repr(x).encode())
    _same_number(f"{x:.17e}".encode())
    _same_number(f"{x:.25g}".encode())


@settings(max_examples=3000, deadline=None)
@given(st.text("0123456789", min_size=1, max_size=30), st.integers(0, 30), st.booleans(),
       st.one_of(st.none(), st.integers(-400, 400)))
def test_decimal_strings_are_correctly_rounded(digits, point, neg, exp):
    digits = digits.lstrip("0") or "0"
    point = min(point, len(digits))
    text = digits[:point] + ("." + digits[point:] if 0 < point < len(digits) else "")
    text = ("-" if neg else "") + text + ("" if exp is None else f"e{exp}")
    _same_number(text.encode())


def test_number_edges():
    cases = ["0", "-0", "-0.0", "0e5", "1e22", "1e23", "9007199254740993", "9007199254740992.5",
             "123456789012345678", "1234567890123456789", "12345678901234567890", "18446744073709551615",
             "18446744073709551616", "9223372036854775807", "-9223372036854775807", "0.1", "2.5e-19",
             "1.7976931348623157e308", "1.7976931348623159e308", "2.2250738585072014e-308",
             "2.2250738585072011e-308", "4.9e-324", "1e-400", "1e400", "0.30000000000000004",
             "359.99999999999994", "1" * 400, "0." + "0" * 300 + "1", "1.00000000000000000000001"]
    for text in cases:
        _same_number(text.encode())
    assert rowjson.parse_number(b"-0") == 0 and rowjson.parse_number(b"7") == 7
    assert str(rowjson.parse_number(b"-0.0")) == "-0.0"
    for bad in (b"", b"-", b"01", b"1.", b".5", b"1e", b"1e+", b"+1", b"0x10", b"NaN", b"Infinity", b"1 ",
                b"9223372036854775808", b"-9223372036854775808", b"4.9e-324", b"1e400", b"1" * 1200 + b".5"):
        got = rowjson.parse_number(bad)
        assert got is None or (type(got) is float and bad in (b"9223372036854775808", b"-9223372036854775808")), bad


@pytest.mark.parametrize("case", sorted(TYPED_CASES))
def test_compiled_path_changes_nothing(case, monkeypatch):
    data = TYPED_CASES[case]
    fast = _outcome(data)
    monkeypatch.setattr(typed_json, "decode_compiled", lambda data: None)
    assert fast == _outcome(data)


def test_compiled_path_takes_well_formed_files():
    for case in ("plain", "empty", "yaw keyed"):
        assert typed_json.decode_compiled(TYPED_CASES[case]) is not None, case
    for case in ("probs", "tricky floats", "integral float frame", "unknown row key", "byte-order mark",
                 "big track id", "duplicate keys", "lone surrogate", "null yaw"):
        assert typed_json.decode_compiled(TYPED_CASES[case]) is None, case


def _real_files() -> list[bytes]:
    ds = grid_dataset(num_videos=2, num_tracks=3, num_frames=4)
    return [dumps(tracking_submission(ds, jitter=2.0, yaw_fn=lambda y: y * 1.1 + 1e-3)),
            dumps(yaw_submission(ds, lambda y, i: y + 0.1 * i)),
            dumps(yaw_submission(ds, lambda y, i: -y / 7, keyed="video"))]


_TOKENS = [b"1e5", b"-0", b"-0.0", b"0.1e-7", b"123456789012345678901234", b"1E+2", b"9223372036854775807",
           b"-9223372036854775808", b"9223372036854775808", b"3.0", b"1.7976931348623157e308", b"4.9e-324",
           b"2.2250738585072014e-308", b"00", b"-", b"1.", b".5", b"1e", b"Infinity", b"NaN", b"null", b"true",
           b'"5"', b'"a\\"b"', b'"\\u0041"', '"\u00e9"'.encode(), b'""', b'"\x01"', b"[]", b"{}", b"[1,2,3,4]",
           b"[1,2,3,4,5]", b'{"a":1}', b"\t", b"\r\n", b"\x0c", b"\xc2\xa0", b"\xff", b"\x00", b",", b":", b"]",
           b"}", b"[", b"{", b'"', b"\\", b'"yaw":1,', b'"frame":2,', b'"video":"v",', b'"bbox":[1,2,3,4],']


def _mutate(data: bytes, rng: random.Random) -> bytes:
    for _ in range(rng.randint(1, 3)):
        op = rng.random()
        i = rng.randrange(len(data) + 1)
        if op < 0.35:          # a token or another number in place of a number or string
            j = i
            while j < len(data) and data[j:j + 1] not in b",]}:":
                j += 1
            x = rng.choice([rng.uniform(-1e4, 1e4), rng.expovariate(1e-3) * 1e-20, rng.randint(-2**70, 2**70)])
            token = rng.choice(_TOKENS) if rng.random() < 0.5 else repr(x).encode()
            data = data[:i] + token + data[j:]
        elif op < 0.55:
            data = data[:i] + rng.choice(_TOKENS) + data[i:]
        elif op < 0.7:
            data = data[:i] + data[i + rng.randint(1, 4):]
        elif op < 0.8:
            data = data[:i]
        elif op < 0.9:         # a row's key-value pair twice
            j = data.find(b",", i)
            k = data.find(b",", j + 1)
            if 0 <= j < k:
                data = data[:k] + data[j:k] + data[k:]
        else:
            data = data[:i] + bytes([rng.randrange(256)]) + data[i + 1:]
    return data


def test_mutated_real_files_decline_or_agree(monkeypatch):
    """Mutations of real submissions: wherever the compiled path takes a file, the whole reading
    (columns bit for bit, envelope, warnings) equals the one without it; error messages too."""
    rng = random.Random(20261221)
    taken = 0
    files = _real_files()
    for data in files:
        assert typed_json.decode_compiled(data) is not None
    for it in range(1500):
        data = _mutate(rng.choice(files), rng)
        compiled = typed_json.decode_compiled(data)
        taken += compiled is not None
        fast = _outcome(data)
        with monkeypatch.context() as m:
            m.setattr(typed_json, "decode_compiled", lambda data: None)
            assert fast == _outcome(data), data
    assert taken > 60                                   # the mutations keep many files well formed


def test_columns_equal_the_msgspec_path_on_a_large_file():
    ds = grid_dataset(num_videos=3, num_tracks=6, num_frames=30, seed=3)
    doc = tracking_submission(ds, jitter=3.0, yaw_fn=lambda y: y / 3 + 0.1)
    for i, p in enumerate(doc["predictions"]):
        if i % 3 == 0:
            p.pop("score")
        if i % 5 == 0:
            p["track_id"] = -i
    data = dumps(doc)
    a, b = typed_json.decode_compiled(data), typed_json.decode_msgspec(data)
    assert a is not None and b is not None and a[0] == b[0]
    _same_columns(a[1], b[1])


def _decode(data: bytes, record=TRACKING_PREDICTION):
    out = rowjson.decode(data, (("predictions", record.row_codes),), _ENVELOPE, ABSENT)
    return None if out is None else out[1]["predictions"]


def test_hostile_inputs_decline_without_harm():
    row = b'{"video":"v","frame":1,"track_id":2,"bbox":[1,2,3,4]}'
    ok = b'{"task":"tracking","predictions":[' + row + b"]}"
    assert _decode(ok) is not None
    for i in range(len(ok)):                           # every truncation
        assert _decode(ok[:i]) is None
    deep = b'{"method":' + b"[" * 200_000 + b"]" * 200_000 + b',"predictions":[]}'
    assert _decode(deep) is None                       # no recursion, a depth limit
    assert _decode(b'{"method":' + b"[" * 1000 + b"]" * 1000 + b',"predictions":[]}') is not None
    assert _decode(b'{"method":"' + b"\\" * 10 + b'","predictions":[]}') is not None
    assert _decode(b'{"method":"\\' + b'","predictions":[]}') is None
    assert _decode(b'{"predictions":[' + b",".join([row] * 100_000) + b"]}")[0] == 100_000
    long_number = b'{"predictions":[' + row.replace(b"[1,", b"[" + b"1" * 5_000_000 + b",") + b"]}"
    assert _decode(long_number) is None
    nested_rows = b'{"predictions":[[' + row + b"]]}"
    assert _decode(nested_rows) is None
    assert _decode(b'{"predictions":[' + row + b"]}" + b" \n\t") is not None
    assert _decode(b'{"predictions":[' + row + b"]} x") is None
    assert _decode(b'{"predictions":[],"predictions":[]}') is None
    for key in (b"vide", b"videoo", b"v\\u0069deo", b"bbox\x00"):
        assert _decode(b'{"predictions":[' + row.replace(b"video", key) + b"]}") is None
    assert _decode(b'{"predictions":[{"yaw":1}]}', YAW_PREDICTION) is not None
    assert _decode(b'{"predictions":[{"yaw":1}]}', TRACKING_PREDICTION) is None     # required keys


def test_strings_are_shared_not_copied_per_row():
    rows = b",".join(b'{"video":"%s","frame":1,"track_id":2,"bbox":[1,2,3,4]}' % v for v in (b"a", b"a", b"b", b"a"))
    out = _decode(b'{"predictions":[' + rows + b"]}")
    videos = out[1]["video"]
    assert videos == ["a", "a", "b", "a"] and videos[0] is videos[1]
    assert orjson.loads(b'"a"') == videos[3]


# --- the COCO-video ground truth ---------------------------------------------------------------------

def _coco_files() -> list[bytes]:
    from boatbench.dataset.coco_video import coco_video_document

    ds = grid_dataset(num_videos=2, num_tracks=3, num_frames=4, ignore_every=3)
    plain = coco_video_document(ds)
    extra = coco_video_document(ds)
    for i, a in enumerate(extra["annotations"]):
        if i % 4 == 1:
            a["yaw"] = None
        if i % 5 == 2:
            a["elevation"] = -3.25
            a["iscrowd"] = 1
        a.pop("area", None) if i % 3 == 0 else None
    extra["licenses"] = [{"id": 1, "name": "CC"}]              # an unknown top-level key: skipped
    from test_dataset_coco import sds_mot_doc

    return [orjson.dumps(plain), orjson.dumps(extra), orjson.dumps(sds_mot_doc())]   # the last: meta objects


def _same_columns(ca, cb):
    """Two readers' columns are equal: keys in order, dtypes, shapes, bytes, presence."""
    assert ca.n == cb.n and list(ca.columns) == list(cb.columns) and list(ca.present) == list(cb.present)
    for k, x in ca.columns.items():
        y = cb.columns[k]
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), k
        else:
            assert x == y, k
        assert np.array_equal(ca.present[k], cb.present[k]), k


def _coco_columns_equal(a, b):
    assert a[0] == b[0] and list(a[0]) == list(b[0])
    for ca, cb in zip(a[1:], b[1:]):
        _same_columns(ca, cb)


def test_coco_columns_equal_the_msgspec_path():
    from boatbench.dataset.coco_video import _decode_compiled, _decode_msgspec

    for data in _coco_files():
        a, b = _decode_compiled(data), _decode_msgspec(data)
        assert a is not ... and a is not None and b is not None
        _coco_columns_equal(a, b)


def _coco_outcome(path):
    from boatbench.dataset.coco_video import load_coco_video
    from boatbench.errors import InputError
    from test_dataset_coco import _dataset_arrays

    try:
        ds = load_coco_video(path, categories="all")
    except InputError as exc:
        return ("error", str(exc))
    return ("ok", repr(_dataset_arrays(ds)), ds.warnings, ds.info, ds.categories)


def test_mutated_coco_files_decline_or_agree(tmp_path, monkeypatch):
    from boatbench.dataset import coco_video

    rng = random.Random(7)
    files = _coco_files()
    path = tmp_path / "gt.json"
    taken = 0
    for it in range(600):
        data = _mutate(rng.choice(files), rng)
        taken += coco_video._decode_compiled(data) not in (None, ...)
        path.write_bytes(data)
        fast = _coco_outcome(path)
        with monkeypatch.context() as m:
            m.setattr(coco_video, "_decode_compiled", lambda data: ...)
            assert fast == _coco_outcome(path), data
    assert taken > 15


def test_too_many_arrays_or_keys_is_an_error_not_a_crash():
    """More arrays or keys than the decoder's fixed tables hold: a ValueError (the caller's bug), no
    write or free past the tables."""
    spec = (("a", 1, False),)
    with pytest.raises(ValueError, match="too many"):
        rowjson.decode(b'{"x": []}', tuple((f"x{i}", spec) for i in range(5)), None, ABSENT)
    with pytest.raises(ValueError, match="too many"):
        rowjson.decode(b'{"x": []}', (("x", tuple((f"k{i}", 1, False) for i in range(33))),), None, ABSENT)
    assert rowjson.decode(b'{"x": [{"a": 1.5}]}', (("x", spec),), None, ABSENT) is not None
