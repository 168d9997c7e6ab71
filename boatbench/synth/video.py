"""Frame-to-frame variation of real video, for the ``video_effects`` generator setting.

On for the default preset since generator 9 (``PRESET_VIDEO_EFFECTS``), off for ``small``. With it, each rendered frame
goes through, in this order (what happens in the scene, then in the optics, then in the camera):

1. **waves and spray at the waterline**: for the low USV camera, wave crests in front of a boat
   hide a wavy band of its lower part, rising and falling with the swell; boats faster than
   2 m/s throw spray (white speckles, drawn afresh each frame) around the bow;
2. **small-object flicker**: boats under 24 px (longer side) lose a random part of their
   contrast on some frames (towards their surroundings' colour), as sub-pixel objects do;
3. **motion blur** over the exposure (a fraction 0.2-0.8 of the frame interval, per video):
   the whole frame along the image motion of the scene point at the image centre (camera
   motion, linearised), each boat's box along the boat's own image motion;
4. **exposure and white balance drift**: a per-video smooth gain (auto exposure, std about
   7 %, correlation 1.5 s) and per-channel white-balance gains (std 2 %, 4 s);
5. **sensor noise**: fresh per frame, signal-dependent (shot + read noise), 1.5-5 grey levels;
6. **compression**: the whole sequence is encoded with H.264 (libx264 through PyAV, constant
   rate factor 23-33 per video, a keyframe every 2 s, single-threaded so it is deterministic)
   and the decoded frames are what gets stored.

Everything is drawn from the video's own random stream (``effects_seed``), separate from the
scene's and the labels', so a video is still a pure function of the seed, and the scene, the
labels and the public detections of a video are those of the plain renderer (except for the
longer synth-usv videos, see ``DatasetPreset.video_frames``). Labels are unchanged: a box
still spans the whole model, also where waves hide it (as annotators label a boat).
Colours are 0-255 floats (H, W, 3) in this module.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from boatbench.synth.render import BoatRender, _project, body_rotation, boat_world_center
from boatbench.synth.scene import Scene, _smooth_noise
from boatbench.camera import camera_axes

#: Boats below this size (longer side, px) flicker.
FLICKER_PX = 32.0
#: Longest motion blur in px (a cap for very fast pans).
MAX_BLUR_PX = 16.0
#: Spray above this speed (m/s).
SPRAY_SPEED = 2.0


def effects_seed(seed: int, ds_code: int, split_code: int, index: int) -> np.random.SeedSequence:
    """The random stream of the video effects, independent of the scene's and the labels'."""
    return np.random.SeedSequence([int(seed), int(ds_code), int(split_code), int(index), 0xE7])


@dataclass
class VideoLook:
    """Per-video draws of the effects (arrays over the F frames)."""

    gain: np.ndarray           # (F,) exposure multiplier
    white: np.ndarray          # (F, 3) white-balance gains
    exposure: float            # fraction of the frame interval the shutter is open
    noise: float               # grey levels of the sensor noise at mid grey
    crf: int                   # H.264 constant rate factor
    wave_height: float         # USV: fraction of a near boat's height the crests reach
    wave_period: float         # s


def draw_look(rng: np.random.Generator, scene: Scene) -> VideoLook:
    n, dt = scene.num_frames, 1.0 / scene.fps
    gain = np.exp(_smooth_noise(rng, n, dt, 1.5, 0.07))
    white = np.exp(np.stack([_smooth_noise(rng, n, dt, 4.0, 0.02) for _ in range(3)], -1))
    wind = float(scene.sea.get("wind", 0.5))
    return VideoLook(gain=gain.astype(np.float32), white=white.astype(np.float32),
                     exposure=float(rng.uniform(0.2, 0.8)), noise=float(rng.uniform(1.5, 5.0)),
                     crf=int(rng.integers(23, 34)), wave_height=float(wind * rng.uniform(0.1, 0.35)),
                     wave_period=float(rng.uniform(1.5, 4.0)))


# --- image motion -----------------------------------------------------------------------------

def _cam(scene: Scene, f: int):
    c = scene.cam
    f = int(np.clip(f, 0, scene.num_frames - 1))
    M = camera_axes(c.heading[f], c.pitch[f], c.roll[f])
    C = np.array([c.east[f], c.north[f], c.altitude[f]])
    return M, C


def _uv(P, M, C, K) -> np.ndarray:
    u, v, z = _project(np.asarray(P, dtype=np.float64), M, C, K)
    return np.array([float(u), float(v)]) if z > 0.1 else np.array([np.nan, np.nan])


def camera_motion_px(scene: Scene, frame: int) -> np.ndarray:
    """Image motion (px per frame) of the scene point at the image centre, from the camera path."""
    M, C = _cam(scene, frame)
    ray = M[:, 2]
    t = C[2] / -ray[2] if ray[2] < -1e-3 else 200.0
    P = C + min(t, 500.0) * ray
    K = scene.K
    a = _uv(P, *_cam(scene, frame - 1), K)
    b = _uv(P, *_cam(scene, frame + 1), K)
    span = min(frame + 1, scene.num_frames - 1) - max(frame - 1, 0)
    d = (b - a) / max(span, 1)
    return np.nan_to_num(d)


def boat_motion_px(scene: Scene, frame: int, b_index: int) -> np.ndarray:
    """Image motion (px per frame) of a boat's 3D centre (boat and camera motion together)."""
    K = scene.K
    lo, hi = max(frame - 1, 0), min(frame + 1, scene.num_frames - 1)
    a = _uv(boat_world_center(scene, b_index, scene.preroll + lo), *_cam(scene, lo), K)
    b = _uv(boat_world_center(scene, b_index, scene.preroll + hi), *_cam(scene, hi), K)
    return np.nan_to_num((b - a) / max(hi - lo, 1))


