"""Times as people read them: UTC, with a countdown beside them, and the audit log's details.

Times are Unix seconds; they are shown as ``YYYY-MM-DD HH:MM UTC`` with a countdown such as
"in 3 d 4 h" or "2 h 5 min ago" (whole units, rounded down, the two largest that are not zero).
"""

from __future__ import annotations

import time

_UNITS = ((86400, "d"), (3600, "h"), (60, "min"), (1, "s"))


def fmt_utc(t: float | None) -> str:
    """``2025-04-30T23:59:59Z`` ("" for none)."""
    return "" if t is None else time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))


def span(seconds: float) -> str:
    """A duration in its two largest units: ``3 d 4 h``, ``5 min 10 s``, ``0 s``."""
    left, parts = int(abs(seconds)), []
    for size, name in _UNITS:
        if left >= size or (parts and size > 1):
            parts.append(f"{left // size} {name}")
            left %= size
        if len(parts) == 2:
            break
    parts = [p for p in parts if not p.startswith("0 ")] or ["0 s"]
    return " ".join(parts)


def countdown(t: float | None, now: float | None = None) -> str:
    """``in 3 d 4 h`` for a time ahead, ``2 h 5 min ago`` for one past ("" for none)."""
    if t is None:
        return ""
    d = t - (time.time() if now is None else now)
    return f"in {span(d)}" if d > 0 else f"{span(d)} ago"


def readable(detail: dict) -> dict:
    """A record's fields with every time (a key ending in ``_at``, a number) as ISO 8601 UTC."""
    out = {}
    for k, v in detail.items():
        is_time = k.endswith("_at") and isinstance(v, (int, float)) and not isinstance(v, bool)
        out[k] = fmt_utc(v) if is_time else v
    return out


def readable_detail(detail) -> str:
    """An audit line's detail (a dict) with its times readable, as ``key value, key value``."""
    if not isinstance(detail, dict):
        return "" if detail is None else str(detail)
    return ", ".join(f"{k} {'none' if v is None else v}" for k, v in readable(detail).items())
