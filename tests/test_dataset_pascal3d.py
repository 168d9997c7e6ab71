"""PASCAL3D+ boat annotations: .mat files written in the release's structure with scipy.io.savemat."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from boatbench.dataset.pascal3d import list_pascal3d_splits, load_pascal3d
from boatbench.dataset.registry import load_split
from boatbench.errors import InputError
from boatbench.rotations import geodesic_distance_deg, viewpoint_to_rotation

OBJ_FIELDS = ("class", "view", "bbox", "viewpoint", "truncated", "occluded", "difficult", "cad_index")


def viewpoint(az, el, th, distance, az_c=0.0, el_c=0.0):
    return {"azimuth_coarse": float(az_c), "elevation_coarse": float(el_c), "azimuth": float(az),
            "elevation": float(el), "distance": float(distance), "focal": 1.0, "px": 250.0, "py": 180.0,
            "theta": float(th), "error": 0.0, "interval_azimuth": 0.0, "interval_elevation": 0.0,
            "num_anchor": 0.0, "viewport": 2000.0}


def write_record(path, filename, objects, size=(500, 375)):
    objs = np.zeros((1, len(objects)), dtype=[(f, "O") for f in OBJ_FIELDS])
    for k, o in enumerate(objects):
        objs[0, k]["class"] = o["class"]
        objs[0, k]["view"] = "Frontal"
        objs[0, k]["bbox"] = np.array(o["bbox"], dtype=float)
        objs[0, k]["viewpoint"] = o.get("viewpoint", np.zeros((0, 0)))
        objs[0, k]["truncated"] = float(o.get("truncated", 0))
        objs[0, k]["occluded"] = float(o.get("occluded", 0))
        objs[0, k]["difficult"] = float(o.get("difficult", 0))
        objs[0, k]["cad_index"] = 1.0
    record = {"filename": filename, "folder": "VOC2012", "source": {"database": "PASCAL VOC"},
              "size": {"width": float(size[0]), "height": float(size[1]), "depth": 3.0},
              "segmented": 0.0, "imgsize": np.array([size[0], size[1], 3], dtype=float), "database": "PASCAL",
              "objects": objs}
    path.parent.mkdir(parents=True, exist_ok=True)
    scipy.io.savemat(str(path), {"record": record})


@pytest.fixture
def p3d(tmp_path):
    base = tmp_path / "pascal3d" / "PASCAL3D+_release1.1"
    write_record(base / "Annotations/boat_pascal/2008_000120.mat", "2008_000120.jpg", [
        {"class": "boat", "bbox": [11, 21, 110, 70], "viewpoint": viewpoint(30.0, 10.0, -5.0, 4.5)},
        {"class": "person", "bbox": [1, 1, 5, 5], "viewpoint": viewpoint(1, 1, 1, 1)},
        {"class": "boat", "bbox": [200, 100, 260, 140], "viewpoint": viewpoint(0, 0, 0, 0.0, az_c=45, el_c=15),
         "occluded": 1},
    ])
    write_record(base / "Annotations/boat_imagenet/n02951358_1.mat", "n02951358_1.JPEG", [
        {"class": "boat", "bbox": [1, 1, 100, 50]},                      # no viewpoint: unlabelled
    ], size=(640, 480))
    (base / "Image_sets").mkdir()
    (base / "Image_sets/boat_imagenet_val.txt").write_text("n02951358_1\n")
    voc = base / "PASCAL/VOCdevkit/VOC2012/ImageSets/Main"
    voc.mkdir(parents=True)
    (voc / "boat_val.txt").write_text("2008_000120  1\n2008_000999 -1\n")
    return tmp_path


def test_pascal3d_records(p3d):
    ds = load_pascal3d(p3d / "pascal3d", "all")
    assert sorted(ds.videos) == ["2008_000120", "n02951358_1"]
    v = ds.videos["2008_000120"]
    assert (v.info.width, v.info.height, v.info.extra["source"]) == (500, 375, "pascal")
    assert v.frames.file_name == ["boat_pascal/2008_000120.jpg"] and v.frames.frame_index.tolist() == [1]
    b = v.boxes
    assert len(b) == 2                                           # the person is dropped
    # [x1 y1 x2 y2] = [11 21 110 70], 1-based inclusive -> [10, 20, 110 - 11 + 1, 70 - 21 + 1]
    assert b.bbox[0].tolist() == [10.0, 20.0, 100.0, 50.0]
    assert b.yaw.tolist() == [30.0, 45.0]                         # distance 0: azimuth_coarse
    assert b.extra["elevation"].tolist() == [10.0, 15.0]
    assert b.extra["theta"].tolist() == [-5.0, 0.0]
    assert b.extra["distance"][0] == 4.5 and np.isnan(b.extra["distance"][1])
    assert b.ignore.tolist() == [False, True]                     # occluded
    assert b.labelled.tolist() == [True, False]
    w = ds.videos["n02951358_1"].boxes
    assert np.isnan(w.yaw[0]) and not w.labelled[0]
    # extra keys give the full rotation for SO(3) evaluation
    R = viewpoint_to_rotation(b.yaw[0], b.extra["elevation"][0], b.extra["theta"][0])
    assert geodesic_distance_deg(R, viewpoint_to_rotation(30.0, 10.0, -5.0)) == pytest.approx(0.0, abs=1e-5)


def test_pascal3d_splits(p3d):
    assert list_pascal3d_splits(p3d / "pascal3d") == ["all", "val"]
    ds = load_split("pascal3d", "val", data_root=p3d)
    # VOC list (flag -1 excluded) + the ImageNet list
    assert list(ds.videos) == ["2008_000120", "n02951358_1"]
    with pytest.raises(InputError) as ei:
        load_split("pascal3d", "train", data_root=p3d)
    assert 'no list for split "train"' in ei.value.lines()[0]


def test_pascal3d_bad_files(p3d):
    base = p3d / "pascal3d" / "PASCAL3D+_release1.1"
    write_record(base / "Annotations/boat_pascal/bad.mat", "bad.jpg",
                 [{"class": "boat", "bbox": [50, 1, 10, 5], "viewpoint": viewpoint(1, 1, 1, 1)}])
    with pytest.raises(InputError) as ei:
        load_pascal3d(p3d / "pascal3d", "all")
    assert ei.value.lines()[0] == ("boat_pascal/bad.mat: record.objects(1).bbox: expected bbox [x1 y1 x2 y2] "
                                   "with x2 >= x1, y2 >= y1, got [50.0, 1.0, 10.0, 5.0]")
    (base / "Annotations/boat_pascal/bad.mat").write_bytes(b"not a mat file")
    with pytest.raises(InputError) as ei:
        load_pascal3d(p3d / "pascal3d", "all")
    assert ei.value.lines()[0].startswith("boat_pascal/bad.mat: cannot read MATLAB file")
