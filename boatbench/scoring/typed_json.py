"""Fast path for well-formed submission JSON: typed decoding straight into columns (msgspec).

Turning half a million prediction objects into Python dicts and then into columns costs about a
second. When the file is a plain, well-formed submission, ``msgspec`` decodes the rows into
typed structs in C (checking JSON syntax, the key set and every value's type on the way) and the
columns are read off those. Anything it does not accept exactly (an unknown key, a missing
required key, a ``null``, an integral float where an integer belongs, a byte-order mark, a
number out of range, any syntax error...) makes :func:`decode` return None, and the general
path (orjson + column-wise checks, :mod:`boatbench.scoring.submission`) reads the file and
reports or accepts it as always. So the fast path changes no result and no message.

msgspec's JSON grammar is the same strict RFC 8259 as orjson's (NaN/Infinity, trailing commas,
invalid UTF-8, lone surrogates and control characters are refused by both; for duplicate keys
the last one wins in both), and both parse numbers correctly rounded.
"""

from __future__ import annotations

import itertools
import math
import operator
from functools import lru_cache

import numpy as np
import orjson

try:
    import msgspec
    from msgspec import UNSET, Raw, Struct, UnsetType
except ImportError:      # the general path reads every submission then
    msgspec = None

_ENVELOPE_KEYS = ("dataset", "split", "task", "method", "yaw_bins")

if msgspec is not None:
    class _Envelope(Struct, forbid_unknown_fields=True, gc=False):
        predictions: Raw
        dataset: Raw | UnsetType = UNSET
        split: Raw | UnsetType = UNSET
        task: Raw | UnsetType = UNSET
        method: Raw | UnsetType = UNSET
        yaw_bins: Raw | UnsetType = UNSET

    class _TrackingRow(Struct, forbid_unknown_fields=True, gc=False):
        video: str
        frame: int
        track_id: int
        bbox: tuple[float, float, float, float]
        score: float | UnsetType = UNSET
        yaw: float | UnsetType = UNSET
        yaw_probs: list[float] | UnsetType = UNSET

    class _YawRow(Struct, forbid_unknown_fields=True, gc=False):
        yaw: float
        annotation_id: int | UnsetType = UNSET
        video: str | UnsetType = UNSET
        frame: int | UnsetType = UNSET
        track_id: int | UnsetType = UNSET
        yaw_probs: list[float] | UnsetType = UNSET
        elevation: float | UnsetType = UNSET
        theta: float | UnsetType = UNSET
        score: float | UnsetType = UNSET


@lru_cache(maxsize=1)
def _types():
    """(envelope decoder, {task: rows decoder}, UNSET, error class), or None without msgspec."""
    if msgspec is None:
        return None
    rows = {"tracking": msgspec.json.Decoder(list[_TrackingRow]), "yaw": msgspec.json.Decoder(list[_YawRow])}
    return msgspec.json.Decoder(_Envelope), rows, UNSET, msgspec.MsgspecError


def decode(data: bytes):
    """``(envelope dict, task, columns dict, n)`` of a well-formed submission, or None.

    ``envelope``: the top-level keys other than predictions, as orjson reads them (in the
    order of the fields above). ``columns``: per prediction key present in some row, the values
    as :func:`boatbench.scoring.submission.columns_from_rows` would set them (numpy arrays, or a
    list of str for ``video``), plus ``has_ann`` for task yaw.
    """
    types = _types()
    if types is None or data[:3] == b"\xef\xbb\xbf":
        return None
    env_dec, row_decs, UNSET, Error = types
    try:
        env = env_dec.decode(data)
        envelope = {k: orjson.loads(bytes(getattr(env, k))) for k in _ENVELOPE_KEYS if getattr(env, k) is not UNSET}
        task = envelope.get("task")
        if task not in row_decs:
            return None
        rows = row_decs[task].decode(env.predictions)
        del env
        cols = _columns(rows, task, envelope.get("yaw_bins"), UNSET)
    except (Error, orjson.JSONDecodeError, OverflowError, ValueError, TypeError, RecursionError):
        return None                     # e.g. nesting too deep for msgspec: the general path reports it
    if cols is None:
        return None
    return envelope, task, cols, len(rows)


_NUMBER = {"tracking": ("score", "yaw"), "yaw": ("yaw", "elevation", "theta", "score")}
_INTEGER = {"tracking": ("frame", "track_id"), "yaw": ("annotation_id", "frame", "track_id")}


def _columns(rows, task, yaw_bins, UNSET):
    n = len(rows)
    out: dict = {}

    def values(key):
        v = list(map(operator.attrgetter(key), rows))
        return v, operator.countOf(v, UNSET)     # UNSET compares equal to nothing but itself

    def present(v):
        """Which rows carry the key whose values are ``v``."""
        return np.fromiter(map(operator.is_not, v, itertools.repeat(UNSET)), bool, count=n)

    for k in _NUMBER[task]:
        v, absent = values(k)
        if absent == n:
            continue
        out[k] = (np.fromiter(v, np.float64, count=n) if not absent
                  else np.array([math.nan if x is UNSET else x for x in v], dtype=np.float64))
    for k in _INTEGER[task]:
        v, absent = values(k)
        if absent == n:
            if k == "annotation_id":
                out["has_ann"] = np.zeros(n, bool)
            continue
        out[k] = (np.fromiter(v, np.int64, count=n) if not absent
                  else np.array([-1 if x is UNSET else x for x in v], dtype=np.int64))
        if k == "annotation_id":
            out["has_ann"] = present(v)
    v, absent = values("video")
    if absent < n:
        out["video"] = v if not absent else [None if x is UNSET else x for x in v]
    if task == "tracking":
        out["bbox"] = np.fromiter(itertools.chain.from_iterable(map(operator.attrgetter("bbox"), rows)),
                                  np.float64, count=4 * n).reshape(n, 4)
    else:
        # the schema's anyOf: an annotation id, or all of video, frame and track_id
        keyed = present(v) if absent else np.ones(n, bool)           # v: the video values
        for k in ("frame", "track_id"):
            keyed &= present(map(operator.attrgetter(k), rows)) if k in out else False
        has_ann = out.get("has_ann", np.zeros(n, bool))
        if not np.all(has_ann | keyed):
            return None
    probs, absent = values("yaw_probs")
    if absent < n:
        if yaw_bins is None or type(yaw_bins) is not int:
            return None
        if absent:
            idx = np.flatnonzero(present(probs))
            sel = [probs[i] for i in idx]
        else:
            idx, sel = None, probs
        if set(map(len, sel)) != {yaw_bins}:
            return None
        arr = np.fromiter(itertools.chain.from_iterable(sel), np.float64, count=len(sel) * yaw_bins)
        arr = arr.reshape(len(sel), yaw_bins)
        if idx is not None:
            full = np.full((n, yaw_bins), np.nan)
            full[idx] = arr
            arr = full
        out["yaw_probs"] = arr
    return out
