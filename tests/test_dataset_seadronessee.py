"""SeaDronesSee-MOT / SeaDronesSee-3D files as distributed, and submissions as its server takes them.

The test files have the shape of the released ones: ``images[]`` and ``videos[]`` entries as the
dataset's README quotes them (``source``, ``date_time``, ``meta`` with ``gps_*_ref`` letters and
``x/y/zspeed``, the misspelt ``"name:"`` holding an absolute path), the detection-v2 key family
(``datetime(utc)``, ``height_above_takeoff(meter)``, ...; no ``video_id``/``frame_index``), the
``licenses`` and ``supercategory`` of the released ``instances_val.json``, and the quirks the
released files contain.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from boatbench.dataset.coco_video import load_coco_video
from boatbench.dataset.registry import load_split
from boatbench.errors import InputError

CATEGORIES = [{"supercategory": "person", "id": 1, "name": "swimmer"},
              {"supercategory": "boat", "id": 2, "name": "boat"},
              {"supercategory": "boat", "id": 3, "name": "jetski"},
              {"supercategory": "object", "id": 4, "name": "buoy"}]


def mot_meta(i: int, lat_in_ref: bool = False) -> dict:
    m = {"date_time": f"2020-08-27T12:18:{36 + i:02d}", "gps_latitude": 47.671949, "gps_latitude_ref": "N",
         "gps_longitude": 9.269724, "gps_longitude_ref": "E", "altitude": 8.599580615665955, "gimbal_pitch": 45.4,
         "compass_heading": 138.2, "gimbal_heading": 140.9, "speed": 0.6399828341528834,
         "xspeed": -0.39998927134555207, "yspeed": 0.39998927134555207, "zspeed": 0.299991953509164}
    if lat_in_ref:                  # as on some released images: the numbers sit in the *_ref keys
        del m["gps_latitude"], m["gps_longitude"]
        m["gps_latitude_ref"], m["gps_longitude_ref"] = 47.67195, 9.26972
    return m


def sds_mot_doc() -> dict:
    """Two listed videos (absolute names, "name:" typo), one video id missing from videos[]."""
    images = []
    for k, (vid, folder, n) in enumerate([(0, "DJI_0057", 4), (1, "DJI_0063", 3), (7, "DJI_0070", 2)]):
        for f in range(n):
            iid = 100 * (k + 1) + f
            images.append({"id": iid, "file_name": f"{iid}.png", "height": 2160, "width": 3840,
                           "source": {"drone": "mavic", "folder_name": folder, "video": f"{folder}.MP4",
                                      "frame_no": 715 + f},
                           "video_id": vid, "frame_index": 715 + f,
                           "date_time": f"2020-08-27T14:18:{35 + f:02d}.823800",
                           "meta": None if (vid == 1 and f == 0) else mot_meta(f, lat_in_ref=(vid == 1 and f == 2))})
    images[1]["meta"]["speed"] = -1
    anns, aid = [], 1
    for im in images:
        for track, cat, x in ((1, 2, 100.0), (2, 1, 900.0), (3, 3, 1500.0)):
            anns.append({"id": aid, "image_id": im["id"], "bbox": [x + im["frame_index"] % 10, 200.0, 40.0, 20.0],
                         "area": 800.0, "category_id": cat, "video_id": im["video_id"], "track_id": track,
                         "yaw": 30.0 * track if cat != 1 else None})
            aid += 1
    # two boxes of track 1 in one frame (the released files have such); the larger one is kept
    anns.append({"id": aid, "image_id": 101, "bbox": [95.0, 195.0, 60.0, 30.0], "area": 1800.0, "category_id": 2,
                 "video_id": 0, "track_id": 1, "yaw": 45.0})
    return {"info": {"year": "2022", "version": "2", "description": "", "contributor": "", "url": "localhost",
                     "date_created": "2022-08-15T15:17:20.683314"},
            "licenses": [{"id": 1, "url": "", "name": "Unknown"}],
            "videos": [{"id": 0, "height": 2160, "width": 3840, "name:": "/data/input/recordings/mavic/DJI_0057.MP4"},
                       {"id": 1, "height": 2160, "width": 3840, "name:": "/data/input/recordings/mavic/DJI_0063.MP4"}],
            "images": images, "annotations": anns, "categories": CATEGORIES}


def layout(tmp_path, doc, name="instances_val_objects_in_water.json"):
    folder = tmp_path / "root" / "seadronessee3d" / "annotations"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(json.dumps(doc))
    return folder / name


def bb(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "boatbench", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


def test_released_mot_file_loads_with_counted_warnings(tmp_path):
    path = layout(tmp_path, sds_mot_doc())
    ds = load_coco_video(path)
    assert list(ds.videos) == ["/data/input/recordings/mavic/DJI_0057.MP4", "/data/input/recordings/mavic/DJI_0063.MP4",
                               "DJI_0070.MP4"]                       # the unlisted id: named by source.video
    assert ds.split == "val_objects_in_water" and ds.dataset == "seadronessee3d"
    v = ds.videos["/data/input/recordings/mavic/DJI_0057.MP4"]
    assert v.frames.frame_index.tolist() == [715, 716, 717, 718]
    b = v.boxes
    assert set(b.category_id.tolist()) == {2, 3}                   # boats only (boat + jetski): the default
    f716 = b.in_frame(716)
    assert f716.of_track(1).bbox.tolist() == [[95.0, 195.0, 60.0, 30.0]]   # the larger of the two boxes
    assert np.isnan(v.frames.meta["speed"][1])                    # speed -1 = unknown
    w = ds.videos["/data/input/recordings/mavic/DJI_0063.MP4"]
    assert np.isnan(w.frames.meta["latitude"][0])                 # meta null
    assert w.frames.meta["latitude"][2] == 47.67195 and w.frames.meta["longitude"][2] == 9.26972
    n_imgs_unlisted = 2
    assert ds.warnings == [
        f"{path.name}: {n_imgs_unlisted} images name 1 video ids missing from videos[] (7): each is read as its own "
        "video, named after the images' source.video or video_<id> (--unlisted-videos drop leaves them out)",
        f"{path.name}: 2 latitude/longitude values stand in gps_latitude_ref/gps_longitude_ref (no value key): "
        "read as the values",
        f"{path.name}: 9 of 28 annotations left out: their categories are not boats (swimmer; "
        "--categories all keeps them)",
        f"{path.name}: 1 boxes repeat a track in a frame that already has a box of it: the largest (by area, else "
        "w*h; the first on ties) is kept, the others dropped"]
    dropped = load_coco_video(path, unlisted_videos="drop")       # as community MOT converters do
    assert list(dropped.videos) == list(ds.videos)[:2] and dropped.num_boxes == ds.num_boxes - 4
    assert any("left out with their annotations" in w for w in dropped.warnings)
    every = load_coco_video(path, categories="all")
    assert set(np.concatenate([v.boxes.category_id for v in every]).tolist()) == {1, 2, 3}
    assert every.num_boxes == ds.num_boxes + 9                      # the 9 swimmer boxes


def test_released_file_warning_lines_and_strict(tmp_path):
    path = layout(tmp_path, sds_mot_doc())
    r = bb("data", "info", "--gt", path)
    assert r.returncode == 0, r.stderr
    warn = r.stderr.splitlines()
    assert len(warn) == 4 and all(w.startswith(f"warning: {path.name}: ") for w in warn)
    assert any("1 boxes repeat a track" in w for w in warn) and any("2 images name 1 video ids" in w for w in warn)
    s = bb("data", "info", "--gt", path, "--strict")
    assert s.returncode == 2 and "Traceback" not in s.stderr
    assert len(s.stderr.splitlines()) == 4 and all(e.startswith("error: ") and e.endswith("(--strict)")
                                                   for e in s.stderr.splitlines())
    with pytest.raises(InputError):
        load_coco_video(path, strict=True)


def test_released_names_through_the_data_root(tmp_path):
    layout(tmp_path, sds_mot_doc())
    ds = load_split("seadronessee3d", "val", data_root=tmp_path / "root")      # instances_val_*.json
    assert len(ds) == 3
    layout(tmp_path, sds_mot_doc(), name="instances_val_swimmer.json")
    with pytest.raises(InputError, match="val_objects_in_water, val_swimmer"):
        load_split("seadronessee3d", "val", data_root=tmp_path / "root")
    assert len(load_split("seadronessee3d", "val_swimmer", data_root=tmp_path / "root")) == 3
    r = bb("data", "info", "seadronessee3d", "--data-root", tmp_path / "root")
    assert r.returncode == 0, r.stderr
    assert "val_objects_in_water" in r.stdout and "val_swimmer" in r.stdout


def test_detection_v2_partial_frame_no_keeps_the_real_numbers(tmp_path):
    """No video_id/frame_index (detection v2); one image lacks source.frame_no."""
    def image(iid, frame_no):
        src = {"drone": "mavic", "folder_name": "DJI_0032", "video": "DJI_0032.MP4"}
        if frame_no is not None:
            src["frame_no"] = frame_no
        return {"id": iid, "file_name": f"{iid}.jpg", "height": 2160, "width": 3840, "source": src,
                "date_time": "2020-08-25T14:19:21.647133",
                "meta": {"image_name": "DJI_0032_merged.MP4_image5316.png", "datetime(utc)": "2020-08-25 12:19:22",
                         "latitude": 47.67209, "longitude": 9.267889, "height_above_takeoff(meter)": 9.99,
                         "speed(m/s)": 2.80, "xspeed(m/s)": -0.09, "yspeed(m/s)": -2.79, "zspeed(m/s)": 0.0,
                         "compass_heading(degrees)": 116.5, "gimbal_heading(degrees)": 99.3,
                         "gimbal_pitch(degrees)": 13.7}}
    doc = {"info": {"year": "2022", "version": "2"}, "licenses": [{"id": 1, "url": "", "name": "Unknown"}],
           "categories": CATEGORIES,
           "images": [image(3464, 5415), image(3465, 5430), image(3466, None), image(3467, 5460)],
           "annotations": [{"id": 1, "image_id": 3464, "bbox": [1, 2, 3, 4], "area": 12, "category_id": 2,
                            "iscrowd": 0}]}
    p = tmp_path / "instances_val.json"
    p.write_text(json.dumps(doc))
    ds = load_coco_video(p)
    v = ds.videos["DJI_0032.MP4"]
    assert v.frames.image_id.tolist() == [3464, 3465, 3467, 3466]
    assert v.frames.frame_index.tolist() == [5415, 5430, 5460, 5461]   # real ones kept; the one without: next
    assert any("1 of 4 images have no source.frame_no" in w for w in ds.warnings)
    assert v.frames.meta["altitude"][0] == 9.99 and v.frames.meta["gimbal_pitch"][0] == 13.7


# --- submissions as the SeaDronesSee server takes them --------------------------------------------

def gt_tracks(ds):
    """The ground truth as tracker lines per video: {video name: [(frame, id, x, y, w, h)]}."""
    return {v.name: [(int(f), int(t), *map(float, b)) for f, t, b in zip(v.boxes.frame, v.boxes.track_id, v.boxes.bbox)]
            for v in ds}


def zip_of(members: dict[str, list[str]]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, lines in members.items():
            z.writestr(name, "".join(line + "\n" for line in lines))
    return buf.getvalue()


@pytest.mark.parametrize("columns", [6, 7, 9, 10])
def test_zip_of_video_ids_scores_against_the_gt_without_flags(tmp_path, columns):
    gt_path = tmp_path / "instances_val.json"
    gt_path.write_text(json.dumps(sds_mot_doc()))
    ds = load_coco_video(gt_path)
    # 9 columns: conf, class, visibility as trackers' MOT writers give them (YOLO class 0, -1)
    tail = {6: "", 7: ",1", 9: ",0.87,0,-1", 10: ",1,-1,-1,-1"}[columns]
    by_id, by_name, by_converter = {}, {}, {}
    for v in ds:
        lines = [f"{f},{t},{x:g},{y:g},{w:g},{h:g}{tail}" for f, t, x, y, w, h in gt_tracks(ds)[v.name]]
        lines = lines[:-1]                                          # one box missed, so not all is perfect
        by_id[f"{v.info.id}.txt"] = lines
        by_name[f"{v.name.rsplit('/', 1)[-1]}.txt"] = lines
        by_converter[f"{v.name.rsplit('/', 1)[-1].replace('.', '_')}.txt"] = lines    # DJI_0057_MP4.txt
    (tmp_path / "ids.zip").write_bytes(zip_of(by_id))
    (tmp_path / "names.zip").write_bytes(zip_of(by_name))
    (tmp_path / "conv.zip").write_bytes(zip_of(by_converter))
    out = {}
    for sub in ("ids.zip", "names.zip", "conv.zip"):
        r = bb("evaluate", tmp_path / sub, "--gt", gt_path, "--format", "json")
        assert r.returncode == 0, r.stderr
        out[sub] = json.loads(r.stdout)
    assert out["ids.zip"]["metrics"] == out["names.zip"]["metrics"] == out["conv.zip"]["metrics"]
    assert out["ids.zip"]["metrics"]["tracking"]["FN"] == 3 and out["ids.zip"]["metrics"]["tracking"]["FP"] == 0
    assert out["ids.zip"]["dataset"] == "unknown" and out["ids.zip"]["split"] == "val"   # from the gt
    assert any("video ids missing from videos[]" in w for w in out["ids.zip"]["warnings"])
    s = bb("evaluate", tmp_path / "ids.zip", "--gt", gt_path, "--strict")
    assert s.returncode == 2 and s.stderr.startswith("error: ") and "Traceback" not in s.stderr


def test_seadronessee_protocol_scores_every_object(tmp_path):
    """A zip of <video_id>.txt with the exact boxes of SeaDronesSee-MOT's file (boats and swimmers,
    10-column CRLF lines): --benchmark seadronessee-mot scores every object, as the SeaDronesSee
    server does; the default (boats only) says in one warning line why the swimmers are FPs."""
    gt_path = tmp_path / "instances_val.json"
    gt_path.write_text(json.dumps(sds_mot_doc()))
    ds = load_coco_video(gt_path, categories="all")
    members = {f"{v.info.id}.txt": [f"{f},{t},{x:g},{y:g},{w:g},{h:g},1,-1,-1,-1\r" for f, t, x, y, w, h in rows]
               for v, rows in zip(ds, gt_tracks(ds).values())}
    (tmp_path / "all.zip").write_bytes(zip_of(members))
    out = {}
    for flags in ((), ("--benchmark", "seadronessee-mot")):
        r = bb("evaluate", tmp_path / "all.zip", "--gt", gt_path, "--format", "json", *flags)
        assert r.returncode == 0, r.stderr
        out[flags] = json.loads(r.stdout)
    every = out[("--benchmark", "seadronessee-mot")]
    assert every["metrics"]["tracking"]["MOTA"] == 100.0 and every["metrics"]["tracking"]["FP"] == 0
    assert not any("carry no class" in w for w in every["warnings"])
    boats = out[()]
    swimmers = sum(1 for v in ds for c in v.boxes.category_id if c == 1)
    assert boats["metrics"]["tracking"]["FP"] == swimmers and boats["metrics"]["tracking"]["MOTA"] < 100
    notes = [w for w in boats["warnings"] if "carry no class" in w]
    assert notes == ["all.zip: MOTChallenge lines carry no class, but the ground truth is read with boats only "
                     "(9 of 28 annotations of other categories left out): predictions of those objects count as "
                     "false positives (--benchmark seadronessee-mot or --categories all scores every object, as "
                     "the SeaDronesSee server does)"]


def test_zip_member_fitting_two_videos_is_an_input_error(tmp_path):
    doc = sds_mot_doc()
    doc["videos"][1]["name:"] = "/data/input/recordings/other/DJI_0057.MP4"     # same file name, two folders
    gt_path = tmp_path / "instances_val.json"
    gt_path.write_text(json.dumps(doc))
    (tmp_path / "s.zip").write_bytes(zip_of({"DJI_0057.MP4.txt": ["715,1,1,2,3,4"]}))
    r = bb("evaluate", tmp_path / "s.zip", "--gt", gt_path)
    assert r.returncode == 2 and "fits 2 videos" in r.stderr and "Traceback" not in r.stderr


def test_repeated_track_box_keeps_the_largest_area_like_the_converters(tmp_path):
    """Community converters keep the box with the largest ``area`` key (numpy argmax: first on ties)."""
    doc = sds_mot_doc()
    doc["annotations"][-1]["area"] = 100.0            # the larger-looking box has the smaller area
    p = tmp_path / "instances_val.json"
    p.write_text(json.dumps(doc))
    v = load_coco_video(p).videos["/data/input/recordings/mavic/DJI_0057.MP4"]
    assert v.boxes.in_frame(716).of_track(1).bbox.tolist() == [[106.0, 200.0, 40.0, 20.0]]
    for a in doc["annotations"]:
        a.pop("area")                                   # without area: w*h
    p.write_text(json.dumps(doc))
    v = load_coco_video(p).videos["/data/input/recordings/mavic/DJI_0057.MP4"]
    assert v.boxes.in_frame(716).of_track(1).bbox.tolist() == [[95.0, 195.0, 60.0, 30.0]]


def test_leaderboard_scores_a_zip_of_video_ids_like_the_cli(tmp_path):
    """The leaderboard's worker scores an upload with the same scorer: `<video_id>.txt` members work."""
    from boatbench.leaderboard.worker import score_file

    gt_path = tmp_path / "instances_val.json"
    gt_path.write_text(json.dumps(sds_mot_doc()))
    ds = load_coco_video(gt_path)
    data = zip_of({f"{v.info.id}.txt": [f"{f},{t},{x:g},{y:g},{w:g},{h:g}" for f, t, x, y, w, h in
                                       gt_tracks(ds)[v.name]] for v in ds})
    (tmp_path / "s.zip").write_bytes(data)
    got = score_file(data, "s.zip", "zip", dataset="seadronessee3d", split="val", task="tracking",
                     gt_file=str(gt_path))
    r = bb("evaluate", tmp_path / "s.zip", "--gt", gt_path, "--dataset", "seadronessee3d", "--split", "val",
           "--format", "json")
    assert r.returncode == 0, r.stderr
    assert got["metrics"] == json.loads(r.stdout)["metrics"]
    assert got["metrics"]["tracking"]["FN"] == 0 and got["metrics"]["tracking"]["FP"] == 0


