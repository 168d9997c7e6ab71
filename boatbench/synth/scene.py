"""Scenes of the synthetic benchmark: camera paths, boats and their motions, light and sea.

Everything is drawn from one ``numpy.random.Generator`` per video, so a video is a pure function
of its seed. World frame: a fixed east-north-up frame in metres for the whole video (the
camera moves in it); the camera module's frame (origin below the camera) is this frame shifted
by the camera's (east, north). Angles in degrees, compass convention (clockwise from north).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from boatbench.camera import Intrinsics, pixel_to_ground
from boatbench.synth.hulls import HULL_TYPES, Mesh, make_hull

#: Seconds of past track kept before frame 0, for the wakes of the first frames.
WAKE_SECONDS = 8.0

MOTIONS = ("straight", "turning", "accelerating", "stationary", "drifting")


@dataclass
class CameraPath:
    """Per-frame camera pose and platform state (arrays of length F)."""

    east: np.ndarray
    north: np.ndarray
    altitude: np.ndarray       # m above the water
    pitch: np.ndarray          # deg, positive down
    heading: np.ndarray        # deg, where the camera looks (gimbal heading)
    roll: np.ndarray           # deg, positive = image right side down
    compass: np.ndarray        # deg, platform (drone / boat) heading
    speed: np.ndarray          # m/s, platform ground speed
    timestamp: np.ndarray      # s since the start


@dataclass
class Boat:
    """A boat and its state at each of the P + F time steps (P = pre-roll steps for wakes)."""

    track_id: int
    mesh: Mesh
    motion: str
    east: np.ndarray
    north: np.ndarray
    heading: np.ndarray        # deg, compass heading of the bow
    speed: np.ndarray          # m/s through the water (0 for stationary / drifting)
    roll: np.ndarray           # deg, heel (positive = starboard down)
    pitch: np.ndarray          # deg, bow up positive


@dataclass
class Scene:
    kind: str                  # "uav" | "usv"
    name: str
    fps: float
    width: int
    height: int
    K: Intrinsics
    cam: CameraPath
    boats: list[Boat]
    preroll: int               # P: boat arrays start P steps before frame 0
    sun_azimuth: float
    sun_elevation: float
    sea: dict = field(default_factory=dict)
    lat0: float = 0.0
    lon0: float = 0.0

    @property
    def num_frames(self) -> int:
        return int(self.cam.east.shape[0])


# --- camera paths ---------------------------------------------------------------------------

def _smooth_noise(rng, n, dt, tau, sigma):
    """Ornstein-Uhlenbeck-like smooth noise with correlation time ``tau`` s and std ``sigma``."""
    a = np.exp(-dt / tau)
    x = np.empty(n)
    x[0] = rng.normal(0, sigma)
    e = rng.normal(0, sigma * np.sqrt(1 - a * a), n)
    for i in range(1, n):
        x[i] = a * x[i - 1] + e[i]
    return x


def _quantile(rng, strata, key) -> float:
    """A uniform draw in [0, 1): ``strata[key]`` where the split stratifies it, else from ``rng``.

    ``rng`` is drawn from either way, so the later draws of a scene do not depend on ``strata``."""
    u = rng.uniform()
    return float(strata[key]) if strata and key in strata else u


def uav_path(rng, n, fps, strata=None) -> CameraPath:
    """A drone: altitude 20-120 m, gimbal pitch 30-90 deg, hovering, flying or circling.

    ``strata``: optional quantiles in [0, 1) for ``altitude`` and ``pitch`` (see
    :func:`boatbench.synth.generate.split_strata`); missing keys are drawn from ``rng``.
    """
    dt = 1.0 / fps
    t = np.arange(n) * dt
    alt0 = 20 + 100 * _quantile(rng, strata, "altitude") ** 0.7     # biased to high: many small boats
    alt = np.clip(alt0 + np.cumsum(_smooth_noise(rng, n, dt, 5.0, 0.6)) * dt, 20, 120)
    p0 = 30 + 60 * _quantile(rng, strata, "pitch")
    pitch = np.clip(p0 + np.cumsum(_smooth_noise(rng, n, dt, 4.0, 1.0)) * dt, 30, 90)
    mode = rng.choice(["hover", "fly", "circle"], p=[0.35, 0.45, 0.2])
    h0 = rng.uniform(0, 360)
    if mode == "hover":
        rate = rng.choice([0.0, rng.uniform(-6, 6)]) + _smooth_noise(rng, n, dt, 3.0, 1.0)
        speed = np.abs(rng.uniform(0, 1.0) + _smooth_noise(rng, n, dt, 4.0, 0.2))
        course_off = rng.uniform(0, 360)
    elif mode == "fly":
        rate = _smooth_noise(rng, n, dt, 4.0, 2.0)
        speed = np.abs(rng.uniform(2, 10) + _smooth_noise(rng, n, dt, 5.0, 0.5))
        course_off = rng.choice([0.0, 0.0, 90.0, -90.0, rng.uniform(-30, 30)])
    else:
        rate = rng.choice([-1, 1]) * rng.uniform(4, 12) + _smooth_noise(rng, n, dt, 3.0, 0.5)
        speed = np.abs(rng.uniform(3, 8) + _smooth_noise(rng, n, dt, 5.0, 0.3))
        course_off = rng.choice([90.0, -90.0])
    compass = np.mod(h0 + np.cumsum(rate) * dt, 360)
    course = np.deg2rad(compass + course_off)
    east = np.cumsum(speed * np.sin(course)) * dt
    north = np.cumsum(speed * np.cos(course)) * dt
    gimbal_off = 0.0 if rng.random() < 0.7 else rng.uniform(-20, 20)
    heading = np.mod(compass + gimbal_off, 360)
    return CameraPath(east, north, alt, pitch, heading, np.zeros(n), compass, speed, t)


def usv_path(rng, n, fps, strata=None) -> CameraPath:
    """A camera 1-3 m above the water on a small boat: roll and pitch from the waves.

    ``strata``: optional quantiles in [0, 1) for ``height`` and ``sea_state``.
    """
    dt = 1.0 / fps
    t = np.arange(n) * dt
    h_cam = 1.0 + 2.0 * _quantile(rng, strata, "height")
    sea_state = 0.3 + 0.7 * _quantile(rng, strata, "sea_state")
    ph = rng.uniform(0, 2 * np.pi, 6)
    roll = sea_state * (rng.uniform(1.5, 7) * np.sin(2 * np.pi * t / rng.uniform(3, 7) + ph[0])
                        + rng.uniform(0.5, 2) * np.sin(2 * np.pi * t / rng.uniform(1.2, 2.5) + ph[1]))
    pitch = (rng.uniform(-0.5, 3.0) + sea_state * (rng.uniform(0.5, 2.5) * np.sin(2 * np.pi * t / rng.uniform(2, 5) + ph[2])
                                                   + 0.5 * np.sin(2 * np.pi * t / rng.uniform(0.8, 1.5) + ph[3])))
    alt = h_cam + sea_state * rng.uniform(0.03, 0.2) * np.sin(2 * np.pi * t / rng.uniform(2, 5) + ph[4])
    v0 = rng.choice([0.0, rng.uniform(0.5, 2.0), rng.uniform(2.0, 6.0)])
    speed = np.abs(v0 + _smooth_noise(rng, n, dt, 5.0, 0.2 * (v0 > 0)))
    rate = (rng.uniform(-3, 3) if rng.random() < 0.5 else 0.0) + _smooth_noise(rng, n, dt, 4.0, 0.7)
    compass = np.mod(rng.uniform(0, 360) + np.cumsum(rate) * dt, 360)
    yaw_wave = sea_state * rng.uniform(0.3, 1.5) * np.sin(2 * np.pi * t / rng.uniform(3, 6) + ph[5])
    heading = np.mod(compass + yaw_wave, 360)
    c = np.deg2rad(compass)
    east = np.cumsum(speed * np.sin(c)) * dt
    north = np.cumsum(speed * np.cos(c)) * dt
    return CameraPath(east, north, alt, pitch, heading, roll, compass, speed, t)


# --- boat motions -----------------------------------------------------------------------------

_SPEEDS = {"motorboat": (3, 12), "sailboat": (1.5, 5), "dinghy": (0.5, 2.5), "rib": (4, 15),
           "canoe": (0.7, 2.0), "ferry": (3, 7)}


def _simulate(rng, mesh: Mesh, motion: str, n: int, dt: float):
    """Track of one boat starting at the origin: east, north, heading, speed (length n)."""
    lo, hi = _SPEEDS[mesh.hull_type]
    h0 = rng.uniform(0, 360)
    drift = np.zeros(2)
    if motion == "straight":
        v = np.full(n, rng.uniform(lo, hi))
        rate = _smooth_noise(rng, n, dt, 3.0, 0.7)
    elif motion == "turning":
        v = np.full(n, rng.uniform(lo, hi))
        r = rng.choice([-1, 1]) * rng.uniform(3, 15) * min(1.0, 6.0 / max(v[0], 0.5))
        start = rng.uniform(0, n * dt)
        tt = np.arange(n) * dt
        rate = np.where(tt > start, r, 0.0) + _smooth_noise(rng, n, dt, 3.0, 0.5)
    elif motion == "accelerating":
        a, b = sorted(rng.uniform(0, hi, 2)) if rng.random() < 0.5 else sorted(rng.uniform(0, hi, 2))[::-1]
        v = np.linspace(a, b, n)
        rate = _smooth_noise(rng, n, dt, 3.0, 0.7)
    elif motion == "stationary":
        v = np.zeros(n)
        rate = _smooth_noise(rng, n, dt, 8.0, 0.4)
    else:  # drifting: moved by wind and current, the bow pointing anywhere
        v = np.zeros(n)
        rate = rng.uniform(-3, 3) + _smooth_noise(rng, n, dt, 5.0, 0.5)
        d = np.deg2rad(rng.uniform(0, 360))
        drift = rng.uniform(0.1, 0.6) * np.array([np.sin(d), np.cos(d)])
    h = np.mod(h0 + np.cumsum(rate) * dt, 360)
    hr = np.deg2rad(h)
    ve = v * np.sin(hr) + drift[0]
    vn = v * np.cos(hr) + drift[1]
    east = np.concatenate([[0.0], np.cumsum(ve[:-1]) * dt])
    north = np.concatenate([[0.0], np.cumsum(vn[:-1]) * dt])
    return east, north, h, v, rate


def _make_boat(rng, track_id, hull_type, n, dt):
    mesh = make_hull(hull_type, rng)
    motion = str(rng.choice(MOTIONS, p=[0.3, 0.2, 0.12, 0.2, 0.18]))
    if hull_type == "ferry" and motion == "drifting":
        motion = "straight"
    e, nn, h, v, rate = _simulate(rng, mesh, motion, n, dt)
    tt = np.arange(n) * dt
    small = 4.0 / mesh.length
    roll = (small * rng.uniform(1, 5) * np.sin(2 * np.pi * tt / rng.uniform(2, 5) + rng.uniform(0, 6.3))
            + np.clip(-rate * v * 0.08, -10, 10))
    pitch = (small * rng.uniform(0.5, 2.5) * np.sin(2 * np.pi * tt / rng.uniform(1.5, 4) + rng.uniform(0, 6.3))
             + np.clip(v, 0, 12) * 0.25 * (mesh.hull_type in ("motorboat", "rib")))
    return Boat(track_id, mesh, motion, e, nn, h, v, roll, pitch)


def _hull_weights(kind):
    w = {"motorboat": 0.24, "sailboat": 0.14, "dinghy": 0.15, "rib": 0.15, "canoe": 0.22, "ferry": 0.10}
    if kind == "uav":
        w["ferry"] = 0.05
    p = np.array([w[h] for h in HULL_TYPES])
    return p / p.sum()


def make_scene(rng: np.random.Generator, kind: str, name: str, num_frames: int, width: int, height: int,
               fps: float, num_boats: tuple[int, int], track_id_base: int = 0, strata=None) -> Scene:
    """A random scene: camera path, boats placed to pass through the view, light and sea.

    ``strata``: quantiles of the camera draws fixed by the split (:func:`uav_path`, :func:`usv_path`).
    """
    dt = 1.0 / fps
    if kind == "uav":
        K = Intrinsics.from_fov(width, height, rng.uniform(60, 85))
        cam = uav_path(rng, num_frames, fps, strata)
    else:
        K = Intrinsics.from_fov(width, height, rng.uniform(65, 90))
        cam = usv_path(rng, num_frames, fps, strata)
    pre = int(round(WAKE_SECONDS * fps))
    n = pre + num_frames
    boats: list[Boat] = []
    k = int(rng.integers(num_boats[0], num_boats[1] + 1))
    hw = _hull_weights(kind)
    anchors = []
    tries = 0
    while len(boats) < k and tries < 20 * k:
        tries += 1
        ht = str(rng.choice(HULL_TYPES, p=hw))
        b = _make_boat(rng, track_id_base + len(boats) + 1, ht, n, dt)
        if boats and rng.random() < 0.15:
            # a companion: alongside (or behind) an earlier boat, moving with it; these occlude
            lead = boats[int(rng.integers(len(boats)))]
            side = rng.choice([-1.0, 1.0]) * (lead.mesh.beam + b.mesh.beam) * rng.uniform(0.7, 3.0)
            back = rng.uniform(-1.0, 1.0) * lead.mesh.length
            h0 = np.deg2rad(lead.heading[pre])
            fwd = np.array([np.sin(h0), np.cos(h0)])
            left = np.array([-np.cos(h0), np.sin(h0)])
            off = side * left + back * fwd
            b.east = lead.east + off[0]
            b.north = lead.north + off[1]
            b.heading = np.mod(lead.heading + rng.normal(0, 4), 360)
            b.speed = lead.speed.copy()
            b.motion = lead.motion
            anchors.append((b.east[pre], b.north[pre], b.mesh.length))
            boats.append(b)
            continue
        fr = int(rng.integers(0, num_frames))      # the frame at which the boat is at its anchor
        if kind == "uav":
            u = rng.uniform(-0.1, 1.1) * width
            v = rng.uniform(-0.1, 1.1) * height
            ge, gn = pixel_to_ground(u, v, K, cam.altitude[fr], cam.pitch[fr], cam.heading[fr], cam.roll[fr])
            if not np.isfinite(ge) or np.hypot(ge, gn) > 1200:
                continue
            ae, an = cam.east[fr] + ge, cam.north[fr] + gn
        else:
            half = np.rad2deg(np.arctan(width / 2 / K.fx))
            bearing = cam.heading[fr] + rng.uniform(-half - 8, half + 8)
            lo = 12.0 + 1.5 * b.mesh.length
            hi = 150.0 if b.mesh.length < 6 else 500.0
            r = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            ae = cam.east[fr] + r * np.sin(np.deg2rad(bearing))
            an = cam.north[fr] + r * np.cos(np.deg2rad(bearing))
        if any(np.hypot(ae - e, an - nn) < (b.mesh.length + L) * 0.8 for e, nn, L in anchors):
            continue
        i = pre + fr
        b.east = b.east - b.east[i] + ae
        b.north = b.north - b.north[i] + an
        if kind == "usv":
            # keep boats off the camera: drop those that come within 10 m or pass behind it
            de = b.east[pre:] - cam.east
            dn = b.north[pre:] - cam.north
            if np.min(np.hypot(de, dn)) < 10.0 + b.mesh.length:
                continue
        anchors.append((ae, an, b.mesh.length))
        boats.append(b)
    if kind == "usv":
        keep = []
        for b in boats:
            de = b.east[pre:] - cam.east
            dn = b.north[pre:] - cam.north
            if np.min(np.hypot(de, dn)) >= 10.0 + b.mesh.length:
                keep.append(b)
        boats = keep
    for j, b in enumerate(boats):
        b.track_id = track_id_base + j + 1
    # light and sea
    overcast = rng.random() < 0.3
    sun_el = rng.uniform(15, 65)
    sun_az = rng.uniform(0, 360)
    if kind == "usv" and rng.random() < 0.35:      # looking towards a low sun: glint and low contrast
        sun_az = float(np.mod(cam.heading[0] + rng.uniform(-25, 25), 360))
        sun_el = rng.uniform(8, 25)
    water_choices = [(0.05, 0.16, 0.25), (0.06, 0.2, 0.22), (0.12, 0.2, 0.22), (0.1, 0.15, 0.2), (0.04, 0.12, 0.2)]
    water = np.array(water_choices[rng.integers(len(water_choices))]) * rng.uniform(0.8, 1.3)
    sea = {
        "water": water,
        "sky_zenith": np.array([0.35, 0.5, 0.75]) if not overcast else np.array([0.62, 0.64, 0.66]),
        "sky_horizon": np.array([0.75, 0.82, 0.9]) if not overcast else np.array([0.75, 0.76, 0.77]),
        "sun_strength": 0.25 if overcast else 1.0,
        "glint": (0.3 if overcast else rng.uniform(0.8, 2.5)),
        "shininess": float(rng.uniform(60, 250)),
        "wind_dir": float(rng.uniform(0, 360)),
        "wind": float(rng.uniform(0.3, 1.0)),
        "ripple_scale": float(rng.uniform(0.15, 0.35)),     # m per texel
        "swell_scale": float(rng.uniform(1.5, 4.0)),
        "haze_dist": float(rng.uniform(600, 3000) if not overcast else rng.uniform(300, 1200)),
        "haze": np.array([0.72, 0.76, 0.8]) if not overcast else np.array([0.7, 0.71, 0.72]),
        "whitecaps": float(rng.uniform(0.0, 1.0) ** 2),
        "coast": (rng.random() < 0.6) if kind == "usv" else False,
        "coast_dist": float(rng.uniform(1500, 5000)),
        "coast_seed": int(rng.integers(1 << 30)),
        "coast_color": np.array([0.16, 0.22, 0.14]) * rng.uniform(0.6, 1.1),
        "noise": float(rng.uniform(0.002, 0.008)),
        "exposure": float(rng.uniform(0.85, 1.15)),
        "tex_seed": int(rng.integers(1 << 30)),
    }
    lat0 = 47.65 + rng.uniform(-0.05, 0.05)
    lon0 = 9.25 + rng.uniform(-0.1, 0.1)
    return Scene(kind, name, fps, width, height, K, cam, boats, pre, float(sun_az), float(sun_el), sea, lat0, lon0)


# --- manoeuvres (video_effects setting) --------------------------------------------------------

MANOEUVRES = ("zigzag", "u-turn", "circle")


def add_manoeuvres(scene: Scene, rng: np.random.Generator, share: float = 0.4) -> None:
    """Give a ``share`` of the moving boats a manoeuvre (in place): ``zigzag`` (turn rate of
    10-25 deg/s switching side every 2-5 s), ``u-turn`` (a 180 deg turn at 15-30 deg/s from a
    random moment) or ``circle`` (8-20 deg/s throughout). The boat keeps its position at the
    middle frame, heels into the turn and is renamed ``motion = "manoeuvring:<kind>"``. For the
    USV a manoeuvre that brings a boat within 10 m + its length of the camera is dropped.
    Companions (boats within 3 lengths of another at the middle frame) keep their course."""
    dt = 1.0 / scene.fps
    mid = scene.preroll + scene.num_frames // 2
    cam = scene.cam
    for i, b in enumerate(scene.boats):
        kind = MANOEUVRES[int(rng.integers(len(MANOEUVRES)))]
        u = rng.uniform()
        amp, per, start = rng.uniform(10, 25), rng.uniform(2, 5), rng.uniform(0, scene.num_frames * dt)
        side = rng.choice([-1.0, 1.0])
        if u >= share or b.speed.size == 0 or float(np.mean(b.speed)) < 1.0:
            continue
        near = [j for j, o in enumerate(scene.boats) if j != i and np.hypot(
            o.east[mid] - b.east[mid], o.north[mid] - b.north[mid]) < 3 * max(o.mesh.length, b.mesh.length)]
        if near:
            continue
        n = len(b.heading)
        t = (np.arange(n) - scene.preroll) * dt
        if kind == "zigzag":
            extra = side * amp * np.tanh(3 * np.sin(2 * np.pi * (t - start) / (2 * per)))
        elif kind == "u-turn":
            rate = side * (amp + 5)
            extra = np.where((t > start) & (t < start + 180.0 / abs(rate)), rate, 0.0)
        else:
            extra = np.full(n, side * amp * 0.8)
        heading = np.mod(b.heading + np.cumsum(extra) * dt, 360)
        hr = np.deg2rad(heading)
        # re-integrate the track with the old velocity through the water turned by the manoeuvre
        ve_old = np.diff(b.east, append=b.east[-1] + (b.east[-1] - b.east[-2])) / dt
        vn_old = np.diff(b.north, append=b.north[-1] + (b.north[-1] - b.north[-2])) / dt
        drift_e = ve_old - b.speed * np.sin(np.deg2rad(b.heading))
        drift_n = vn_old - b.speed * np.cos(np.deg2rad(b.heading))
        ve = b.speed * np.sin(hr) + drift_e
        vn = b.speed * np.cos(hr) + drift_n
        east = np.concatenate([[0.0], np.cumsum(ve[:-1]) * dt])
        north = np.concatenate([[0.0], np.cumsum(vn[:-1]) * dt])
        east += b.east[mid] - east[mid]
        north += b.north[mid] - north[mid]
        if scene.kind == "usv":
            d = np.hypot(east[scene.preroll:] - cam.east, north[scene.preroll:] - cam.north)
            if np.min(d) < 10.0 + b.mesh.length:
                continue
        b.east, b.north, b.heading = east, north, heading
        b.roll = b.roll + np.clip(-extra * b.speed * 0.08, -10, 10)
        b.motion = f"manoeuvring:{kind}"


# --- camera sweep and shake (video_effects setting) --------------------------------------------

def add_gimbal_pans(scene: Scene, rng: np.random.Generator, share: float = 0.5) -> None:
    """Pan the UAV gimbal (in place) on a ``share`` of the videos: the camera heading swings
    ``A sin(2 pi t / T + phi)`` about the drone's (A 10-35 deg, T 6-16 s), as a pilot follows or
    scans, so the camera-relative yaw of every boat sweeps over tens of degrees along a track.
    The recorded ``gimbal_heading`` follows (it is the exact heading plus sensor noise)."""
    u, amp, per, ph = rng.uniform(), rng.uniform(10, 35), rng.uniform(6, 16), rng.uniform(0, 2 * np.pi)
    if scene.kind != "uav" or u >= share:
        return
    t = scene.cam.timestamp
    scene.cam.heading = np.mod(scene.cam.heading + amp * np.sin(2 * np.pi * t / per + ph), 360)


def add_camera_shake(scene: Scene, rng: np.random.Generator) -> None:
    """Per-frame camera shake (in place): white noise on the exact pitch, heading and roll the
    frames are rendered with (UAV gimbal micro-jitter 0.02-0.1 deg, USV engine and hull vibration
    0.04-0.2 deg, per video). Labels made at keyframes and interpolated do not follow it, so the
    labelled box sits a pixel or two off the boat on the frames between keyframes, as in real
    footage; the recorded metadata is the exact camera plus sensor noise, shake included."""
    lo, hi = (0.02, 0.1) if scene.kind == "uav" else (0.04, 0.2)
    sd = rng.uniform(lo, hi)
    n = scene.num_frames
    cam = scene.cam
    cam.pitch = cam.pitch + rng.normal(0, sd, n)
    cam.heading = np.mod(cam.heading + rng.normal(0, sd, n), 360)
    cam.roll = cam.roll + rng.normal(0, sd * (0.5 if scene.kind == "uav" else 1.0), n)
