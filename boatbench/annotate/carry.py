"""Carry a box to the next frames (proposals the user accepts or corrects at the next keyframe).

The tracker is OpenCV's normalised cross-correlation (``cv2.matchTemplate``, ``TM_CCOEFF_NORMED``)
of the boat's grey-level patch in a window around its last place, the patch renewed at each
confident match. Compared once with OpenCV's ``TrackerMIL`` on a synthetic video, it kept more
boats after 10 frames at a small fraction of the CPU time (docs/annotate.md). Boxes are
``[x, y, w, h]`` in pixels and keep their size; a box under ``MIN_SIDE_PX`` on a side stays put.
"""

from __future__ import annotations

import numpy as np

MIN_SIDE_PX = 4.0
#: Search reach around the last place, as a share of the box's longer side (at least ``MIN_REACH_PX``).
REACH = 0.5
MIN_REACH_PX = 8
#: A match at least this good (correlation) renews the template.
RENEW_SCORE = 0.5


def carry_box(images, bbox) -> list[list[float]]:
    """Boxes in ``images[1:]`` for a boat at ``bbox`` in ``images[0]`` (RGB uint8 arrays)."""
    import cv2

    x, y, w, h = (float(t) for t in bbox)
    if len(images) < 2:
        return []
    if min(w, h) < MIN_SIDE_PX:
        return [[x, y, w, h] for _ in images[1:]]
    grey = [cv2.cvtColor(np.ascontiguousarray(im), cv2.COLOR_RGB2GRAY) for im in images]
    H, W = grey[0].shape
    pw, ph = max(1, int(round(w))), max(1, int(round(h)))
    ox, oy = x - round(x), y - round(y)          # sub-pixel offset kept from the user's box

    def patch(img, px, py):
        px, py = int(np.clip(round(px), 0, W - pw)), int(np.clip(round(py), 0, H - ph))
        return img[py:py + ph, px:px + pw]

    tpl = patch(grey[0], x, y)
    cur = [x, y]
    out = []
    reach = max(MIN_REACH_PX, int(REACH * max(pw, ph)))
    for img in grey[1:]:
        sx0, sy0 = max(0, int(cur[0]) - reach), max(0, int(cur[1]) - reach)
        sx1, sy1 = min(W, int(cur[0]) + pw + reach), min(H, int(cur[1]) + ph + reach)
        win = img[sy0:sy1, sx0:sx1]
        if win.shape[0] >= tpl.shape[0] and win.shape[1] >= tpl.shape[1] and tpl.size:
            score = cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED)
            _, best, _, loc = cv2.minMaxLoc(score)
            if np.isfinite(best):
                cur = [sx0 + loc[0] + ox, sy0 + loc[1] + oy]
                if best >= RENEW_SCORE:
                    tpl = patch(img, cur[0], cur[1])
        out.append([float(cur[0]), float(cur[1]), w, h])
    return out


def carry_tracks(session, frame: int, image_at) -> int:
    """Proposals at ``frame`` for every track that ended before it (at most ``max_gap`` frames back)
    and has no box there: the tracker runs from the track's last keyframe or proposal. ``image_at(row)``
    gives a frame's RGB array. How many tracks were carried."""
    row = session.row_of(frame)
    shown = {b["track"] for b in session.boxes_at(frame)}
    carried = 0
    for t, keys in sorted(session.tracks.items()):
        if t in shown or not keys:
            continue
        last_key = max(keys)
        if last_key > frame:
            continue
        props = {f: b for f, b in session.proposals.get(t, {}).items() if last_key < f < frame}
        start = max(props) if props else last_key
        if frame - start > session.max_gap:
            continue
        start_box = props[start] if props else keys[last_key].bbox
        r0 = session.row_of(start)
        rows = list(range(r0, row + 1))
        boxes = carry_box([image_at(r) for r in rows], start_box)
        session.add_proposals(t, [int(session.frames.frame_index[r]) for r in rows[1:]], boxes)
        carried += 1
    return carried
