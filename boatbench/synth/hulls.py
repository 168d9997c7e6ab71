"""Low-polygon 3D boat models for the synthetic benchmark.

Body frame, metres: ``x`` forward (bow at ``+length/2``), ``y`` to port (left), ``z`` up, the
waterline at ``z = 0`` and the hull's midship at the origin. Only the part above the water is
modelled. A :class:`Mesh` is a flat list of planar polygons (3 or 4 corners, counter-clockwise
seen from outside, so the right-hand normal points out), each with an RGB colour and a layer:
layers are drawn in increasing order (hull, deck, superstructure, rig), faces within a layer
far to near, which is a correct painter's order for these shapes.

Hull types (``HULL_TYPES``): ``motorboat`` (cabin cruiser), ``sailboat`` (mast and sails),
``dinghy`` (open rowing boat with a transom), ``rib`` (grey tubes, centre console), ``canoe``
(double-ended, bow and stern nearly alike) and ``ferry`` (large double-ended vessel with a
central bridge; also nearly symmetric). Canoe and ferry are the near-symmetric hulls on which
single-image yaw estimators flip by 180 degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HULL_TYPES = ("motorboat", "sailboat", "dinghy", "rib", "canoe", "ferry")
#: Types whose bow and stern look almost the same from a distance.
SYMMETRIC_TYPES = ("canoe", "ferry")

LAYER_HULL, LAYER_DECK, LAYER_SUPER, LAYER_RIG = 0, 1, 2, 3


@dataclass
class Mesh:
    """Polygons of one boat. ``faces`` index ``vertices``; triangles repeat their last corner."""

    hull_type: str
    length: float                # m, overall
    beam: float                  # m
    height: float                # m, highest point above the waterline
    vertices: np.ndarray         # (V, 3) float64, body frame
    faces: np.ndarray            # (F, 4) int64
    colors: np.ndarray           # (F, 3) float64 in 0..1
    layers: np.ndarray           # (F,) int64
    two_sided: np.ndarray        # (F,) bool (sails, thin plates): never culled
    normals: np.ndarray          # (F, 3) float64, unit, body frame

    @property
    def center(self) -> np.ndarray:
        """Centre of the model's 3D bounding box (body frame, m)."""
        return (self.vertices.min(0) + self.vertices.max(0)) / 2.0


class _Builder:
    def __init__(self):
        self.verts: list[np.ndarray] = []
        self.faces: list[list[int]] = []
        self.colors: list = []
        self.layers: list[int] = []
        self.two: list[bool] = []
        self.n = 0

    def poly(self, pts, color, layer, two_sided=False, out=None):
        """Add a polygon; with ``out`` given, its winding is flipped so the normal points along ``out``."""
        pts = np.asarray(pts, dtype=np.float64)
        k = len(pts)
        if out is not None and k >= 3:
            nrm = np.cross(pts[min(2, k - 1)] - pts[0], pts[-1] - pts[1]) if k == 4 else np.cross(pts[1] - pts[0], pts[2] - pts[0])
            if float(np.dot(nrm, out)) < 0:
                pts = pts[::-1]
        if k > 4:     # fan into quads/triangles
            for i in range(1, k - 1, 2):
                sub = [pts[0], pts[i], pts[i + 1]] + ([pts[i + 2]] if i + 2 < k else [])
                self.poly(sub, color, layer, two_sided)
            return
        idx = list(range(self.n, self.n + k))
        self.verts.append(pts)
        self.n += k
        if k == 3:
            idx.append(idx[-1])
        self.faces.append(idx)
        self.colors.append(np.asarray(color, dtype=np.float64))
        self.layers.append(layer)
        self.two.append(two_sided)

    def box(self, x0, x1, y0, y1, z0, z1, color, layer, top=None, front=None, taper=0.0):
        """Axis-aligned box (optionally the top narrowed by ``taper`` m on each side)."""
        t = taper
        c = np.asarray(color, dtype=np.float64)
        top = c if top is None else top
        b = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0)]
        u = [(x0 + t, y0 + t, z1), (x1 - t, y0 + t, z1), (x1 - t, y1 - t, z1), (x0 + t, y1 - t, z1)]
        self.poly(u, top, layer)                                     # top (normal +z)
        self.poly([b[0], b[1], u[1], u[0]], c * 0.97, layer)         # starboard side (-y)
        self.poly([b[2], b[3], u[3], u[2]], c * 0.97, layer)         # port side (+y)
        self.poly([b[1], b[2], u[2], u[1]], c if front is None else front, layer)   # front (+x)
        self.poly([b[3], b[0], u[0], u[3]], c * 0.95, layer)         # back (-x)

    def build(self, hull_type, length, beam) -> Mesh:
        V = np.concatenate(self.verts, 0)
        F = np.asarray(self.faces, dtype=np.int64)
        a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
        nrm = np.cross(b - a, c - a)
        # quads: use the diagonal cross product, robust for slightly non-planar quads
        d = V[F[:, 3]]
        nq = np.cross(c - a, d - b)
        is_quad = F[:, 3] != F[:, 2]
        nrm = np.where(is_quad[:, None], nq, nrm)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        return Mesh(hull_type, float(length), float(beam), float(V[:, 2].max()), V, F,
                    np.clip(np.asarray(self.colors), 0, 1), np.asarray(self.layers, dtype=np.int64),
                    np.asarray(self.two, dtype=bool), nrm)


