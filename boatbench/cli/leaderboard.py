"""`boatbench leaderboard` commands (being written)."""


def register(subparsers) -> None:
    pass
