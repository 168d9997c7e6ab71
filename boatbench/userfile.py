"""Reading a file a user named (a submission, a ground truth, a MOTChallenge text, a phases file):
the one place that turns the operating system's errors and a file's form into :class:`InputError`.

Every message names the file as the user gave it: ``no such file``, ``is a folder, expected
<what>``, ``permission denied``, ``cannot read: <reason>``, ``file is N bytes, more than the limit
of M``, ``expected a UTF-8 text file``; JSON is strict RFC 8259 by orjson (no ``NaN`` /
``Infinity`` tokens, no trailing commas), the same rule for submissions and ground truth.
"""

from __future__ import annotations

from pathlib import Path

import orjson

from boatbench.errors import InputError


def read_bytes(path, *, what: str = "a file", max_bytes: int | None = None, limit_hint: str = "",
               label: str | None = None) -> bytes:
    """The bytes of the file at ``path``. ``what``: what the user should have named (``"a JSON
    file"``), for the message about a folder; ``max_bytes``: the largest size read (``limit_hint``
    follows the limit in its message, e.g. ``" (--max-bytes)"``); ``label``: how every message
    names the file (default: the path as given)."""
    path = Path(path)
    shown = label or str(path)
    try:
        if path.is_dir():
            raise InputError(f"is a folder, expected {what}", file=shown)
        if max_bytes is not None:
            size = path.stat().st_size
            if size > max_bytes:
                raise InputError(f"file is {size} bytes, more than the limit of {max_bytes}{limit_hint}", file=shown)
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError("no such file", file=shown) from None
    except PermissionError:
        raise InputError("permission denied", file=shown) from None
    except IsADirectoryError:
        raise InputError(f"is a folder, expected {what}", file=shown) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=shown) from None


def read_text(path, *, what: str = "a text file", max_bytes: int | None = None, label: str | None = None) -> str:
    """The UTF-8 text of the file at ``path`` (a byte-order mark dropped): the errors of
    :func:`read_bytes`, and ``expected a UTF-8 text file`` for other bytes."""
    data = read_bytes(path, what=what, max_bytes=max_bytes, label=label)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError("expected a UTF-8 text file", file=label or str(path)) from None


def parse_json(data: bytes, name: str, warnings: list[str] | None = None):
    """``data`` as strict JSON (orjson), with messages that give line and column. A UTF-8 byte-order
    mark is dropped with a warning (appended to ``warnings`` where given); UTF-16/32, an empty file,
    ``NaN`` / ``Infinity``, trailing commas and nesting deeper than 1024 levels are refused."""
    if not data or data.isspace():          # (as ``not data.strip()``, without copying the file)
        raise InputError("empty file, expected a JSON object", file=name)
    if data[:4] in (b"\x00\x00\xfe\xff", b"\xff\xfe\x00\x00") or data[:2] in (b"\xfe\xff", b"\xff\xfe"):
        raise InputError("file is UTF-16/UTF-32 encoded, expected UTF-8 (save it as UTF-8)", file=name)
    if data[:3] == b"\xef\xbb\xbf":
        data = data[3:]
        if warnings is not None:
            warnings.append(f"{name}: UTF-8 byte-order mark ignored")
    try:
        return orjson.loads(data)
    except orjson.JSONDecodeError as exc:
        msg = str(exc)
        if "recursion" in msg or "depth" in msg:
            raise InputError("not valid JSON: nested deeper than 1024 levels", file=name) from None
        raise InputError(f"not valid JSON: {msg} (NaN, Infinity and trailing commas are not JSON)"
                         if "expected a JSON value" in msg else f"not valid JSON: {msg}", file=name) from None