def line_blur(arr: np.ndarray, vec) -> np.ndarray:
    """Average of ``arr`` (H, W, C) shifted along ``vec`` (px, centred); edges replicated."""
    vx, vy = float(vec[0]), float(vec[1])
    length = float(np.hypot(vx, vy))
    if length < 0.75:
        return arr
    if length > MAX_BLUR_PX:
        vx, vy, length = vx * MAX_BLUR_PX / length, vy * MAX_BLUR_PX / length, MAX_BLUR_PX
    taps = int(np.ceil(length)) + 1
    ts = np.linspace(-0.5, 0.5, taps)
    dx = np.round(ts * vx).astype(int)
    dy = np.round(ts * vy).astype(int)
    p = int(max(np.abs(dx).max(), np.abs(dy).max()))
    H, W = arr.shape[:2]
    pad = np.pad(arr, ((p, p), (p, p), (0, 0)), mode="edge")
    out = np.zeros_like(arr)
    for x, y in zip(dx, dy):
        out += pad[p + y:p + y + H, p + x:p + x + W]
    return out / taps


# --- scene effects ----------------------------------------------------------------------------

def _box(r: BoatRender, W: int, H: int):
    x0, y0, x1, y1 = r.extent
    return (int(np.floor(max(x0, 0))), int(np.floor(max(y0, 0))),
            int(np.ceil(min(x1, W))), int(np.ceil(min(y1, H))))


def draw_specks(arr: np.ndarray, us, vs, radii, alphas, level: float) -> None:
    """Blend round Gaussian specks into ``arr`` (H, W, 3, 0-255 floats) in place: centres ``us``,
    ``vs`` (px), ``radii`` (px, the Gaussian's std), opacities ``alphas`` (0-1), towards grey
    ``level`` (spray 240, glints 250)."""
    H, W = arr.shape[:2]
    for cu, cv, rr, al in zip(us, vs, radii, alphas):
        a0, a1 = int(max(cu - 2 * rr - 1, 0)), int(min(cu + 2 * rr + 2, W))
        b0, b1 = int(max(cv - 2 * rr - 1, 0)), int(min(cv + 2 * rr + 2, H))
        if a1 <= a0 or b1 <= b0:
            continue
        yy, xx = np.mgrid[b0:b1, a0:a1].astype(np.float32)
        m = al * np.exp(-((xx + 0.5 - cu) ** 2 + (yy + 0.5 - cv) ** 2) / (2 * rr * rr))
        arr[b0:b1, a0:a1] += (level - arr[b0:b1, a0:a1]) * m[..., None]


