"""One declarative description of each input record, and everything derived from it.

A :class:`Record` lists its :class:`Key` entries: each key's kind (:class:`Int`, :class:`Real`,
:class:`Str`, :class:`Enum`, :class:`Vector`, :class:`Probs`, :class:`Obj`, :class:`Array`,
:class:`Time`, :class:`Value`), whether it is required, its range, unit and other spellings
(:class:`Alias`). From that one description come

* the JSON Schemas shipped in ``schemas/`` (:meth:`Record.json_schema`, :func:`submission_schema`),
* the typed decoder (:func:`decode_typed` with :meth:`Record.struct_of`: msgspec structs built
  from the keys the first rows carry),
* the one column-wise checker (:meth:`Record.check_rows`) that turns rows into columns and produces
  every message about a row's form (``expected a number, got "abc"``, ``missing required key``).

Rows from a general JSON parser (dicts) become per-key value lists with :data:`ABSENT` where a row
lacks the key; rows from the typed decoder become the same lists or, for numbers and boxes, arrays
read straight off the structs (:meth:`Kind.typed_array`); the checker takes either, and each kind
runs the same checks after the conversion, so the fast and the general path are one path after
decoding. Absent values become the kind's default in the columns: NaN for numbers, -1 for
integers, ``None`` for strings, NaN rows for vectors. Values of ``Int`` keys may be written as
integral floats (``3.0``), as JSON Schema's ``integer`` allows; the typed decoder refuses them, and
the general path reads such a file.
"""

from __future__ import annotations

import itertools
import json
import math
import operator
from dataclasses import dataclass, field
from datetime import datetime, timezone
from functools import cached_property, lru_cache
from typing import Annotated

import msgspec
import numpy as np

from boatbench.errors import InputError, ProblemCollector, describe_value, json_pointer

try:            # the compiled row decoder, built at install where a C compiler is present (setup.py)
    from boatbench import _rowjson
except ImportError:
    _rowjson = None

#: The one "key absent from this row" marker of every decoder and checker.
ABSENT = msgspec.UNSET
_ABSENT_TYPE = type(ABSENT)
#: The typed decoder's integers (within 64 bits, -2**63 excluded) and its mark of an absent one.
_INT_ABSENT = -(1 << 63)
_TYPED_INT = Annotated[int, msgspec.Meta(ge=_INT_ABSENT + 1, le=(1 << 63) - 1)]
_NUMBER_TYPES = {int, float}
#: The compiled row decoder's mark of a ``null`` number (a NaN that no arithmetic makes; ``_rowjson.c``).
_NULL_NAN_BITS = np.uint64(0x7FF8000000000001)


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

    def row_code(self, required: bool) -> int | None:
        """How the compiled row decoder (``boatbench._rowjson``) reads this kind: 0 an integer into
        int64 (absent: -2**63, as :meth:`typed_array`), 1 a number into float64 (absent: NaN), 2 a
        string (absent: ABSENT), 3 four numbers (required keys only), 4 a number or null into float64
        (absent: NaN, null: the NaN of bits ``_NULL_NAN_BITS``), 6 true / false and 7 true / false /
        0 / 1 into uint8 (1, 0; absent: 2), 8 any value as its raw JSON (:func:`decode_compiled` parses
        them all with one msgspec call); None: not at all (a row with the key makes it decline)."""
        return None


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

    def row_code(self, required):
        return None if self.text else 4 if self.nullable else 1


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

    def row_code(self, required):
        return 0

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

    def row_code(self, required):
        return 7 if self.integers else 6

    def array_column(self, arr, present, report, context):
        return arr == 1          # the compiled decoder's 1 / 0 / 2 (absent): absent = False


@dataclass(frozen=True)
class Str(Kind):
    """A JSON string; absent = None."""

    min_length: int = 0

    def schema(self) -> dict:
        return {"type": "string", **({"minLength": self.min_length} if self.min_length else {})}

    def annotation(self):
        return str

    def row_code(self, required):
        return 2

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

    record: "Record | None" = None
    nullable: bool = False       # ``null`` allowed (read as None)
    #: the reader checks the objects' keys column-wise itself (images[].meta): here only that each is an object
    apart: bool = False

    def schema(self) -> dict:
        out = self.record.json_schema(closed=False) if self.record else {"type": "object"}
        return {**out, "type": ["object", "null"]} if self.nullable else out

    def row_code(self, required):
        return 8                 # the value's raw JSON, parsed by msgspec as the typed path does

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

    def row_code(self, required):
        return 3 if required and self.length == 4 else None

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


# --- keys and records -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Alias:
    """Another spelling of a key that a real format uses (``"name:"`` in SeaDronesSee's videos), read
    as the key where the row lacks it, with a warning that names the rule (``warn=False``: a key
    family that is as valid as the key's own spelling, such as DJI flight-log names). Messages
    about a value read so name the key as the row spells it."""

    name: str
    rule: str
    warn: bool = True


