"""The annotation tool's parts: yaw from stern/bow clicks (boatbench's convention, pitched cameras),
click-to-box on real pixels, keyframes/interpolation/undo/merge/split, the written file, the CLI's
error lines and the web app's guards against other sites."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from boatbench.angles import heading_to_yaw, yaw_error_deg
from boatbench.camera import Intrinsics, ground_to_pixel
from boatbench.errors import InputError

pytest.importorskip("cv2")

from boatbench.annotate.stern_bow import FrameCamera, yaw_arrow, yaw_from_clicks  # noqa: E402

K = Intrinsics.from_fov(640, 480, 60.0)


def _run(*args):
    return subprocess.run([sys.executable, "-m", "boatbench", *args], capture_output=True, text=True, timeout=120)


# --- yaw from clicks ---------------------------------------------------------------------------

@pytest.mark.parametrize("bow_offset, yaw", [((0, 40), 0.0), ((-40, 0), 90.0), ((0, -40), 180.0), ((40, 0), 270.0)])
def test_nadir_camera_yaw_follows_the_conventions_table(bow_offset, yaw):
    # docs/conventions.md, downward-looking camera: yaw 0 bow to the image bottom, 90 left, 180 top, 270 right
    cam = FrameCamera(K, pitch=90.0)
    stern = (320.0, 240.0)
    bow = (stern[0] + bow_offset[0], stern[1] + bow_offset[1])
    assert yaw_error_deg(yaw_from_clicks(stern, bow, cam), yaw) < 1e-6


@pytest.mark.parametrize("pitch, roll", [(30.0, 0.0), (12.0, 3.0), (55.0, -2.0)])
@pytest.mark.parametrize("heading", [0.0, 37.0, 145.0, 260.0, 333.0])
def test_pitched_camera_back_projects_the_clicks_onto_the_water(pitch, roll, heading):
    # a boat 40 m in front of the camera with its bow at compass `heading`; the camera looks at 70 deg
    cam_heading, altitude, length = 70.0, 12.0, 8.0
    fwd = np.deg2rad(cam_heading)
    centre = np.array([np.sin(fwd), np.cos(fwd)]) * 40.0
    bow_dir = np.array([np.sin(np.deg2rad(heading)), np.cos(np.deg2rad(heading))])
    pts = np.stack([centre - bow_dir * length / 2, centre + bow_dir * length / 2])
    u, v, depth = ground_to_pixel(pts[:, 0], pts[:, 1], K, altitude, pitch, cam_heading, roll)
    assert (depth > 0).all()
    cam = FrameCamera(K, pitch=pitch, roll=roll, heading=cam_heading)
    got = yaw_from_clicks((u[0], v[0]), (u[1], v[1]), cam)
    assert yaw_error_deg(got, heading_to_yaw(heading, cam_heading)) < 1e-6
    # the image direction alone would be wrong at a low pitch: the back-projection is what matters
    if pitch < 20 and heading in (37.0, 145.0):
        naive = FrameCamera(K, pitch=90.0)
        assert yaw_error_deg(yaw_from_clicks((u[0], v[0]), (u[1], v[1]), naive), got) > 5


def test_clicks_above_the_horizon_or_on_one_point_are_input_errors():
    cam = FrameCamera(K, pitch=5.0)
    with pytest.raises(InputError, match="horizon"):
        yaw_from_clicks((320, 10), (330, 12), cam)            # above the horizon at 5 deg down
    with pytest.raises(InputError, match="same point"):
        yaw_from_clicks((320, 400), (320, 400), cam)


def test_arrow_points_stern_to_bow():
    box = [300, 200, 40, 80]
    up = yaw_arrow(box, 180.0, FrameCamera(K, pitch=90.0))     # nadir, yaw 180: bow to the image top
    assert up[3] < up[1] and abs(up[2] - up[0]) < 1e-6
    left = yaw_arrow(box, 90.0, FrameCamera(K, pitch=90.0))
    assert left[2] < left[0]
    # pitched camera: the arrow is the projection of the ground direction the yaw gives
    cam = FrameCamera(K, pitch=30.0)
    a = yaw_arrow(box, 37.0, cam)
    assert yaw_error_deg(yaw_from_clicks(a[:2], a[2:], cam), 37.0) < 0.5


# --- click-to-box ------------------------------------------------------------------------------

def _sea_with_boat(rng, box, size=(240, 320)):
    """A noisy sea (dark blue) with a bright hull filling ``box`` [x, y, w, h] (whole pixels)."""
    H, W = size
    img = np.empty((H, W, 3), np.float64)
    img[...] = (20, 60, 110)
    img += rng.normal(0, 6, img.shape)
    x, y, w, h = box
    img[y:y + h, x:x + w] = (225, 225, 220)
    img[y + h // 3:y + 2 * h // 3, x + w // 4:x + 3 * w // 4] = (120, 120, 125)     # a cabin
    return np.clip(img, 0, 255).astype(np.uint8)


def _iou(a, b):
    ax1, ay1, bx1, by1 = a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]
    iw = max(0.0, min(ax1, bx1) - max(a[0], b[0]))
    ih = max(0.0, min(ay1, by1) - max(a[1], b[1]))
    inter = iw * ih
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


@pytest.mark.parametrize("box", [(150, 100, 12, 30), (60, 40, 48, 20), (200, 120, 90, 40), (0, 0, 20, 14)])
def test_click_at_the_centre_finds_the_hull(box):
    from boatbench.annotate.clickbox import click_to_box

    img = _sea_with_boat(np.random.default_rng(1), box)
    got = click_to_box(img, box[0] + box[2] / 2, box[1] + box[3] / 2)
    assert _iou(got, box) > 0.85, (got, box)


def test_click_on_open_water_gives_a_small_box_to_drag():
    from boatbench.annotate.clickbox import FALLBACK_HALF, click_to_box

    img = _sea_with_boat(np.random.default_rng(2), (10, 10, 8, 8))
    got = click_to_box(img, 250.0, 180.0)
    assert got[2] <= 2 * FALLBACK_HALF + 1 and got[3] <= 2 * FALLBACK_HALF + 1


def test_click_to_box_on_a_rendered_frame(synth_root):
    from boatbench.annotate.clickbox import click_to_box
    from boatbench.annotate.images import read_rgb
    from boatbench.dataset.registry import load_path

    ds = load_path(synth_root / "synth-uav" / "annotations" / "instances_val.json")
    v = next(iter(ds))
    img = read_rgb(Path(ds.image_root) / v.frames.file_name[0])
    b = v.boxes.in_frame(int(v.frames.frame_index[0]))
    big = int(np.argmax(b.bbox[:, 2] * b.bbox[:, 3]))
    x, y, w, h = b.bbox[big]
    assert _iou(click_to_box(img, x + w / 2, y + h / 2), b.bbox[big]) >= 0.7


# --- the session -------------------------------------------------------------------------------

def _frames(tmp_path, n=21, size=(320, 240)):
    from PIL import Image

    from boatbench.annotate.sources import frames_from_folder

    folder = tmp_path / "clip"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(n):
        Image.fromarray(_sea_with_boat(rng, (20 + 5 * i, 50, 30, 14), (size[1], size[0]))).save(folder / f"{i:06d}.png")
    return frames_from_folder(folder)


def _session(tmp_path, **kw):
    from boatbench.annotate.sources import open_session

    return open_session(_frames(tmp_path), tmp_path / "ann.json", **kw)[0]


def test_keyframes_interpolate_boxes_and_yaws_along_the_shorter_arc(tmp_path):
    s = _session(tmp_path)
    t = s.set_box(0, [20, 50, 30, 14])
    assert s.set_box(10, [70, 60, 30, 14], track=t) == t
    s.tracks[t][0].yaw, s.tracks[t][10].yaw = 350.0, 10.0
    s._derived = None
    mid = {b["track"]: b for b in s.boxes_at(5)}[t]
    assert mid["kind"] == "interpolated"
    assert mid["bbox"] == [45.0, 55.0, 30.0, 14.0]
    assert yaw_error_deg(mid["yaw"], 0.0) < 1e-9                 # 350 -> 10 passes through 0
    assert s.labelled_rows().sum() == 11 and s.keyframe_rows().sum() == 2


def test_undo_redo_merge_split_and_delete(tmp_path):
    s = _session(tmp_path)
    a = s.set_box(0, [20, 50, 30, 14])
    b = s.set_box(10, [70, 50, 30, 14])                          # a second track by mistake
    assert a != b
    s.merge_tracks(a, b)
    assert set(s.tracks) == {a} and sorted(s.tracks[a]) == [0, 10]
    assert s.undo() and set(s.tracks) == {a, b}
    assert s.redo() and set(s.tracks) == {a}
    with pytest.raises(InputError, match="itself"):
        s.merge_tracks(a, a)
    new = s.split_track(a, 5)
    assert sorted(s.tracks[a]) == [0] and sorted(s.tracks[new]) == [10]
    with pytest.raises(InputError, match="both sides"):
        s.split_track(a, 0)
    assert s.delete_box(0, a) == "keyframe" and a not in s.tracks
    with pytest.raises(InputError, match="no keyframe"):
        s.delete_box(3, new)
    assert s.undo() and a in s.tracks


def test_yaw_on_an_interpolated_box_makes_it_a_keyframe_and_pitch_recomputes(tmp_path):
    s = _session(tmp_path)
    t = s.set_box(0, [20, 50, 30, 14])
    s.set_box(10, [70, 50, 30, 14], track=t)
    yaw = s.set_yaw(5, t, (46, 57), (72, 57))        # bow to the image right: 270 at nadir
    assert yaw_error_deg(yaw, 270.0) < 1e-6 and 5 in s.tracks[t]
    s.set_default_pitch(20.0)                        # no metadata: the user's pitch applies
    assert s.cameras.pitch_source(s.row_of(5)) == "user"
    assert yaw_error_deg(s.tracks[t][5].yaw, 270.0) < 1e-6      # a horizontal line stays horizontal
    with pytest.raises(InputError, match="pitch"):
        s.set_default_pitch(120.0)


def test_proposals_from_the_tracker_are_shown_not_saved(tmp_path):
    from boatbench.annotate.app import Images
    from boatbench.annotate.carry import carry_tracks

    s = _session(tmp_path)
    t = s.set_box(0, [20, 50, 30, 14])
    assert carry_tracks(s, 4, Images(s.frames.paths)) == 1
    shown = {b["track"]: b for b in s.boxes_at(4)}[t]
    assert shown["kind"] == "proposal"
    assert abs(shown["bbox"][0] - 40) <= 4           # the hull moves 5 px a frame
    assert len(s.labels()) == 1
    assert s.accept(4) == 1 and sorted(s.tracks[t]) == [0, 4] and len(s.labels()) == 5


def test_saved_file_loads_validates_and_resumes(tmp_path):
    from boatbench.annotate.sources import open_session
    from boatbench.dataset.coco_video import load_coco_video

    s = _session(tmp_path, pitch=60.0)
    t = s.set_box(0, [20, 50, 30, 14])
    s.set_box(10, [70, 50, 30, 14], track=t)
    s.set_yaw(0, t, (22, 57), (48, 57))
    s.set_yaw(10, t, (72, 57), (98, 57))
    ds = load_coco_video(s.out, carry=True)
    v = next(iter(ds))
    assert len(v.boxes) == 11 and np.isfinite(v.boxes.yaw).all()
    assert np.isnan(v.boxes.heading).all()                       # no camera heading: unknown
    r = _run("data", "info", "--gt", str(s.out))
    assert r.returncode == 0, r.stderr
    assert "11" in r.stdout
    again, origin = open_session(s.frames, s.out)
    assert origin.startswith("resuming") and "2 keyframes" in origin
    assert sorted(again.tracks[t]) == [0, 10] and again.cameras.default_pitch == 60.0
    assert again.tracks[t][0].clicks == [[22.0, 57.0], [48.0, 57.0]]


# --- the command line --------------------------------------------------------------------------

def test_box_command_prints_json(tmp_path):
    from PIL import Image

    img = _sea_with_boat(np.random.default_rng(3), (100, 80, 40, 20))
    Image.fromarray(img).save(tmp_path / "f.png")
    r = _run("annotate", "box", str(tmp_path / "f.png"), "--click", "120,90")
    assert r.returncode == 0, r.stderr
    import json

    bbox = json.loads(r.stdout)["bbox"]
    assert _iou(bbox, (100, 80, 40, 20)) > 0.85


def _one_error_line(r, *needles):
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    assert "Traceback" not in r.stderr


def test_bad_input_gets_one_error_line(tmp_path, synth_root):
    from PIL import Image

    Image.fromarray(_sea_with_boat(np.random.default_rng(4), (10, 10, 20, 10))).save(tmp_path / "f.png")
    (tmp_path / "broken.jpg").write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    _one_error_line(_run("annotate", "box", str(tmp_path / "f.png"), "--click", "400,20"), "outside the image")
    _one_error_line(_run("annotate", "box", str(tmp_path / "f.png"), "--click", "4;5"), "--click")
    _one_error_line(_run("annotate", "box", str(tmp_path / "broken.jpg"), "--click", "1,1"), "not a readable image")
    ckpt = next((Path(__file__).resolve().parents[1] / "baselines" / "checkpoints").glob("*.pt"))
    _one_error_line(_run("annotate", "box", str(tmp_path / "f.png"), "--click", "5,5", "--sam-checkpoint", str(ckpt)),
                    "not a Segment Anything checkpoint")
    _one_error_line(_run("annotate", "box", str(tmp_path / "f.png"), "--click", "5,5", "--sam-checkpoint",
                         str(tmp_path / "broken.jpg")), "not a PyTorch checkpoint")
    # serve: an unreadable frame among the frames, a --gt whose frames are not these
    frames = tmp_path / "clip"
    frames.mkdir()
    for i in range(3):
        Image.fromarray(_sea_with_boat(np.random.default_rng(i), (10, 10, 20, 10))).save(frames / f"{i:06d}.png")
    (frames / "000003.png").write_bytes(b"garbage")
    _one_error_line(_run("annotate", "serve", str(frames), "--out", str(tmp_path / "a.json"), "--port", "0"),
                    "000003.png", "not a readable image")
    (frames / "000003.png").unlink()
    gt = synth_root / "synth-uav" / "annotations" / "instances_val.json"
    _one_error_line(_run("annotate", "serve", str(frames), "--gt", str(gt), "--out", str(tmp_path / "a.json"),
                         "--port", "0"), "--video-name")
    _one_error_line(_run("annotate", "serve", str(frames), "--out", str(tmp_path / "a.txt")), ".json")


def test_sam_checkpoint_without_the_package_or_of_another_shape(tmp_path):
    import torch

    from boatbench.annotate.sam import read_sam_state

    torch.save({"image_encoder.pos_embed": torch.zeros(1, 64, 64, 512)}, tmp_path / "odd.pth")
    with pytest.raises(InputError, match="shape"):
        read_sam_state(tmp_path / "odd.pth")
    torch.save({"model": {"image_encoder.trunk.pos_embed": torch.zeros(1)}}, tmp_path / "sam2.pt")
    with pytest.raises(InputError, match="SAM 2"):
        read_sam_state(tmp_path / "sam2.pt")
    torch.save({"image_encoder.pos_embed": torch.zeros(1, 64, 64, 768)}, tmp_path / "vitb.pth")
    assert read_sam_state(tmp_path / "vitb.pth")[0] == "vit_b"


def test_sam_box_with_a_randomly_initialised_model(tmp_path):
    """The SAM plumbing end to end with a ViT-B built without weights (random initialisation)."""
    try:
        from segment_anything import sam_model_registry
    except Exception as exc:         # absent, or its torchvision does not match this torch
        pytest.skip(f"segment-anything is not importable here: {type(exc).__name__}: {exc}")
    import torch

    from boatbench.annotate.sam import SamBoxer

    torch.manual_seed(0)
    torch.save(sam_model_registry["vit_b"](checkpoint=None).state_dict(), tmp_path / "random_vit_b.pth")
    img = _sea_with_boat(np.random.default_rng(5), (100, 80, 40, 20))
    box = SamBoxer(tmp_path / "random_vit_b.pth").box(img, 120.0, 90.0, key=0)
    x, y, w, h = box
    assert 0 <= x and 0 <= y and x + w <= 320 and y + h <= 240 and w > 0 and h > 0


# --- the web app's guards ----------------------------------------------------------------------

def test_other_sites_can_neither_read_nor_change_the_labels(tmp_path):
    from fastapi.testclient import TestClient

    from boatbench.annotate.app import Tool, create_app

    s = _session(tmp_path)
    tool = Tool(s)
    app = create_app(tool)
    app.state.allowed_hosts.add("testserver")
    with TestClient(app) as c:
        assert c.get("/api/state").status_code == 403                      # no session key
        assert c.get("/frame/0").status_code == 403
        assert c.post("/api/action", json={"op": "undo"}).status_code == 403
        page = c.get("/")
        assert page.status_code == 200 and "script-src 'self'" in page.headers["content-security-policy"]
        assert "<script src=\"/static/annotate.js\">" in page.text
        assert c.get("/api/state").status_code == 200                      # the cookie is set now
        r = c.post("/api/action", json={"op": "set_box", "frame": 0, "bbox": [1, 1, 5, 5]},
                   headers={"Origin": "http://evil.example"})
        assert r.status_code == 403 and not s.tracks
        r = c.get("/api/state", headers={"Host": "rebound.example:8765"})
        assert r.status_code == 421
        r = c.post("/api/action", content=b"x" * 100_000, headers={"Content-Type": "application/json"})
        assert r.status_code == 413
        r = c.post("/api/action", json={"op": "set_box", "frame": 0, "bbox": ["<script>", 1, 2, 3]})
        assert r.status_code == 400 and r.json()["error"].startswith("bbox:")
        r = c.post("/api/action", json={"op": "click", "frame": 0, "x": 5000, "y": 3})
        assert r.status_code == 400 and "outside the image" in r.json()["error"]
        assert c.get("/frame/999").status_code == 400
        assert c.get("/frame/..%2f..%2fetc%2fpasswd").status_code in (404, 422)


def test_a_video_file_is_decoded_into_frames_to_label(tmp_path):
    import av

    from boatbench.annotate.sources import frames_from_video, open_session

    path = tmp_path / "clip.mp4"
    rng = np.random.default_rng(6)
    with av.open(str(path), "w") as out:
        stream = out.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = 320, 240, "yuv420p"
        for i in range(12):
            frame = av.VideoFrame.from_ndarray(_sea_with_boat(rng, (40 + 6 * i, 100, 36, 16)), format="rgb24")
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)
    frames = frames_from_video(path, tmp_path / "decoded")
    assert frames.name == "clip" and len(frames.frame_index) == 12 and (frames.width, frames.height) == (320, 240)
    assert frames.frame_index[0] == 0 and frames.file_names[3] == "clip/000003.png"
    s, origin = open_session(frames, tmp_path / "clip.json", pitch=45.0)
    from boatbench.annotate.app import Tool

    tool = Tool(s)
    bbox = tool.click_box(0, 58.0, 108.0)
    assert _iou(bbox, (40, 100, 36, 16)) > 0.7
    assert s.cameras.at(0).pitch == 45.0 and s.cameras.pitch_source(0) == "user"
