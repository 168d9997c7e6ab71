"""Click-to-box on CPU: OpenCV GrabCut seeded by the click, with the sea around it as background.

A crop centred on the click is segmented: its outer ring is certain background (open water), a
small disc at the click certain foreground (the boat), the rest undecided. The box is the one of
the foreground's connected part that holds the click. Crops of growing size (x2, up to
``MAX_HALF`` pixels) are tried; the box of the smallest crop that has water all around it and
that the next crop confirms is taken. Pixels, ``[x, y, w, h]`` with ``(x, y)`` the top-left corner, as everywhere in boatbench.

Low contrast and very distant boats fail (the paper notes the same of its SAM click): the tool
then keeps the fallback box (``FALLBACK_HALF`` around the click) for the user to drag.
"""

from __future__ import annotations

import numpy as np

#: Half-sizes of the crops tried, in pixels (the first that holds the whole boat wins).
CROP_HALVES = (16, 32, 64, 128, 256)
MAX_HALF = CROP_HALVES[-1]
#: Half-size of the box returned when no boat is found (the user drags it), pixels.
FALLBACK_HALF = 8
GRABCUT_ITERATIONS = 4
#: Crops larger than this (pixels, longer side) are shrunk to it before GrabCut (its time grows
#: with the pixels; a large boat keeps a box within a few pixels).
MAX_WORK_SIDE = 96
#: Two crop sizes agree on a box when their boxes overlap this much (intersection over union).
AGREE_IOU = 0.8
AGREE_PX = 2.0


def _cv2():
    try:
        import cv2
    except ImportError as exc:           # pragma: no cover - the extra is missing
        from boatbench.errors import InputError

        raise InputError(f"click-to-box needs OpenCV: pip install 'boatbench[annotate]' ({exc})") from None
    return cv2


