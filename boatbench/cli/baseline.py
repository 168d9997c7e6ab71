"""`boatbench baseline` commands (being written)."""


def register(subparsers) -> None:
    pass
