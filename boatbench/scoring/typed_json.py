"""Typed decoding of a well-formed submission JSON straight into columns (msgspec).

Turning half a million prediction objects into Python dicts and then into columns costs about a
second. msgspec decodes the whole document in one pass: the envelope's keys as raw JSON (each then
read by orjson) and the rows into the structs that :mod:`boatbench.records` builds from its
records, for the keys the first rows carry (checking JSON syntax, the key set and every value's
type in C); the per-key values go through the records' one column checker, as on the general path.
The rows are decoded as the task the file is tried for first (a tracking row is refused by the yaw
struct and the other way round at the first row, so a wrong try costs nothing); the envelope's
``task`` must then name it. Anything the typed decoder does not take exactly (an unknown key, a
missing required key, a ``null``, an integral float where an integer belongs, a byte-order mark, a
number out of range, a syntax error...) makes :func:`decode` return None; the general path
(orjson, the same records and checker, :mod:`boatbench.scoring.submission`) then reads the file
and reports it.

msgspec's JSON grammar is the same strict RFC 8259 as orjson's (NaN/Infinity, trailing commas,
invalid UTF-8, lone surrogates and control characters are refused by both; for duplicate keys
the last one wins in both), and both parse numbers correctly rounded.
"""

from __future__ import annotations

from functools import lru_cache

import msgspec
import orjson

from boatbench.errors import InputError
from boatbench.records import ABSENT, PREDICTION, SUBMISSION, TASKS, Columns, check_envelope, decode_typed

#: The envelope's keys other than predictions, each kept as raw JSON.
_ENVELOPE_KEYS = tuple(k.name for k in SUBMISSION.keys if k.name != "predictions")


@lru_cache(maxsize=None)
def _decoder(structs: tuple):
    """The document decoder whose predictions are rows of ``structs[0]``."""
    fields = [("predictions", list[structs[0]])] + [(k, msgspec.Raw | msgspec.UnsetType, ABSENT) for k in _ENVELOPE_KEYS]
    return msgspec.json.Decoder(msgspec.defstruct("_submission", fields, kw_only=True, forbid_unknown_fields=True,
                                                  gc=False))


def _task_order(data: bytes) -> list:
    return sorted(TASKS, key=lambda t: b'"task":"%s"' % t.encode() not in data[:4096])   # the likely task first


def _envelope(raw: dict) -> dict | None:
    """The envelope's keys read by orjson from their raw JSON, checked; None where the general path must say why."""
    try:
        envelope = {k: orjson.loads(raw[k]) for k in _ENVELOPE_KEYS if k in raw}
        check_envelope(dict(envelope, predictions=[]), SUBMISSION, "")
    except (orjson.JSONDecodeError, InputError, RecursionError, ValueError):
        return None                 # e.g. nesting too deep: the general path reports it
    return envelope


def decode(data: bytes) -> tuple[dict, Columns] | None:
    """``(envelope, columns)`` of a well-formed submission, or None (the general path reads it).

    ``envelope``: the top-level keys other than predictions, as orjson reads them; ``columns``: the
    prediction record's checked columns, exactly as the general path builds them.
    """
    if data[:3] == b"\xef\xbb\xbf":
        return None
    for task in _task_order(data):
        record = PREDICTION[task]
        doc = decode_typed(data, _decoder, ((record, b'"predictions"'),))
        if doc is None:
            continue
        envelope = _envelope({k: bytes(getattr(doc, k)) for k in _ENVELOPE_KEYS if getattr(doc, k) is not ABSENT})
        if envelope is None:
            return None
        if envelope["task"] != task:
            continue
        cols = record.struct_columns(doc.predictions, context={"yaw_bins": envelope.get("yaw_bins")})
        return None if cols is None else (envelope, cols)
    return None
