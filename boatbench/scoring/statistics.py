"""Per-video sufficient statistics as tables: any weighting of the videos combined and finalized.

A :class:`StatisticsTable` holds one family's statistics (declared in
:mod:`boatbench.scoring.registry`) for ``U`` units (videos): sums as ``(U,)`` or ``(U, 19)`` arrays,
samples as each unit's sorted values, TrackEval's weighted means as value x weight. Given weights
``(R, U)`` (how often each unit counts in each of ``R`` combinations: a bootstrap resample, a
within-video swap pattern, a public or private part as 0/1) it combines every statistic at once
and finalizes every asked metric with the registry's own ``finalize``, so resampled values are
computed by the same function as the reported ones:

* ``sum``: ``weights @ per_unit``;
* ``sample``: the weighted multiset in which unit ``u``'s sample appears ``weights[r, u]`` times;
  its median is an exact weighted order statistic (vectorised bisection over the pooled values),
  never a median of medians;
* ``weighted_mean``: ``(weights @ (value x weight)) / max(floor, weights @ weight)``.
"""

from __future__ import annotations

import numpy as np

from boatbench.scoring.registry import METRICS_BY_FAMILY, STATISTICS

#: Largest pooled values x units of the count table of :func:`weighted_order_statistic` (8 bytes each).
COUNT_TABLE_CELLS = 8_000_000


class PooledSamples:
    """Units' sorted samples pooled once, with the count table ``#(samples[u] <= pool[i])`` when it
    fits in :data:`COUNT_TABLE_CELLS`."""

    def __init__(self, samples: list):
        self.samples = [np.asarray(s, dtype=np.float64) for s in samples]
        self.sizes = np.asarray([len(s) for s in self.samples], dtype=np.float64)
        self.pool = np.sort(np.concatenate(self.samples)) if self.samples else np.zeros(0)
        self.used = [u for u, s in enumerate(self.samples) if len(s)]
        self.table = None
        if self.used and self.pool.size * len(self.used) <= COUNT_TABLE_CELLS:
            self.table = np.stack([np.searchsorted(self.samples[u], self.pool, side="right") for u in self.used],
                                  axis=1).astype(np.float64)

    def order_statistic(self, weights: np.ndarray, rank: np.ndarray) -> np.ndarray:
        weights = np.asarray(weights, dtype=np.float64)
        rank = np.asarray(rank, dtype=np.float64)
        r = weights.shape[0]
        out = np.full(r, np.nan)
        total = weights @ self.sizes if self.samples else np.zeros(r)
        valid = (rank >= 0) & (rank < total)
        if self.pool.size == 0 or not valid.any():
            return out
        w_used = weights[:, self.used]
        lo = np.zeros(r, np.int64)
        hi = np.full(r, self.pool.size - 1, np.int64)
        while np.any(lo < hi):
            mid = (lo + hi) // 2
            if self.table is not None:
                count = np.einsum("ru,ru->r", w_used, self.table[mid])
            else:
                x = self.pool[mid]
                count = np.zeros(r)
                for j, u in enumerate(self.used):
                    count += w_used[:, j] * np.searchsorted(self.samples[u], x, side="right")
            ok = count >= rank + 1
            hi = np.where(ok, mid, hi)
            lo = np.where(ok, lo, mid + 1)
        out[valid] = self.pool[lo[valid]]
        return out


def weighted_order_statistic(samples: list, weights: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """The ``rank``-th smallest (0-based, per row) of the multiset in which unit ``u``'s sorted
    sample ``samples[u]`` appears ``weights[r, u]`` times; NaN where ``rank`` is out of range.

    Exact: bisection over the pooled sorted values, counting ``sum_u w[r, u] * #(samples[u] <= x)``.
    """
    return PooledSamples(samples).order_statistic(weights, rank)


def weighted_median(samples, weights: np.ndarray) -> np.ndarray:
    """``numpy.median`` of each row's weighted multiset (mean of the two middle values when the
    count is even); NaN for an empty multiset. ``samples``: a list of sorted arrays (or their
    :class:`PooledSamples`)."""
    pooled = samples if isinstance(samples, PooledSamples) else PooledSamples(samples)
    weights = np.asarray(weights, dtype=np.float64)
    total = weights @ pooled.sizes if pooled.samples else np.zeros(len(weights))
    low = pooled.order_statistic(weights, np.floor((total - 1) / 2))
    high = pooled.order_statistic(weights, np.floor(total / 2))
    return np.where(total > 0, (low + high) / 2.0, np.nan)


class WeightedSample:
    """A ``sample`` statistic combined under weights ``(R, U)``: what ``finalize`` asks of it."""

    def __init__(self, pooled: PooledSamples, weights: np.ndarray):
        self.pooled, self.weights = pooled, weights

    def median(self) -> np.ndarray:
        return weighted_median(self.pooled, self.weights)


class StatisticsTable:
    """One family's statistics of ``U`` units; ``per_unit``: each unit's ``name -> value`` (only the
    statistics every unit has are kept)."""

    def __init__(self, family: str, per_unit: list):
        self.family = family
        declared = STATISTICS[family]
        names = [n for n in declared if all(n in p for p in per_unit)] if per_unit else []
        self.columns: dict = {}
        self.samples: dict = {}
        self._pooled: dict = {}
        for name in names:
            st = declared[name]
            if st.kind == "sample":
                self.samples[name] = [np.sort(np.asarray(p[name], dtype=np.float64)) for p in per_unit]
            else:
                rows = [np.asarray(p[name], dtype=np.float64) for p in per_unit]
                if st.kind == "weighted_mean":
                    rows = [v * np.asarray(p[st.weight], dtype=np.float64) for v, p in zip(rows, per_unit)]
                self.columns[name] = np.stack(rows)
        self.names = set(names)

    def has(self, metric) -> bool:
        """Whether the table holds every statistic ``metric`` needs."""
        return all(n in self.names for n in metric.needs)

    def combined(self, weights: np.ndarray, needed) -> dict:
        """``name -> combined value`` for the statistics ``needed``, per weight row."""
        declared = STATISTICS[self.family]
        out = {}
        for name in needed:
            st = declared[name]
            if st.kind == "sample":
                if name not in self._pooled:
                    self._pooled[name] = PooledSamples(self.samples[name])
                out[name] = WeightedSample(self._pooled[name], weights)
            elif st.kind == "sum":
                out[name] = weights @ self.columns[name]
        for name in needed:
            st = declared[name]
            if st.kind == "weighted_mean":
                num = weights @ self.columns[name]
                den = weights @ self.columns[st.weight]
                out[name] = (np.maximum(st.floor, num) if st.floor_numerator else num) / np.maximum(st.floor, den)
        return out

    def values(self, weights: np.ndarray, keys) -> dict:
        """``key -> (R,)`` values of the metrics ``keys`` under ``weights`` ``(R, U)``; NaN where undefined."""
        metrics = [METRICS_BY_FAMILY[self.family][k] for k in keys]
        needed = {n for m in metrics for n in m.needs}
        for m in metrics:
            for n in m.needs:
                w = STATISTICS[self.family][n].weight
                if w:
                    needed.add(w)
        stats = self.combined(np.asarray(weights, dtype=np.float64), needed)
        out = {}
        for m in metrics:
            with np.errstate(invalid="ignore", divide="ignore"):
                out[m.key] = np.asarray(m.finalize(stats), dtype=np.float64).reshape(len(weights))
        return out
