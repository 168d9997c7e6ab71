"""The synthetic benchmark: layouts, label geometry, bow direction, determinism."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from boatbench.angles import yaw_error_deg, yaw_to_heading
from boatbench.camera import gps_to_offset, world_to_pixel
from boatbench.dataset.registry import load_public_detections, load_split
from boatbench.dataset.root import PRESET_VIDEO_EFFECTS
from boatbench.synth import PRESETS, write_benchmark
from boatbench.synth.generate import build_scene
from boatbench.synth.render import SeaTextures, boat_world_center, render_frame

SPLITS = ("train", "val", "test")
DATASETS = ("synth-uav", "synth-usv")


@pytest.mark.parametrize("ds", DATASETS)
def test_small_preset_loads_every_split(synth_root, ds):
    p = PRESETS["small"][ds]
    for split in SPLITS:
        d = load_split(ds, split, data_root=synth_root)
        assert len(d) == p.videos[split]
        assert d.num_labelled > 20
        dets = load_public_detections(ds, split, data_root=synth_root)
        assert set(dets) == set(d.videos)
        for v in d:
            assert len(v.frames) == p.frames
            assert v.info.camera is not None and v.info.fps == p.fps
            b = v.boxes
            assert np.all(b.bbox[:, 2:] > 0)
            assert np.all(b.bbox[:, 0] >= 0) and np.all(b.bbox[:, 0] + b.bbox[:, 2] <= p.width + 1e-6)
            assert np.all(b.bbox[:, 1] >= 0) and np.all(b.bbox[:, 1] + b.bbox[:, 3] <= p.height + 1e-6)
            vis = b.extra["visibility"]
            assert np.all((vis >= 0) & (vis <= 1))
            assert np.all(b.extra["distance"] > 0)
            # every frame exists as an image file
            root = Path(d.image_root)
            assert all((root / fn).is_file() for fn in v.frames.file_name)
            assert np.all(np.isfinite(dets[v.name].extra["score"]))


def test_some_boxes_ignored_and_some_yaw_unlabelled(synth_root):
    ign = unl = tot = 0
    for ds in DATASETS:
        for split in SPLITS:
            for v in load_split(ds, split, data_root=synth_root):
                ign += int(v.boxes.ignore.sum())
                unl += int(np.isnan(v.boxes.yaw).sum())
                tot += len(v.boxes)
    assert 0 < ign < 0.3 * tot
    assert 0 < unl < 0.2 * tot


@pytest.mark.parametrize("ds", DATASETS)
def test_heading_formula_holds(synth_root, ds):
    """heading = (camera_heading + 180 + yaw) mod 360 with camera_heading = gimbal_heading."""
    n = 0
    for split in SPLITS:
        for v in load_split(ds, split, data_root=synth_root):
            cam_h = v.frame_meta_for_boxes("gimbal_heading")
            ok = np.isfinite(v.boxes.yaw) & np.isfinite(cam_h)
            err = yaw_error_deg(v.boxes.heading[ok], yaw_to_heading(v.boxes.yaw[ok], cam_h[ok]))
            assert np.max(err) < 0.01
            n += int(ok.sum())
    assert n > 100


@pytest.mark.parametrize("ds", DATASETS)
def test_boxes_contain_projected_boat_centres(synth_root, ds):
    """Project each boat's 3D centre with the exact render camera of the scene (the recorded
    metadata of the files carries sensor noise, see test_recorded_metadata_is_noisy_but_close)."""
    checked = 0
    for split in ("train", "val"):
        d = load_split(ds, split, data_root=synth_root)
        for i, v in enumerate(d):
            scene = build_scene(0, ds, split, i, PRESETS["small"][ds])
            assert scene.name == v.name
            first = int(v.frames.frame_index[0])
            by_track = {b.track_id: j for j, b in enumerate(scene.boats)}
            cam = scene.cam
            east, north = cam.east, cam.north
            b = v.boxes
            inner = ((b.bbox[:, 0] > 1) & (b.bbox[:, 1] > 1) & (b.bbox[:, 0] + b.bbox[:, 2] < v.info.width - 1)
                     & (b.bbox[:, 1] + b.bbox[:, 3] < v.info.height - 1))
            for k in np.nonzero(inner)[0]:
                f = int(b.frame[k]) - first
                c = boat_world_center(scene, by_track[int(b.track_id[k])], scene.preroll + f)
                rel = c - np.array([east[f], north[f], 0.0])
                u, vv, z = world_to_pixel(rel, v.info.camera, cam.altitude[f], cam.pitch[f],
                                          cam.heading[f], cam.roll[f])
                x, y, w, h = b.bbox[k]
                tol = 0.6          # metadata and boxes are rounded in the files
                assert z > 0
                assert x - tol <= u <= x + w + tol and y - tol <= vv <= y + h + tol, (v.name, b.frame[k], b.track_id[k])
                checked += 1
    assert checked > 100


@pytest.mark.parametrize("ds", DATASETS)
def test_recorded_metadata_is_noisy_but_close(synth_root, ds):
    """GPS off by a few metres, headings and attitude by a few degrees, never exact."""
    from boatbench.angles import wrap_deg_signed

    pos, hd, att = [], [], []
    for i, v in enumerate(load_split(ds, "train", data_root=synth_root)):
        scene = build_scene(0, ds, "train", i, PRESETS["small"][ds])
        cam = scene.cam
        fr = v.frames
        east, north = gps_to_offset(scene.lat0, scene.lon0, fr.column("latitude"), fr.column("longitude"))
        pos.append(np.hypot(east - cam.east, north - cam.north))
        hd.append(np.abs(wrap_deg_signed(fr.column("gimbal_heading") - cam.heading)))
        hd.append(np.abs(wrap_deg_signed(fr.column("compass_heading") - cam.compass)))
        att.append(np.abs(fr.column("gimbal_pitch") - cam.pitch))
        att.append(np.abs(fr.column("gimbal_roll") - cam.roll))
    pos, hd, att = (np.concatenate(x) for x in (pos, hd, att))
    assert 0.2 < np.median(pos) < 6.0 and np.max(pos) < 15.0
    assert 0.1 < np.median(hd) < 4.0 and np.max(hd) < 12.0
    assert 0.05 < np.median(att) < 2.0 and np.max(att) < 6.0


def _bow_scene(yaw, cam_heading=30.0, hull="motorboat"):
    from boatbench.synth.hulls import make_hull
    from boatbench.synth.scene import Boat, CameraPath, make_scene

    rng = np.random.default_rng(5)
    scene = make_scene(rng, "uav", "bow", 1, 320, 320, 10.0, (1, 1))
    one = np.ones(1)
    scene.cam = CameraPath(0 * one, 0 * one, 40 * one, 90 * one, cam_heading * one, 0 * one, cam_heading * one,
                           0 * one, 0 * one)
    heading = float(yaw_to_heading(yaw, cam_heading))
    mesh = make_hull(hull, np.random.default_rng(1))
    scene.boats = [Boat(1, mesh, "stationary", 0 * one, 0 * one, heading * one, 0 * one, 0 * one, 0 * one)]
    scene.preroll = 0
    scene.sea["sun_strength"] = 0.25      # no shadow
    scene.sea["glint"] = 0.0
    return scene


@pytest.mark.parametrize("yaw,direction", [(0, (0, 1)), (90, (-1, 0)), (180, (0, -1)), (270, (1, 0))])
def test_bow_points_where_the_yaw_convention_says(yaw, direction):
    """Downward camera: yaw 0 -> bow to the image bottom, 90 -> left, 180 -> top, 270 -> right.

    Checked on the rendered pixels: the boat's silhouette is pointed at the bow, so of the two
    halves of its mask along the expected axis, the bow half holds fewer pixels; and the far end of
    the mask in the expected direction is where the bow vertex projects.
    """
    scene = _bow_scene(yaw)
    tex = SeaTextures(1, 0.0)
    with_boat, res, _ = render_frame(scene, tex, 0, np.random.default_rng(0))
    boats = scene.boats
    scene.boats = []
    bare, _, _ = render_frame(scene, tex, 0, np.random.default_rng(0))
    scene.boats = boats
    diff = np.abs(np.asarray(with_boat, np.int32) - np.asarray(bare, np.int32)).sum(-1) > 30
    ys, xs = np.nonzero(diff)
    assert len(xs) > 200
    cx, cy = xs.mean(), ys.mean()
    dx, dy = direction
    proj = (xs + 0.5 - cx) * dx + (ys + 0.5 - cy) * dy       # coordinate along the expected bow axis
    mid = (proj.min() + proj.max()) / 2
    bow_half = np.sum(proj > mid)
    stern_half = np.sum(proj < mid)
    assert bow_half < 0.85 * stern_half, (bow_half, stern_half)
    # the mask extends farther along the bow direction than across it
    across = (xs - cx) * dy - (ys - cy) * dx
    assert np.ptp(proj) > 1.8 * np.ptp(across)


def _digest(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_deterministic_and_independent_of_workers(synth_root, tmp_path):
    """Same seed -> byte-identical files, whether rendered serially or by a process pool."""
    write_benchmark(tmp_path, preset="small", seed=0, datasets=("synth-uav",), workers=1)
    a = _digest(tmp_path / "synth-uav")
    b = _digest(Path(synth_root) / "synth-uav")
    assert a == b and len(a) > 100


def test_other_seed_differs():
    p = PRESETS["small"]["synth-uav"]
    a = build_scene(0, "synth-uav", "train", 0, p)
    b = build_scene(1, "synth-uav", "train", 0, p)
    assert not np.array_equal(a.cam.altitude, b.cam.altitude)


@pytest.mark.parametrize("yaw,sign", [(90, -1), (270, 1)])
def test_low_camera_bow_side(yaw, sign):
    """USV-like camera (2 m, looking at the horizon): yaw 90 -> bow image-left, 270 -> image-right;
    yaw 0 -> bow nearer the camera than the stern."""
    from boatbench.synth.hulls import make_hull
    from boatbench.synth.render import body_rotation

    cam_h = 200.0
    mesh = make_hull("motorboat", np.random.default_rng(2))
    ahead = 40.0 * np.array([np.sin(np.deg2rad(cam_h)), np.cos(np.deg2rad(cam_h)), 0.0])
    from boatbench.camera import Intrinsics

    K = Intrinsics.from_fov(640, 360, 70)
    bow_stern = np.array([[mesh.length / 2, 0, 0.5], [-mesh.length / 2, 0, 0.5]])
    for y, check in ((yaw, "side"), (0.0, "depth")):
        R = body_rotation(float(yaw_to_heading(y, cam_h)))
        P = bow_stern @ R.T + ahead
        u, v, z = world_to_pixel(P, K, 2.0, 0.0, cam_h, 0.0)
        if check == "side":
            assert sign * (u[0] - u[1]) > 0
        else:
            assert z[0] < z[1]


def test_camera_draws_are_stratified_over_each_split():
    """Every split covers the altitude/pitch (UAV) and height/sea-state (USV) ranges evenly: video
    i of n falls in its own 1/n stratum, so val and test are not harder or easier by chance."""
    from boatbench.synth.generate import STRATIFIED, split_strata

    for ds in ("synth-uav", "synth-usv"):
        for split in ("train", "val", "test"):
            n = 12
            q = [split_strata(0, ds, split, i, n) for i in range(n)]
            for key in STRATIFIED[ds.split("-")[1]]:
                vals = np.array([s[key] for s in q])
                assert ((0 <= vals) & (vals < 1)).all()
                assert sorted(np.floor(vals * n).astype(int)) == list(range(n)), (ds, split, key)
            assert q == [split_strata(0, ds, split, i, n) for i in range(n)]       # deterministic
    assert split_strata(0, "synth-uav", "val", 0, 12) != split_strata(0, "synth-uav", "test", 0, 12)


def test_uav_path_uses_the_strata():
    from boatbench.synth.scene import uav_path, usv_path

    low = uav_path(np.random.default_rng(0), 5, 10.0, {"altitude": 0.0, "pitch": 0.999})
    high = uav_path(np.random.default_rng(0), 5, 10.0, {"altitude": 0.999, "pitch": 0.0})
    assert low.altitude[0] < 21 and high.altitude[0] > 119
    assert low.pitch[0] > 89 and high.pitch[0] < 31
    cam = usv_path(np.random.default_rng(0), 5, 30.0, {"height": 0.0, "sea_state": 0.0})
    assert abs(cam.altitude[0] - 1.0) < 0.25


# --- the video_effects setting ------------------------------------------------------------------

def _tiny(ds, frames=8, video_frames=12):
    import dataclasses

    return dataclasses.replace(PRESETS["small"][ds], width=161, height=91, frames=frames,
                               video_frames=video_frames if ds == "synth-usv" else 0)


def _frames(folder: Path) -> np.ndarray:
    from PIL import Image

    return np.stack([np.asarray(Image.open(p), dtype=np.float64) for p in sorted(folder.glob("*.jpg"))])


def test_h264_roundtrip_is_lossy_close_and_deterministic():
    pytest.importorskip("av")
    from boatbench.synth.video import h264_roundtrip

    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:91, 0:161]
    base = np.stack([xx * 1.5, yy * 2.5, 128 + 0 * xx], -1)
    frames = [np.clip(np.roll(base, k, 1) + rng.normal(0, 4, base.shape), 0, 255).astype(np.uint8) for k in range(9)]
    a = h264_roundtrip(frames, 10.0, 28)
    b = h264_roundtrip(frames, 10.0, 28)
    assert len(a) == len(frames) and all(x.shape == (91, 161, 3) for x in a)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    err = np.array([np.abs(x.astype(float) - f).mean() for x, f in zip(a, frames)])
    assert np.all(err > 0.3), "a real codec loses detail (the noise)"
    assert np.all(err < 8.0), err


def test_line_blur_spreads_an_impulse_along_the_motion():
    from boatbench.synth.video import line_blur

    arr = np.zeros((21, 31, 1), np.float32)
    arr[10, 15] = 90.0
    out = line_blur(arr, (8.0, 0.0))
    assert out.sum() == pytest.approx(90.0)
    cols = np.nonzero(out[10, :, 0])[0]
    assert np.all(out[:10] == 0) and np.all(out[11:] == 0)
    assert cols.min() == 11 and cols.max() == 19
    assert line_blur(arr, (0.2, 0.3)) is arr


def test_manoeuvres_turn_boats_and_keep_the_middle_position():
    import dataclasses

    from boatbench.synth.scene import add_manoeuvres

    p = dataclasses.replace(PRESETS["small"]["synth-uav"], frames=60)
    changed = 0
    for i in range(6):
        plain = build_scene(0, "synth-uav", "val", i, p)
        scene = build_scene(0, "synth-uav", "val", i, p)
        add_manoeuvres(scene, np.random.default_rng(i), share=1.0)
        mid = scene.preroll + scene.num_frames // 2
        for b0, b1 in zip(plain.boats, scene.boats):
            if b1.motion.startswith("manoeuvring:"):
                changed += 1
                assert b1.east[mid] == pytest.approx(b0.east[mid]) and b1.north[mid] == pytest.approx(b0.north[mid])
                rate = np.diff(np.unwrap(np.deg2rad(b1.heading))) * scene.fps
                rate0 = np.diff(np.unwrap(np.deg2rad(b0.heading))) * scene.fps
                assert np.max(np.abs(np.rad2deg(rate - rate0))) > 5.0
                # the track follows the new heading: speed through the water unchanged
                v = np.hypot(np.diff(b1.east), np.diff(b1.north)) * scene.fps
                v0 = np.hypot(np.diff(b0.east), np.diff(b0.north)) * scene.fps
                assert np.allclose(v, v0, atol=1e-6)
            else:
                assert np.array_equal(b1.heading, b0.heading)
    assert changed >= 3


@pytest.mark.parametrize("ds", DATASETS)
def test_video_effects_deterministic_and_frames_vary(tmp_path, ds):
    pytest.importorskip("av")
    from boatbench.synth.generate import render_video

    p = _tiny(ds)
    v0, d0, _ = render_video(0, ds, "val", 1, p, tmp_path / "plain")
    v1, d1, t1 = render_video(0, ds, "val", 1, p, tmp_path / "fx1", video_effects=True)
    v2, d2, _ = render_video(0, ds, "val", 1, p, tmp_path / "fx2", video_effects=True)
    assert len(v1.frames) == p.with_effects(True).frames
    assert _digest(tmp_path / "fx1") == {k.replace("fx2", "fx1"): h for k, h in _digest(tmp_path / "fx2").items()}
    assert np.array_equal(v1.boxes.bbox, v2.boxes.bbox) and np.array_equal(d1.bbox, d2.bbox)
    a, b = _frames(tmp_path / "plain"), _frames(tmp_path / "fx1")
    assert b.shape[1:] == a.shape[1:]
    # per-frame exposure drift: the frame means wander more than the plain renderer's
    if ds == "synth-uav":
        # the effects' world moves its cameras (pans, shake) and labels keyframes, so its boxes are
        # its own; the exposure drift shows in the frame means
        ratio_plain = a.mean((1, 2, 3))[1:] / a.mean((1, 2, 3))[:-1]
        ratio_fx = b.mean((1, 2, 3))[1:] / b.mean((1, 2, 3))[:-1]
        assert np.std(np.log(ratio_fx)) > np.std(np.log(ratio_plain))


def test_uav_video_effects_in_the_coco_info(tmp_path):
    pytest.importorskip("av")
    import dataclasses
    import json

    p = _tiny("synth-uav", frames=4)
    tiny = dataclasses.replace(p, videos={"train": 1, "val": 1, "test": 1})
    PRESETS["tiny-test"] = {"synth-uav": tiny}
    try:
        write_benchmark(tmp_path, preset="tiny-test", seed=0, datasets=("synth-uav",), workers=1, video_effects=True)
    finally:
        del PRESETS["tiny-test"]
    info = json.loads((tmp_path / "synth-uav" / "annotations" / "instances_val.json").read_text())["info"]
    assert info["video_effects"] is True
    assert load_split("synth-uav", "val", data_root=tmp_path).num_labelled > 0


def test_video_effects_recorded_in_info_and_marker(tmp_path):
    pytest.importorskip("av")
    import dataclasses
    import json

    from boatbench.dataset.root import split_is_current, synthetic_is_current, write_marker

    p = dataclasses.replace(_tiny("synth-usv", frames=4, video_frames=6), videos={"train": 1, "val": 1, "test": 1})
    PRESETS["tiny-test"] = {"synth-usv": p}
    try:
        write_benchmark(tmp_path, preset="tiny-test", seed=0, datasets=("synth-usv",), workers=1, video_effects=True)
    finally:
        del PRESETS["tiny-test"]
    d = load_split("synth-usv", "val", data_root=tmp_path)
    assert all(len(v.frames) == 6 for v in d)
    gen = json.loads((tmp_path / "synth-usv" / "synth_generator.json").read_text())
    assert gen["video_effects"] is True and gen["preset"] == "tiny-test"
    # the default preset renders with the effects: data written without them is not current
    (tmp_path / "synth-uav").mkdir()
    write_marker(tmp_path, "default", 0, video_effects=False)
    assert not split_is_current(tmp_path, "synth-usv", "val")
    assert (tmp_path / "synth-usv" / ".synth-val").read_text().split()[1:] == [
        "preset=default", "seed=0", "video_effects=0"]
    write_marker(tmp_path, "default", 0)
    assert (tmp_path / "synth-usv" / ".synth-val").read_text().split()[1:] == [
        "preset=default", "seed=0", "video_effects=1"]
    assert split_is_current(tmp_path, "synth-usv", "val")
    assert not synthetic_is_current(tmp_path)              # synth-uav's splits are not on disk


def test_cli_synth_lists_the_video_effects_flag(capsys):
    from boatbench.cli import main

    with pytest.raises(SystemExit) as e:
        main(["data", "synth", "--help"])
    assert e.value.code == 0
    assert "--video-effects" in capsys.readouterr().out


def test_cli_video_effects_without_pyav_is_an_input_error(tmp_path, monkeypatch, capsys):
    import sys

    from boatbench.cli import main

    monkeypatch.setitem(sys.modules, "av", None)          # PyAV not installed
    assert main(["data", "synth", "--out", str(tmp_path), "--preset", "small", "--video-effects"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --video-effects: the video effects need PyAV (pip install 'boatbench[video]')"]
    assert not (tmp_path / "synth-uav").exists()


# --- lazy, per-split generation (boatbench.synth.cache) ---------------------------------------

def _split_digest(root: Path, ds: str, split: str) -> dict:
    from boatbench.synth.generate import split_paths

    out = {}
    for top in split_paths(Path(root) / ds, ds, split):
        files = [top] if top.is_file() else sorted(p for p in top.rglob("*") if p.is_file())
        for p in files:
            out[p.relative_to(Path(root) / ds).as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.mark.parametrize("ds, split", [("synth-uav", "val"), ("synth-usv", "train")])
def test_lazy_split_is_byte_identical_to_the_full_render(synth_root, tmp_path, ds, split):
    """One split rendered alone (first use) has exactly the files, bytes and ids of that split in
    a whole-benchmark render; nothing of the other splits is written."""
    from boatbench.dataset.root import split_is_current
    from boatbench.synth.cache import ensure_synthetic

    assert ensure_synthetic(tmp_path, datasets=(ds,), splits=(split,), preset="small", workers=1) == [(ds, split)]
    lazy, eager = _split_digest(tmp_path, ds, split), _split_digest(synth_root, ds, split)
    assert lazy == eager and len(lazy) > 50
    every = {p.relative_to(tmp_path / ds).as_posix() for p in (tmp_path / ds).rglob("*") if p.is_file()}
    assert every - set(lazy) == {f".synth-{split}"}            # only the split (and its marker)
    assert not (tmp_path / ("synth-usv" if ds == "synth-uav" else "synth-uav")).exists()
    assert split_is_current(tmp_path, ds, split)
    assert ensure_synthetic(tmp_path, datasets=(ds,), splits=(split,), preset="small", workers=1) == []


def test_stale_marker_rerenders_that_split_only(tmp_path):
    from boatbench.dataset.root import split_marker
    from boatbench.synth.cache import ensure_synthetic

    kw = {"datasets": ("synth-usv",), "preset": "small", "workers": 1}
    assert ensure_synthetic(tmp_path, splits=("val", "test"), **kw) == [("synth-usv", "val"), ("synth-usv", "test")]
    test_inode = (tmp_path / "synth-usv" / "test").stat().st_ino
    val_before = _split_digest(tmp_path, "synth-usv", "val")
    split_marker(tmp_path, "synth-usv", "val").write_text("0.0.0+gen0 preset=small seed=0 video_effects=0\n")
    (tmp_path / ".tmp-synth-synth-usv-val-999999999" / "synth-usv").mkdir(parents=True)   # a dead render's
    assert ensure_synthetic(tmp_path, splits=("val", "test"), **kw) == [("synth-usv", "val")]
    assert (tmp_path / "synth-usv" / "test").stat().st_ino == test_inode    # untouched
    assert _split_digest(tmp_path, "synth-usv", "val") == val_before
    assert split_marker(tmp_path, "synth-usv", "val").read_text().split()[1:] == [
        "preset=small", "seed=0", "video_effects=0"]
    assert not list(tmp_path.glob(".tmp-synth-*"))


_RACE = """
import sys, time
from boatbench.synth.cache import ensure_synthetic
if __name__ == "__main__":
    start = float(sys.argv[2])
    time.sleep(max(0.0, start - time.time()))
    got = ensure_synthetic(sys.argv[1], datasets=("synth-uav",), splits=("val",), preset="small", workers=1)
    print(len(got))
