"""The kinds of value a record's key holds (:class:`Int`, :class:`Real`, :class:`Str`, :class:`Enum`,
:class:`Vector`, :class:`Probs`, :class:`Obj`, :class:`Array`, :class:`Time`, :class:`Value`, ...).

Each kind gives its JSON Schema (:meth:`Kind.schema`), the msgspec annotation of the typed decoder
(:meth:`Kind.annotation`, :meth:`Kind.typed_array`) and the column check that every message about
a value's form comes from (:meth:`Kind.column`, :meth:`Kind.array_column`). Absent values become
the kind's default in the columns: NaN for numbers, -1 for integers, ``None`` for strings, NaN
rows for vectors.
"""

from __future__ import annotations

import itertools
import json
import math
import operator
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Annotated

import msgspec
import numpy as np

from boatbench.errors import ProblemCollector, describe_value

#: The one "key absent from this row" marker of every decoder and checker.
ABSENT = msgspec.UNSET
_ABSENT_TYPE = type(ABSENT)
#: The typed decoder's integers (within 64 bits, -2**63 excluded) and its mark of an absent one.
_INT_ABSENT = -(1 << 63)
_TYPED_INT = Annotated[int, msgspec.Meta(ge=_INT_ABSENT + 1, le=(1 << 63) - 1)]
_NUMBER_TYPES = {int, float}


def _is_number(v) -> bool:
    return type(v) in _NUMBER_TYPES


def _is_integer(v) -> bool:
    t = type(v)
    return (t is int and -(1 << 63) <= v < (1 << 63)) or (t is float and v.is_integer() and abs(v) < 2.0 ** 63)


class _Report:
    """Where a column's problems go: the collector, and the pointer of row ``i``'s key. ``typed``: the
    values come from the typed decoder, which has checked every value's type against the key's
    annotation already; the kinds then skip only their type scans (ranges and lengths still run)."""

    def __init__(self, pc: ProblemCollector, where, typed: bool = False, absent: int | None = None):
        self.pc, self.where, self.typed, self._absent = pc, where, typed, absent

    def some_absent(self, values) -> bool:
        """Whether some row lacks the key (counted once by the record)."""
        return self._absent > 0 if self._absent is not None else ABSENT in values

    def rows(self, idx, message_of) -> None:
        for i in idx[:self.pc.limit]:
            self.pc.add(message_of(int(i)), self.where(int(i)))
        self.pc.total += max(0, len(idx) - self.pc.limit)


def _range_words(lo, hi, lo_open=False):
    out = []
    if lo is not None:
        out.append((">" if lo_open else ">=", lo))
    if hi is not None:
        out.append(("<=", hi))
    return out


# --- kinds ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Kind:
    """What a key holds. ``column`` checks a list of values (``ABSENT`` where absent) and returns the
    column, or None after reporting the rows that do not fit."""

    def schema(self) -> dict:
        raise NotImplementedError

    def annotation(self):
        return object

    def column(self, values: list, n: int, report: _Report, context: dict):
        raise NotImplementedError

    def typed_array(self, required: bool):
        """How the typed decoder reads this kind straight into an array (no list of values per key):
        ``(annotation, default, to_array, present_of)`` or None (the values stay a list). The struct
        field gets ``annotation`` and, for an optional key, ``default`` (a value no JSON document
        decodes to); ``to_array(values, n)`` turns the rows' values into the array and
        ``present_of(array)`` tells the rows that carry the key. :meth:`array_column` checks it."""
        return None

    def array_column(self, arr, present, report: _Report, context: dict):
        """The checks of :meth:`column` that follow the conversion, on an array from :meth:`typed_array`."""
        raise NotImplementedError


def _as_written(values, report: _Report, fits, expected: str):
    """The column as written (absent = None) when every present value ``fits``; else report the
    rows that do not (``expected ..., got ...``) and return None."""
    bad = [i for i, v in enumerate(values) if v is not ABSENT and not fits(v)]
    if bad:
        report.rows(bad, lambda i: f"expected {expected}, got {describe_value(values[i])}")
        return None
    return [None if v is ABSENT else v for v in values]


