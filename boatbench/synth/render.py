"""Rasteriser for synthetic frames: sea and sky, boat shadows, wakes, shaded boat models.

The sea and sky are computed per pixel at a reduced resolution (``SEA_SCALE``) from the camera
rays: a procedural wave field (two ripple layers and a swell, animated), Fresnel reflection of
the sky, sun glint, whitecaps, haze, an optional distant coastline. Boats are drawn one by one,
far to near (painter's algorithm), each face Lambert-shaded, rasterised with PIL at 2-4x
supersampling inside the boat's box and reduced, which antialiases the small ones. An owner map
records which boat covers each pixel, giving the visibility (fraction of a boat's own pixels not
covered by nearer boats).

Pixel coordinates are continuous with pixel ``i`` spanning ``[i, i + 1)`` (PIL's convention and
the camera model's with ``cx = width / 2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

from boatbench.camera import camera_axes
from boatbench.synth.hulls import LAYER_RIG, Mesh
from boatbench.synth.scene import Scene

SEA_SCALE = 2          # sea/sky computed at 1/SEA_SCALE resolution, then upsampled
TEX_SIZE = 256


@dataclass
class BoatRender:
    """What the renderer knows about one boat in one frame."""

    index: int                 # position in scene.boats
    extent: np.ndarray         # (4,) x0, y0, x1, y1 of the projected model, unclipped (px)
    area: int                  # own pixels inside the image when drawn alone
    visible: int               # own pixels left after nearer boats were drawn
    distance: float            # m, camera centre to the model's 3D centre
    center_uv: np.ndarray      # (2,) projection of the model's 3D centre


# --- helpers ----------------------------------------------------------------------------------

def body_rotation(heading_deg, pitch_deg=0.0, roll_deg=0.0) -> np.ndarray:
    """Body (x fwd, y port, z up) -> ENU rotation. Heading compass, pitch bow-up, roll starboard-down."""
    h, p, r = np.deg2rad([heading_deg, pitch_deg, roll_deg])
    Rh = np.array([[np.sin(h), -np.cos(h), 0.0], [np.cos(h), np.sin(h), 0.0], [0.0, 0.0, 1.0]])
    Rp = np.array([[np.cos(p), 0.0, -np.sin(p)], [0.0, 1.0, 0.0], [np.sin(p), 0.0, np.cos(p)]])
    Rr = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(r), -np.sin(r)], [0.0, np.sin(r), np.cos(r)]])
    return Rh @ Rr @ Rp


def boat_world_vertices(scene: Scene, b_index: int, step: int) -> np.ndarray:
    """ENU vertices (V, 3) of a boat at time step ``step`` (``preroll + frame``), world frame."""
    b = scene.boats[b_index]
    R = body_rotation(b.heading[step], b.pitch[step], b.roll[step])
    return b.mesh.vertices @ R.T + np.array([b.east[step], b.north[step], 0.0])


def boat_world_center(scene: Scene, b_index: int, step: int) -> np.ndarray:
    b = scene.boats[b_index]
    R = body_rotation(b.heading[step], b.pitch[step], b.roll[step])
    return R @ b.mesh.center + np.array([b.east[step], b.north[step], 0.0])


def _spectral_field(rng, n, beta, direction_deg, spread):
    """Periodic height field with a power-law spectrum, elongated across ``direction_deg``."""
    kx = np.fft.fftfreq(n)[None, :]
    ky = np.fft.fftfreq(n)[:, None]
    k = np.hypot(kx, ky)
    k[0, 0] = 1.0
    d = np.deg2rad(direction_deg)
    cosang = (kx * np.sin(d) + ky * np.cos(d)) / k
    amp = k ** (-beta) * (spread + (1 - spread) * cosang ** 2)
    amp[0, 0] = 0.0
    amp[k < 2.0 / n] *= 0.3
    spec = amp * (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n)))
    h = np.real(np.fft.ifft2(spec))
    gx = np.real(np.fft.ifft2(spec * 2j * np.pi * kx))
    gy = np.real(np.fft.ifft2(spec * 2j * np.pi * ky))
    sg = np.sqrt((gx ** 2 + gy ** 2).mean() / 2) + 1e-12
    return h / (h.std() + 1e-12), gx / sg, gy / sg


class SeaTextures:
    """Per-video wave layers: (N, N, 3) tables of (height, slope east, slope north), unit std."""

    def __init__(self, seed: int, wind_dir: float):
        rng = np.random.default_rng(seed)
        self.seed = int(seed)
        self.noise: dict = {}
        self.layers = []
        for beta, spread in ((1.6, 0.35), (1.8, 0.5), (2.2, 0.15)):
            h, gx, gy = _spectral_field(rng, TEX_SIZE, beta, wind_dir, spread)
            self.layers.append(np.stack([h, gx, gy], -1).astype(np.float32))
        self.cloud = _spectral_field(rng, 128, 1.9, wind_dir, 0.6)[0].astype(np.float32)
        prof = np.cumsum(rng.normal(size=720))
        prof = np.convolve(np.concatenate([prof[-30:], prof, prof[:30]]), np.ones(15) / 15, "same")[30:-30]
        self.coast_profile = (prof - prof.min()) / (np.ptp(prof) + 1e-9)
        self.coast_mask = _spectral_field(rng, 720, 2.5, 0.0, 1.0)[0][0] > -0.2
        self.corners = [corner_table(t) for t in self.layers]
        self.cloud_corners = corner_table(self.cloud[..., None])


def _wrap(i: np.ndarray, n: int) -> np.ndarray:
    """``i mod n`` (non-negative) of integer indices; a bit mask when ``n`` is a power of two."""
    return i & (n - 1) if n & (n - 1) == 0 else i % n


def _lookup(table, a, b):
    """Nearest-texel lookup in a periodic table (``a`` along columns, ``b`` along rows)."""
    n = table.shape[0]
    i = _wrap(np.floor(a).astype(np.int64), n)
    j = _wrap(np.floor(b).astype(np.int64), n)
    return table[j, i]


def corner_table(table: np.ndarray) -> np.ndarray:
    """(N * N, C, 4) float32 of a periodic (N, N, C) table: per texel and channel its value and
    those of its column, row and diagonal neighbours (wrapping), so that a bilinear lookup is one
    gather."""
    n = table.shape[0]
    right = np.roll(table, -1, axis=1)
    down = np.roll(table, -1, axis=0)
    both = np.roll(down, -1, axis=1)
    return np.ascontiguousarray(np.stack([table, right, down, both], -1).reshape(n * n, table.shape[2], 4),
                                np.float32)


def _lookup_bilinear(table, a, b, corners=None):
    """Bilinear lookup in a periodic (N, N, C) table (``a`` along columns, ``b`` along rows);
    ``corners``: its :func:`corner_table` (computed here when not given)."""
    n = table.shape[0]
    if corners is None:
        corners = corner_table(table)
    fa, fb = np.floor(a), np.floor(b)
    wa = (a - fa).astype(np.float32)
    wb = (b - fb).astype(np.float32)
    q = np.take(corners, _wrap(fb.astype(np.int64), n) * n + _wrap(fa.astype(np.int64), n), axis=0)
    w = np.stack([(1 - wa) * (1 - wb), wa * (1 - wb), (1 - wa) * wb, wa * wb], -1)
    return np.einsum("nck,nk->nc", q, w)


# --- background -------------------------------------------------------------------------------

def _unit(x, y, z):
    """Components of ``(x, y, z) / |(x, y, z)|`` (arrays of one shape)."""
    inv = 1.0 / np.sqrt(x * x + y * y + z * z)
    return x * inv, y * inv, z * inv


def _mix(weights, colours) -> np.ndarray:
    """(N, 3) float32 ``sum_k weights[k] * colours[k]`` of (N,) weights and RGB colours (channel by
    channel: no BLAS call, whose threads only wait on a loaded machine)."""
    out = np.empty((len(weights[0]), 3), np.float32)
    for c in range(3):
        acc = weights[0] * np.float32(colours[0][c])
        for w, col in zip(weights[1:], colours[1:]):
            acc += w * np.float32(col[c])
        out[:, c] = acc
    return out


def render_background(scene: Scene, tex: SeaTextures, frame: int, rng: np.random.Generator):
    """Sea and sky: ``(PIL image, glint map at reduced resolution, foam texture (H, W) in 0..1)``.

    Per pixel of the reduced grid, in float32 and one component array per axis (the colour of a
    pixel is a per-pixel weight vector times a small per-video colour matrix)."""
    W, H, K, s = scene.width, scene.height, scene.K, SEA_SCALE
    cam, sea = scene.cam, scene.sea
    w, h = (W + s - 1) // s, (H + s - 1) // s
    u = (np.arange(w, dtype=np.float32) + 0.5) * s
    v = (np.arange(h, dtype=np.float32) + 0.5) * s
    M = camera_axes(cam.heading[frame], cam.pitch[frame], cam.roll[frame]).astype(np.float32)
    a = ((u - K.cx) / K.fx)[None, :]
    b = ((v - K.cy) / K.fy)[:, None]
    dx, dy, dz = _unit(*(a * M[k, 0] + b * M[k, 1] + M[k, 2] for k in range(3)))     # ray directions, ENU
    t_s = float(cam.timestamp[frame])
    sa, se = np.deg2rad(scene.sun_azimuth), np.deg2rad(scene.sun_elevation)
    sun = np.array([np.cos(se) * np.sin(sa), np.cos(se) * np.cos(sa), np.sin(se)], np.float32)
    zen, hor = sea["sky_zenith"].astype(np.float32), sea["sky_horizon"].astype(np.float32)
    haze = sea["haze"].astype(np.float32)
    strength = sea["sun_strength"]

    def sky_weight(z):
        """Weight of the zenith colour against the horizon's for rays of elevation sine ``z``."""
        return np.clip(np.clip(z, 0, 1) / 0.6, 0, 1) ** 0.6

    out = np.empty((h, w, 3), np.float32)
    below = dz < -1e-4
    alt = float(cam.altitude[frame])
    # sea
    ex, ey, ez = dx[below], dy[below], dz[below]
    tt = alt / (-ez)
    ge = float(cam.east[frame]) + tt * ex
    gn = float(cam.north[frame]) + tt * ey
    dist = tt
    footprint = dist * s / K.fx / np.maximum(-ez, 0.08)
    wd = np.deg2rad(sea["wind_dir"])
    wv = [float(np.sin(wd)), float(np.cos(wd))]
    sx = np.zeros_like(tt)
    sy = np.zeros_like(tt)
    hh = np.zeros_like(tt)
    wind = sea["wind"]
    layers = ((sea["ripple_scale"], 0.10 * wind, 1.2), (sea["ripple_scale"] * 2.37, 0.07 * wind, 1.9),
              (sea["swell_scale"], 0.05, 4.0))
    for i, ((scale, slope, speed), table) in enumerate(zip(layers, tex.layers)):
        off = (wv[0] * speed * t_s, wv[1] * speed * t_s)
        vals = _lookup_bilinear(table, (ge - off[0]) / scale, (gn - off[1]) / scale, tex.corners[i])
        fade = np.clip(1.5 * scale / np.maximum(footprint, 1e-6), 0, 1) ** 1.5
        g = slope * fade          # slope tables have unit standard deviation
        sx += vals[:, 1] * g
        sy += vals[:, 2] * g
        if i == 0:
            crest = vals[:, 0] * fade
        hh += vals[:, 0] * fade
    # the surface normal (-sx, -sy, 1) / |.|, and a smoother one for the reflection (less
    # aliasing at grazing angles than the glint's)
    q = sx * sx + sy * sy
    nz = 1.0 / np.sqrt(q + 1.0)
    nx, ny = -sx * nz, -sy * nz
    sz = 1.0 / np.sqrt(0.25 * q + 1.0)
    cos_i = np.clip(-(ex * (-0.5 * sx * sz) + ey * (-0.5 * sy * sz) + ez * sz), 0.0, 1.0)
    fres = 0.02 + 0.98 * (1 - cos_i) ** 5
    refl_z = ez + 2 * cos_i * sz                        # elevation sine of the reflected ray
    ci = np.clip(-(ex * nx + ey * ny + ez * nz), 0.0, 1.0)
    n_sun = nx * sun[0] + ny * sun[1] + nz * sun[2]
    r_sun = ex * sun[0] + ey * sun[1] + ez * sun[2] + 2 * ci * n_sun     # mirror ray . sun
    lit = 0.95 + 1.6 * strength * (n_sun - sun[2]) + 0.3 * (1 - strength) * (nz - 1) * 10
    water_k = np.clip(lit, 0.5, 1.6) * (1.0 + 0.08 * np.clip(hh, -2.5, 2.5))
    spec = sea["glint"] * strength * np.clip(r_sun, 0, 1) ** sea["shininess"]
    # whitecaps: speckled foam on the highest ripple crests (fine world-fixed noise breaks them up)
    fn = _lookup(tex.layers[1][..., 0], ge / 0.12, gn / 0.12)
    foam = (np.clip((crest - (3.0 - 0.5 * sea["whitecaps"])) / 0.5, 0, 1) * np.clip(fn - 0.8, 0, 1)
            * sea["whitecaps"])
    hz = 1 - np.exp(-dist / sea["haze_dist"])
    # colour = ((water lit (1 - F) + 0.8 sky(reflection) F + glint) (1 - 0.7 foam) + 0.595 foam) (1 - haze)
    #          + haze colour * haze
    keep = (1 - 0.7 * foam) * (1 - hz)
    f_sky = 0.8 * fres * keep
    out[below] = _mix([water_k * (1 - fres) * keep, f_sky, f_sky * sky_weight(refl_z), spec * keep,
                       0.595 * foam * (1 - hz), hz],
                      [sea["water"], hor, zen - hor, (1.0, 0.97, 0.9), (1.0, 1.0, 1.0), haze])
    # world-anchored foam texture for the wakes (0..1)
    foam_tex = np.full((h, w), 0.5, np.float32)
    foam_tex[below] = np.clip(0.55 + 0.35 * fn, 0, 1)
    # sky (only where visible)
    above = ~below
    if above.any():
        ax, ay, az = dx[above], dy[above], dz[above]
        cs = np.clip(ax * sun[0] + ay * sun[1] + az * sun[2], 0, 1)
        halo = strength * (0.5 * cs ** 400 + 0.15 * cs ** 12)
        cz = np.maximum(az, 0.02)
        cl = _lookup_bilinear(tex.cloud[..., None], ax / cz * 25 + t_s * 0.3, ay / cz * 25, tex.cloud_corners)[:, 0]
        cover = np.clip((cl - 0.3) / 1.2, 0, 1) * np.clip((az - 0.02) / 0.12, 0, 1)
        clear = 1 - cover
        out[above] = _mix([clear, clear * sky_weight(az), clear * halo, cover],
                          [hor, zen - hor, (1.0, 1.0, 1.0), (0.92, 0.92, 0.93)])
    if sea.get("coast"):
        az = np.mod(np.rad2deg(np.arctan2(dx, dy)), 360)
        ai = (az * 2).astype(np.int64) % 720
        elev = np.rad2deg(np.arcsin(np.clip(dz, -1, 1)))
        dip = np.rad2deg(np.arctan(alt / sea["coast_dist"]))
        top = 0.15 + 1.6 * tex.coast_profile[ai]
        land = tex.coast_mask[ai] & (elev < top) & (elev > -dip)
        if land.any():
            hzc = 0.85 * (1 - np.exp(-sea["coast_dist"] / (sea["haze_dist"] * 4.0)))
            shade = 0.85 + 0.3 * ((elev[land] - -dip) / (top[land] + dip + 1e-6))
            lc = sea["coast_color"].astype(np.float32) * shade[:, None].astype(np.float32)
            out[land] = lc * (1 - hzc) + haze * hzc
    out *= sea["exposure"]
    # sensor noise: a per-video noise tile at a random offset per frame (cheaper than fresh noise)
    key = (h, w)
    if key not in tex.noise:
        nr = np.random.default_rng(tex.seed + 7)
        tex.noise[key] = nr.normal(0, 1, (h + 32, w + 32, 3)).astype(np.float32)
    oy, ox = (int(x) for x in rng.integers(0, 32, 2))
    out += sea["noise"] * tex.noise[key][oy:oy + h, ox:ox + w]
    img = Image.fromarray(np.clip(out * 255, 0, 255).astype(np.uint8))
    if s != 1:
        img = img.resize((w * s, h * s), Image.BILINEAR).crop((0, 0, W, H))
    glint = np.zeros((h, w), np.float32)
    glint[below] = spec
    ft = Image.fromarray(foam_tex, mode="F")
    if s != 1:
        ft = ft.resize((w * s, h * s), Image.BILINEAR).crop((0, 0, W, H))
    return img, glint, np.asarray(ft)