def _hull(bld: _Builder, L, B, sheer, beam_fn, hull_color, deck_color, stripe_color=None,
          n=10, open_interior=None, flare=0.82):
    """Hull sides, transom/stem and deck from a half-beam profile ``beam_fn(s)``, s: 0 stern -> 1 bow.

    ``sheer(s)`` is the gunwale height above the waterline (m). The waterline is ``flare`` times
    narrower than the gunwale. Returns the gunwale outline (port side, stern to bow).
    """
    s = np.linspace(0.0, 1.0, n + 1)
    x = -L / 2 + s * L
    bw = np.maximum(beam_fn(s) * B / 2, 0.0)
    zg = sheer(s)
    wl = bw * flare
    for i in range(n):
        x0, x1 = x[i], x[i + 1]
        for side in (1, -1):
            lo0, lo1 = np.array([x0, side * wl[i], 0.0]), np.array([x1, side * wl[i + 1], 0.0])
            hi0, hi1 = np.array([x0, side * bw[i], zg[i]]), np.array([x1, side * bw[i + 1], zg[i + 1]])
            out = (0.0, float(side), 0.0)
            if stripe_color is not None:     # a coloured band below the gunwale
                f = 0.7
                m0, m1 = lo0 + f * (hi0 - lo0), lo1 + f * (hi1 - lo1)
                bld.poly([lo0, lo1, m1, m0], hull_color, LAYER_HULL, out=out)
                bld.poly([m0, m1, hi1, hi0], stripe_color, LAYER_HULL, out=out)
            else:
                bld.poly([lo0, lo1, hi1, hi0], hull_color, LAYER_HULL, out=out)
    # ends: a transom where the profile is wide at an end
    for end, sgn in ((0, -1.0), (n, 1.0)):
        if bw[end] > 0.02:
            xe = x[end]
            p = [(xe, -wl[end], 0.0), (xe, wl[end], 0.0), (xe, bw[end], zg[end]), (xe, -bw[end], zg[end])]
            bld.poly(p, np.asarray(hull_color) * 0.9, LAYER_HULL, out=(sgn, 0.0, 0.0))
    # deck (or the open interior) as quads between port and starboard gunwales
    dc = deck_color if open_interior is None else open_interior
    for i in range(n):
        p = [(x[i], -bw[i], zg[i]), (x[i + 1], -bw[i + 1], zg[i + 1]),
             (x[i + 1], bw[i + 1], zg[i + 1]), (x[i], bw[i], zg[i])]
        bld.poly(p, dc, LAYER_DECK, out=(0.0, 0.0, 1.0))
    return x, bw, zg