"""


def test_two_processes_render_a_split_once(tmp_path):
    """Two real processes asking for the same split at the same moment: one renders, the other
    waits on the split's lock and finds it current."""
    import subprocess
    import sys
    import time

    script = tmp_path / "race.py"
    script.write_text(_RACE)
    root = tmp_path / "root"
    start = str(time.time() + 3.0)           # both past their imports before either starts
    procs = [subprocess.Popen([sys.executable, str(script), str(root), start], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [e for _, e in outs]
    assert sorted(o.strip() for o, _ in outs) == ["0", "1"]
    assert _split_digest(root, "synth-uav", "val") and not list(root.glob(".tmp-synth-*"))


def test_cli_first_use_renders_only_the_needed_split(tmp_path, monkeypatch, capsys):
    """In the default cache a command on synth-uav val renders synth-uav val only (announced on
    stderr with its progress bar), then runs; a second command renders nothing."""
    from boatbench.cli import main
    from boatbench.dataset.root import default_cache_root

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setitem(PRESETS, "default", PRESETS["small"])        # the small preset's sizes
    monkeypatch.setitem(PRESET_VIDEO_EFFECTS, "default", False)      # ... and setting
    assert main(["data", "info", "synth-uav", "--split", "val"]) == 0
    cap = capsys.readouterr()
    assert "boatbench: generating synth-uav val (first use; default preset, seed 0)" in cap.err
    assert "synth-uav val: 100%" in cap.err                             # the progress bar
    assert "synth-uav" in cap.out and "val" in cap.out
    root = default_cache_root()
    assert [p.name for p in (root / "synth-uav" / "annotations").iterdir()] == ["instances_val.json"]
    assert not (root / "synth-usv").exists()
    assert main(["data", "info", "synth-uav", "--split", "val"]) == 0
    assert "generating" not in capsys.readouterr().err


def test_cli_synth_one_split_matches_the_full_render(synth_root, tmp_path, capsys):
    from boatbench.cli import main

    out = tmp_path / "bb"
    assert main(["data", "synth", "--out", str(out), "--preset", "small", "--dataset", "synth-usv",
                 "--split", "val"]) == 0
    assert "wrote synth-usv val (small preset, seed 0)" in capsys.readouterr().out
    assert _split_digest(out, "synth-usv", "val") == _split_digest(synth_root, "synth-usv", "val")
    assert sorted(p.name for p in (out / "synth-usv").iterdir()) == ["synth_tracks_val.json", "val"]
    assert not (out / "synth-uav").exists()


@pytest.mark.parametrize("flag, value", [("--dataset", "../synth-uav"), ("--dataset", "/etc"),
                                         ("--split", "val/../../x"), ("--split", "VAL"), ("--split", "")])
def test_cli_synth_hostile_dataset_or_split_is_an_input_error(tmp_path, flag, value):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "boatbench", "data", "synth", "--out", str(tmp_path / "bb"),
                        "--preset", "small", flag, value], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith(f"error: boatbench data synth: argument {flag}")
    assert "Traceback" not in r.stderr and not (tmp_path / "bb").exists()


def test_whole_render_marker_is_honoured_and_a_stale_one_rerenders_per_split(synth_root, tmp_path, monkeypatch,
                                                                              capsys):
    """A cache rendered whole (root marker ``.synth-version``, no per-split markers) stays current;
    once its marker is outdated, a command re-renders only the split it needs."""
    import shutil

    from boatbench.cli import main
    from boatbench.dataset.root import MARKER, default_cache_root, generator_version, split_is_current

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setitem(PRESETS, "default", PRESETS["small"])
    monkeypatch.setitem(PRESET_VIDEO_EFFECTS, "default", False)
    root = default_cache_root()
    for d in DATASETS:
        shutil.copytree(synth_root / d, root / d)
    (root / MARKER).write_text(f"{generator_version()} preset=default seed=0\n")
    assert main(["data", "info", "synth-usv"]) == 0                      # every split: all current
    assert "generating" not in capsys.readouterr().err
    (root / MARKER).write_text("0.0.0+gen0 preset=default seed=0\n")
    train = (root / "synth-usv" / "train").stat().st_ino
    assert main(["data", "info", "synth-usv", "--split", "val"]) == 0
    assert "generating synth-usv val (outdated; default preset, seed 0)" in capsys.readouterr().err
    assert split_is_current(root, "synth-usv", "val") and not split_is_current(root, "synth-usv", "train")
    assert (root / "synth-usv" / "train").stat().st_ino == train
    assert _split_digest(root, "synth-usv", "val") == _split_digest(synth_root, "synth-usv", "val")


def test_sharded_render_merges_to_the_same_bytes(tmp_path):
    """`data synth --shard I/N` then `--merge` (small preset, val of both datasets, 2 shards of
    whole videos) writes the files of an unsharded render, byte for byte."""
    from boatbench.cli import main
    from boatbench.synth.shards import ShardError, merge_shards, write_shard

    kw = {"preset": "small", "seed": 0, "splits": ("val",)}
    write_benchmark(tmp_path / "whole", workers=1, **kw)
    assert main(["data", "synth", "--out", str(tmp_path / "sharded"), "--preset", "small", "--split", "val",
                 "--shard", "2/2"]) == 0
    with pytest.raises(ShardError, match="2 of 4 videos not rendered yet"):
        merge_shards(tmp_path / "sharded", **kw)
    assert write_shard(tmp_path / "sharded", 0, 2, workers=1, **kw) == 2
    with pytest.raises(ShardError, match="rendered with"):
        merge_shards(tmp_path / "sharded", **{**kw, "seed": 1})
    assert main(["data", "synth", "--out", str(tmp_path / "sharded"), "--preset", "small", "--split", "val",
                 "--merge"]) == 0
    a, b = _digest(tmp_path / "whole"), _digest(tmp_path / "sharded")
    assert a == b and len(a) > 100


@pytest.mark.parametrize("flag", ["--shard=0/2", "--shard=3/2", "--shard=x", "--shard=1/0"])
def test_bad_shard_is_an_input_error(flag, tmp_path, capsys):
    from boatbench.cli import main

    assert main(["data", "synth", "--out", str(tmp_path), "--preset", "small", flag]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --shard:") and err.count("\n") == 1