@dataclass(frozen=True)
class Key:
    """One key of a record: name, kind, required, unit and a short description (degrees, pixels, ...);
    ``aliases``: the format quirks that spell it otherwise."""

    name: str
    kind: Kind
    required: bool = False
    description: str = ""
    aliases: tuple = ()
    #: the value of rows that lack the key (COCO's category_id 1); None: the kind's absent value
    default: object = None
    #: in every row or in none (a file that gives some rows a frame_index is inconsistent)
    all_or_none: bool = False


@dataclass(frozen=True)
class Columns:
    """A checked record array: ``columns[key]`` (absent rows filled with the kind's default; None for a
    vector no row carries), ``present[key]`` (bool per row), ``n`` rows, ``warnings``."""

    columns: dict
    present: dict
    n: int
    warnings: list = field(default_factory=list)


def _absent_column(kind: Kind, n: int):
    if isinstance(kind, (Real, Time)):
        return np.full(n, np.nan)
    if isinstance(kind, Int):
        return np.full(n, -1, np.int64)
    if isinstance(kind, Bool):
        return np.zeros(n, bool)
    if isinstance(kind, Vector):
        return np.full((n, kind.length), np.nan) if isinstance(kind.length, int) else None
    return [None] * n


def _row_order(problem) -> tuple:
    parts = problem.pointer.split("/")
    row = int(parts[2]) if len(parts) > 2 and parts[2].isdigit() else -1
    return (row, problem.pointer)


