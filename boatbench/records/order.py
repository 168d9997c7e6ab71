"""Row order of key columns: a stable sort by several integer keys and the rows that repeat a key."""

from __future__ import annotations

import math

import numpy as np

def stable_order(*keys: np.ndarray) -> np.ndarray:
    """The rows in the order of the first key, then the next, ... (stable: ``np.lexsort(keys[::-1])``,
    the same permutation), as one argsort of a packed key where every key is a signed integer
    array and the product of their value ranges is below 2**62; else by ``np.lexsort``."""
    keys = [np.asarray(k) for k in keys]
    if keys[0].size and all(k.dtype.kind == "i" for k in keys):
        spans = [(int(k.min()), int(k.max()) - int(k.min()) + 1) for k in keys]
        if math.prod(w for _, w in spans) < (1 << 62):
            packed = np.zeros(keys[0].shape, np.int64)
            for k, (lo, w) in zip(keys, spans):
                packed *= w
                packed += k.astype(np.int64, copy=False) - lo
            return np.argsort(packed, kind="stable")
    return np.lexsort(keys[::-1])


def repeated_rows(*keys: np.ndarray) -> np.ndarray:
    """Row numbers whose key tuple (one array per key part) already occurred in an earlier row."""
    n = len(keys[0])
    if n < 2:
        return np.zeros(0, np.int64)
    order = stable_order(*keys)             # stable: the first occurrence comes first
    same = np.ones(n - 1, bool)
    for k in keys:
        s = k[order]
        same &= s[1:] == s[:-1]
    return np.sort(order[1:][same])