def waves_and_spray(arr: np.ndarray, scene: Scene, frame: int, results, look: VideoLook, rng) -> None:
    """Wave crests over the lower part of boats (USV) and bow spray of fast boats, in place."""
    H, W = arr.shape[:2]
    t = frame / scene.fps
    step = scene.preroll + frame
    M, C = _cam(scene, frame)
    for r in results:
        x0, y0, x1, y1 = _box(r, W, H)
        if x1 - x0 < 2 or y1 - y0 < 2:
            continue
        b = scene.boats[r.index]
        if scene.kind == "usv" and look.wave_height > 0 and y1 + 3 <= H:     # the sea visible below
            h = y1 - y0
            # crests a few tenths of a metre high: hide more of a boat the closer it is
            near = float(np.clip(30.0 / max(r.distance, 1.0), 0.2, 1.0))
            phase = (b.track_id * 0.7) % (2 * np.pi)
            level = look.wave_height * near * (0.5 + 0.5 * np.sin(2 * np.pi * t / look.wave_period + phase))
            level = level * float(rng.uniform(0.7, 1.3))
            xs = np.arange(x0, x1, dtype=np.float32)
            k = 2 * np.pi / max(8.0, (x1 - x0) / rng.uniform(1.0, 3.0))
            top = y1 - h * level * (1 + 0.35 * np.sin(k * xs + rng.uniform(0, 2 * np.pi)))
            rows = np.arange(y0, y1, dtype=np.float32)[:, None]
            cover = np.clip(rows + 1 - top[None, :], 0, 1)           # 1 below the crest line
            if cover.any():
                sea = arr[y1:y1 + 3, x0:x1].mean(0)[None, :, :]
                sea = sea * (1 + 0.04 * rng.standard_normal((1, x1 - x0, 1)).astype(np.float32))
                reg = arr[y0:y1, x0:x1]
                arr[y0:y1, x0:x1] = reg * (1 - cover[..., None]) + sea * cover[..., None]
        sp = float(b.speed[step]) if b.speed.size else 0.0
        if sp > SPRAY_SPEED:
            # bow at the waterline, projected
            R = body_rotation(b.heading[step], b.pitch[step], b.roll[step])
            bow = R @ np.array([b.mesh.length * 0.45, 0.0, 0.0]) + np.array([b.east[step], b.north[step], 0.0])
            uv = _uv(bow, M, C, scene.K)
            if not np.all(np.isfinite(uv)):
                continue
            size = max(x1 - x0, y1 - y0)
            n = int(min(40, 3 + sp * 1.5))
            spread = 0.06 * size + 0.5
            pts = uv[None, :] + rng.normal(0, spread, (n, 2))
            rad = rng.uniform(0.6, 0.6 + 0.04 * size, n)
            alpha = rng.uniform(0.3, 0.8, n) * min(1.0, (sp - SPRAY_SPEED) / 4.0)
            draw_specks(arr, pts[:, 0], pts[:, 1], rad, alpha, 240.0)


#: Hulls low enough for waves to wash over them (seen from above too).
LOW_HULLS = ("canoe", "dinghy", "rib")
#: Per frame, the chance that a wave or spray washes over part of a low hull.
WASH_CHANCE = 0.35