@dataclass(frozen=True)
class Record:
    """The description of one kind of row (a yaw prediction, a tracking box, an envelope...).

    ``any_of``: alternative sets of keys of which a row must carry one in full (after ``required``).
    ``noun``: how warnings name the rows' keys ("prediction" -> "unknown prediction keys ignored").
    """

    name: str
    keys: tuple
    any_of: tuple = ()
    noun: str = ""
    description: str = ""
    #: unknown keys are the format's own (COCO's area, segmentation, source): read on without a warning
    open: bool = False

    @cached_property
    def by_name(self) -> dict:
        return {k.name: k for k in self.keys}

    # -- JSON Schema --

    def json_schema(self, *, closed: bool = False) -> dict:
        props = {}
        for k in self.keys:
            s = dict(k.kind.schema())
            if k.description:
                s["description"] = k.description
            if k.default is not None:
                s["default"] = k.default
            props[k.name] = s
            for a in k.aliases:
                props[a.name] = {**k.kind.schema(), "description": f'{a.rule}: read as "{k.name}"'}
        out = {"type": "object", "properties": props}
        if self.description:
            out = {"description": self.description, **out}
        required = [k.name for k in self.keys if k.required and not k.aliases]
        if required:
            out["required"] = required
        alternatives = [[{"required": list(group)} for group in self.any_of]] if self.any_of else []
        alternatives += [[{"required": [n]} for n in (k.name, *(a.name for a in k.aliases))]
                         for k in self.keys if k.required and k.aliases]
        if len(alternatives) == 1:
            out["anyOf"] = alternatives[0]
        elif alternatives:
            out["allOf"] = [{"anyOf": alt} for alt in alternatives]
        if closed:
            out["additionalProperties"] = False
        return out

    # -- the typed decoder --

    @cached_property
    def struct(self):
        """A msgspec Struct of these keys (unknown keys refused; an optional key's default marks it
        absent: ABSENT, or NaN / -2**63 for numbers, :meth:`Kind.typed_array`)."""
        return self.struct_of(None)

    def struct_of(self, names: frozenset | None):
        """The Struct of the required keys and the optional ones in ``names`` (None: every key), so
        that reading rows that carry few of the optional keys costs no pass over the others. A row
        with another key of the record is refused as an unknown key, as by :attr:`struct` a key of
        no record; :func:`decode_typed` then decodes again with the full struct."""
        if names is not None and (any(k.aliases for k in self.keys) or names >= set(self.by_name)):
            names = None
        cache = self.__dict__.setdefault("_structs", {})
        if names not in cache:
            fields, rename = [], {}
            for k in self.keys:
                if names is not None and not k.required and k.name not in names:
                    continue
                t = k.kind.annotation()
                typed = k.kind.typed_array(k.required and not k.aliases)
                if k.required and not k.aliases:
                    fields.append((k.name, t if typed is None else typed[0]))
                elif typed is not None:
                    fields.append((k.name, typed[0], typed[1]))
                else:
                    fields.append((k.name, t | msgspec.UnsetType, ABSENT))
                for j, a in enumerate(k.aliases):
                    fields.append((f"{k.name}__alias{j}", t | msgspec.UnsetType, ABSENT))
                    rename[f"{k.name}__alias{j}"] = a.name
            cache[names] = msgspec.defstruct(f"_{self.name.replace(' ', '_')}", fields, kw_only=True,
                                             rename=rename or None, forbid_unknown_fields=True, gc=False)
        return cache[names]

    def keys_in(self, first_rows: bytes) -> frozenset:
        """The names of this record's keys that occur quoted in ``first_rows`` (the first bytes of an
        array of these rows): the optional keys :meth:`struct_of` is built for."""
        return frozenset(k.name for k in self.keys if b'"%s"' % k.name.encode() in first_rows)

    def struct_columns(self, rows: list, *, context: dict | None = None) -> Columns | None:
        """Columns of rows that the typed decoder made (instances of :meth:`struct_of`), or None where
        the checker finds a problem (the general path then reports it with the pointers). Keys the
        rows' struct lacks are absent from every row; required keys are in every row."""
        if any(k.aliases for k in self.keys):
            return None          # the general path reads aliases, with their warning
        n = len(rows)
        values, absent, arrays = {}, {}, {}
        for name in (type(rows[0]).__struct_fields__ if rows else ()):
            k = self.by_name[name]
            typed = k.kind.typed_array(k.required)
            if typed is not None:        # one pass over the rows into an array
                arr = typed[2](map(operator.attrgetter(name), rows), n)
                present = typed[3](arr)
                arrays[name] = (arr, present)
                absent[name] = n - int(np.count_nonzero(present))
            else:
                v = values[name] = list(map(operator.attrgetter(name), rows))
                absent[name] = 0 if k.required else operator.countOf(v, ABSENT)
        return self._typed_columns(values, n, absent, arrays, context)

    def _typed_columns(self, values, n, absent, arrays, context) -> Columns | None:
        pc = ProblemCollector()
        cols = self._columns(values, n, pc, "rows", context or {}, seen=None, typed=True, absent=absent, arrays=arrays)
        return None if pc.problems or pc.total else cols

    @cached_property
    def row_codes(self) -> tuple:
        """``((name, code, required), ...)`` of the keys that the compiled row decoder
        (``boatbench._rowjson``) reads (:meth:`Kind.row_code`); a row with any other key makes it decline."""
        if any(k.aliases for k in self.keys):
            return ()
        return tuple((k.name, code, k.required) for k in self.keys
                     if (code := k.kind.row_code(k.required)) is not None)

    def buffer_columns(self, n: int, raw: dict, present: dict, *, context: dict | None = None) -> Columns | None:
        """Columns of rows that the compiled row decoder read: ``raw[name]`` a buffer of the key's
        numbers (:meth:`Kind.row_code`'s markers where a row lacks it) or a list of strings (ABSENT
        where absent), ``present[name]`` how many rows carry it; the same checks as
        :meth:`struct_columns`, or None where the checker finds a problem."""
        if any(k.aliases for k in self.keys):
            return None
        values, absent, arrays = {}, {}, {}
        for k in self.keys:
            if k.name not in raw:
                continue
            absent[k.name] = n - present[k.name]
            buf = raw[k.name]
            if type(buf) is list:
                values[k.name] = buf
                continue
            arr = np.frombuffer(buf, np.int64 if isinstance(k.kind, Int) else np.uint8 if isinstance(k.kind, Bool)
                                else np.float64)
            if isinstance(k.kind, Bool):
                arrays[k.name] = (arr, arr != 2)
                continue
            if isinstance(k.kind, Vector):
                arr = arr.reshape(n, k.kind.length)
            if isinstance(k.kind, Real) and k.kind.nullable:     # null: its own NaN, read as NaN; present
                bits = arr.view(np.uint64)
                null = bits == _NULL_NAN_BITS
                mask = null | ~np.isnan(arr)
                arr[null] = np.nan
            else:
                mask = k.kind.typed_array(k.required)[3](arr)
            arrays[k.name] = (arr, mask)
        return self._typed_columns(values, n, absent, arrays, context)

    # -- the checker --

    def check_rows(self, rows: list, *, file: str, pointer: str, context: dict | None = None,
                   inner: tuple = ()) -> Columns:
        """Check a list of rows (dicts from a JSON parser) and turn it into columns; raises
        :class:`~boatbench.errors.InputError` with every problem (the first 20 shown). ``inner``:
        where in each array item the row stands (``("meta",)``: ``/images/<i>/meta/<key>``)."""
        pc = ProblemCollector(file=file)
        n = len(rows)
        if set(map(type, rows)) - {dict}:
            nondict = [i for i, r in enumerate(rows) if type(r) is not dict]
            for i in nondict[:pc.limit]:
                pc.add(f"expected an object, got {describe_value(rows[i])}", json_pointer(pointer, i))
            pc.total += max(0, len(nondict) - pc.limit)
            pc.raise_if_any()
        values = {}
        for k in self.keys:      # keys every row has: one C-level pass each
            try:
                values[k.name] = list(map(operator.itemgetter(k.name), rows))
            except KeyError:
                pass
        if n and set(map(len, rows)) == {len(values)}:
            seen = set(values)
        else:
            seen = set(itertools.chain.from_iterable(rows))
            for k in self.keys:
                if k.name in seen and k.name not in values:
                    values[k.name] = [r.get(k.name, ABSENT) for r in rows]
        spelled: dict = {}
        notes = self._merge_aliases(rows, values, seen, file, spelled)
        cols = self._columns(values, n, pc, pointer, context or {}, seen=seen, inner=inner, spelled=spelled)
        pc.problems.sort(key=_row_order)
        pc.raise_if_any()
        cols.warnings.extend(notes)
        unknown = [] if self.open else sorted(str(k) for k in seen - set(self.by_name) - self.alias_names)
        if unknown:
            cols.warnings.append(f"{file}: unknown {self.noun or self.name} keys ignored: {', '.join(unknown[:10])}")
        return cols

    @cached_property
    def alias_names(self) -> set:
        return {a.name for k in self.keys for a in k.aliases}

    def _merge_aliases(self, rows, values, seen, file, spelled: dict) -> list[str]:
        """Read each alias where a row lacks the key itself; one warning per alias used (that warns).
        ``spelled[key][row]``: the alias a row's value was read from."""
        notes = []
        for k in self.keys:
            for a in k.aliases:
                if a.name not in seen:
                    continue
                cur = values.get(k.name) or [ABSENT] * len(rows)
                alt = [r.get(a.name, ABSENT) for r in rows]
                took = [i for i, (c, x) in enumerate(zip(cur, alt)) if c is ABSENT and x is not ABSENT]
                if took:
                    values[k.name] = [x if c is ABSENT else c for c, x in zip(cur, alt)]
                    spelled.setdefault(k.name, {}).update(dict.fromkeys(took, a.name))
                    if a.warn:
                        notes.append(f'{file}: {len(took)} {self.noun or self.name} rows spell "{k.name}" as '
                                     f'"{a.name}" ({a.rule}); read as "{k.name}"')
        return notes

    def check_object(self, obj: dict, pc: ProblemCollector, pointer: str, context: dict | None = None) -> Columns:
        """Check one JSON object (an envelope, a nested object) with the same rules; problems go to ``pc``."""
        values = {k.name: [obj.get(k.name, ABSENT)] for k in self.keys if k.name in obj}
        return self._columns(values, 1, pc, None, context or {}, seen=set(obj), base=pointer)

    def _columns(self, values, n, pc, pointer, context, *, seen, base: str = "", typed: bool = False,
                 absent: dict | None = None, arrays: dict | None = None, inner: tuple = (),
                 spelled: dict | None = None) -> Columns:
        """The one checker: per-key ``values`` (lists, ABSENT where absent) or, from the typed decoder,
        ``arrays`` (``name: (array, present)``, :meth:`Kind.typed_array`), with the rows lacking each key
        counted in ``absent`` where known; returns the columns, the problems go to ``pc``."""
        spelled = spelled or {}

        def where_row(i, key=None):
            if key is not None:
                key = spelled.get(key, {}).get(i, key)
            parts = ((pointer, i, *inner) if pointer is not None else ()) + ((key,) if key is not None else ())
            return base + json_pointer(*parts)

        present, absent_counts = {}, {}
        arrays = arrays or {}
        for name, (arr, mask) in arrays.items():
            absent_counts[name] = absent[name]
            if absent[name] < n:
                present[name] = mask
        for name, v in values.items():
            count = absent_counts[name] = absent[name] if absent is not None else operator.countOf(v, ABSENT)
            if count == n:
                continue
            present[name] = (np.ones(n, bool) if not count
                             else np.fromiter(map(operator.is_not, v, itertools.repeat(ABSENT)), bool, count=n))
        nobody = np.zeros(n, bool)
        for k in self.keys:
            if k.all_or_none and k.name in present and absent_counts[k.name]:
                first = int(np.flatnonzero(~present[k.name])[0])
                noun = self.noun or self.name
                pc.add(f'missing key "{k.name}" in {absent_counts[k.name]} of {n} {noun}s (the other {noun}s have '
                       f'it: give it to every {noun} or to none)', where_row(first))
            if k.required:
                miss = np.flatnonzero(~present.get(k.name, nobody))
                also = "".join(f' ({a.rule} "{a.name}" is accepted too)' for a in k.aliases)
                _Report(pc, where_row).rows(miss, lambda i, name=k.name: f'missing required key "{name}"{also}')
        if self.any_of:
            ok = np.zeros(n, bool)
            for group in self.any_of:
                has = np.ones(n, bool)
                for name in group:
                    has &= present.get(name, nobody)
                ok |= has
            first, *rest = self.any_of
            words = " or ".join("all of " + ", ".join(f'"{x}"' for x in g[:-1]) + f' and "{g[-1]}"'
                                if len(g) > 1 else f'"{g[0]}"' for g in rest)
            _Report(pc, where_row).rows(np.flatnonzero(~ok), lambda i: 'missing required key '
                                        + ", ".join(f'"{x}"' for x in first) + f" (or {words})")
        cols = {}
        for k in self.keys:
            if k.name not in present:
                cols[k.name] = _absent_column(k.kind, n)
                continue
            length = k.kind.length if isinstance(k.kind, Vector) else None
            if isinstance(length, str) and context.get(length) is None:
                first = int(np.flatnonzero(present[k.name])[0])
                pc.add(f'missing "{length}": required when {self.noun or self.name}s carry {k.name}', f"/{length}")
                pc.add(f"{k.name} given here", where_row(first, k.name))
                continue
            report = _Report(pc, lambda i, key=k.name: where_row(i, key), typed, absent_counts.get(k.name))
            if k.name in arrays:
                cols[k.name] = k.kind.array_column(*arrays[k.name], report, context)
            else:
                cols[k.name] = k.kind.column(values[k.name], n, report, context)
        for k in self.keys:
            present.setdefault(k.name, nobody)
            col = cols.get(k.name)
            if k.default is not None and isinstance(col, np.ndarray) and not present[k.name].all():
                col[~present[k.name]] = k.default
        return Columns(cols, present, n)