def test_evaluate_categories_all_scores_every_object_and_the_cache_keeps_them_apart(tmp_path, monkeypatch):
    """SeaDronesSee's MOT challenge counts every object: `--categories all`; the default is boats."""
    from boatbench.scoring import evaluate, gt_cache

    monkeypatch.setattr(gt_cache, "RACY_SECONDS", -1.0)          # cache even this fresh file
    monkeypatch.setenv("BOATBENCH_GT_CACHE", str(tmp_path / "cache"))
    gt_path = tmp_path / "instances_val.json"
    gt_path.write_text(json.dumps(sds_mot_doc()))
    every = load_coco_video(gt_path, categories="all")
    swimmers = sum(int((v.boxes.category_id == 1).sum()) for v in every)
    (tmp_path / "all.zip").write_bytes(zip_of({f"{v.info.id}.txt": [f"{f},{t},{x:g},{y:g},{w:g},{h:g}" for f, t, x, y, w, h
                                                                     in gt_tracks(every)[v.name]] for v in every}))
    got = {}
    for run, cats in enumerate(["boats", "all", "boats"]):      # the gt cache must not mix the two
        got[(run, cats)] = evaluate(str(tmp_path / "all.zip"), gt_file=str(gt_path), categories=cats)["metrics"]["tracking"]
    assert len(list((tmp_path / "cache").glob(f"*{gt_cache.SUFFIX}"))) == 2     # one entry per choice
    assert got[(1, "all")]["FP"] == 0 and got[(1, "all")]["FN"] == 0
    r = bb("evaluate", tmp_path / "all.zip", "--gt", gt_path, "--categories", "all", "--format", "json")
    assert r.returncode == 0 and json.loads(r.stdout)["metrics"]["tracking"] == got[(1, "all")]
    assert got[(0, "boats")]["FP"] == swimmers == got[(2, "boats")]["FP"] and got[(0, "boats")]["FN"] == 0


