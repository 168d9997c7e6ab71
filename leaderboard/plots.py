"""Plots for a submission's result page: :func:`boatbench.scoring.plots.write_plots` as PNG bytes.

The figures are the scorer's own (yaw error histogram, accuracy curve, yaw along the longest
tracks, the ranking metrics per video), so the web page shows what ``boatbench evaluate --plots``
would draw locally.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

ORDER = ("per_video", "error_histogram", "accuracy_curve", "tracks")
# Plots that draw the ground truth itself (the true yaw along the tracks): never drawn or shown
# for a phase whose ground truth is hidden.
GROUND_TRUTH_PLOTS = frozenset({"tracks"})
# Plots of per-video scores: withheld from teams where the per-video tables are
# (boatbench.leaderboard.visibility.shows_per_video).
PER_VIDEO_PLOTS = frozenset({"per_video"})


def result_plots(results: dict, stats=None, count_missing: bool | None = None) -> dict[str, bytes]:
    """``{name: png bytes}`` for ``results`` and the per-box statistics ``stats`` (may be None)."""
    from boatbench.scoring.plots import write_plots

    with tempfile.TemporaryDirectory(prefix="bb-plots-") as tmp:
        paths = write_plots(results, tmp, stats=stats, count_missing=count_missing)
        return {Path(p).stem: Path(p).read_bytes() for p in paths}