#: How many bytes of an array's start name the keys its rows are decoded for (:func:`decode_typed`).
FIRST_ROWS_BYTES = 8192


def decode_typed(data: bytes, decoder_of, arrays):
    """Decode ``data`` with ``decoder_of(structs)`` (a msgspec decoder, cached by the caller), one
    struct per ``(record, anchor)`` of ``arrays``: the record's :meth:`Record.struct_of` for the keys
    quoted in the :data:`FIRST_ROWS_BYTES` after the first ``anchor`` (``b'"annotations"'``), so
    that no pass runs over keys no row has; where msgspec refuses that (a later row carries another
    key of the record), once more with the full structs. None where msgspec refuses the bytes."""
    guessed = []
    for rec, anchor in arrays:
        at = data.find(anchor)
        guessed.append(rec.struct if at < 0 else rec.struct_of(rec.keys_in(data[at:at + FIRST_ROWS_BYTES])))
    tries = dict.fromkeys((tuple(guessed), tuple(rec.struct for rec, _ in arrays)))
    for structs in tries:
        try:
            return decoder_of(structs).decode(data)
        except msgspec.ValidationError:
            continue                    # a type or key the structs do not take: perhaps the full ones do
        except (msgspec.MsgspecError, RecursionError, OverflowError, ValueError):
            return None                 # not JSON (or nested too deep for msgspec): the general path says why
    return None