def test_leaderboard_results_never_carry_the_ground_truths_own_warnings(tmp_path):
    """The hidden file's quirk warnings (counts of unlisted videos, repeated boxes) are the hosts',
    not the team's: the leaderboard's scorer drops them from the results it stores."""
    pytest.importorskip("sqlalchemy")
    from boatbench.leaderboard.worker import load_ground_truth, score_file

    gt_file = layout(tmp_path, sds_mot_doc())
    gt = load_ground_truth("seadronessee3d", "val", gt_file=str(gt_file))
    assert gt.warnings                                      # the file has quirks ...
    ds = load_split("seadronessee3d", "val", gt_file=gt_file)
    labelled = [int(a) for v in ds for a, lab in zip(v.boxes.ann_id, v.boxes.labelled) if lab]
    sub = {"dataset": "seadronessee3d", "split": "val", "task": "yaw", "method": {"name": "probe"},
           "predictions": [{"annotation_id": a, "yaw": 0.0} for a in labelled[1:]]}   # one box left out
    results = score_file(json.dumps(sub).encode(), "probe.json", "json", dataset="seadronessee3d", split="val",
                         task="yaw", gt=gt)
    assert not set(gt.warnings) & set(results["warnings"])   # ... that the team never sees
    assert results["metrics"]["yaw"]["n_missing"] == 1      # while the submission is scored as usual