# --- wakes and shadows ------------------------------------------------------------------------

def _project(P, M, C, K):
    rel = P - C
    pc = rel @ M
    z = pc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uu = K.fx * pc[..., 0] / z + K.cx
        vv = K.fy * pc[..., 1] / z + K.cy
    return uu, vv, z


def draw_wakes_and_shadows(img: Image.Image, scene: Scene, frame: int, M, C, visible_idx, foam_tex=None):
    """Foam wakes of moving boats and sun shadows of all boats, blended onto ``img``."""
    W, H, K = scene.width, scene.height, scene.K
    foam = Image.new("L", (W, H), 0)
    shade = Image.new("L", (W, H), 0)
    df = ImageDraw.Draw(foam)
    dsh = ImageDraw.Draw(shade)
    fps = scene.fps
    step = scene.preroll + frame
    sa, se = np.deg2rad(scene.sun_azimuth), np.deg2rad(scene.sun_elevation)
    sun = np.array([np.cos(se) * np.sin(sa), np.cos(se) * np.cos(sa), np.sin(se)])
    any_foam = any_shade = False
    for bi in visible_idx:
        b = scene.boats[bi]
        L, B = b.mesh.length, b.mesh.beam
        # shadow: hull and superstructure faces projected onto the water along the sun
        if scene.sea["sun_strength"] > 0.5:
            V = boat_world_vertices(scene, bi, step)
            Vs = V - V[:, 2:3] / sun[2] * sun[None, :]
            uu, vv, z = _project(Vs, M, C, K)
            if np.all(z > 0.5):
                F = b.mesh.faces[b.mesh.layers < LAYER_RIG]
                for pts in _face_points(uu, vv, F):
                    dsh.polygon(pts, fill=150)
                any_shade = True
        sp = b.speed[step] if b.speed.size else 0.0
        if sp < 0.4:
            continue
        ages = np.arange(0.0, 6.0 + 1e-9, 0.25)
        steps = np.clip(np.round(step - ages * fps).astype(np.int64), 0, None)
        hd = np.deg2rad(b.heading[steps])
        fwd = np.stack([np.sin(hd), np.cos(hd)], -1)
        left = np.stack([-np.cos(hd), np.sin(hd)], -1)
        pos = np.stack([b.east[steps], b.north[steps]], -1)
        v_at = np.maximum(b.speed[steps], 0.0)
        inten = np.clip(v_at / 8.0, 0.12, 1.0) * np.exp(-ages / 1.6)
        stern = pos - fwd * (L / 2)
        bow = pos + fwd * (L * 0.35)
        half = B * 0.25 + ages * np.minimum(v_at, 8) * 0.04
        arm = 0.35 * ages * np.minimum(v_at, 10) + B * 0.45
        arm_w = 0.15 + 0.01 * ages * np.minimum(v_at, 10)
        bands = [(stern, 0.0, half, 1.0)]
        if sp > 1.5:
            short = ages <= 3.5
            bands += [(bow, arm, arm_w, 0.35 * short), (bow, -arm, arm_w, 0.35 * short)]
        for centre, offs, width, gain in bands:
            a = centre + left * (offs + width)[:, None]
            c = centre + left * (offs - width)[:, None]
            pa = np.concatenate([a, np.zeros((len(a), 1))], 1)
            pc_ = np.concatenate([c, np.zeros((len(c), 1))], 1)
            ua, va, za = _project(pa, M, C, K)
            uc, vc, zc = _project(pc_, M, C, K)
            for j in range(len(ages) - 1, 0, -1):
                if min(za[j], za[j - 1], zc[j], zc[j - 1]) < 1.0:
                    continue
                val = int(255 * (gain[j - 1] if np.ndim(gain) else gain) * inten[j - 1])
                if val < 4:
                    continue
                df.polygon([(ua[j], va[j]), (ua[j - 1], va[j - 1]), (uc[j - 1], vc[j - 1]), (uc[j], vc[j])], fill=val)
                any_foam = True
    if not (any_foam or any_shade):
        return img
    # blend only inside the region the masks touch (pad for the blur), and there only on the
    # pixels a blurred mask reaches (the others would be multiplied by one)
    boxes = [m.getbbox() for m, used in ((shade, any_shade), (foam, any_foam)) if used]
    boxes = [b for b in boxes if b]
    if not boxes:
        return img
    x0 = max(min(b[0] for b in boxes) - 4, 0)
    y0 = max(min(b[1] for b in boxes) - 4, 0)
    x1 = min(max(b[2] for b in boxes) + 4, W)
    y1 = min(max(b[3] for b in boxes) + 4, H)
    box = (x0, y0, x1, y1)
    m_shade = _blurred(shade, box, ImageFilter.BoxBlur(1)) if any_shade else None
    m_foam = _blurred(foam, box, ImageFilter.GaussianBlur(1.5)) if any_foam else None
    touched = np.zeros((y1 - y0, x1 - x0), bool)
    for m in (m_shade, m_foam):
        if m is not None:
            touched |= m > 0
    if not touched.any():
        return img
    region = np.array(img.crop(box))
    px = region[touched].astype(np.float32)
    if m_shade is not None:
        px *= (1 - 0.45 * m_shade[touched] / 255.0)[:, None]
    if m_foam is not None:
        m = m_foam[touched] / 255.0
        if foam_tex is not None:
            m = m * foam_tex[y0:y1, x0:x1][touched]
        m = m[:, None]
        px = px * (1 - 0.8 * m) + 0.8 * m * np.array([225, 232, 235], np.float32)
    region[touched] = np.clip(px, 0, 255).astype(np.uint8)
    img.paste(Image.fromarray(region), (x0, y0))
    return img