def decode_compiled(data: bytes, arrays: tuple, other_keys: tuple | None):
    """The compiled row decoder (``boatbench._rowjson``) over a JSON object whose ``arrays``
    (``((key, record), ...)``, each present) hold flat rows: ``(raw, tables)`` with ``raw[key]`` the
    raw JSON of each other top-level key (a memoryview, unchecked: the caller parses it) and
    ``tables[key] = (n, buffers, present)`` for :meth:`Record.buffer_columns`; ``other_keys``: the
    other keys allowed (None: any). None where it is not built or declines (a byte-order mark,
    any key, value or form it does not take exactly: the caller reads the file another way)."""
    if _rowjson is None or data[:3] == b"\xef\xbb\xbf":
        return None
    out = _rowjson.decode(data, tuple((key, rec.row_codes) for key, rec in arrays), other_keys, ABSENT)
    if out is None:
        return None
    spans, tables = out
    view = memoryview(data)
    for key, rec in arrays:
        n, raw, present = tables[key]
        for name, code, _ in rec.row_codes:
            if code == 8 and name in raw:      # raw JSON per row: one msgspec call over all of them
                at = np.frombuffer(raw[name], np.int64).reshape(n, 2)
                rows = np.flatnonzero(at[:, 0] >= 0)
                try:
                    parsed = msgspec.json.decode(b"[" + b",".join([view[a:b] for a, b in at[rows].tolist()]) + b"]")
                except (msgspec.MsgspecError, RecursionError, OverflowError, ValueError):
                    return None
                if type(parsed) is not list or len(parsed) != len(rows):    # one value per span, or not taken
                    return None
                values = [ABSENT] * n
                for i, v in zip(rows.tolist(), parsed):
                    values[i] = v
                raw[name] = values
    return {k: view[a:b] for k, (a, b) in spans.items()}, tables


# --- the records of a submission ----------------------------------------------------------------------

YAW_PREDICTION = Record("yaw prediction", (
    Key("annotation_id", Int(), description="the ground truth's annotation id"),
    Key("video", Str(), description="video name (keyed the video way)"),
    Key("frame", Int(), description="the ground truth's frame_index"),
    Key("track_id", Int(), description="ground-truth track id"),
    Key("yaw", Real(unit="deg"), required=True, description="degrees"),
    Key("yaw_probs", Probs(), description="probabilities of the yaw_bins bins (non-negative, sum 1 within 1e-3)"),
    Key("elevation", Real(unit="deg"), description="degrees, PASCAL3D+ full viewpoint (optional)"),
    Key("theta", Real(unit="deg"), description="degrees, PASCAL3D+ in-plane rotation (optional)"),
    Key("score", Real()),
), any_of=(("annotation_id",), ("video", "frame", "track_id")), noun="prediction")