def _check_range(arr, present, lo, hi, report, values, lo_open=False):
    bad = np.zeros(arr.shape[0], bool)
    with np.errstate(invalid="ignore"):
        for word, bound in _range_words(lo, hi, lo_open):
            fails = {">=": arr < bound, ">": arr <= bound, "<=": arr > bound}[word] & present
            rows = np.flatnonzero(fails & ~bad)
            report.rows(rows, lambda i, w=word, b=bound: f"expected a value {w} {b}, got {describe_value(values[i])}")
            bad |= fails
    return None if bad.any() else arr


@dataclass(frozen=True)
class Real(Kind):
    """A JSON number (not a boolean), as float64; absent = NaN."""

    unit: str = ""
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    nullable: bool = False       # ``null`` allowed (read as NaN)
    unknown: float | None = None  # a value that means "unknown" (SeaDronesSee's speed -1): read as NaN
    finite: bool = False         # NaN / Infinity literals (Python's json.dump writes them) refused
    text: bool = False           # a number written as a string ("12.5", as some metadata logs do) is read

    def schema(self) -> dict:
        out = {"type": ["number", "null"] if self.nullable else "number"}
        if self.text:
            out["type"] = [*out["type"], "string"] if isinstance(out["type"], list) else [out["type"], "string"]
        if self.min is not None:
            out["exclusiveMinimum" if self.min_exclusive else "minimum"] = self.min
        if self.max is not None:
            out["maximum"] = self.max
        return out

    def annotation(self):
        return float | None if self.nullable else float

    def column(self, values, n, report, context):
        if report.typed:         # floats, ABSENT where absent, None where null
            types = {float} | ({_ABSENT_TYPE} if report.some_absent(values) else set()) \
                | ({type(None)} if self.nullable and operator.countOf(values, None) else set())
        else:
            types = set(map(type, values))
        if self.text and str in types:
            values = self._numbers_of_text(values, report)
            if values is None:
                return None
            types = set(map(type, values))
        ok = {int, float, _ABSENT_TYPE} | ({type(None)} if self.nullable else set())
        if not types <= ok:
            what = "a number or null" if self.nullable else "a number"
            report.rows([i for i, v in enumerate(values) if type(v) not in ok],
                        lambda i: f"expected {what}, got {describe_value(values[i])}")
            return None
        if types <= _NUMBER_TYPES:
            arr = np.fromiter(values, dtype=np.float64, count=n)
        else:
            arr = np.array([np.nan if v is ABSENT or v is None else v for v in values], dtype=np.float64)
        if self.finite and float in types and not np.isfinite(arr).all():    # NaN: absent, null or a literal
            bad = [i for i, v in enumerate(values) if type(v) is float and not math.isfinite(v)]
            if bad:
                report.rows(bad, lambda i: f"expected a finite number, got {describe_value(values[i])}")
                return None
        return self._checked(arr, report, values)

    @staticmethod
    def _numbers_of_text(values, report):
        """``values`` with each string read as the number it writes; None after reporting those that write none."""
        out, bad = list(values), []
        for i, v in enumerate(values):
            if type(v) is str:
                try:
                    out[i] = float(v)
                except ValueError:
                    bad.append(i)
        if bad:
            what = "a number or null"
            report.rows(bad, lambda i: f"expected {what}, got {describe_value(values[i])}")
            return None
        return out

    def _checked(self, arr, report, shown):
        if self.unknown is not None:
            arr[arr == self.unknown] = np.nan
        if self.min is None and self.max is None:
            return arr
        return _check_range(arr, ~np.isnan(arr), self.min, self.max, report, shown, self.min_exclusive)

    def typed_array(self, required):
        if self.nullable:
            return None          # null and absent differ (present): the values stay a list
        # msgspec decodes no JSON number to NaN or infinity, so NaN marks the absent
        return float, math.nan, lambda values, n: np.fromiter(values, np.float64, n), lambda arr: ~np.isnan(arr)

    def array_column(self, arr, present, report, context):
        return self._checked(arr, report, arr)



