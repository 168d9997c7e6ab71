"""Draw docs/img/yaw_convention.png: the yaw convention in a top view and in a UAV image.

Both panels are computed with boatbench's own code (angles.yaw_to_heading, camera.ground_to_pixel),
so the figure shows what the code does. Port side is marked red, starboard green (navigation lights).

    python scripts/make_convention_figure.py [--out docs/img/yaw_convention.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from boatbench.angles import yaw_to_heading
from boatbench.camera import Intrinsics, ground_to_pixel

YAWS = (0.0, 90.0, 180.0, 270.0)
# hull outline in the boat frame: x = starboard, y = bow (metres)
HULL = np.array([[0.0, 2.2], [0.8, 0.9], [0.8, -2.0], [-0.8, -2.0], [-0.8, 0.9], [0.0, 2.2]])
PORT, STARBOARD = np.array([-0.8, 0.6]), np.array([0.8, 0.6])


def boat_to_enu(points: np.ndarray, heading_deg: float, centre) -> np.ndarray:
    """Boat-frame points (x starboard, y bow) -> east/north for a compass heading of the bow."""
    h = np.deg2rad(heading_deg)
    fwd = np.array([np.sin(h), np.cos(h)])
    stb = np.array([np.cos(h), -np.sin(h)])
    return np.asarray(centre) + points[..., :1] * stb + points[..., 1:2] * fwd


def main(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cam_heading = 0.0            # the camera looks north
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 5.6))

    # (a) top view: camera at the origin looking north, boats in front of it
    centres = [(-9.0, 14.0), (-3.0, 14.0), (3.0, 14.0), (9.0, 14.0)]
    ax1.add_patch(plt.Polygon([[0, 0], [-7, 22], [7, 22]], closed=True, color="0.9", zorder=0))
    ax1.plot([0], [0], marker="^", ms=14, color="k")
    ax1.annotate("", xy=(0, 5), xytext=(0, 0.6), arrowprops=dict(arrowstyle="->", lw=2))
    ax1.text(0.6, 2.5, "camera looks north\n(camera_heading 0)", fontsize=8)
    for yaw, c in zip(YAWS, centres):
        heading = float(yaw_to_heading(yaw, cam_heading))
        hull = boat_to_enu(HULL, heading, c)
        ax1.fill(hull[:, 0], hull[:, 1], color="tab:blue", alpha=0.35)
        ax1.plot(hull[:, 0], hull[:, 1], color="tab:blue")
        bow = boat_to_enu(np.array([[0.0, 3.6]]), heading, c)[0]
        ax1.annotate("", xy=bow, xytext=c, arrowprops=dict(arrowstyle="->", lw=1.8, color="k"))
        for side, col in ((PORT, "red"), (STARBOARD, "green")):
            p = boat_to_enu(side[None], heading, c)[0]
            ax1.plot(*p, "o", color=col, ms=6)
        ax1.text(c[0], c[1] - 5.2, f"yaw {yaw:.0f}\nheading {heading:.0f}", ha="center", fontsize=9)
    ax1.annotate("N", xy=(-12, 23), xytext=(-12, 19), ha="center",
                 arrowprops=dict(arrowstyle="->", lw=1.5), fontsize=11, fontweight="bold")
    ax1.set_xlim(-14, 14)
    ax1.set_ylim(-2, 25)
    ax1.set_aspect("equal")
    ax1.set_xlabel("east (m)")
    ax1.set_ylabel("north (m)")
    ax1.set_title("(a) top view: heading = (camera_heading + 180 + yaw) mod 360", fontsize=10)

    # (b) the image of a downward-looking UAV camera (pitch 90, gimbal_heading 0)
    K = Intrinsics(800.0, 800.0, 640.0, 360.0)
    alt, pitch = 20.0, 90.0
    spots = [(-11.0, 0.0), (-3.7, 0.0), (3.7, 0.0), (11.0, 0.0)]
    for yaw, c in zip(YAWS, spots):
        heading = float(yaw_to_heading(yaw, cam_heading))
        hull = boat_to_enu(HULL * 1.4, heading, c)
        u, v, _ = ground_to_pixel(hull[:, 0], hull[:, 1], K, alt, pitch, cam_heading)
        ax2.fill(u, v, color="tab:blue", alpha=0.35)
        ax2.plot(u, v, color="tab:blue")
        cu, cv, _ = ground_to_pixel(c[0], c[1], K, alt, pitch, cam_heading)
        tip = boat_to_enu(np.array([[0.0, 4.0]]), heading, c)[0]
        tu, tv, _ = ground_to_pixel(tip[0], tip[1], K, alt, pitch, cam_heading)
        ax2.annotate("", xy=(tu, tv), xytext=(cu, cv), arrowprops=dict(arrowstyle="->", lw=1.8, color="k"))
        for side, col in ((PORT, "red"), (STARBOARD, "green")):
            p = boat_to_enu(side[None] * 1.4, heading, c)[0]
            pu, pv, _ = ground_to_pixel(p[0], p[1], K, alt, pitch, cam_heading)
            ax2.plot(pu, pv, "o", color=col, ms=6)
        ax2.text(cu, cv + 215, f"yaw {yaw:.0f}", ha="center", fontsize=9)
    ax2.text(640, 60, "image top = north (gimbal_heading 0)", ha="center", fontsize=8)
    ax2.set_xlim(0, 1280)
    ax2.set_ylim(720, 0)               # v grows downwards
    ax2.set_aspect("equal")
    ax2.set_xlabel("u (px)")
    ax2.set_ylabel("v (px)")
    ax2.set_title("(b) nadir UAV image: yaw 0 bow down, 90 left, 180 up, 270 right", fontsize=10)
    fig.text(0.5, 0.01, "red dot = port (left) side, green dot = starboard; arrow = bow", ha="center", fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "img" / "yaw_convention.png")
    main(ap.parse_args().out)
