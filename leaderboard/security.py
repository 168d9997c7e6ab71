"""Tokens, upload checks and rate limits.

Tokens are 256-bit random strings shown once; the database keeps their SHA-256 (a fast hash is
enough for random secrets of that length) and comparisons use :func:`hmac.compare_digest`.
"""

from __future__ import annotations

import hashlib
import hmac
import io
import re
import secrets
import threading
import time
import zipfile
from collections import deque
from typing import BinaryIO

# The scorer's own zip limits, so the upload check and `boatbench evaluate` agree.
from boatbench.scoring.mot_zip import MAX_MEMBERS as MAX_ZIP_MEMBERS
from boatbench.scoring.mot_zip import MAX_RATIO as MAX_ZIP_RATIO

TOKEN_PREFIX = "bbt_"
MAX_ZIP_UNCOMPRESSED = 1 << 30


class UploadRejected(ValueError):
    """An upload refused before it becomes a submission (size, zip safety)."""


def new_token() -> str:
    return TOKEN_PREFIX + secrets.token_urlsafe(32)


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


def token_matches(token: str, stored_hash: str) -> bool:
    return hmac.compare_digest(hash_token(token), stored_hash)


_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def display_filename(name: str | None) -> str:
    """A harmless label for an uploaded file's name (never used as a path)."""
    base = (name or "").replace("\\", "/").rsplit("/", 1)[-1]
    base = _SAFE.sub("_", base).strip("._") or "submission"
    return base[:100]


def sniff_kind(head: bytes) -> str:
    """``zip`` for a zip archive (by magic number), else ``json``; ``head``: the first bytes."""
    return "zip" if head[:4] in (b"PK\x03\x04", b"PK\x05\x06") else "json"


def check_json_start(head: bytes) -> None:
    """Refuse a JSON upload that cannot be a submission object (junk is never stored)."""
    text = head.lstrip(b" \t\r\n")
    if text.startswith(b"\xef\xbb\xbf"):
        text = text[3:].lstrip(b" \t\r\n")
    if not text.startswith(b"{"):
        raise UploadRejected("not a submission: expected a JSON object (starting with '{') "
                             "or a zip of MOT text files")


def check_zip(data: bytes | BinaryIO, max_uncompressed: int = MAX_ZIP_UNCOMPRESSED) -> None:
    """Refuse zip bombs and odd member paths, reading only the central directory."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(data) if isinstance(data, (bytes, bytearray)) else data)
    except (zipfile.BadZipFile, ValueError) as exc:
        raise UploadRejected(f"not a readable zip archive ({exc})") from None
    infos = zf.infolist()
    if len(infos) > MAX_ZIP_MEMBERS:
        raise UploadRejected(f"zip has {len(infos)} members (expected at most {MAX_ZIP_MEMBERS})")
    total = 0
    for info in infos:
        name = info.filename
        parts = name.replace("\\", "/").split("/")
        if (name.startswith(("/", "\\")) or ".." in parts or ":" in name or "\x00" in name
                or "\\" in name):
            raise UploadRejected(f"zip member {name!r} has an unsafe path (expected plain names like video.txt)")
        if info.flag_bits & 0x1:
            raise UploadRejected(f"zip member {name!r} is encrypted")
        if (info.external_attr >> 16) & 0o170000 == 0o120000:
            raise UploadRejected(f"zip member {name!r} is a symbolic link")
        total += info.file_size
        if info.file_size > 1 << 20 and info.file_size > MAX_ZIP_RATIO * max(info.compress_size, 1):
            raise UploadRejected(f"zip member {name!r} expands {info.file_size // max(info.compress_size, 1)}x "
                                 f"(expected at most {MAX_ZIP_RATIO}x)")
    if total > max_uncompressed:
        raise UploadRejected(f"zip expands to {total} bytes (expected at most {max_uncompressed})")


class DbRateLimiter:
    """:class:`RateLimiter` kept in the database (table ``rate_events``), so that several web
    processes, on one machine or several, share one count per key."""

    def __init__(self, engine, name: str, limit: int, window: float = 60.0):
        self.engine = engine
        self.name = name
        self.limit = limit
        self.window = window

    def _bucket(self, key: str) -> str:
        return f"{self.name}:{key}"[:120]

    def hit(self, key: str) -> float:
        """Record an event; return 0 if allowed, else the seconds to wait."""
        from sqlalchemy import delete, func, insert, select

        from boatbench.leaderboard import db
        from boatbench.leaderboard.tables import rate_events as r

        if self.limit <= 0:
            return 0.0
        bucket, now = self._bucket(key), time.time()
        with db.write(self.engine) as c:
            if secrets.randbelow(100) == 0:      # now and then, forget every idle key
                c.execute(delete(r).where(r.c.at <= now - self.window))
            else:
                c.execute(delete(r).where(r.c.bucket == bucket, r.c.at <= now - self.window))
            n, first = c.execute(select(func.count(), func.min(r.c.at)).where(r.c.bucket == bucket)).one()
            if n >= self.limit:
                return max(first + self.window - now, 0.001)
            c.execute(insert(r).values(bucket=bucket, at=now))
        return 0.0


class RateLimiter:
    """At most ``limit`` events per ``window`` seconds per key (sliding window, in memory)."""

    def __init__(self, limit: int, window: float = 60.0):
        self.limit = limit
        self.window = window
        self._events: dict[str, deque] = {}
        self._lock = threading.Lock()

    def hit(self, key: str) -> float:
        """Record an event; return 0 if allowed, else the seconds to wait."""
        if self.limit <= 0:
            return 0.0
        now = time.monotonic()
        with self._lock:
            q = self._events.setdefault(key, deque())
            while q and q[0] <= now - self.window:
                q.popleft()
            if len(q) >= self.limit:
                return max(q[0] + self.window - now, 0.001)
            q.append(now)
            if len(self._events) > 10_000:   # forget idle keys
                for k in [k for k, v in self._events.items() if not v]:
                    del self._events[k]
            return 0.0
