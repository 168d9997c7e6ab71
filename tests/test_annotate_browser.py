"""The annotation tool in headless Chromium (Debian's /usr/bin/chromium through playwright): two
boats of a rendered synthetic video labelled over 20 frames with clicks, yaw clicks, keyframes
every 10 frames and interpolation; undo/redo; the page reloaded and the server restarted on the
same file; the file checked against the shipped schema, loaded, and read by ``data info``.

The driver (clicks in frame pixels, the true hull's stern and bow) is the one of
benchmarks/bench_annotate.py, so the measured session and this test run the same script."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.browser, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]


def _bench():
    """benchmarks/bench_annotate.py: its page driver and the true hull's stern and bow."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_annotate

    return bench_annotate


@pytest.fixture(scope="module")
def chromium():
    if not os.path.exists("/usr/bin/chromium"):
        pytest.skip("needs Debian's chromium at /usr/bin/chromium")
    sync_api = pytest.importorskip("playwright.sync_api")
    pytest.importorskip("cv2")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path="/usr/bin/chromium", args=_bench().CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


def test_label_two_boats_over_20_frames_save_reload_resume(chromium, synth_root, tmp_path):
    from boatbench.angles import yaw_error_deg
    from boatbench.dataset.coco_video import load_coco_video

    bench = _bench()
    ds = bench.load_split(synth_root, "synth-uav", "val")
    video = ds.videos[sorted(ds.videos)[0]]
    scene = bench.scenes_of(ds)[video.name]
    first = int(video.frames.frame_index[0])
    b = video.boxes
    span = (b.frame < first + 20) & ~b.ignore
    tracks = [t for t in np.unique(b.track_id[span]) if (b.track_id[span] == t).sum() == 20][:2]
    assert len(tracks) == 2
    K = video.info.camera
    cam_csv = bench.write_camera_csv(video, tmp_path / "camera.csv")
    out = tmp_path / "ann.json"
    args = [str(Path(ds.image_root) / video.name), "--out", str(out), "--camera", str(cam_csv), "--fx", str(K.fx),
            "--fy", str(K.fy), "--cx", str(K.cx), "--cy", str(K.cy), "--to", "mot"]
    server = bench.Server(args)
    try:
        page = bench.Page(chromium.new_page(viewport={"width": 1300, "height": 850}), server.base)
        bench.label_video(page, video, scene, tracks, 20, keyframe_every=10)
        state = page.api("/api/state")
        assert state["done"] == 20 and sum(state["keyframes"]) == 3 and len(state["tracks"]) == 2
        assert page.page.locator("#progress-text").inner_text() == f"20 / {len(video.frames)} frames labelled"
        # undo the last yaw and redo it, with the keys
        before = page.api("/api/frame/19")["boxes"]
        page.key("Control+z")
        after_undo = page.api("/api/frame/19")["boxes"]
        assert sorted(x["yaw"] is None for x in after_undo) == [False, True], (before, after_undo)
        page.key("Control+y")
        assert page.api("/api/frame/19")["boxes"] == before
        # a refused action changes nothing and says why in one line
        page.page.locator("#tracks li").first.click()
        page.key("Home")
        page.yaw((100, 100), (100.2, 100.1))
        assert page.status().startswith("error: yaw: stern and bow clicks are at the same point")
        r = page.page.evaluate("""fetch('/api/action', {method: 'POST', headers: {'Content-Type': 'application/json'},
            body: JSON.stringify({op: 'click', frame: 0, x: 5000, y: 10})}).then(r => r.json().then(j => [r.status, j]))""")
        assert r[0] == 400 and "outside the image" in r[1]["error"]
        # every label drawn: an arrow on each box of a labelled frame
        mid = page.api("/api/frame/5")["boxes"]
        assert [x["kind"] for x in mid] == ["interpolated", "interpolated"] and all(x["arrow"] for x in mid)
        page.page.reload()
        page.page.wait_for_selector("body[data-ready='1']", state="attached")
        assert len(page.api("/api/frame/0")["boxes"]) == 2 and page.api("/api/state")["done"] == 20
        assert page.errors == []
    finally:
        server.stop()
    # the file: the shipped schema, the loader, the truth, data info
    jsonschema = pytest.importorskip("jsonschema")
    doc = json.loads(out.read_text())
    jsonschema.validate(doc, json.loads((ROOT / "schemas" / "annotations.schema.json").read_text()))
    saved = next(iter(load_coco_video(out)))
    assert len(saved.boxes) == 40 and np.isfinite(saved.boxes.yaw).all()
    assert sum(1 for a in doc["annotations"] if a.get("keyframe")) == 6
    errs, ious = [], []
    for j in range(len(saved.boxes)):
        tb = b.in_frame(int(saved.boxes.frame[j]))
        k = int(np.argmax([bench.iou(saved.boxes.bbox[j], tb.bbox[i]) for i in range(len(tb))]))
        ious.append(bench.iou(saved.boxes.bbox[j], tb.bbox[k]))
        errs.append(yaw_error_deg(saved.boxes.yaw[j], tb.yaw[k]))
    assert np.median(ious) > 0.6 and np.median(errs) < 10, (np.median(ious), np.median(errs))
    assert np.isfinite(saved.boxes.heading).all()        # camera.csv gave the camera heading
    info = subprocess.run([sys.executable, "-m", "boatbench", "data", "info", "--gt", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert info.returncode == 0, info.stderr
    assert "40" in info.stdout
    assert (tmp_path / "ann-mot").is_dir() and any((tmp_path / "ann-mot").rglob("gt.txt"))
    # the server again on the same file: it resumes with the 6 keyframes
    server = bench.Server(args)
    try:
        assert any("resuming" in ln and "6 keyframes" in ln for ln in server.lines), server.lines
        page = bench.Page(chromium.new_page(), server.base)
        assert page.api("/api/state")["done"] == 20
    finally:
        server.stop()
