"""FrameTable.row_of: the offset shortcut for consecutive frame indices gives what a search gives."""

from __future__ import annotations

import numpy as np
import pytest

from boatbench.dataset.model import FrameTable


def _searched(frame_index: np.ndarray, query: np.ndarray) -> np.ndarray:
    """The row of each query by binary search (-1 where the frame is not in the table)."""
    pos = np.clip(np.searchsorted(frame_index, query), 0, max(len(frame_index) - 1, 0))
    hit = frame_index[pos] == query if len(frame_index) else np.zeros(query.shape, bool)
    return np.where(hit, pos, -1)


@pytest.mark.parametrize("table", [[0, 1, 2, 3], [5, 6, 7], [-2, -1, 0, 1], [7], [],
                                   [0, 2, 2], [0, 2, 3], [1, 1, 2], [0, 5, 9, 10],
                                   [2**63 - 3, 2**63 - 2, 2**63 - 1], [-2**63, -2**63 + 1]])
def test_row_of_equals_a_binary_search(table):
    frames = FrameTable.empty()
    frames.frame_index = np.array(table, np.int64)
    rng = np.random.default_rng(len(table))
    query = np.concatenate([np.array([-2**63, -2**63 + 1, 2**63 - 1, 2**63 - 2, -1, 0, 1, 2, 3, 4, 7, 8, 11], np.int64),
                            rng.integers(-12, 12, 200)] + ([np.array(table, np.int64)] if table else []))
    got = frames.row_of(query)
    assert got.dtype == np.int64
    assert np.array_equal(got, _searched(frames.frame_index, query))