def test_test_split_without_annotations_loads_without_boxes(tmp_path):
    """A split released without labels (no "annotations" key) is a split without boxes, with a warning."""
    doc = sds_mot_doc()
    del doc["annotations"]
    path = layout(tmp_path, doc, name="instances_test_objects_in_water.json")
    ds = load_coco_video(path)
    assert ds.split == "test_objects_in_water" and ds.num_boxes == 0
    assert sum(len(v.frames) for v in ds) == len(doc["images"])
    assert f'{path.name}: no "annotations": a split without labels, read without boxes' in ds.warnings
    r = bb("data", "info", "--gt", path, "--format", "json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)[0]["boxes"] == 0 and 'warning: ' in r.stderr and '"annotations"' in r.stderr
    s = bb("data", "info", "--gt", path, "--strict")
    assert s.returncode == 2 and "Traceback" not in s.stderr and "(--strict)" in s.stderr
    converted = tmp_path / "test.json"
    assert bb("data", "convert", path, converted, "--to", "coco-video").returncode == 0
    assert load_coco_video(converted).num_boxes == 0


@pytest.mark.parametrize("key", ["video_id", "frame_index"])
def test_images_where_only_some_carry_the_key_are_refused_with_the_count(tmp_path, key):
    doc = sds_mot_doc()
    for i in (3, 5):
        del doc["images"][i][key]
    path = layout(tmp_path, doc)
    r = bb("data", "info", "--gt", path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.splitlines() == [
        f'error: {path.name}: /images/3: missing key "{key}" in 2 of {len(doc["images"])} images (the other images '
        f'have it: give it to every image or to none)']
    for im in doc["images"]:                         # in none: derived (source.video, source.frame_no)
        im.pop(key, None)
    path = layout(tmp_path, doc)
    assert len(load_coco_video(path, categories="all")) == 3
