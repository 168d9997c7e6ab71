"""`boatbench data` commands (being written)."""


def register(subparsers) -> None:
    pass
