"""Who sees what: the one visibility policy every route, page and export asks.

The *guard* of hidden ground truth: on a phase whose ground truth is hidden, until the hosts' final
reveal (``admin reveal --final``), teams and the public see of any submission only the phase's
ranking metrics, rounded to the phase's ``shown_decimals``: no aggregate from which single boxes
can be recovered (``mean_error``, ``yaw_aos``, ``n_missing``, the breakdowns, per-video scores,
intervals, plots), and the leaderboard ranks by the rounded values, so its order says nothing
finer either. The hosts always see everything. docs/leaderboard.md gives the threat model and the
probing budget this leaves.

The *guard of part membership*: on a split test set, until the final reveal, teams and the public
see no count of a part's boxes or videos (the ``count`` metrics: ``n``, ``n_missing``, ``FN``, ...),
no per-video scores, intervals or plots, whether the ground truth is hidden or public: teams know
the split's videos (and, with public ground truth, every video's boxes), so each of these would
tell which videos form the private part.
"""

from __future__ import annotations

from boatbench.leaderboard import ranking
from boatbench.leaderboard.plots import GROUND_TRUTH_PLOTS, PER_VIDEO_PLOTS
from boatbench.scoring.registry import METRICS_BY_FAMILY

#: Warnings of the scorer that count hidden labels (which boxes are ignored or unlabelled): shown
#: only where full results are.
LABEL_WARNINGS = ("predictions are for unlabelled or ignored boxes",)

#: Each family's metrics that count boxes, pairs or tracks (unit ``count``): withheld where part
#: membership is (:func:`hides_parts`).
COUNT_METRICS = {family: frozenset(k for k, m in metrics.items() if m.unit == "count")
                 for family, metrics in METRICS_BY_FAMILY.items()}


def is_host(who) -> bool:
    return who is not None and who.admin


def guarded(ph) -> bool:
    """True while the phase's ground truth is hidden and the hosts have not revealed it finally
    (nor chosen to show full results with ``show_per_video``)."""
    return not ph.gt_public and not ph.final and not ph.show_per_video


def full_scores(who, ph) -> bool:
    """May ``who`` see a submission's scores unrounded, every metric and breakdown?"""
    return is_host(who) or not guarded(ph)


def shown_decimals(who, ph) -> int | None:
    """Decimals of the ranking metrics ``who`` sees (None: all of them, as computed)."""
    return None if full_scores(who, ph) else int(ph.shown_decimals)


def can_view(who, sub, ph) -> bool:
    """Results of a submission: its team, the hosts, and everyone once the phase is public
    (unless the hosts' reveal rule is ``board``: then only the leaderboard becomes public)."""
    if who is not None and (who.admin or who.team_id == sub.team_id):
        return True
    return bool(ph.public) and ph.reveal == "results" and sub.status == "finished"


def shows_private_part(who, ph) -> bool:
    """The private part's scores of a split phase: the hosts, and everyone once final."""
    return bool(ph.final) or is_host(who)


def hides_parts(who, ph) -> bool:
    """True while ``who`` may learn nothing of which videos form each part of a split phase: everyone
    but the hosts before the final reveal, with hidden or public ground truth alike. Then no count
    metric, per-video score or interval of a part is shown (see the module's docstring)."""
    return bool(ph.private_videos) and not shows_private_part(who, ph)


def part_sizes(who, ph, videos: list | None) -> dict:
    """How many videos each part of the phase's test set has, as ``who`` may know it: ``all``,
    ``public``, ``private`` and ``ranked`` (the part the leaderboard ranks); ``videos``: the split's
    videos (None where this process cannot read the ground truth: counts None). On a split test set
    a team learns nothing about the private part's size before the final reveal, so there every
    count is None (the whole split's size would give it away: teams know the split's videos)."""
    n = len(videos) if videos is not None else None
    if not ph.private_videos:
        return {"all": n, "public": n, "private": 0, "ranked": n}
    if not shows_private_part(who, ph):
        return {"all": None, "public": None, "private": None, "ranked": None}
    n_private = len(ph.private_videos)
    n_public = n - n_private if n is not None else None
    return {"all": n, "public": n_public, "private": n_private, "ranked": n_private if ph.final else n_public}


def is_own(who, sub) -> bool:
    """Is ``sub`` a submission of ``who``'s team?"""
    return who is not None and who.team_id is not None and who.team_id == sub.team_id


def listed_team(who) -> int | None:
    """Whose submissions a listing shows ``who``: every team's to the hosts (None), else their own
    team's."""
    return None if is_host(who) else who.team_id


def shows_uploader(who, sub) -> bool:
    """Which member of the team uploaded ``sub``: its team and the hosts only."""
    return is_host(who) or is_own(who, sub)


def shows_internals(who) -> bool:
    """The scoring's internals (internal errors, the worker, result writes): the hosts only."""
    return is_host(who)


def shows_shake_up(ph) -> bool:
    """The two parts' boards side by side: once a split phase is final."""
    return bool(ph.private_videos) and bool(ph.final)