def make_hull(hull_type: str, rng: np.random.Generator) -> Mesh:
    """A random instance of ``hull_type`` (dimensions and colours drawn from ``rng``)."""
    u = rng.uniform
    white = np.array([0.93, 0.93, 0.92])
    palette = [white, white, white, np.array([0.15, 0.2, 0.35]), np.array([0.55, 0.1, 0.1]),
               np.array([0.5, 0.53, 0.55]), np.array([0.12, 0.3, 0.2]), np.array([0.25, 0.35, 0.45])]
    hull_color = palette[rng.integers(len(palette))] * u(0.85, 1.0)
    bld = _Builder()
    if hull_type == "motorboat":
        L = u(6.0, 12.0)
        B = L * u(0.32, 0.38)
        beam_fn = lambda s: np.where(s < 0.45, 0.88 + 0.12 * s / 0.45,
                                     np.sqrt(np.clip(1 - ((s - 0.45) / 0.55) ** 2, 0, 1)))
        fb = 0.09 * L
        sheer = lambda s: fb * (1.0 + 0.35 * s ** 2)
        stripe = palette[rng.integers(3, len(palette))] if rng.random() < 0.5 else None
        _hull(bld, L, B, sheer, beam_fn, hull_color, np.array([0.85, 0.84, 0.8]), stripe_color=stripe)
        cab_x0, cab_x1 = -0.12 * L, 0.22 * L
        w = 0.34 * B
        z0 = fb * 1.05
        glass = np.array([0.12, 0.16, 0.2])
        bld.box(cab_x0, cab_x1, -w, w, z0, z0 + 0.11 * L, white * 0.97, LAYER_SUPER, front=glass, taper=0.06 * L * 0.3)
        bld.box(-0.5 * L, -0.5 * L + 0.35, -0.2, 0.2, 0.0, fb * 1.1, np.array([0.1, 0.1, 0.1]), LAYER_SUPER)
    elif hull_type == "sailboat":
        L = u(7.0, 14.0)
        B = L * u(0.3, 0.34)
        beam_fn = lambda s: np.where(s < 0.4, 0.7 + 0.3 * s / 0.4,
                                     np.sqrt(np.clip(1 - ((s - 0.4) / 0.6) ** 2, 0, 1)))
        fb = 0.08 * L
        sheer = lambda s: fb * (1.0 + 0.25 * s ** 2)
        _hull(bld, L, B, sheer, beam_fn, hull_color, np.array([0.8, 0.72, 0.55]))
        bld.box(-0.15 * L, 0.12 * L, -0.28 * B, 0.28 * B, fb, fb + 0.06 * L, white * 0.95, LAYER_SUPER,
                front=np.array([0.2, 0.22, 0.25]), taper=0.05)
        mx = 0.12 * L
        mh = L * u(1.1, 1.4)
        mw = 0.08 + 0.01 * L
        bld.box(mx - mw, mx + mw, -mw, mw, fb, fb + mh, np.array([0.75, 0.75, 0.75]), LAYER_RIG)
        if rng.random() < 0.75:      # sails up, boom swung out by a random angle
            ang = np.deg2rad(u(-35, 35))
            boom = 0.55 * L
            bx, by = mx - boom * np.cos(ang), boom * np.sin(ang)
            sail = np.array([0.97, 0.97, 0.95]) * u(0.9, 1.0)
            zb = fb + 0.12 * L
            bld.poly([(mx, 0, zb), (bx, by, zb), (mx, 0, fb + mh * 0.95)], sail, LAYER_RIG, two_sided=True)
            jx = 0.5 * L
            jang = ang * 0.6
            bld.poly([(jx, 0, fb + 0.05 * L), (mx - 0.1 * L * np.cos(jang), 0.25 * L * np.sin(jang), fb + 0.08 * L),
                      (mx, 0, fb + mh * 0.8)], sail, LAYER_RIG, two_sided=True)
    elif hull_type == "dinghy":
        L = u(3.0, 5.0)
        B = L * u(0.36, 0.42)
        beam_fn = lambda s: np.where(s < 0.5, 0.72 + 0.28 * s / 0.5,
                                     np.sqrt(np.clip(1 - ((s - 0.5) / 0.5) ** 2, 0, 1)) * 0.98 + 0.02)
        fb = 0.14 * L
        sheer = lambda s: fb * (1.0 + 0.4 * s ** 2)
        wood = np.array([0.55, 0.4, 0.25]) * u(0.8, 1.1)
        inner = wood if rng.random() < 0.5 else hull_color * 0.75
        _hull(bld, L, B, sheer, beam_fn, hull_color, inner, open_interior=inner * 0.85)
        for xs in (-0.3 * L, 0.05 * L):        # thwarts
            bld.box(xs - 0.12, xs + 0.12, -0.45 * B, 0.45 * B, fb * 0.9, fb * 1.12, wood, LAYER_SUPER)
        if rng.random() < 0.5:                  # outboard motor
            bld.box(-0.5 * L - 0.3, -0.5 * L + 0.05, -0.15, 0.15, 0.0, fb * 1.5, np.array([0.15, 0.15, 0.15]), LAYER_SUPER)
    elif hull_type == "rib":
        L = u(5.0, 9.0)
        B = L * u(0.38, 0.42)
        beam_fn = lambda s: np.where(s < 0.55, 1.0, np.sqrt(np.clip(1 - ((s - 0.55) / 0.45) ** 2, 0, 1)) * 0.97 + 0.03)
        fb = 0.08 * L
        sheer = lambda s: fb * (1.0 + 0.5 * s ** 2)
        tube = np.array([0.25, 0.26, 0.27]) if rng.random() < 0.6 else np.array([0.85, 0.35, 0.08])
        _hull(bld, L, B, sheer, beam_fn, tube, tube, open_interior=np.array([0.35, 0.35, 0.33]), flare=0.9)
        bld.box(-0.05 * L, 0.12 * L, -0.18 * B, 0.18 * B, fb * 0.6, fb * 0.6 + 1.0, np.array([0.8, 0.8, 0.8]),
                LAYER_SUPER, front=np.array([0.15, 0.17, 0.2]))
        bld.box(-0.5 * L - 0.4, -0.5 * L + 0.1, -0.25, 0.25, 0.0, fb * 1.6, np.array([0.1, 0.1, 0.1]), LAYER_SUPER)
    elif hull_type == "canoe":
        L = u(4.0, 6.0)
        B = L * u(0.15, 0.2)
        beam_fn = lambda s: np.sin(np.pi * s) ** 0.7
        fb = 0.06 * L
        sheer = lambda s: fb * (1.0 + 0.6 * (2 * s - 1) ** 4)
        colors = [np.array([0.9, 0.75, 0.1]), np.array([0.85, 0.2, 0.1]), np.array([0.1, 0.45, 0.2]),
                  np.array([0.2, 0.35, 0.7]), white, np.array([0.6, 0.45, 0.3])]
        c = colors[rng.integers(len(colors))] * u(0.85, 1.0)
        kayak = rng.random() < 0.5
        _hull(bld, L, B, sheer, beam_fn, c, c * 0.95, n=12, open_interior=None if kayak else c * 0.6)
        if kayak:   # cockpit, only slightly aft of midship
            bld.box(-0.12 * L, 0.06 * L, -0.3 * B, 0.3 * B, fb, fb + 0.05, np.array([0.08, 0.08, 0.08]), LAYER_SUPER)
        else:
            for xs in (-0.3 * L, 0.3 * L):
                bld.box(xs - 0.08, xs + 0.08, -0.4 * B, 0.4 * B, fb * 0.85, fb * 1.0, c * 0.7, LAYER_SUPER)
        # a paddler's upper body (centred) makes the boat look like an occupied canoe/kayak
        bld.box(-0.04 * L - 0.2, -0.04 * L + 0.2, -0.22, 0.22, fb, fb + 0.7, np.array([0.2, 0.2, 0.25]) * u(0.6, 1.6),
                LAYER_SUPER, top=np.array([0.8, 0.6, 0.45]))
    elif hull_type == "ferry":
        L = u(20.0, 40.0)
        B = L * u(0.25, 0.3)
        beam_fn = lambda s: np.clip(1.0 - (np.abs(2 * s - 1) ** 3) * 0.6, 0, 1)
        fb = 0.06 * L
        sheer = lambda s: fb * (1.0 + 0.15 * (2 * s - 1) ** 2)
        c = [white, np.array([0.9, 0.85, 0.2]), np.array([0.2, 0.3, 0.5])][rng.integers(3)]
        _hull(bld, L, B, sheer, beam_fn, c * u(0.85, 1.0), np.array([0.45, 0.45, 0.47]),
              stripe_color=np.array([0.1, 0.2, 0.4]) if rng.random() < 0.5 else None, n=8)
        w = 0.4 * B
        bld.box(-0.3 * L, 0.3 * L, -w, w, fb, fb + 0.08 * L, white * 0.95, LAYER_SUPER,
                front=np.array([0.2, 0.25, 0.3]))
        # bridge slightly off centre: the only cue that breaks the symmetry
        off = 0.04 * L
        bld.box(off - 0.06 * L, off + 0.06 * L, -0.3 * B, 0.3 * B, fb + 0.08 * L, fb + 0.13 * L, white, LAYER_SUPER,
                front=np.array([0.15, 0.2, 0.25]))
    else:
        raise ValueError(f"unknown hull type {hull_type!r}")
    return bld.build(hull_type, L, B)