def hull_glints_and_wash(arr: np.ndarray, scene: Scene, frame: int, results, rng) -> None:
    """Per-frame nuisance on the hulls (in place), drawn afresh every frame:

    * **glints**: sun sparkles on wet hulls, windows and chrome, a few bright specks at random
      places inside each boat's box (more on bigger boats; weak under an overcast sky), because
      the boat's roll and pitch and the waves change which facets catch the sun;
    * **wash**: on low hulls (canoes, kayaks, dinghies, RIBs), with chance ``WASH_CHANCE`` a wave
      or spray hides a patch of 15-35 % of the box in the colour of the water around it.

    Both change how a hull looks from one frame to the next without changing where it points,
    so a single-image model's cue for bow against stern comes and goes, as in real video."""
    H, W = arr.shape[:2]
    strength = float(scene.sea.get("sun_strength", 1.0))
    for r in results:
        x0, y0, x1, y1 = _box(r, W, H)
        bw, bh = x1 - x0, y1 - y0
        if bw < 3 or bh < 3:
            continue
        size = float(max(bw, bh))
        n = int(min(25, rng.poisson(1.0 + size / 15.0)))
        if n:
            cu = x0 + bw * (0.5 + 0.35 * rng.uniform(-1, 1, n))
            cv = y0 + bh * (0.5 + 0.35 * rng.uniform(-1, 1, n))
            rad = rng.uniform(0.4, 0.4 + 0.03 * size, n)
            alpha = rng.uniform(0.3, 0.9, n) * strength
            draw_specks(arr, cu, cv, rad, alpha, 250.0)
        hull = scene.boats[r.index].mesh.hull_type
        if hull in LOW_HULLS and rng.random() < WASH_CHANCE:
            a0, a1, b0, b1 = max(x0 - 2, 0), min(x1 + 2, W), max(y0 - 2, 0), min(y1 + 2, H)
            ring = np.concatenate([arr[b0, a0:a1], arr[b1 - 1, a0:a1], arr[b0:b1, a0], arr[b0:b1, a1 - 1]])
            sea = ring.mean(0)
            rad = rng.uniform(0.15, 0.35) * size
            u, v = x0 + bw * rng.uniform(0.1, 0.9), y0 + bh * rng.uniform(0.1, 0.9)
            yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
            d2 = ((xx + 0.5 - u) ** 2 + (yy + 0.5 - v) ** 2) / (rad * rad)
            m = float(rng.uniform(0.5, 0.9)) * np.clip(1.5 - d2, 0, 1)
            arr[y0:y1, x0:x1] += (sea - arr[y0:y1, x0:x1]) * m[..., None]


def flicker(arr: np.ndarray, results, rng) -> None:
    """Small boats lose part of their contrast on some frames (towards their border's mean)."""
    H, W = arr.shape[:2]
    for r in results:
        x0, y0, x1, y1 = _box(r, W, H)
        size = max(r.extent[2] - r.extent[0], r.extent[3] - r.extent[1])
        if size >= FLICKER_PX or x1 - x0 < 1 or y1 - y0 < 1:
            continue
        a = float(rng.uniform(0.0, 0.6)) if rng.random() < 0.5 else 0.0
        if a == 0.0:
            continue
        a0, a1, b0, b1 = max(x0 - 1, 0), min(x1 + 1, W), max(y0 - 1, 0), min(y1 + 1, H)
        ring = np.concatenate([arr[b0, a0:a1], arr[b1 - 1, a0:a1], arr[b0:b1, a0], arr[b0:b1, a1 - 1]])
        bg = ring.mean(0)
        arr[y0:y1, x0:x1] += (bg - arr[y0:y1, x0:x1]) * a


# --- one frame, one sequence ------------------------------------------------------------------