def serves_ground_truth(ph) -> bool:
    """The ground truth itself as a download: only while the hosts publish it (``--public-gt``),
    for everyone alike."""
    return bool(ph.gt_public)


def can_download(who, sub) -> bool:
    """The uploaded file itself: its team and the hosts only (while it is kept)."""
    return who is not None and (who.admin or who.team_id == sub.team_id) and sub.file_deleted_at is None


def shows_ground_truth(who, ph) -> bool:
    """What is drawn from the phase's ground truth (the tracks plot): the hosts, unless the phase's
    ground truth is public."""
    return bool(ph.gt_public) or is_host(who)


def shows_per_video(who, ph) -> bool:
    """A submission's per-video scores (table, ``per_video`` of the results, the per-video plot):
    full scores only, and for teams only once the results are public to them: public ground truth,
    the hosts' ``show_per_video``, or the phase revealed with its result pages (reveal rule
    ``results``); for a split test set, only once final (:func:`hides_parts`)."""
    if is_host(who):
        return True
    if guarded(ph) or hides_parts(who, ph):
        return False
    if ph.gt_public or ph.show_per_video:
        return True
    return bool(ph.public) and ph.reveal == "results" and (not ph.private_videos or bool(ph.final))


def visible_board(ph, who) -> bool:
    return bool(ph.public) or is_host(who)


def visible_plots(sub, ph, who) -> dict:
    """The submission's plots that may be shown: none while guarded or while part membership is
    hidden (every plot is drawn from the part's per-box errors), none drawn from hidden ground
    truth, and the per-video one only where ``who`` may see per-video scores."""
    if not full_scores(who, ph) or hides_parts(who, ph):
        return {}
    have = sub.plots or {}
    per_video = shows_per_video(who, ph)
    return {k: v for k, v in have.items() if (shows_ground_truth(who, ph) or k not in GROUND_TRUTH_PLOTS)
            and (per_video or k not in PER_VIDEO_PLOTS)}


def rounded(value, decimals: int):
    """``value`` rounded half to even at ``decimals`` (None and NaN kept)."""
    if isinstance(value, float) and value == value:
        return round(value, decimals)
    return value


def is_count(key: str) -> bool:
    """Is flat ``family.metric`` a count metric (:data:`COUNT_METRICS`)?"""
    family, _, name = key.partition(".")
    return name in COUNT_METRICS.get(family, ())


def shown_metrics(metrics: dict | None, ph, decimals: int | None, counts: bool = True) -> dict | None:
    """A flat ``{family.metric: value}`` as shown: all of it (``decimals`` None), else only the
    phase's ranking metrics, rounded; without the count metrics unless ``counts`` (pass
    ``not hides_parts(who, ph)``)."""
    if metrics is not None and not counts:
        metrics = {k: v for k, v in metrics.items() if not is_count(k)}
    if metrics is None or decimals is None:
        return metrics
    return {k: rounded(metrics[k], decimals) for k, _ in ranking.ranking(ph.task) if k in metrics}


def shown_results(results: dict | None, ph, who) -> dict | None:
    """A results object as ``who`` may see it: while guarded, the file's identity, its warnings
    that count no hidden label, and the ranking metrics rounded; ``gt_sha256`` only with public
    ground truth; ``per_video`` emptied where per-video scores are withheld; while part membership
    is hidden (:func:`hides_parts`), no count metric (in ``metrics`` or ``breakdowns``) and no
    intervals."""
    if results is None:
        return None
    decimals = shown_decimals(who, ph)
    if decimals is not None:
        flat = shown_metrics(ranking.flatten_metrics(results), ph, decimals)
        metrics: dict = {}
        for key, value in flat.items():
            family, _, name = key.partition(".")
            metrics.setdefault(family, {})[name] = value
        keep = ("boatbench", "dataset", "split", "task", "method", "submission_sha256", "engine")
        out = {k: results[k] for k in keep if k in results}
        out["metrics"] = metrics
        out["warnings"] = [w for w in results.get("warnings") or [] if not any(s in w for s in LABEL_WARNINGS)]
        out["withheld"] = (f"the ground truth of this phase is hidden: until the hosts' final reveal the "
                           f"ranking metrics are shown rounded to {decimals} decimal{'' if decimals == 1 else 's'}, "
                           "and nothing else")
        return out
    out = dict(results)
    if not shows_ground_truth(who, ph):
        out.pop("gt_sha256", None)
    if not shows_per_video(who, ph):
        out["per_video"] = {}
    if hides_parts(who, ph):
        out["metrics"] = {family: _without_counts(values, COUNT_METRICS.get(family, ()))
                          for family, values in (out.get("metrics") or {}).items()}
        if "breakdowns" in out:
            out["breakdowns"] = _without_counts(out["breakdowns"], COUNT_METRICS["yaw"])
        out.pop("intervals", None)
        out.pop("interval_settings", None)
    return out


def _without_counts(value, names):
    """``value`` with every key in ``names`` removed, at any depth of its dicts."""
    if isinstance(value, dict):
        return {k: _without_counts(v, names) for k, v in value.items() if k not in names}
    return value
