"""The leaderboard's database tables (SQLAlchemy Core), the single source for the schema.

Times are seconds since the epoch (UTC) as floats, so SQLite and PostgreSQL compare them the
same way. JSON payloads are ``JSON`` columns: SQLAlchemy reads and writes them as Python values
(:func:`boatbench.leaderboard.db.json_text` writes them; numbers that are not finite are stored as
``null``, which JSON and PostgreSQL's ``json`` type require). The migrations in
``migrations/versions`` create exactly these tables; a test checks that the two agree.
"""

from __future__ import annotations

from sqlalchemy import (JSON, Boolean, Column, Float, ForeignKey, Index, Integer, MetaData, String,
                        Table, Text, UniqueConstraint, false)

metadata = MetaData()
# A JSON payload; Python None is SQL NULL (not the JSON value null), as it was in the text columns.
JSON_VALUE = JSON(none_as_null=True)

challenges = Table(
    "challenges", metadata,
    Column("id", Integer, primary_key=True),
    Column("slug", String(64), nullable=False, unique=True),
    Column("title", String(200), nullable=False),
    Column("description", Text, nullable=False, default=""),
    Column("created_at", Float, nullable=False),
)

phases = Table(
    "phases", metadata,
    Column("id", Integer, primary_key=True),
    Column("challenge_id", Integer, ForeignKey("challenges.id", ondelete="CASCADE"), nullable=False),
    Column("slug", String(64), nullable=False),
    Column("title", String(200), nullable=False),
    Column("description", Text, nullable=False, default=""),
    Column("dataset", String(64), nullable=False),
    Column("split", String(64), nullable=False),
    Column("task", String(32), nullable=False),
    Column("data_root", Text, nullable=True),     # None: the default data root
    Column("gt_file", Text, nullable=True),       # overrides data_root's ground truth
    Column("rule", String(16), nullable=False, default="best"),   # best | latest
    Column("public", Boolean, nullable=False, default=True),     # leaderboard visible to all
    Column("max_per_day", Integer, nullable=True),    # None: unlimited
    Column("max_total", Integer, nullable=True),
    Column("max_attempts", Integer, nullable=True),   # all uploads, failed ones included
    Column("max_failed_per_day", Integer, nullable=True),   # failed uploads per team and UTC day
    # Public/private split of the test set: the list of the videos of the private part (None: no
    # split). Until `final`, teams and the leaderboard see the public part's scores only.
    Column("private_videos", JSON_VALUE, nullable=True),
    Column("final", Boolean, nullable=False, default=False),
    Column("reveal", String(16), nullable=False, default="results"),   # results | board: what reveal shows
    Column("max_bytes", Integer, nullable=False, default=50 << 20),
    Column("opens_at", Float, nullable=True),
    Column("closes_at", Float, nullable=True),
    Column("score_version", Integer, nullable=False, default=1),
    Column("created_at", Float, nullable=False),
    # False: the ground truth is hidden; nothing drawn from it (the tracks plot) is shown to teams.
    Column("gt_public", Boolean, nullable=False, default=False),
    Column("frozen_at", Float, nullable=True),    # leaderboard shows submissions before this time only
    # True: teams see per-video scores even while the ground truth is hidden (the host's choice)
    Column("show_per_video", Boolean, nullable=False, server_default=false()),
    # The guard of hidden ground truth (boatbench.leaderboard.visibility): the least share of the
    # split's boxes a yaw submission must predict to be scored (0..1), and the decimals of the
    # ranking metrics teams see until the final reveal.
    Column("min_coverage", Float, nullable=False, server_default="0"),
    Column("shown_decimals", Integer, nullable=False, server_default="1"),
    UniqueConstraint("challenge_id", "slug", name="uq_phase_slug"),
)

teams = Table(
    "teams", metadata,
    Column("id", Integer, primary_key=True),
    Column("name", String(100), nullable=False, unique=True),
    Column("baseline", Boolean, nullable=False, default=False),
    Column("created_at", Float, nullable=False),
    Column("approved", Boolean, nullable=False, default=True),   # False: registered, awaiting the hosts
    Column("contact", String(200), nullable=True),               # the e-mail a registering team gave
)

# The people of a team: each has their own tokens; one is the team's owner (its contact), who
# invites and removes the others. A removed member keeps its row (submissions name it).
members = Table(
    "members", metadata,
    Column("id", Integer, primary_key=True),
    Column("team_id", Integer, ForeignKey("teams.id", ondelete="CASCADE"), nullable=False),
    Column("name", String(100), nullable=False),
    Column("email", String(200), nullable=False),        # "" when the hosts gave none
    Column("owner", Boolean, nullable=False),
    Column("created_at", Float, nullable=False),
    Column("removed_at", Float, nullable=True),
    Index("ix_members_team", "team_id"),
)