@dataclass(frozen=True)
class Int(Kind):
    """A JSON integer within 64 bits (an integral float such as ``3.0`` too), as int64; absent = -1."""

    min: int | None = None
    max: int | None = None

    def schema(self) -> dict:
        out = {"type": "integer"}
        if self.min is not None:
            out["minimum"] = self.min
        if self.max is not None:
            out["maximum"] = self.max
        return out

    def annotation(self):
        return int

    def column(self, values, n, report, context):
        types = ({int, _ABSENT_TYPE} if report.some_absent(values) else {int}) if report.typed \
            else set(map(type, values))
        arr = None
        if types <= {int, _ABSENT_TYPE}:
            try:
                arr = (np.fromiter(values, dtype=np.int64, count=n) if _ABSENT_TYPE not in types
                       else np.array([-1 if v is ABSENT else v for v in values], dtype=np.int64))
            except OverflowError:
                pass
        if arr is None:
            bad = [i for i, v in enumerate(values) if not (v is ABSENT or _is_integer(v))]
            if bad:
                report.rows(bad, lambda i: f"expected an integer (within 64 bits), got {describe_value(values[i])}")
                return None
            arr = np.array([-1 if v is ABSENT else int(v) for v in values], dtype=np.int64)
        if self.min is None and self.max is None:
            return arr
        present = np.fromiter(map(operator.is_not, values, itertools.repeat(ABSENT)), bool, count=n)
        return _check_range(arr, present, self.min, self.max, report, values)

    def typed_array(self, required):
        # the typed decoder takes -2**63 + 1 .. 2**63 - 1, so -2**63 marks the absent (a row that
        # writes -2**63 or a value beyond 64 bits goes the general way, which reads or reports it)
        return (_TYPED_INT, _INT_ABSENT, lambda values, n: np.fromiter(values, np.int64, n),
                lambda arr: arr != _INT_ABSENT)


    def array_column(self, arr, present, report, context):
        if not present.all():
            arr[~present] = -1
        if self.min is None and self.max is None:
            return arr
        return _check_range(arr, present, self.min, self.max, report, arr)


@dataclass(frozen=True)
class Bool(Kind):
    """``true``/``false`` as bool; absent = False. ``integers=True``: 0 and 1 too (COCO's ``iscrowd``)."""

    integers: bool = False

    def schema(self) -> dict:
        return {"type": ["boolean", "integer"]} if self.integers else {"type": "boolean"}

    def annotation(self):
        return bool | int if self.integers else bool

    def column(self, values, n, report, context):
        def ok(v):
            return v is ABSENT or type(v) is bool or (self.integers and type(v) is int and v in (0, 1))

        if not set(map(type, values)) <= {bool, _ABSENT_TYPE}:
            bad = [i for i, v in enumerate(values) if not ok(v)]
            if bad:
                report.rows(bad, lambda i: f"expected true or false, got {describe_value(values[i])}")
                return None
        return np.fromiter((v is not ABSENT and bool(v) for v in values), bool, count=n)



@dataclass(frozen=True)
class Str(Kind):
    """A JSON string; absent = None."""

    min_length: int = 0

    def schema(self) -> dict:
        return {"type": "string", **({"minLength": self.min_length} if self.min_length else {})}

    def annotation(self):
        return str


    def column(self, values, n, report, context):
        if not report.typed and not set(map(type, values)) <= {str, _ABSENT_TYPE}:
            report.rows([i for i, v in enumerate(values) if not (v is ABSENT or type(v) is str)],
                        lambda i: f"expected a string, got {describe_value(values[i])}")
            return None
        if self.min_length:
            short = [i for i, v in enumerate(values) if v is not ABSENT and len(v) < self.min_length]
            if short:
                report.rows(short, lambda i: f"expected a non-empty string, got {describe_value(values[i])}")
                return None
        return [None if v is ABSENT else v for v in values] if report.some_absent(values) else values


@dataclass(frozen=True)
class Label(Kind):
    """A JSON string or number (a version "1.0" or 1.0); kept as written; absent = None."""

    def schema(self) -> dict:
        return {"type": ["string", "number"]}

    def column(self, values, n, report, context):
        return _as_written(values, report, lambda v: type(v) in (str, int, float), "a string or a number")


