"""User-facing errors.

A mistake in a user's input (a file, a value, a flag) raises :class:`InputError`. The CLI turns it
into lines ``error: <where>: <what>`` and exit code 2; anything else is a bug (exit 1).
``where`` is a file name and/or a JSON pointer (RFC 6901) such as ``/predictions/17/yaw``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

MAX_REPORTED_PROBLEMS = 20


def json_pointer(*parts: object) -> str:
    """Join path parts into an RFC 6901 JSON pointer (``~`` and ``/`` escaped)."""
    out = []
    for p in parts:
        s = str(p).replace("~", "~0").replace("/", "~1")
        out.append(s)
    return "/" + "/".join(out) if out else ""


def describe_value(value: object, limit: int = 40) -> str:
    """Short, safe rendering of a user's value for an error message."""
    if isinstance(value, str):
        text = repr(value) if len(value) <= limit else repr(value[:limit]) + "..."
        return text.replace("'", '"', 2) if text.startswith("'") else text
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        text = repr(value)
        return text if len(text) <= limit else text[:limit] + "..."
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    return type(value).__name__


@dataclass
class Problem:
    """One problem found in a user's input."""

    message: str
    pointer: str = ""
    file: str | None = None

    def __str__(self) -> str:
        where = ": ".join(p for p in (self.file, self.pointer) if p)
        return f"{where}: {self.message}" if where else self.message


class InputError(Exception):
    """Bad user input: one or more problems, each with a place and a reason."""

    def __init__(self, message: str | None = None, *, pointer: str = "", file: str | None = None,
                 problems: list[Problem] | None = None, total: int | None = None):
        self.problems: list[Problem] = list(problems or [])
        if message is not None:
            self.problems.insert(0, Problem(message, pointer, file))
        if not self.problems:
            self.problems = [Problem("invalid input")]
        self.total = total if total is not None else len(self.problems)
        super().__init__(str(self.problems[0]))

    def lines(self) -> list[str]:
        """The lines the CLI prints (without the ``error:`` prefix), first 20 problems."""
        shown = [str(p) for p in self.problems[:MAX_REPORTED_PROBLEMS]]
        if self.total > len(shown):
            shown.append(f"... and {self.total - len(shown)} more problems")
        return shown


def exit_code_of(main, *args) -> int:
    """Run a script's ``main(*args)``; an :class:`InputError` (a bad data root, a missing split...)
    becomes its ``error:`` lines on stderr and exit code 2, as on the command line, not a traceback."""
    try:
        return int(main(*args) or 0)
    except InputError as exc:
        for line in exc.lines():
            sys.stderr.write(f"error: {line}\n")
        return 2


@dataclass
class ProblemCollector:
    """Collects problems up to a cap, then raises them together as one :class:`InputError`."""

    file: str | None = None
    limit: int = MAX_REPORTED_PROBLEMS
    problems: list[Problem] = field(default_factory=list)
    total: int = 0

    def add(self, message: str, pointer: str = "") -> None:
        self.total += 1
        if len(self.problems) < self.limit:
            self.problems.append(Problem(message, pointer, self.file))

    @property
    def full(self) -> bool:
        return len(self.problems) >= self.limit

    def raise_if_any(self) -> None:
        if self.problems:
            raise InputError(problems=self.problems, total=self.total)
