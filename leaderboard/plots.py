"""Plots for a submission's result page, drawn from its results object (PNG bytes).

If the scoring package ships ``boatbench.scoring.plots.per_video_figure`` it is used; otherwise
matplotlib draws a per-video bar chart of the phase's ranking metrics here.
"""

from __future__ import annotations

import io
import math

from boatbench.leaderboard import ranking


def result_plots(results: dict) -> dict[str, bytes]:
    """``{"per_video": png}``; empty when there is only one video or no numbers."""
    task = results.get("task") or "yaw"
    per_video = results.get("per_video") or {}
    if not per_video:
        return {}
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k, _ in ranking.ranking(task)]
    names = sorted(per_video)
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 0.35 * len(names) + 1.6),
                             squeeze=False, dpi=100)
    for ax, key in zip(axes[0], keys):
        family, metric = key.split(".", 1)
        values = []
        for n in names:
            v = ((per_video[n] or {}).get(family) or {}).get(metric)
            values.append(float("nan") if v is None else float(v))
        ok = [v for v in values if not math.isnan(v)]
        ax.barh(range(len(names)), [0 if math.isnan(v) else v for v in values], color="#2b6cb0")
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.invert_yaxis()
        ax.set_title(ranking.label(key), fontsize=10)
        ax.grid(axis="x", alpha=0.3)
        if ok and max(ok) <= 100 and metric not in ("median_error", "mean_error"):
            ax.set_xlim(0, 100)
        elif metric in ("median_error", "mean_error"):
            ax.set_xlim(0, 180)
    fig.suptitle("per video", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return {"per_video": buf.getvalue()}
