"""From per-sequence statistics (or TrackEval's result dicts) to boatbench's tracking fields.

Both engines produce TrackEval-style (HOTA, CLEAR, Identity) dicts per sequence (``HOTA_TP``
arrays over the 19 alphas, ``CLR_TP``, ``IDTP``, ...). The fast engine's fields are the registry's
entries finalized on the combined statistics (:func:`statistics_result`); the reference engine
reports TrackEval's own final fields (:func:`tracking_fields`), so the parity tests compare two
independent computations. Ratios are percentages (HOTA-family values averaged over the alphas
0.05, 0.10, ..., 0.95 as TrackEval reports them), counts ``int``.
"""

from __future__ import annotations

import numpy as np

from boatbench.scoring.engine.base import TrackingResult
from boatbench.scoring.registry import (HOTA_FIELDS, TrackEvalDicts, combine, finalize_tracking, statistics_of,
                                        trackeval_fields, tracking_alpha_values)

#: HOTA's localisation thresholds, exactly as TrackEval builds them.
ALPHAS = np.arange(0.05, 0.99, 0.05)


def tracking_fields(hota: dict, clear: dict, identity: dict) -> dict:
    """Fields of ``metrics.tracking`` read from TrackEval's own result dicts of one sequence (or the
    combined set)."""
    return trackeval_fields(TrackEvalDicts(hota, clear, identity))


def _curves(per_alpha: dict) -> dict:
    out = {"alpha": [float(a) for a in ALPHAS]}
    for key in HOTA_FIELDS:
        out[key] = [100.0 * float(v) for v in np.broadcast_to(np.asarray(per_alpha[key], dtype=float), ALPHAS.shape)]
    return out


def alpha_curves(hota: dict) -> dict:
    """Per-alpha HOTA-family values (percent, lists of 19) of TrackEval's HOTA dict, and the alphas."""
    return _curves(hota)


def tracking_result(combined: tuple, per: dict, *, with_curves: bool = False) -> TrackingResult:
    """A :class:`TrackingResult` from TrackEval's combined and per-sequence result triples."""
    return TrackingResult(tracking_fields(*combined), {k: tracking_fields(*v) for k, v in per.items()},
                          alpha_curves(combined[0]) if with_curves else None)


def statistics_result(per: dict, pool: dict, *, with_curves: bool = False) -> TrackingResult:
    """A :class:`TrackingResult` from per-sequence statistics ``per`` (``pool``: what is combined,
    ``per`` itself or one empty sequence): combined and finalized by the registry."""
    parts = {name: statistics_of("tracking", triple) for name, triple in pool.items()}
    combined = combine("tracking", list(parts.values()))
    return TrackingResult(finalize_tracking(combined), {k: finalize_tracking(parts[k], one_sequence=True) for k in per},
                          _curves(tracking_alpha_values(combined)) if with_curves else None)
