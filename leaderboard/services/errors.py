"""The refusals every service raises; the web layer answers each with its ``status``."""

from __future__ import annotations


class ServiceError(Exception):
    """A refused request; ``status`` is the HTTP status the web layer answers with."""

    status = 400

    def __init__(self, message: str, status: int | None = None):
        super().__init__(message)
        if status is not None:
            self.status = status


class NotFound(ServiceError):
    status = 404


class LimitReached(ServiceError):
    status = 429
