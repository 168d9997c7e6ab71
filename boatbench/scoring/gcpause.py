"""Pausing Python's cyclic garbage collector while millions of small objects are built.

Parsing a large JSON file creates one dict or list per row; each allocation batch triggers a
collection that walks every object still alive, so parsing and turning rows into columns take
two to three times longer with the collector running. JSON data has no reference cycles, so
pausing loses nothing (reference counting still frees everything). Nested and concurrent uses
are counted: the collector runs again when the last one ends (if it ran before the first).
"""

from __future__ import annotations

import functools
import gc
import threading
from contextlib import contextmanager

_lock = threading.Lock()
_depth = 0
_was_enabled = False


@contextmanager
def paused_gc():
    """Context in which the cyclic garbage collector does not run."""
    global _depth, _was_enabled
    with _lock:
        if _depth == 0:
            _was_enabled = gc.isenabled()
            gc.disable()
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0 and _was_enabled:
                gc.enable()


def gc_paused(func):
    """Decorator: run ``func`` inside :func:`paused_gc`."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with paused_gc():
            return func(*args, **kwargs)
    return wrapper