TRACKING_PREDICTION = Record("tracking prediction", (
    Key("video", Str(), required=True, description="video name"),
    Key("frame", Int(), required=True, description="the ground truth's frame_index"),
    Key("track_id", Int(), required=True),
    Key("bbox", Vector(4, "[x, y, w, h]"), required=True, description="[x, y, w, h] pixels, w and h > 0"),
    Key("score", Real()),
    Key("yaw", Real(unit="deg"), description="degrees"),
    Key("yaw_probs", Probs(), description="probabilities of the yaw_bins bins (non-negative, sum 1 within 1e-3)"),
), noun="prediction")

#: Prediction rows per task.
PREDICTION = {"yaw": YAW_PREDICTION, "tracking": TRACKING_PREDICTION}
TASKS = tuple(PREDICTION)

METHOD = Record("method", (Key("name", Str()), Key("description", Str()), Key("url", Str())))

SUBMISSION = Record("submission", (
    Key("dataset", Str(min_length=1), required=True, description="dataset id, e.g. synth-uav"),
    Key("split", Str(min_length=1), required=True, description="split name, e.g. val"),
    Key("task", Enum(TASKS), required=True),
    Key("method", Obj(METHOD)),
    Key("yaw_bins", Int(min=2, max=100000),
        description="number of equal yaw bins of yaw_probs; bin i is centred at i * 360 / yaw_bins degrees"),
    Key("predictions", Array(), required=True),
), noun="top-level")


def submission_schema() -> dict:
    """The JSON Schema of a submission (``schemas/submission.schema.json``), from the records above."""
    env = SUBMISSION.json_schema()
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://boatbench.readthedocs.io/schemas/submission.schema.json",
        "title": "boatbench submission",
        "description": "A boatbench submission (docs/evaluation.md, Submission formats). Angles in degrees "
                       "(any real value, wrapped to [0, 360)); boxes [x, y, w, h] in pixels; frame = the ground "
                       "truth's frame_index. Generated from boatbench.records; boatbench checks the envelope "
                       "and the predictions column-wise with the same rules, plus consistency with the ground truth.",
        **env,
        "allOf": [
            {"if": {"properties": {"task": {"const": task}}, "required": ["task"]},
             "then": {"properties": {"predictions": {"items": {"$ref": f"#/$defs/{task}_prediction"}}}}}
            for task in TASKS
        ],
        "$defs": {f"{task}_prediction": rec.json_schema() for task, rec in PREDICTION.items()},
    }


# --- the records of COCO-video ground truth (docs/formats.md) ----------------------------------------

COCO_CAMERA = Record("camera", (
    Key("fx", Real(unit="px", min=0, min_exclusive=True, finite=True), required=True),
    Key("fy", Real(unit="px", min=0, min_exclusive=True, finite=True), required=True),
    Key("cx", Real(unit="px", finite=True), required=True),
    Key("cy", Real(unit="px", finite=True), required=True),
))

COCO_VIDEO = Record("video", (
    Key("id", Int(), required=True),
    Key("name", Str(min_length=1), required=True,
        aliases=(Alias("name:", "SeaDronesSee's misspelling"),)),
    Key("width", Int(min=0), description="pixels"),
    Key("height", Int(min=0), description="pixels"),
    Key("fps", Real(min=0, min_exclusive=True, nullable=True, finite=True)),
    Key("camera", Obj(COCO_CAMERA, nullable=True)),
), noun="video", open=True)

def _meta_number(unit: str, **kw) -> Real:
    return Real(unit=unit, nullable=True, finite=True, text=True, **kw)


def _spelt(*names: str) -> tuple:
    """The other key families of images[].meta (SeaDronesSee detection v2 / DJI flight logs, plain names)."""
    return tuple(Alias(n, "another metadata key family", warn=False) for n in names)


