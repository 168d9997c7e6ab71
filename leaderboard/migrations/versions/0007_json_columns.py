"""JSON payloads in JSON columns: a phase's private videos, a submission's results, metrics,
private part, plots and error lines, an audit line's detail and a queued mail's request.

Every stored text is rewritten as standard JSON (numbers that are not finite become null, as
:func:`boatbench.leaderboard.db.json_text` writes them; a text that is no JSON becomes a JSON
string of itself). On PostgreSQL the columns then become ``json``; on SQLite they keep their
declared type (its JSON is text, and a batch rebuild of ``phases`` would cascade-delete).

Revision ID: 0007
Revises: 0006
"""

import json

import sqlalchemy as sa
from alembic import op

from boatbench.leaderboard.db import json_text

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None

COLUMNS = {"phases": ("private_videos",),
           "submissions": ("error", "results", "metrics", "plots", "private_results", "private_metrics"),
           "audit": ("detail",),
           "mail_outbox": ("request",)}
BATCH = 200     # rows read at a time (a results object can be megabytes)


def _standard(text: str) -> str:
    try:
        value = json.loads(text)
    except ValueError:
        value = text
    return json_text(value)


def upgrade() -> None:
    conn = op.get_bind()
    for name, columns in COLUMNS.items():
        for col in columns:
            t = sa.table(name, sa.column("id", sa.Integer), sa.column(col, sa.Text))
            last = 0
            while True:
                rows = conn.execute(sa.select(t.c.id, t.c[col]).where(t.c.id > last, t.c[col].is_not(None))
                                    .order_by(t.c.id).limit(BATCH)).all()
                if not rows:
                    break
                for rid, text in rows:
                    new = _standard(text)
                    if new != text:
                        conn.execute(sa.update(t).where(t.c.id == rid).values({col: new}))
                last = rows[-1][0]
            if conn.dialect.name == "postgresql":
                op.execute(f'ALTER TABLE {name} ALTER COLUMN "{col}" TYPE JSON USING "{col}"::json')


def downgrade() -> None:
    if op.get_bind().dialect.name != "postgresql":
        return
    for name, columns in COLUMNS.items():
        for col in columns:
            op.execute(f'ALTER TABLE {name} ALTER COLUMN "{col}" TYPE TEXT USING "{col}"::text')
