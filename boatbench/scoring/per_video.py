"""One helper for "do this to each video's rows": box arrays that hold several videos, one call per video."""

from __future__ import annotations

import numpy as np


def by_video(video, fn, *columns, start: tuple):
    """Apply ``fn(name, *column_rows)`` to each video's rows and put its outputs back in place.

    ``video``: ``(N,)`` video name (or id) per row; ``columns``: ``(N, ...)`` arrays handed to
    ``fn`` cut to one video's rows, in their input order; ``start``: one ``(N, ...)`` array per
    output of ``fn``, the values of rows no call replaces. ``fn`` returns a tuple of that many
    arrays (its rows in the order given), any of which may be ``None``. Returns copies of
    ``start`` with every video's rows replaced; an output that some video gave as ``None`` is
    ``None``. Videos are visited in sorted order of their names.
    """
    video = np.asarray(video)
    outs = [None if s is None else np.array(s, copy=True) for s in start]
    if video.size == 0:
        return tuple(outs)
    names, group = np.unique(video, return_inverse=True)
    order = np.argsort(group.reshape(-1), kind="stable")
    bounds = np.cumsum(np.bincount(group.reshape(-1), minlength=len(names)))[:-1]
    cols = [np.asarray(c) for c in columns]
    for name, rows in zip(names.tolist(), np.split(order, bounds)):
        got = fn(name, *(c[rows] for c in cols))
        if len(got) != len(outs):
            raise ValueError(f"by_video: fn gave {len(got)} outputs, start has {len(outs)}")
        for k, g in enumerate(got):
            if g is None or outs[k] is None:
                outs[k] = None
            else:
                outs[k][rows] = g
    return tuple(outs)