#: images[].meta of COCO-video: per-frame camera metadata in either SeaDronesSee key family (the
#: first spelling present wins; numbers, numbers written as strings, or null). The keys are the
#: SeaDronesSee-MOT family's; ``boatbench.dataset.meta_keys`` maps them onto the frame columns.
COCO_META = Record("frame metadata", (
    Key("altitude", _meta_number("m"), aliases=_spelt("height_above_takeoff(meter)", "altitude(m)", "height"),
        description="metres, camera height above the water plane"),
    Key("gimbal_pitch", _meta_number("deg"), aliases=_spelt("gimbal_pitch(degrees)", "pitch"),
        description="degrees, positive down (90 = nadir) unless info.gimbal_pitch_convention says otherwise"),
    Key("gimbal_heading", _meta_number("deg"), aliases=_spelt("gimbal_heading(degrees)", "camera_heading"),
        description="degrees, compass direction the camera looks in"),
    Key("gimbal_roll", _meta_number("deg"), aliases=_spelt("gimbal_roll(degrees)", "roll"), description="degrees"),
    Key("compass_heading", _meta_number("deg"), aliases=_spelt("compass_heading(degrees)", "heading"),
        description="degrees, the platform's own heading"),
    Key("gps_latitude", _meta_number("deg"), aliases=_spelt("latitude", "lat"), description="degrees"),
    Key("gps_longitude", _meta_number("deg"), aliases=_spelt("longitude", "lon"), description="degrees"),
    Key("speed", _meta_number("m/s", unknown=-1.0), aliases=_spelt("speed(m/s)"),
        description="m/s of the platform; -1 = unknown"),
    Key("timestamp", Time(), aliases=_spelt("time", "date_time", "datetime(utc)", "datetime"),
        description="seconds, or an ISO-8601 string read as UTC epoch seconds"),
    Key("gps_latitude_ref", Value(), aliases=_spelt("latitude_ref"),
        description='"N" or "S" (S negates gps_latitude); a number where gps_latitude is absent is the value'),
    Key("gps_longitude_ref", Value(), aliases=_spelt("longitude_ref"),
        description='"E" or "W" (W negates gps_longitude); a number where gps_longitude is absent is the value'),
), noun="meta", open=True)


COCO_IMAGE = Record("image", (
    Key("id", Int(), required=True),
    Key("video_id", Int(), all_or_none=True,
        description="in every image or in none (some images without it: an error naming how many); derived when "
                    "absent from every image (docs/formats.md)"),
    Key("frame_index", Int(min=0), all_or_none=True,
        description="in every image or in none; derived when absent from every image (docs/formats.md)"),
    Key("file_name", Str(), required=True),
    Key("width", Int(min=0), description="pixels"),
    Key("height", Int(min=0), description="pixels"),
    Key("meta", Obj(COCO_META, nullable=True, apart=True),
        description="per-frame camera metadata in either SeaDronesSee key family (the record frame metadata)"),
), noun="image", open=True)


def _box_number(lo=None, hi=None, unit=""):
    return Real(unit=unit, min=lo, max=hi, nullable=True, finite=True)


#: Optional numbers of an annotation read into ``BoxTable.extra`` (null or absent = NaN): the model's
#: visibility/distance, PASCAL3D+'s viewpoint, flags and camera (pixels, degrees), and MOT15's
#: world coordinates (gt columns 8-10).
COCO_BOX_NUMBERS = (
    Key("visibility", _box_number(0, 1), description="fraction of the boat visible, in [0, 1]"),
    Key("distance", _box_number(0, unit="m"), description="metres"),
    Key("elevation", _box_number(unit="deg"), description="degrees, PASCAL3D+ viewpoint"),
    Key("theta", _box_number(unit="deg"), description="degrees, PASCAL3D+ in-plane rotation"),
    Key("truncated", _box_number(0, 1)),
    Key("occluded", _box_number(0, 1)),
    Key("difficult", _box_number(0, 1)),
    Key("focal", _box_number(), description="PASCAL3D+ camera"),
    Key("px", _box_number(unit="px"), description="PASCAL3D+ principal point, pixels"),
    Key("py", _box_number(unit="px"), description="PASCAL3D+ principal point, pixels"),
    Key("viewport", _box_number(), description="PASCAL3D+ camera"),
    Key("cad_index", _box_number(), description="PASCAL3D+ CAD model"),
    Key("x3d", _box_number(), description="MOT15 world x (-1 = none)"),
    Key("y3d", _box_number(), description="MOT15 world y (-1 = none)"),
    Key("z3d", _box_number(), description="MOT15 world z (-1 = none)"),
)

COCO_ANNOTATION = Record("annotation", (
    Key("id", Int(), required=True),
    Key("image_id", Int(), required=True),
    Key("video_id", Int(), description="where absent: its image's video id"),
    Key("track_id", Int(), all_or_none=True, description="in every annotation or in none (then: the annotation id)"),
    Key("category_id", Int(), default=1),
    Key("bbox", Vector(4, "[x, y, w, h]", position_min=(None, None, 0, 0), finite=True), required=True,
        description="[x, y, w, h] pixels"),
    Key("area", Real(unit="px^2", nullable=True, finite=True),
        description="pixels^2; ranks repeated boxes of a track in a frame (else w * h)"),
    Key("yaw", Real(unit="deg", nullable=True, finite=True), description="degrees; null = not labelled"),
    Key("heading", Real(unit="deg", nullable=True, finite=True), description="degrees"),
    Key("ignore", Bool(integers=True)),
    Key("iscrowd", Bool(integers=True), description="read as ignore"),
    *COCO_BOX_NUMBERS,
), noun="annotation", open=True)

COCO_CATEGORY = Record("category", (Key("id", Int(), required=True), Key("name", Str(), required=True)),
                       noun="category", open=True)

