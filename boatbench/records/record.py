"""Keys and records: a :class:`Record` lists its :class:`Key` entries, and from that one description
come its JSON Schema (:meth:`Record.json_schema`), the typed decoder's structs
(:meth:`Record.struct_of`, :func:`decode_typed`) and the one column-wise checker
(:meth:`Record.check_rows`, :meth:`Record.struct_columns`) that turns rows into columns and
produces every message about a row's form.
"""

from __future__ import annotations

import itertools
import operator
from dataclasses import dataclass, field
from functools import cached_property

import msgspec
import numpy as np

from boatbench.errors import ProblemCollector, describe_value, json_pointer
from boatbench.records.kinds import ABSENT, Bool, Int, Kind, Real, Time, Vector, _Report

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



def check_envelope(doc: dict, record: Record, file: str) -> Columns:
    """Check a document's top-level object against ``record`` (its rows are checked separately)."""
    pc = ProblemCollector(file=file)
    cols = record.check_object(doc, pc, "")
    pc.problems.sort(key=lambda p: p.pointer)
    pc.raise_if_any()
    return cols