def _blurred(mask: Image.Image, box, blur) -> np.ndarray:
    """``mask`` (mode L) blurred by ``blur`` inside ``box``, computed on the padded bounding box of
    its pixels only (the same values: outside it the mask is 0), as (box height, box width) float32."""
    x0, y0, x1, y1 = box
    out = np.zeros((y1 - y0, x1 - x0), np.float32)
    bb = mask.getbbox()
    if bb:
        a0, b0 = max(bb[0] - 4, x0), max(bb[1] - 4, y0)
        a1, b1 = min(bb[2] + 4, x1), min(bb[3] + 4, y1)
        out[b0 - y0:b1 - y0, a0 - x0:a1 - x0] = np.asarray(mask.crop((a0, b0, a1, b1)).filter(blur), np.float32)
    return out


def _face_points(uu, vv, faces) -> list:
    """Per face, the flat ``[x0, y0, x1, y1, ...]`` list of its projected corners (for PIL)."""
    return np.stack([uu[faces], vv[faces]], -1).reshape(len(faces), -1).tolist()


# --- boats ------------------------------------------------------------------------------------

def _shade(mesh: Mesh, R, sun, strength, ambient):
    n = mesh.normals @ R.T
    lam = n @ sun
    lam = np.where(mesh.two_sided, np.abs(lam), np.clip(lam, 0, None))
    sky = 0.15 * np.clip(n[:, 2], 0, 1)
    k = ambient + strength * 0.6 * lam + sky
    return mesh.colors * k[:, None], n


