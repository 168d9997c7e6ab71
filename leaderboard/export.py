"""A challenge of the leaderboard's database as ``boatbench challenge export`` takes it.

Each phase becomes a :class:`boatbench.scoring.adapters.bundle.Phase` with its title, dataset,
split, task, window (``opens_at``/``closes_at``; a phase that never opened explicitly opens when
it was created), limits (none becomes the platforms' largest, 100000), ground truth (the phase's
``--gt`` file or its data root's), whether the ground truth is public, and the private videos of a
split test set. Times are Unix seconds here and naive UTC datetimes in the bundle.
"""

from __future__ import annotations

import datetime as dt

from boatbench.errors import InputError
from boatbench.scoring.adapters.bundle import Phase, Texts, default_gt

UNLIMITED = 100_000   # the platforms' largest submission limit


def _utc(t: float) -> dt.datetime:
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).replace(tzinfo=None, microsecond=0)


def challenge_for_export(board, slug: str) -> tuple[Texts, list[Phase]]:
    """The texts and phases of challenge ``slug`` (raises InputError for an unknown one or a phase
    without a closing time, which both platforms need)."""
    from boatbench.leaderboard.service import NotFound

    try:
        ch = board.challenge(slug)
    except NotFound:
        raise InputError(f"no challenge {slug!r} in the leaderboard's database", file="--from-leaderboard") from None
    out = []
    for ph in board.phases(ch.id):
        where = f"phase {ch.slug}/{ph.slug}"
        if ph.closes_at is None:
            raise InputError("has no closing time; the platforms need one (admin edit-phase "
                             f"{ch.slug}/{ph.slug} --closes TIME)", file=where)
        per_day = ph.max_per_day if ph.max_per_day is not None else UNLIMITED
        total = ph.max_total if ph.max_total is not None else UNLIMITED
        gt = ph.gt_file or default_gt(ph.dataset, ph.split, ph.data_root)
        out.append(Phase(name=ph.title, dataset=ph.dataset, split=ph.split, task=ph.task,
                         start=_utc(ph.opens_at if ph.opens_at is not None else ph.created_at),
                         end=_utc(ph.closes_at), max_submissions_per_day=min(per_day, total),
                         max_submissions=total, gt=gt, description=ph.description or "",
                         public_gt=bool(ph.gt_public),
                         private_videos=list(ph.private_videos) if ph.private_videos else None))
    if not out:
        raise InputError(f"challenge {slug!r} has no phases", file="--from-leaderboard")
    return Texts(title=ch.title, description=ch.description or ""), out
