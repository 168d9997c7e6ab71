"""`boatbench evaluate` commands (being written)."""


def register(subparsers) -> None:
    pass