def render_frame(scene: Scene, tex: SeaTextures, frame: int, rng: np.random.Generator):
    """One frame: ``(PIL image, [BoatRender], glint candidates (N, 3) of u, v, strength)``."""
    W, H, K = scene.width, scene.height, scene.K
    cam = scene.cam
    M = camera_axes(cam.heading[frame], cam.pitch[frame], cam.roll[frame])
    C = np.array([cam.east[frame], cam.north[frame], cam.altitude[frame]])
    step = scene.preroll + frame
    img, glint, foam_tex = render_background(scene, tex, frame, rng)

    # which boats are in front of the camera and near the view; order far -> near
    cand = []
    for bi in range(len(scene.boats)):
        V = boat_world_vertices(scene, bi, step)
        uu, vv, z = _project(V, M, C, K)
        if np.any(z < 0.5):
            continue
        ext = np.array([uu.min(), vv.min(), uu.max(), vv.max()])
        if ext[2] < 0 or ext[3] < 0 or ext[0] > W or ext[1] > H:
            continue
        ctr = boat_world_center(scene, bi, step)
        cu, cv, _ = _project(ctr, M, C, K)
        cand.append((float(np.linalg.norm(ctr - C)), bi, V, uu, vv, z, ext, np.array([cu, cv])))
    cand.sort(key=lambda c: -c[0])
    img = draw_wakes_and_shadows(img, scene, frame, M, C, [c[1] for c in cand], foam_tex)

    sa, se = np.deg2rad(scene.sun_azimuth), np.deg2rad(scene.sun_elevation)
    sun = np.array([np.cos(se) * np.sin(sa), np.cos(se) * np.cos(sa), np.sin(se)])
    strength = scene.sea["sun_strength"]
    ambient = 0.5 if strength > 0.5 else 0.8
    owner = np.full((H, W), -1, np.int32)
    results: list[BoatRender] = []
    haze = scene.sea["haze"]
    for k, (dist, bi, V, uu, vv, z, ext, cuv) in enumerate(cand):
        b = scene.boats[bi]
        R = body_rotation(b.heading[step], b.pitch[step], b.roll[step])
        col, nw = _shade(b.mesh, R, sun, strength, ambient)
        hz = 1 - np.exp(-dist / scene.sea["haze_dist"])
        col = (col * (1 - hz) + haze * hz) * scene.sea["exposure"]
        F = b.mesh.faces
        cen = V[F].mean(1)
        facing = ((cen - C) * nw).sum(1) < 0
        vis = facing | b.mesh.two_sided
        depth = np.linalg.norm(cen - C, axis=1)
        order = np.lexsort((-depth, b.mesh.layers))
        order = order[vis[order]]
        x0 = int(np.floor(max(ext[0], 0)))
        y0 = int(np.floor(max(ext[1], 0)))
        x1 = int(np.ceil(min(ext[2], W)))
        y1 = int(np.ceil(min(ext[3], H)))
        if x1 <= x0 or y1 <= y0:
            continue
        size = max(ext[2] - ext[0], ext[3] - ext[1])
        ss = 4 if size < 16 else (2 if size < 250 else 1)
        cw, ch = (x1 - x0) * ss, (y1 - y0) * ss
        crop = img.crop((x0, y0, x1, y1))
        if ss > 1:
            crop = crop.resize((cw, ch), Image.NEAREST)
        mask = Image.new("L", (cw, ch), 0)
        dr = ImageDraw.Draw(crop)
        dm = ImageDraw.Draw(mask)
        pu = (uu - x0) * ss
        pv = (vv - y0) * ss
        rgb = np.clip(col * 255, 0, 255).astype(np.int64)
        fills = [tuple(c) for c in rgb[order].tolist()]
        for pts, fill in zip(_face_points(pu, pv, F[order]), fills):
            dr.polygon(pts, fill=fill)
            dm.polygon(pts, fill=255)
        if ss > 1:
            crop = crop.reduce(ss)
            mask = mask.reduce(ss)
        img.paste(crop, (x0, y0))
        cov = np.asarray(mask)
        sel = cov >= 128
        if not sel.any() and cov.max() > 0:
            sel = cov == cov.max()
        owner[y0:y1, x0:x1][sel] = k
        results.append(BoatRender(bi, ext, int(sel.sum()), 0, dist, cuv))
    if results:
        counts = np.bincount(owner[owner >= 0].ravel(), minlength=len(cand))
        kmap = {c[1]: k for k, c in enumerate(cand)}
        for r in results:
            r.visible = int(counts[kmap[r.index]])
    # glint candidates (for false-positive detections)
    gh, gw = glint.shape
    flat = glint.ravel()
    bright = np.flatnonzero(flat > 0.35)            # the 40 brightest of these (ties: lower index first)
    top = bright[np.argsort(-flat[bright], kind="stable")[:40]]
    gl = np.stack([(top % gw + 0.5) * SEA_SCALE, (top // gw + 0.5) * SEA_SCALE, flat[top]], -1) if top.size else np.zeros((0, 3))
    return img, results, gl
