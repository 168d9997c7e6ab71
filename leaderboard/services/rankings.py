"""The leaderboard of a phase: each team's ranked submission (its choice, else the phase's rule),
ranks with ties, the public or private part of a split test set, the rounded view of hidden
ground truth, and each entry's interval and comparison with the entry above."""

from __future__ import annotations

from sqlalchemy import select

from boatbench.leaderboard import ranking, visibility
from boatbench.leaderboard.services.challenges import phase_row
from boatbench.leaderboard.services.store import Store
from boatbench.leaderboard.tables import submissions, teams
from boatbench.leaderboard.uncertainty import interval_of


class Rankings:
    """Leaderboards from the shared :class:`~boatbench.leaderboard.services.store.Store` (the
    intervals' per-video scores in its file store, through its separation cache)."""

    def __init__(self, store: Store):
        self.store = store

    def _add_uncertainty(self, rows: list[dict], key: str, private: bool) -> None:
        """Give each ranked row ``interval`` (its 95 % interval of the first ranking metric ``key``)
        and ``vs_above`` (the paired comparison with the row above, ``None`` for the first).
        Results are read only for stored scores the cache has not seen (the interval is a function
        of them)."""
        s = submissions.c
        results_col, scores_col = (s.private_results, s.private_scores_file) if private else (s.results, s.scores_file)
        ids = [r["submission_id"] for r in rows]
        files = {}
        if ids:
            with self.store.read() as c:
                files = dict(c.execute(select(s.id, scores_col).where(s.id.in_(ids))).all())
        unseen = [i for i in ids if files.get(i) and not self.store.separation.knows_interval(files[i], key)]
        if unseen:
            with self.store.read() as c:
                for sid, results in c.execute(select(s.id, results_col).where(s.id.in_(unseen))):
                    self.store.separation.remember_interval(files[sid], key, interval_of(results or {}, key))
        above = None
        for row in rows:
            scores = files.get(row["submission_id"])
            row["interval"] = self.store.separation.interval(scores, key)
            row["vs_above"] = None if above is None else self.store.separation.compare(above, scores, key)
            above = scores

    def leaderboard(self, phase_id: int, part: str | None = None, decimals: int | None = None,
                    hide_parts: bool = False) -> dict:
        """``{"phase", "columns", "ranking", "rows"}``: one row per team (per method for baseline
        teams): the finished submission the team selected, else its best or latest by the phase's
        rule; equal keys share a rank. A frozen phase ranks only submissions made before the freeze.
        A split phase ranks its public part's scores until it is final, then the private part's
        (``part``: ``"public"`` or ``"private"`` to choose, for the hosts). ``decimals`` (the guard of
        hidden ground truth, :func:`~boatbench.leaderboard.visibility.shown_decimals`): rows carry
        only the ranking metrics rounded so, are chosen and ranked by those, and have no intervals.
        ``hide_parts`` (:func:`~boatbench.leaderboard.visibility.hides_parts`): rows carry no count
        metric and no intervals."""
        with self.store.read() as c:
            ph = phase_row(c, phase_id)
            rules = ranking.ranking(ph.task)
            rows = list(c.execute(
                select(submissions.c.id, submissions.c.team_id, submissions.c.created_at, submissions.c.method,
                       submissions.c.metrics, submissions.c.private_metrics, submissions.c.selected,
                       teams.c.name, teams.c.baseline)
                .join(teams, teams.c.id == submissions.c.team_id)
                .where(submissions.c.phase_id == phase_id, submissions.c.status == "finished",
                       *([submissions.c.created_at < ph.frozen_at] if ph.frozen_at is not None else []))
                .order_by(submissions.c.id)))
        # One entry per team; a baseline team gets one entry per method.
        chosen: dict[tuple, dict] = {}
        n_by_group: dict[tuple, int] = {}
        final = bool(ph.private_videos) and (ph.final if part is None else part == "private")
        for r in rows:
            m = visibility.shown_metrics((r.private_metrics if final else r.metrics) or {}, ph, decimals,
                                         counts=not hide_parts)
            entry = {"submission_id": r.id, "team": r.name, "team_id": r.team_id, "baseline": bool(r.baseline),
                     "method": r.method, "submitted_at": r.created_at, "metrics": m,
                     "_key": ranking.sort_key(m, rules)}
            group = (r.team_id, r.method if r.baseline else None)
            n_by_group[group] = n_by_group.get(group, 0) + 1
            entry["_group"] = group
            entry["selected"] = bool(r.selected)
            prev = chosen.get(group)
            if prev is not None and prev["selected"]:
                continue                    # the team's own choice outranks the phase's rule
            if (prev is None or r.selected or ph.rule == "latest"
                    or (ph.rule == "best" and entry["_key"] < prev["_key"])):
                chosen[group] = entry
        ordered = sorted(chosen.values(), key=lambda e: (e["_key"], e["submitted_at"]))
        out, last_key, rank = [], None, 0
        for i, e in enumerate(ordered, 1):
            if e["_key"] != last_key:
                rank, last_key = i, e["_key"]
            e = {k: v for k, v in e.items() if k not in ("_key", "_group")} | {"n_submissions": n_by_group[e["_group"]]}
            e["rank"] = rank
            out.append(e)
        if decimals is None and not hide_parts:
            self._add_uncertainty(out, rules[0][0], final)
        else:
            for row in out:
                row["interval"] = row["vs_above"] = None
        ms = [e["metrics"] for e in out]
        return {"phase": ph, "ranking": rules, "columns": ranking.columns(ph.task, ms),
                "part": ("private" if final else "public") if ph.private_videos else None,
                "all_columns": ranking.all_columns(ph.task, ms), "rows": out}

