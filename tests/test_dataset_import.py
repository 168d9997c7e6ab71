"""`boatbench data import`: downloaded files laid into the data root as they are, sha256 recorded."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from boatbench.dataset.registry import load_split
from test_dataset_seadronessee import sds_mot_doc


def bb(*args):
    return subprocess.run([sys.executable, "-m", "boatbench", *map(str, args)], capture_output=True, text=True)


def sds_download(tmp_path) -> Path:
    """A SeaDronesSee-MOT download: annotations/instances_<split>_<kind>.json, images/<split>/<id>.png."""
    dl = tmp_path / "SeaDronesSee MOT"                       # the release's own folder name has a space
    (dl / "annotations").mkdir(parents=True)
    doc = sds_mot_doc()
    (dl / "annotations" / "instances_val_objects_in_water.json").write_text(json.dumps(doc))
    (dl / "images" / "val").mkdir(parents=True)
    for im in doc["images"]:
        (dl / "images" / "val" / im["file_name"]).write_bytes(b"\x89PNG" + str(im["id"]).encode())
    (dl / "readme.txt").write_text("not part of the layout\n")
    return dl


def test_import_seadronessee_mot_links_and_manifest(tmp_path):
    dl, root = sds_download(tmp_path), tmp_path / "root"
    r = bb("data", "import", "seadronessee-mot", dl, "--data-root", root)
    assert r.returncode == 0, r.stderr
    folder = root / "seadronessee3d"
    ann = folder / "annotations" / "instances_val_objects_in_water.json"
    assert ann.is_symlink() and ann.resolve() == (dl / "annotations" / ann.name).resolve()     # no renaming
    manifest = json.loads((folder / "import-manifest.json").read_text())
    for rel, rec in manifest["files"].items():
        assert rec["sha256"] == hashlib.sha256((folder / rel).read_bytes()).hexdigest()
    assert len(manifest["files"]) == 1 + 9 and "readme.txt" in r.stderr
    assert "splits on disk: val_objects_in_water" in r.stdout
    ds = load_split("seadronessee3d", "val", data_root=root)
    v = next(iter(ds))
    assert (Path(ds.image_root) / v.frames.file_name[0]).is_file()    # images/val/<file_name>
    again = bb("data", "import", "seadronessee-mot", dl, "--data-root", root)
    assert again.returncode == 0 and "10 were there already" in again.stdout


def test_import_split_folders_without_images_folder(tmp_path):
    """Some copies of the release keep the images in <download>/<split>/ (no images/ folder)."""
    dl = sds_download(tmp_path)
    (dl / "images").rename(tmp_path / "imgs")
    (tmp_path / "imgs" / "val").rename(dl / "val")
    root = tmp_path / "root"
    assert bb("data", "import", "seadronessee3d", dl, "--data-root", root).returncode == 0
    ds = load_split("seadronessee3d", "val", data_root=root)
    v = next(iter(ds))
    assert (Path(ds.image_root) / v.frames.file_name[0]).is_file()


def test_import_copy_and_mirror(tmp_path):
    src = tmp_path / "BOArienT" / "val" / "usv-0001"
    (src / "gt").mkdir(parents=True)
    (src / "seqinfo.ini").write_text("[Sequence]\nname=usv-0001\nseqLength=2\nimExt=.jpg\n")
    (src / "gt" / "gt.txt").write_text("1,1,10,10,5,5,1,1,1,30\n")
    root = tmp_path / "root"
    r = bb("data", "import", "boarient", tmp_path / "BOArienT", "--data-root", root, "--copy")
    assert r.returncode == 0, r.stderr
    gt = root / "boarient" / "val" / "usv-0001" / "gt" / "gt.txt"
    assert gt.is_file() and not gt.is_symlink() and "splits on disk: val" in r.stdout


@pytest.mark.parametrize("hostile", ["link-out", "newline", "different"])
def test_import_refuses_hostile_sources(tmp_path, hostile):
    dl, root = sds_download(tmp_path), tmp_path / "root"
    if hostile == "link-out":
        os.symlink("/etc", dl / "images" / "val" / "escape")
    elif hostile == "newline":
        (dl / "images" / "val" / "bad\nname.png").write_bytes(b"x")
    else:
        dest = root / "seadronessee3d" / "annotations"
        dest.mkdir(parents=True)
        (dest / "instances_val_objects_in_water.json").write_text("{}")
    r = bb("data", "import", "seadronessee3d", dl, "--data-root", root)
    assert r.returncode == 2 and r.stderr.startswith("error: ") and "Traceback" not in r.stderr
    assert len(r.stderr.splitlines()) == 1
    if hostile == "different":
        assert "already holds a different file" in r.stderr
    else:
        assert not (root / "seadronessee3d" / "import-manifest.json").exists()


def test_import_unknown_dataset_is_an_input_error(tmp_path):
    r = bb("data", "import", "imagenet", tmp_path)
    assert r.returncode == 2 and r.stderr.startswith('error: DATASET: cannot import "imagenet"')


def test_import_keeps_any_name_inside_or_refuses_it(tmp_path):
    """Property: whatever a downloaded file is called, it lands under its own name inside the
    dataset folder, or the import refuses it (control characters), writing nothing outside."""
    import tempfile

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from boatbench.dataset.importer import import_dataset
    from boatbench.errors import InputError

    names = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="/\x00"), min_size=1,
                    max_size=40).filter(lambda n: n not in (".", "..") and len(n.encode()) < 200)

    @settings(max_examples=60, deadline=None)
    @given(names)
    def check(name):
        with tempfile.TemporaryDirectory() as tmp:
            src, root = Path(tmp) / "dl" / "val", Path(tmp) / "root"
            src.mkdir(parents=True)
            (src / name).write_bytes(b"x")
            try:
                import_dataset("seadronessee3d", src.parent, root)
            except InputError:
                assert any(ord(c) < 32 or ord(c) == 127 or c == "\\" for c in name)
                assert not root.exists()                       # refused before writing
                return
            assert (root / "seadronessee3d" / "images" / "val" / name).is_symlink()
            outside = [p for p in Path(tmp).rglob("*") if not (p.is_relative_to(root) or p.is_relative_to(src.parent))]
            assert outside == []

    check()


def test_data_info_lists_imported_mot17(tmp_path):
    """After `data import mot17`, `data info` lists it with its splits (MOTChallenge text)."""
    seq = tmp_path / "MOT17" / "train" / "MOT17-02-DPM"
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=MOT17-02-DPM\nimDir=img1\nframeRate=30\nseqLength=2\n"
                                     "imWidth=1920\nimHeight=1080\nimExt=.jpg\n")
    (seq / "gt" / "gt.txt").write_text("1,1,912,484,97,109,0,7,1\n2,1,912,485,97,109,0,7,1\n")
    root = tmp_path / "root"
    assert bb("data", "import", "mot17", tmp_path / "MOT17", "--data-root", root).returncode == 0
    r = bb("data", "info", "--data-root", root, "--format", "json")
    assert r.returncode == 0, r.stderr
    rows = {row["dataset"]: row for row in __import__("json").loads(r.stdout)}
    assert rows["mot17"]["layout"] == "mot" and rows["mot17"]["splits"] == "train"
    assert "--benchmark MOT17" in rows["mot17"]["description"]