@dataclass(frozen=True)
class Time(Kind):
    """A moment: a number of seconds as is, or an ISO-8601 string (``2020-08-27 13:58:30.5``; UTC
    unless it names a zone) as epoch seconds, as float64; anything else (and absent) = NaN, unknown."""

    def schema(self) -> dict:
        return {"type": ["number", "string", "null"]}

    def column(self, values, n, report, context):
        return np.fromiter((math.nan if t is None else t for t in map(parse_time, values)), np.float64, count=n)


def parse_time(value) -> float | None:
    """Seconds: a number as is, an ISO-8601 string (``2020-08-27 13:58:30.5``) as UTC epoch seconds; else None."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, str):
        text = value.strip().replace("Z", "+00:00")
        for candidate in (text, text.replace(" ", "T", 1)):
            try:
                dt = datetime.fromisoformat(candidate)
            except ValueError:
                continue
            if dt.tzinfo is None:
                dt = dt.replace(tzinfo=timezone.utc)
            return dt.timestamp()
    return None


@dataclass(frozen=True)
class Value(Kind):
    """Any JSON value, kept as written (a rule of the reader gives it its meaning); absent = None."""

    def schema(self) -> dict:
        return {}

    def column(self, values, n, report, context):
        return [None if v is ABSENT else v for v in values]


@dataclass(frozen=True)
class Enum(Kind):
    """One of a few JSON values."""

    choices: tuple = ()

    def schema(self) -> dict:
        return {"enum": list(self.choices)}

    def column(self, values, n, report, context):
        allowed = ", ".join(json.dumps(a) for a in self.choices)
        return _as_written(values, report, lambda v: any(type(v) is type(c) and v == c for c in self.choices),
                           f"one of {allowed}")


@dataclass(frozen=True)
class Array(Kind):
    """A JSON array of anything (its items are another record's business)."""

    def schema(self) -> dict:
        return {"type": "array"}

    def column(self, values, n, report, context):
        return _as_written(values, report, lambda v: type(v) is list, "an array")


@dataclass(frozen=True)
class Obj(Kind):
    """A JSON object, its keys described by ``record`` (unknown keys allowed)."""

    record: object = None        # a :class:`~boatbench.records.record.Record`, or None: any keys
    nullable: bool = False       # ``null`` allowed (read as None)
    #: the reader checks the objects' keys column-wise itself (images[].meta): here only that each is an object
    apart: bool = False

    def schema(self) -> dict:
        out = self.record.json_schema(closed=False) if self.record else {"type": "object"}
        return {**out, "type": ["object", "null"]} if self.nullable else out


    def column(self, values, n, report, context):
        column = _as_written(values, report, lambda v: type(v) is dict or (self.nullable and v is None),
                             f"an object{' or null' if self.nullable else ''}")
        if column is None:
            return None
        if self.record is not None and not self.apart:
            before = report.pc.total
            for i, v in enumerate(values):
                if type(v) is dict:
                    self.record.check_object(v, report.pc, report.where(i))
            if report.pc.total > before:
                return None
        return column


@dataclass(frozen=True)
class Vector(Kind):
    """An array of ``length`` numbers, as an (n, length) float64 block; absent = a NaN row.
    ``length`` may name a context value (``"yaw_bins"``) that the enclosing document declares."""

    length: int | str = 4
    words: str = ""              # what the numbers are, for messages: "[x, y, w, h]"
    item_min: float | None = None   # schema only; the consistency checks report it with the sum
    #: per position: the smallest value allowed (``(None, None, 0, 0)``: w and h >= 0), checked here
    position_min: tuple = ()
    finite: bool = False         # NaN / Infinity literals refused

    def schema(self) -> dict:
        items = {"type": "number", **({"minimum": self.item_min} if self.item_min is not None else {})}
        out = {"type": "array", "items": items}
        if self.position_min:
            out = {"type": "array", "minItems": self.length, "maxItems": self.length,
                   "prefixItems": [{"type": "number", **({} if m is None else {"minimum": m})}
                                   for m in self.position_min]}
        if isinstance(self.length, int):
            out.update(minItems=self.length, maxItems=self.length)
        return out

    def annotation(self):
        return tuple[(float,) * self.length] if isinstance(self.length, int) else list[float]

    def _items_fit(self, arr, idx, report, shown) -> bool:
        """Whether every item is at least its position's minimum; else the first item too small in
        each row is reported at its own pointer (``shown(k, j)``: the value as written)."""
        low = np.zeros(arr.shape, bool)
        for j, lo in enumerate(self.position_min):
            if lo is not None:
                low[:, j] = arr[:, j] < lo
        if not low.any():
            return True
        pc = report.pc
        rows = np.flatnonzero(low.any(axis=1))
        for k in rows[:pc.limit].tolist():
            j = int(np.argmax(low[k]))
            lo = self.position_min[j]
            what = "a non-negative number" if lo == 0 else f"a number >= {lo:g}"
            pc.add(f"expected {what}, got {describe_value(shown(k, j))}", report.where(int(idx[k])) + f"/{j}")
        pc.total += max(0, len(rows) - pc.limit)
        return False

    def typed_array(self, required):
        if not (required and isinstance(self.length, int)):
            return None          # an optional vector (absent rows) or one of a declared length: a list
        length = self.length
        return (self.annotation(), ABSENT,
                lambda values, n: np.fromiter(itertools.chain.from_iterable(values), np.float64,
                                              n * length).reshape(n, length),
                lambda arr: np.ones(arr.shape[0], bool))


    def array_column(self, arr, present, report, context):
        # msgspec's floats are finite: only the items' minimums are left to check
        return arr if self._items_fit(arr, np.arange(arr.shape[0]), report, lambda k, j: arr[k, j]) else None

    def expected(self, length) -> str:
        if isinstance(self.length, str):
            return f"an array of {self.length} = {length} numbers"
        return f"an array of {length} numbers" + (f" {self.words}" if self.words else "")

    def column(self, values, n, report, context):
        if report.some_absent(values):
            idx = np.flatnonzero(np.fromiter(map(operator.is_not, values, itertools.repeat(ABSENT)), bool, count=n))
            sel = [values[i] for i in idx]
        else:
            idx, sel = np.arange(n), values
        if not sel:
            return None
        length = self.length if isinstance(self.length, int) else context.get(self.length)
        if report.typed and isinstance(self.length, int):
            pass                                 # typed: tuples of exactly this length of floats
        elif not set(map(type, sel)) <= {list, tuple}:       # tuple: from the typed decoder
            report.rows([int(idx[k]) for k, v in enumerate(sel) if type(v) not in (list, tuple)],
                        lambda i: f"expected {self.expected(length)}, got {describe_value(values[i])}")
            return None
        elif set(map(len, sel)) != {length}:
            report.rows([int(idx[k]) for k, v in enumerate(sel) if len(v) != length],
                        lambda i: f"expected {self.expected(length)}, got an array of {len(values[i])}")
            return None
        elif not report.typed and not set(map(type, itertools.chain.from_iterable(sel))) <= _NUMBER_TYPES:
            pc = report.pc
            for k, v in enumerate(sel):
                for j, x in enumerate(v):
                    if not _is_number(x):
                        pc.add(f"expected a number, got {describe_value(x)}", report.where(int(idx[k])) + f"/{j}")
                        if pc.full:
                            return None
            return None
        arr = np.fromiter(itertools.chain.from_iterable(sel), dtype=np.float64,
                          count=len(sel) * length).reshape(len(sel), length)
        if self.finite and not np.isfinite(arr).all():
            rows, cols = np.nonzero(~np.isfinite(arr))
            pc = report.pc
            for k, j in zip(rows[:pc.limit].tolist(), cols[:pc.limit].tolist()):
                pc.add(f"expected a finite number, got {describe_value(sel[k][j])}", report.where(int(idx[k])) + f"/{j}")
            pc.total += max(0, len(rows) - pc.limit)
            return None
        if not self._items_fit(arr, idx, report, lambda k, j: sel[k][j]):
            return None
        if idx.size == n:
            return arr
        out = np.full((n, length), np.nan)
        out[idx] = arr
        return out


def Probs(length: str = "yaw_bins") -> Vector:
    """A distribution over ``length`` equal bins (non-negative numbers summing to 1)."""
    return Vector(length=length, item_min=0)

