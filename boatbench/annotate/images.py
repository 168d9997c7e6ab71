"""Reading a frame for the annotation tool: RGB uint8 arrays, one clear error for a bad file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from boatbench.errors import InputError

#: Largest image the tool opens (pixels), against decompression bombs.
MAX_PIXELS = 80_000_000


def read_rgb(path) -> np.ndarray:
    """The image at ``path`` as an (H, W, 3) uint8 RGB array (raises InputError if unreadable)."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    if not path.exists():
        raise InputError("no such file", file=str(path))
    if not path.is_file():
        raise InputError("expected an image file, got a folder", file=str(path))
    try:
        with Image.open(path) as im:
            if im.width * im.height > MAX_PIXELS:
                raise InputError(f"image of {im.width}x{im.height} pixels is larger than the tool opens "
                                 f"({MAX_PIXELS} pixels)", file=str(path))
            return np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError, ValueError, Image.DecompressionBombError) as exc:
        raise InputError(f"not a readable image ({type(exc).__name__})", file=str(path)) from None


def check_click(x: float, y: float, width: int, height: int, where: str = "--click") -> tuple[float, float]:
    """A click ``(x, y)`` in pixels that lies inside a ``width`` x ``height`` image, else InputError."""
    if not (np.isfinite(x) and np.isfinite(y)):
        raise InputError(f"expected finite pixel coordinates, got {x},{y}", pointer=where)
    if not (0 <= x < width and 0 <= y < height):
        raise InputError(f"click {x:g},{y:g} is outside the image ({width}x{height} pixels)", pointer=where)
    return float(x), float(y)
