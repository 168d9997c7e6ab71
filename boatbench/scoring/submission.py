"""Reading a submission: size limit, strict JSON, the envelope and the rows, through the records.

A submission is a JSON file (docs/evaluation.md, Submission formats) or, for task ``tracking``, a
zip of MOTChallenge text files (:mod:`boatbench.scoring.mot_zip`). The envelope and the prediction
rows are described once, in :mod:`boatbench.records` (``SUBMISSION``, ``YAW_PREDICTION``,
``TRACKING_PREDICTION``), from which ``schemas/submission.schema.json`` is generated; the rows are
checked column-wise by the records' one checker (one pass per key over the rows, numpy for the
numbers), so a million rows take about a second. A well-formed file is decoded typed
(:mod:`boatbench.scoring.typed_json`) into the same per-key values, which the same checker turns
into columns. Consistency with the ground truth is :mod:`boatbench.scoring.validation`.

JSON rules: UTF-8 (a UTF-8 byte-order mark is accepted with a warning; UTF-16/32 is refused);
``NaN``/``Infinity`` tokens, trailing commas and numbers beyond float range are refused (orjson);
nesting deeper than 1024 levels is refused; for duplicate keys the last one wins.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from boatbench import userfile
from boatbench.errors import InputError, describe_value
from boatbench.hashing import Hasher, sha256_hex
from boatbench.records import PREDICTION, SUBMISSION, TASKS, Columns, check_envelope
from boatbench.scoring import typed_json
from boatbench.scoring.mot_zip import read_mot_zip
from boatbench.scoring.submission_model import Submission
from boatbench.userfile import parse_json

DEFAULT_MAX_BYTES = 1 << 30
__all__ = ["DEFAULT_MAX_BYTES", "TASKS", "Submission", "columns_from_rows", "load_submission", "parse_json",
           "read_bytes"]


# --- reading ----------------------------------------------------------------------------------------

def read_bytes(source, *, max_bytes: int = DEFAULT_MAX_BYTES, name: str | None = None) -> tuple[bytes, str]:
    """The submission's bytes and a display name; refuses files larger than ``max_bytes``."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        data = bytes(source)
        name = name or "<submission>"
    else:
        path = Path(source)
        name = name or path.name
        data = userfile.read_bytes(path, what="a submission file (.json or .zip)", max_bytes=max_bytes,
                                   limit_hint=" (--max-bytes)")
    if len(data) > max_bytes:
        raise InputError(f"submission is {len(data)} bytes, more than the limit of {max_bytes} (--max-bytes)",
                         file=name)
    return data, name


def load_submission(source, *, max_bytes: int = DEFAULT_MAX_BYTES, dataset: str | None = None,
                    split: str | None = None, name: str | None = None) -> Submission:
    """Read, parse and check the form of a submission (path or bytes). Raises :class:`InputError`.

    ``dataset``/``split`` are needed for a MOTChallenge zip (it names neither).
    """
    data, name = read_bytes(source, max_bytes=max_bytes, name=name)
    if data[:4] == b"PK\x03\x04" or data[:4] == b"PK\x05\x06" or name.lower().endswith(".zip"):
        return read_mot_zip(data, name=name, sha256=sha256_hex(data), dataset=dataset, split=split,
                            max_bytes=max_bytes)
    hasher = Hasher(data)         # the digest is computed on another core while the JSON is parsed
    warnings: list[str] = []
    try:
        typed = typed_json.decode(data)
        if typed is None:
            doc = parse_json(data, name, warnings)
    finally:
        digest = hasher.result()
    del data
    if typed is not None:
        envelope, cols = typed
    else:
        if not isinstance(doc, dict):
            raise InputError(f"expected a JSON object with dataset, split, task and predictions, got "
                             f"{describe_value(doc)}", file=name, pointer="")
        check_envelope(doc, SUBMISSION, name)
        envelope = doc
        cols = PREDICTION[doc["task"]].check_rows(doc["predictions"], file=name, pointer="predictions",
                                                  context={"yaw_bins": doc.get("yaw_bins")})
        unknown_top = sorted(set(doc) - set(SUBMISSION.by_name))
        if unknown_top:
            cols.warnings.append(f"{name}: unknown top-level keys ignored: {', '.join(unknown_top)}")
    sub = _submission(cols, task=envelope["task"], name=name, yaw_bins=envelope.get("yaw_bins"))
    sub.dataset, sub.split = envelope["dataset"], envelope["split"]
    sub.method = dict(envelope.get("method") or {})
    sub.sha256 = digest
    sub.warnings = warnings + sub.warnings
    return sub


def columns_from_rows(rows: list, *, task: str, name: str, yaw_bins: int | None = None) -> Submission:
    """Check prediction rows (a list of dicts) and convert them to a :class:`Submission`'s columns."""
    cols = PREDICTION[task].check_rows(rows, file=name, pointer="predictions", context={"yaw_bins": yaw_bins})
    return _submission(cols, task=task, name=name, yaw_bins=yaw_bins)


def _submission(cols: Columns, *, task: str, name: str, yaw_bins: int | None) -> Submission:
    """A :class:`Submission` from a prediction record's columns (columns the task has not: NaN)."""
    n = cols.n
    sub = Submission(task=task, dataset=None, split=None, method={}, yaw_bins=yaw_bins, n=n, name=name, sha256="",
                     **cols.columns)
    if task == "yaw":
        sub.has_ann = cols.present["annotation_id"]
    for k in ("elevation", "theta"):
        if getattr(sub, k) is None:
            setattr(sub, k, np.full(n, np.nan))
    if sub.bbox is None:
        sub.bbox = np.full((n, 4), np.nan)
    sub.warnings = list(cols.warnings)
    return sub
