"""boatbench's challenge service (``boatbench leaderboard``): web app, job queue, scoring workers.

Modules: ``tables``/``db`` (schema, engines, Alembic migrations), ``storage`` (content-addressed
files), ``security`` (tokens, upload checks, rate limits), ``services`` (one module per concern:
challenges and phases, teams, tokens, submissions and quotas, rankings, audit; ``service.Board``
is them as one object), ``visibility`` (who sees what), ``jobs`` (the leased queue), ``worker``
(scoring), ``app`` (assembles the FastAPI application), ``routes`` (its pages, sign-in, downloads,
JSON API and the hosts' pages, one router each, their guards FastAPI dependencies), ``server``
(``serve``), ``demo`` (``serve --demo``). See docs/leaderboard.md.
"""