tokens = Table(
    "tokens", metadata,
    Column("id", Integer, primary_key=True),
    Column("team_id", Integer, ForeignKey("teams.id", ondelete="CASCADE"), nullable=True),
    Column("member_id", Integer, ForeignKey("members.id", ondelete="CASCADE"), nullable=True),  # None: admin
    Column("role", String(16), nullable=False),          # team | admin
    Column("token_hash", String(64), nullable=False, unique=True),  # sha256 hex of the token
    Column("label", String(100), nullable=False, default=""),
    Column("created_at", Float, nullable=False),
    Column("revoked_at", Float, nullable=True),
)

submissions = Table(
    "submissions", metadata,
    Column("id", Integer, primary_key=True),
    Column("phase_id", Integer, ForeignKey("phases.id", ondelete="CASCADE"), nullable=False),
    Column("team_id", Integer, ForeignKey("teams.id", ondelete="CASCADE"), nullable=False),
    Column("created_at", Float, nullable=False),
    Column("filename", String(200), nullable=False),   # display only, never a path
    Column("sha256", String(64), nullable=False),
    Column("size", Integer, nullable=False),
    Column("kind", String(8), nullable=False),          # json | zip
    Column("method", String(200), nullable=False, default=""),
    Column("status", String(16), nullable=False),       # queued | running | finished | failed
    Column("error", JSON_VALUE, nullable=True),               # list of lines shown to the team
    Column("internal_error", Text, nullable=True),      # traceback, hosts only
    Column("results", JSON_VALUE, nullable=True),             # the scorer's results object
    Column("metrics", JSON_VALUE, nullable=True),             # flat {family.metric: value} for ranking
    Column("plots", JSON_VALUE, nullable=True),               # {name: sha256 of a PNG}
    Column("lease_token", String(64), nullable=True),
    Column("lease_expires", Float, nullable=True),
    Column("worker", String(100), nullable=True),
    Column("attempts", Integer, nullable=False, default=0),
    Column("scored_count", Integer, nullable=False, default=0),   # result writes in this score_version
    Column("score_version", Integer, nullable=False, default=1),
    Column("started_at", Float, nullable=True),
    Column("finished_at", Float, nullable=True),
    Column("by_host", Boolean, nullable=False, default=False),   # 'admin submit': outside the team's limits
    Column("file_deleted_at", Float, nullable=True),             # stored file removed (retention of failed ones)
    Column("selected", Boolean, nullable=False, default=False),  # the team chose it to be ranked
    Column("private_results", JSON_VALUE, nullable=True),     # the private part's results (split phases)
    Column("private_metrics", JSON_VALUE, nullable=True),
    # sha256 in the file store of the per-video scores (zlib-compressed JSON of
    # boatbench.scoring.intervals.to_json), for intervals and paired comparisons; None before 0003
    Column("scores_file", String(64), nullable=True),
    Column("private_scores_file", String(64), nullable=True),
    Column("member_id", Integer, ForeignKey("members.id", ondelete="SET NULL"), nullable=True),  # who uploaded
    Index("ix_submissions_queue", "status", "lease_expires"),
    Index("ix_submissions_phase_team", "phase_id", "team_id"),
)

recoveries = Table(
    "recoveries", metadata,
    Column("id", Integer, primary_key=True),
    Column("team_id", Integer, ForeignKey("teams.id", ondelete="CASCADE"), nullable=False),
    # the member whose token the code replaces (recovery) or first gives (an owner's invitation)
    Column("member_id", Integer, ForeignKey("members.id", ondelete="CASCADE"), nullable=True),
    Column("code_hash", String(64), nullable=False, unique=True),   # sha256 of the e-mailed code
    Column("expires_at", Float, nullable=False),
    Column("used_at", Float, nullable=True),
)

rate_events = Table(
    "rate_events", metadata,
    Column("id", Integer, primary_key=True),
    Column("bucket", String(120), nullable=False),    # limiter name and key, e.g. "upload:t17"
    Column("at", Float, nullable=False),
    Index("ix_rate_events_bucket_at", "bucket", "at"),
)

audit = Table(
    "audit", metadata,
    Column("id", Integer, primary_key=True),
    Column("at", Float, nullable=False),
    Column("actor", String(100), nullable=False),     # "cli", or "admin token <id>"
    Column("action", String(64), nullable=False),
    Column("detail", JSON_VALUE, nullable=False),           # {key: value} of the action
)

# Mail waits here and is sent outside the request path (boatbench.leaderboard.mail.MailSender), so
# that an answer takes the same time whether a mail follows or not.
mail_outbox = Table(
    "mail_outbox", metadata,
    Column("id", Integer, primary_key=True),
    Column("kind", String(16), nullable=False),          # recovery | invite
    Column("created_at", Float, nullable=False),
    Column("team_id", Integer, ForeignKey("teams.id", ondelete="CASCADE"), nullable=True),   # invites: the inviter
    Column("recipient", String(200), nullable=True),     # invites: given; recoveries: found when sent
    Column("request", JSON_VALUE, nullable=False),             # recovery {team, email, client}; invite {subject, body}
    Column("claimed_at", Float, nullable=True),
    Column("done_at", Float, nullable=True),
    Column("outcome", String(16), nullable=True),        # sent | unknown | limited | failed
    Index("ix_mail_outbox_done", "done_at"),
    Index("ix_mail_outbox_recipient", "recipient", "created_at"),
)
