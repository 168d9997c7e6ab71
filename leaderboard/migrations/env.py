"""Alembic environment for the leaderboard: run programmatically by ``boatbench.leaderboard.db``.

The caller passes an open connection in ``config.attributes["connection"]``; the offline
(SQL script) mode uses the URL in the config.
"""

from alembic import context

from boatbench.leaderboard.tables import metadata

config = context.config


def run_offline() -> None:
    context.configure(url=config.get_main_option("sqlalchemy.url"), target_metadata=metadata,
                      literal_binds=True, render_as_batch=True)
    with context.begin_transaction():
        context.run_migrations()


def run_online() -> None:
    connection = config.attributes["connection"]
    context.configure(connection=connection, target_metadata=metadata, render_as_batch=True)
    with context.begin_transaction():
        context.run_migrations()


if context.is_offline_mode():
    run_offline()
else:
    run_online()