def _segment(cv2, crop: np.ndarray, cx: int, cy: int, open_edges: tuple[bool, bool, bool, bool]):
    """Foreground mask (bool) of ``crop`` for a click at ``(cx, cy)`` in crop pixels, and the
    number of seed pixels forced to foreground.

    ``open_edges`` (left, top, right, bottom): which crop edges lie inside the image (open water
    seeds); an edge on the image border is left undecided.
    """
    h, w = crop.shape[:2]
    mask = np.full((h, w), cv2.GC_PR_BGD, np.uint8)
    ring = max(2, min(h, w) // 16)
    left, top, right, bottom = open_edges
    if left:
        mask[:, :ring] = cv2.GC_BGD
    if right:
        mask[:, w - ring:] = cv2.GC_BGD
    if top:
        mask[:ring, :] = cv2.GC_BGD
    if bottom:
        mask[h - ring:, :] = cv2.GC_BGD
    yy, xx = np.ogrid[:h, :w]
    r2 = (xx - cx) ** 2 + (yy - cy) ** 2
    probable = max(2.0, min(h, w) / 5.0)
    mask[(r2 <= probable ** 2) & (mask != cv2.GC_BGD)] = cv2.GC_PR_FGD
    sure = r2 <= max(1.0, min(h, w) / 24.0) ** 2
    mask[sure] = cv2.GC_FGD
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    bgr = np.ascontiguousarray(crop[..., ::-1])
    cv2.setRNGSeed(0)                    # GrabCut's k-means start: the same box for the same click
    cv2.grabCut(bgr, mask, None, bgd, fgd, GRABCUT_ITERATIONS, cv2.GC_INIT_WITH_MASK)
    return (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD), int(sure.sum())


def _part_at(cv2, fg: np.ndarray, cx: int, cy: int) -> np.ndarray | None:
    """The connected part of ``fg`` that holds (or is nearest to) the click, as a bool mask."""
    n, labels = cv2.connectedComponents(fg.astype(np.uint8), connectivity=8)
    if n <= 1:
        return None
    lab = labels[cy, cx]
    if lab == 0:
        ys, xs = np.nonzero(labels)
        k = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
        if (xs[k] - cx) ** 2 + (ys[k] - cy) ** 2 > 9:       # nothing within 3 px of the click
            return None
        lab = labels[ys[k], xs[k]]
    return labels == lab


def _box_at(cv2, image: np.ndarray, px: int, py: int, half: int):
    """``(box, roomy)`` from the crop of half-size ``half`` around the click, or None when the crop
    finds nothing beyond the seed or the boat reaches the crop's edge. ``roomy``: the box spans at
    most half the crop, so GrabCut saw water all around it."""
    H, W = image.shape[:2]
    x0, y0 = max(0, px - half), max(0, py - half)
    x1, y1 = min(W, px + half + 1), min(H, py + half + 1)
    if x1 - x0 < 8 or y1 - y0 < 8:
        return None
    open_edges = (x0 > 0, y0 > 0, x1 < W, y1 < H)
    if not any(open_edges):
        return None
    crop = image[y0:y1, x0:x1]
    f = max(1.0, max(x1 - x0, y1 - y0) / MAX_WORK_SIDE)    # large crops are segmented shrunk
    if f > 1:
        crop = cv2.resize(crop, (max(8, round((x1 - x0) / f)), max(8, round((y1 - y0) / f))),
                          interpolation=cv2.INTER_AREA)
    ch, cw = crop.shape[:2]
    sx, sy = (x1 - x0) / cw, (y1 - y0) / ch
    cx, cy = min(cw - 1, int((px - x0) / sx)), min(ch - 1, int((py - y0) / sy))
    fg, seed = _segment(cv2, crop, cx, cy, open_edges)
    part = _part_at(cv2, fg, cx, cy)
    if part is None or part.sum() <= 2 * seed:           # nothing beyond the seed itself
        return None
    ys, xs = np.nonzero(part)
    bx0, by0, bx1, by1 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
    margin = max(2, cw // 16)
    if ((open_edges[0] and bx0 <= margin) or (open_edges[1] and by0 <= margin)
            or (open_edges[2] and bx1 >= cw - margin) or (open_edges[3] and by1 >= ch - margin)):
        return None
    roomy = bool((bx1 - bx0) <= cw / 2 and (by1 - by0) <= ch / 2)
    bx0, bx1, by0, by1 = bx0 * sx, bx1 * sx, by0 * sy, by1 * sy
    box = [round(float(x0 + bx0), 2), round(float(y0 + by0), 2), round(float(bx1 - bx0), 2),
           round(float(by1 - by0), 2)]
    return box, roomy


def _iou(a, b) -> float:
    iw = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = iw * ih
    return inter / max(a[2] * a[3] + b[2] * b[3] - inter, 1e-9)


def _agree(a, b) -> bool:
    """Two boxes of one boat: IoU >= ``AGREE_IOU``, or every edge within ``AGREE_PX`` (small boats)."""
    edges_a = (a[0], a[1], a[0] + a[2], a[1] + a[3])
    edges_b = (b[0], b[1], b[0] + b[2], b[1] + b[3])
    return _iou(a, b) >= AGREE_IOU or max(abs(p - q) for p, q in zip(edges_a, edges_b)) <= AGREE_PX


def click_to_box(image: np.ndarray, x: float, y: float) -> list[float]:
    """Box ``[x, y, w, h]`` (pixels) of the boat under the click ``(x, y)`` in an RGB image.

    A crop's box is taken when the next larger crop agrees with it (:func:`_agree`): a part
    of the boat (a cabin of another colour, the hull cut by a too small crop) grows in the larger
    crop, the whole boat stays the same.
    """
    cv2 = _cv2()
    H, W = image.shape[:2]
    px, py = int(np.clip(np.floor(x), 0, W - 1)), int(np.clip(np.floor(y), 0, H - 1))
    found = [_box_at(cv2, image, px, py, half) for half in CROP_HALVES[:2]]
    k = 0
    while True:
        here, bigger = found[k], found[k + 1]
        if here is not None and here[1] and bigger is not None and _agree(here[0], bigger[0]):
            return here[0]
        if k + 2 >= len(CROP_HALVES):
            break
        found.append(_box_at(cv2, image, px, py, CROP_HALVES[k + 2]))
        k += 1
    for res in reversed(found):                 # no two crops agree: the largest roomy box
        if res is not None and res[1]:
            return res[0]
    for res in reversed(found):
        if res is not None:
            return res[0]
    return fallback_box(x, y, W, H)


def fallback_box(x: float, y: float, width: int, height: int, half: float = FALLBACK_HALF) -> list[float]:
    """A ``2 half`` square around the click, clipped to the image (pixels)."""
    x0, y0 = max(0.0, x - half), max(0.0, y - half)
    x1, y1 = min(float(width), x + half), min(float(height), y + half)
    return [x0, y0, x1 - x0, y1 - y0]