#: The rows of a COCO-video file, by the array they stand in.
COCO_ROWS = {"videos": COCO_VIDEO, "images": COCO_IMAGE, "annotations": COCO_ANNOTATION, "categories": COCO_CATEGORY}

COCO_INFO = Record("info", (
    Key("dataset", Str()),
    Key("split", Str()),
    Key("version", Label()),
    Key("gimbal_pitch_convention", Enum(("positive-down", "negative-down")),
        description="positive-down: 90 = nadir (boatbench); negative-down: DJI's -90 = nadir"),
))

#: The top level of a COCO-video file (its arrays' rows are the records of COCO_ROWS).
COCO_DOCUMENT = Record("COCO-video document", (
    Key("info", Obj(COCO_INFO)),
    Key("videos", Array()),
    Key("images", Array(), required=True),
    Key("annotations", Array(), description="absent: a split released without labels (a test split), read "
                                            "without boxes, with a warning"),
    Key("categories", Array()),
), noun="top-level", open=True)


def annotations_schema() -> dict:
    """The JSON Schema of COCO-video ground truth (``schemas/annotations.schema.json``), from the records above."""
    top = COCO_DOCUMENT.json_schema()
    for array, rec in COCO_ROWS.items():
        top["properties"][array] = {"type": "array", "items": {"$ref": f"#/$defs/{rec.name}"}}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://boatbench.readthedocs.io/schemas/annotations.schema.json",
        "title": "boatbench COCO-video annotations",
        "description": "Ground truth of one split (docs/formats.md, COCO-video JSON): a superset of SeaDronesSee-MOT, "
                       "so its files load unchanged. Angles in degrees, boxes [x, y, w, h] in pixels. Generated from "
                       "boatbench.records; the loader checks the rows column-wise with the same rules, plus the "
                       "consistency rules of docs/formats.md (unique ids, known image ids, ...).",
        **top,
        "$defs": {rec.name: rec.json_schema() for rec in COCO_ROWS.values()},
    }


#: Schemas generated from records, by the name they are shipped under (``schemas/<name>.schema.json``).
GENERATED_SCHEMAS = {"submission": submission_schema, "annotations": annotations_schema}


def schema_text(schema: dict) -> str:
    """A generated schema as it is shipped (stable, two-space indented, UTF-8)."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


@lru_cache(maxsize=None)
def load_schema(name: str) -> dict:
    """A schema shipped in ``boatbench.schemas`` (``submission``, ``results`` or ``annotations``)."""
    from importlib import resources      # lazy: 4 ms of start-up that scoring does not need

    text = resources.files("boatbench.schemas").joinpath(f"{name}.schema.json").read_text("utf-8")
    return json.loads(text)


def stable_order(*keys: np.ndarray) -> np.ndarray:
    """The rows in the order of the first key, then the next, ... (stable: ``np.lexsort(keys[::-1])``,
    the same permutation), as one argsort of a packed key where every key is a signed integer
    array and the product of their value ranges is below 2**62; else by ``np.lexsort``."""
    keys = [np.asarray(k) for k in keys]
    if keys[0].size and all(k.dtype.kind == "i" for k in keys):
        spans = [(int(k.min()), int(k.max()) - int(k.min()) + 1) for k in keys]
        if math.prod(w for _, w in spans) < (1 << 62):
            packed = np.zeros(keys[0].shape, np.int64)
            for k, (lo, w) in zip(keys, spans):
                packed *= w
                packed += k.astype(np.int64, copy=False) - lo
            return np.argsort(packed, kind="stable")
    return np.lexsort(keys[::-1])


def repeated_rows(*keys: np.ndarray) -> np.ndarray:
    """Row numbers whose key tuple (one array per key part) already occurred in an earlier row."""
    n = len(keys[0])
    if n < 2:
        return np.zeros(0, np.int64)
    order = stable_order(*keys)             # stable: the first occurrence comes first
    same = np.ones(n - 1, bool)
    for k in keys:
        s = k[order]
        same &= s[1:] == s[:-1]
    return np.sort(order[1:][same])


def check_envelope(doc: dict, record: Record, file: str) -> Columns:
    """Check a document's top-level object against ``record`` (its rows are checked separately)."""
    pc = ProblemCollector(file=file)
    cols = record.check_object(doc, pc, "")
    pc.problems.sort(key=lambda p: p.pointer)
    pc.raise_if_any()
    return cols


__all__ = ["ABSENT", "Alias", "Array", "Bool", "COCO_ANNOTATION", "COCO_BOX_NUMBERS", "COCO_CATEGORY",
           "COCO_DOCUMENT", "COCO_IMAGE", "COCO_META", "COCO_ROWS", "COCO_VIDEO", "Columns", "Enum", "InputError", "Int",
           "Key", "Label", "Obj", "PREDICTION", "Probs", "Real", "Record", "SUBMISSION", "Str", "TASKS",
           "Vector", "annotations_schema", "check_envelope", "decode_typed", "load_schema", "repeated_rows", "schema_text",
           "stable_order",
           "submission_schema"]