def apply_frame_effects(img, scene: Scene, frame: int, results, look: VideoLook, rng) -> np.ndarray:
    """The frame as the camera records it before compression: (H, W, 3) uint8."""
    arr = np.asarray(img, dtype=np.float32).copy()
    H, W = arr.shape[:2]
    waves_and_spray(arr, scene, frame, results, look, rng)
    hull_glints_and_wash(arr, scene, frame, results, rng)
    flicker(arr, results, rng)
    cam_v = camera_motion_px(scene, frame) * look.exposure
    out = line_blur(arr, cam_v)
    for r in results:
        bv = boat_motion_px(scene, frame, r.index) * look.exposure
        if np.hypot(*(bv - cam_v)) < 0.5:
            continue
        x0, y0, x1, y1 = _box(r, W, H)
        p = int(np.ceil(min(np.hypot(*bv), MAX_BLUR_PX) / 2)) + 1
        a0, a1, b0, b1 = max(x0 - p, 0), min(x1 + p, W), max(y0 - p, 0), min(y1 + p, H)
        if a1 - a0 < 2 or b1 - b0 < 2:
            continue
        out[y0:y1, x0:x1] = line_blur(arr[b0:b1, a0:a1], bv)[y0 - b0:y1 - b0, x0 - a0:x1 - a0]
    out *= look.gain[frame] * look.white[frame][None, None, :]
    sig = look.noise * np.sqrt(np.clip(out, 0, 255) / 128.0 + 0.1)
    out += sig * rng.standard_normal(out.shape, dtype=np.float32)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def h264_roundtrip(frames: list[np.ndarray], fps: float, crf: int) -> list[np.ndarray]:
    """Encode ``frames`` (H, W, 3 uint8) with H.264 and return the decoded frames (same size)."""
    H, W = frames[0].shape[:2]
    dec = h264_decode(h264_encode(frames, fps, crf), H, W)
    if len(dec) != len(frames):
        raise RuntimeError(f"H.264 round trip returned {len(dec)} frames for {len(frames)}")
    return dec


def _av():
    try:
        import av
    except ImportError as e:       # pragma: no cover - av is a declared dependency of the extra
        raise RuntimeError("video effects need PyAV (pip install 'boatbench[video]')") from e
    return av


def h264_encode(frames: list[np.ndarray], fps: float, crf: int) -> bytes:
    """An MP4 file (bytes) of ``frames`` (H, W, 3 uint8) encoded by libx264 at constant rate
    factor ``crf``, a keyframe every 2 s, single-threaded, without macroblock-tree rate control.

    Deterministic: libx264's output was found to vary from run to run in one process with
    macroblock-tree rate control (its default) and with frame sizes that are not whole 16-px
    macroblocks; so ``no-mbtree`` is set and frames are padded (edge replicated) to multiples of
    16 px, which :func:`h264_decode` crops back."""
    av = _av()
    H, W = frames[0].shape[:2]
    ph, pw = -H % 16, -W % 16
    rate = Fraction(fps).limit_denominator(1001)
    gop = max(1, int(round(2 * fps)))
    buf = io.BytesIO()
    with av.open(buf, mode="w", format="mp4") as out:
        st = out.add_stream("libx264", rate=rate, options={
            "crf": str(int(crf)), "preset": "veryfast", "g": str(gop), "threads": "1",
            "x264-params": "threads=1:lookahead-threads=1:sliced-threads=0:no-mbtree=1"})
        st.width, st.height, st.pix_fmt = W + pw, H + ph, "yuv420p"
        st.codec_context.thread_count = 1
        st.codec_context.thread_type = "NONE"
        for i, a in enumerate(frames):
            if ph or pw:
                a = np.pad(a, ((0, ph), (0, pw), (0, 0)), mode="edge")
            vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(a), format="rgb24")
            vf.pts, vf.time_base = i, 1 / rate
            for pkt in st.encode(vf):
                out.mux(pkt)
        for pkt in st.encode():
            out.mux(pkt)
    return buf.getvalue()


def h264_decode(data: bytes, height: int, width: int) -> list[np.ndarray]:
    """Decode an MP4 file (bytes) to (height, width, 3) uint8 frames (single-threaded)."""
    av = _av()
    dec = []
    with av.open(io.BytesIO(data), mode="r") as inp:
        vs = inp.streams.video[0]
        vs.codec_context.thread_count = 1
        vs.codec_context.thread_type = "NONE"
        for fr in inp.decode(vs):
            dec.append(fr.to_ndarray(format="rgb24")[:height, :width])
    return dec
