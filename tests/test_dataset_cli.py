"""`boatbench data ...`: bad data exits 2 with one clear line; info, convert, interpolate, synth."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import orjson
import pytest

import boatbench.synth
from boatbench.cli import main

GOOD = {
    "videos": [{"id": 1, "name": "v1", "width": 100, "height": 80}],
    "images": [{"id": i + 1, "video_id": 1, "frame_index": i, "file_name": f"v1/{i:06d}.jpg", "width": 100,
                "height": 80, "meta": {"altitude": 10.0}} for i in range(3)],
    "annotations": [{"id": 1, "image_id": 1, "video_id": 1, "track_id": 1, "category_id": 1,
                     "bbox": [1, 2, 3, 4], "yaw": 10.0},
                    {"id": 2, "image_id": 3, "video_id": 1, "track_id": 1, "category_id": 1,
                     "bbox": [3, 2, 3, 4], "yaw": 30.0}],
    "categories": [{"id": 1, "name": "boat"}],
}


def doc_with(change):
    d = json.loads(json.dumps(GOOD))
    change(d)
    return d


def gt_file(tmp_path, doc=None, raw=None, name="instances_val.json"):
    p = tmp_path / name
    p.write_bytes(raw if raw is not None else orjson.dumps(doc))
    return p


# (what, file maker, expected error line)
BAD_JSON = [
    ("negative width", lambda d: d["annotations"][1]["bbox"].__setitem__(2, -3),
     "error: instances_val.json: /annotations/1/bbox/2: expected a non-negative number, got -3"),
    ("duplicate ids", lambda d: d["annotations"][1].__setitem__("id", 1),
     "error: instances_val.json: /annotations/1/id: duplicate annotation id 1"),
    ("unknown image", lambda d: d["annotations"][0].__setitem__("image_id", 7),
     "error: instances_val.json: /annotations/0/image_id: unknown image id 7 (not in images[])"),
    ("yaw is text", lambda d: d["annotations"][1].__setitem__("yaw", "north"),
     'error: instances_val.json: /annotations/1/yaw: expected a number or null, got "north"'),
    ("bbox not 4", lambda d: d["annotations"][0].__setitem__("bbox", [1, 2]),
     "error: instances_val.json: /annotations/0/bbox: expected an array of 4 numbers [x, y, w, h], got an array of 2"),
    ("no images", lambda d: d.pop("images"),              # (no "annotations" is a test split: a warning)
     'error: instances_val.json: missing required key "images"'),
    ("annotations not array", lambda d: d.__setitem__("annotations", {"a": 1}),
     "error: instances_val.json: /annotations: expected an array, got an object"),
    ("images not array", lambda d: d.__setitem__("images", {"a": 1}),
     "error: instances_val.json: /images: expected an array, got an object"),
    ("category text", lambda d: d["annotations"][0].__setitem__("category_id", "boat"),
     'error: instances_val.json: /annotations/0/category_id: expected an integer (within 64 bits), got "boat"'),
    ("meta not object", lambda d: d["images"][1].__setitem__("meta", [1]),
     "error: instances_val.json: /images/1/meta: expected an object or null, got an array of 1"),
    ("fps negative", lambda d: d["videos"][0].__setitem__("fps", -5),
     "error: instances_val.json: /videos/0/fps: expected a value > 0, got -5"),
]


@pytest.mark.parametrize("what, change, line", BAD_JSON, ids=[b[0] for b in BAD_JSON])
def test_bad_coco_video_exits_2_with_one_line(tmp_path, capsys, what, change, line):
    p = gt_file(tmp_path, doc_with(change))
    assert main(["data", "info", "--gt", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [line]
    assert "Traceback" not in err


BAD_OTHER = [
    ("not json", lambda t: gt_file(t, raw=b"{nope"), "error: instances_val.json: not valid JSON: unexpected character, expected a string key: line 1 column 2"),
    ("mot cell", lambda t: gt_file(t, raw=b"1,1,1,2,3,4,1,1,1,10\n2,1,x,2,3,4,1,1,1,10\n", name="gt.txt"),
     'error: gt.txt: line 2: column 3 (x): expected a number, got "x"'),
    ("mot columns", lambda t: gt_file(t, raw=b"1,1,1,2\n", name="gt.txt"),
     "error: gt.txt: line 1: expected 9 comma-separated columns"),
    ("missing file", lambda t: t / "absent.json", "error: "),
    ("boarient seqinfo", lambda t: _seq(t, "[Sequence]\nname=s\nseqLength=abc\n"),
     'error: s/seqinfo.ini: [Sequence] seqLength: expected an integer, got "abc"'),
    ("boarient no section", lambda t: _seq(t, "[Other]\nx=1\n"), "error: s/seqinfo.ini: missing section [Sequence]"),
]


def _seq(tmp_path, seqinfo):
    (tmp_path / "split" / "s").mkdir(parents=True)
    (tmp_path / "split" / "s" / "seqinfo.ini").write_text(seqinfo)
    return tmp_path / "split"


@pytest.mark.parametrize("what, make, start", BAD_OTHER, ids=[b[0] for b in BAD_OTHER])
def test_bad_other_inputs_exit_2(tmp_path, capsys, what, make, start):
    p = make(tmp_path)
    assert main(["data", "info", "--gt", str(p)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(start), err


def test_convert_bad_input_and_bad_destination(tmp_path, capsys):
    bad = gt_file(tmp_path, doc_with(lambda d: d["annotations"][0]["bbox"].__setitem__(3, -1)))
    assert main(["data", "convert", str(bad), str(tmp_path / "o"), "--to", "boarient"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "error: instances_val.json: /annotations/0/bbox/3: expected a non-negative number, got -1"]
    good = gt_file(tmp_path, GOOD, name="good.json")
    assert main(["data", "convert", str(good), str(tmp_path / "o.txt"), "--to", "coco-video"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"error: {tmp_path / 'o.txt'}: expected a .json output file for --to coco-video"]
    assert main(["data", "interpolate", str(good), str(tmp_path / "i.json"), "--every", "0"]) == 2
    assert capsys.readouterr().err.splitlines() == ["error: --every: expected a positive integer, got 0"]


def test_subprocess_exit_code_and_single_line(tmp_path):
    p = gt_file(tmp_path, doc_with(lambda d: d["annotations"][1]["bbox"].__setitem__(2, -3)))
    r = subprocess.run([sys.executable, "-m", "boatbench", "data", "info", "--gt", str(p)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.splitlines() == ["error: instances_val.json: /annotations/1/bbox/2: expected a non-negative number, got -3"]
    assert r.stdout == ""


def test_info_convert_interpolate(tmp_path, capsys):
    good = gt_file(tmp_path, GOOD, name="good.json")
    assert main(["data", "info", "--gt", str(good)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["dataset", "split", "videos", "frames", "boxes", "labelled", "tracks"]
    assert out[2].split() == ["unknown", "unknown", "1", "3", "2", "2", "1"]
    assert main(["data", "convert", str(good), str(tmp_path / "bo"), "--to", "boarient", "--split", "val"]) == 0
    # frame_index 0 and 2 on disk as MOTChallenge frames 1 and 3 (frameOffset=1 in seqinfo.ini)
    assert (tmp_path / "bo" / "v1" / "gt" / "gt.txt").read_text() == "1,1,1,2,3,4,1,1,-1,10\n3,1,3,2,3,4,1,1,-1,30\n"
    assert "frameOffset=1\n" in (tmp_path / "bo" / "v1" / "seqinfo.ini").read_text()
    capsys.readouterr()
    assert main(["data", "interpolate", str(good), str(tmp_path / "full.json"), "--every", "2"]) == 0
    assert "boxes 2 -> 3, labelled 2 -> 3" in capsys.readouterr().out
    full = json.loads((tmp_path / "full.json").read_text())
    mid = [a for a in full["annotations"] if a["image_id"] == 2][0]
    # frame 1 between frames 0 and 2: x = (1 + 3) / 2 = 2, yaw = (10 + 30) / 2 = 20
    assert mid["bbox"] == [2, 2, 3, 4] and mid["yaw"] == 20
    assert main(["data", "info", "--gt", str(tmp_path / "bo"), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["boxes"] == 2 and rows[0]["frames"] == 3


def test_info_listing_and_dataset(tmp_path, capsys, synth_root):
    assert main(["data", "info", "--data-root", str(synth_root)]) == 0
    out = capsys.readouterr().out
    assert "synth-uav" in out and "train,val,test" in out and "pascal3d" in out
    assert main(["data", "info", "synth-usv", "--split", "val", "--data-root", str(synth_root)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2].split()[:2] == ["synth-usv", "val"]
    assert main(["data", "info", "nope", "--data-root", str(synth_root)]) == 2
    assert capsys.readouterr().err.startswith('error: dataset: unknown dataset "nope"')
    # --videos: the split's video names, as a phase's --private-videos takes them
    from boatbench.dataset.registry import load_split

    names = list(load_split("synth-usv", "val", str(synth_root)).videos)
    assert main(["data", "info", "synth-usv", "--split", "val", "--videos", "--data-root", str(synth_root)]) == 0
    assert capsys.readouterr().out.splitlines() == names
    assert main(["data", "info", "synth-usv", "--split", "val", "--videos", "--format", "json",
                 "--data-root", str(synth_root)]) == 0
    assert json.loads(capsys.readouterr().out) == names
    assert main(["data", "info", "nope", "--data-root", str(synth_root)]) == 2
    assert capsys.readouterr().err.startswith('error: dataset: unknown dataset "nope"')


def test_synth_command_writes_into_out(tmp_path, capsys, monkeypatch, synth_root):
    seen = {}

    def fake_write(out, preset="default", seed=0, progress=False, **kw):
        seen.update(out=out, preset=preset, seed=seed)
        for d in ("synth-uav", "synth-usv"):
            shutil.copytree(synth_root / d, out / d)
        return {"synth-uav": {"val": {"videos": 2, "frames": 60}}}

    monkeypatch.setattr(boatbench.synth, "write_benchmark", fake_write)
    assert main(["data", "synth", "--out", str(tmp_path / "r"), "--preset", "small", "--seed", "3"]) == 0
    assert seen == {"out": tmp_path / "r", "preset": "small", "seed": 3}
    out = capsys.readouterr().out
    assert "small preset, seed 3" in out and "synth-uav" in out
    with pytest.raises(SystemExit) as ei:                 # argparse usage error
        main(["data", "synth", "--preset", "huge"])
    assert ei.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1].startswith("error: boatbench data synth: argument --preset")
