"""Column-wise checks of JSON rows (lists of dicts), fast on hundreds of thousands of rows.

Each check first tries a vectorised pass (``set(map(type, ...))`` and one numpy conversion) and
only when that fails walks the rows to name the offending ones with JSON pointers. Problems go to
a :class:`~boatbench.errors.ProblemCollector`, so one run reports up to 20 of them.
"""

from __future__ import annotations

import itertools
import math
import operator

import numpy as np

from boatbench.errors import ProblemCollector, describe_value, json_pointer

MISSING = object()
_NUM = (int, float)


def is_number(v) -> bool:
    return type(v) in _NUM


def column(rows: list[dict], key: str, default=MISSING) -> list:
    """The values of ``key`` in every row (``default`` where absent).

    C-level passes for the usual cases (every row has the key, or none has it).
    """
    try:
        return list(map(operator.itemgetter(key), rows))
    except KeyError:
        pass
    if not any(map(operator.contains, rows, itertools.repeat(key))):
        return [default] * len(rows)
    return [r.get(key, default) for r in rows]


def check_objects(rows, array: str, pc: ProblemCollector) -> bool:
    """Every row is a JSON object; returns False (and reports) otherwise."""
    if set(map(type, rows)) <= {dict}:
        return True
    for i, r in enumerate(rows):
        if type(r) is not dict:
            pc.add(f"expected an object, got {describe_value(r)}", json_pointer(array, i))
            if pc.full:
                break
    return False


def presence(col: list) -> str:
    """"all", "none" or "some": how many rows carry the key."""
    n_missing = operator.countOf(col, MISSING)       # JSON values never equal MISSING but by identity
    return "none" if n_missing == len(col) else ("all" if n_missing == 0 else "some")


def int_column(col: list, array: str, key: str, pc: ProblemCollector, *, minimum=None) -> np.ndarray:
    """Integer column (int64). Integral floats (``3.0``) are accepted; anything else is reported."""
    types = set(map(type, col))
    if types <= {int}:
        try:
            out = np.fromiter(col, dtype=np.int64, count=len(col))
        except OverflowError:
            out = None
        if out is not None and (minimum is None or not len(out) or out.min() >= minimum):
            return out
    out = np.zeros(len(col), np.int64)
    for i, v in enumerate(col):
        p = json_pointer(array, i, key)
        if v is MISSING:
            pc.add(f'missing required key "{key}"', json_pointer(array, i))
        elif type(v) is int or (type(v) is float and math.isfinite(v) and v.is_integer()):
            if not -(1 << 63) <= v < (1 << 63):
                pc.add(f"expected a 64-bit integer, got {describe_value(v)}", p)
            elif minimum is not None and v < minimum:
                pc.add(f"expected an integer >= {minimum}, got {describe_value(v)}", p)
            else:
                out[i] = int(v)
        else:
            pc.add(f"expected an integer, got {describe_value(v)}", p)
        if pc.full:
            break
    return out


def num_column(col: list, array: str, key: str, pc: ProblemCollector, *, nullable=False,
               minimum=None, maximum=None, required=False, missing_value=np.nan) -> np.ndarray:
    """Float column; null (if ``nullable``) and absent keys give ``missing_value``; NaN/inf reported."""
    types = set(map(type, col))
    allowed = {int, float}
    if nullable:
        allowed.add(type(None))
    if not required:
        allowed.add(object)          # MISSING
    if types <= allowed:
        if types <= {int, float}:
            out = np.fromiter(col, dtype=np.float64, count=len(col))
        else:
            out = np.array([missing_value if (v is None or v is MISSING) else v for v in col], dtype=np.float64)
        present = np.array([v is not None and v is not MISSING for v in col]) if types - {int, float} else None
        vals = out if present is None else out[present]
        ok = np.isfinite(vals).all()
        if ok and minimum is not None and len(vals):
            ok = vals.min() >= minimum
        if ok and maximum is not None and len(vals):
            ok = vals.max() <= maximum
        if ok:
            return out
    out = np.full(len(col), np.nan)
    for i, v in enumerate(col):
        p = json_pointer(array, i, key)
        if v is MISSING:
            if required:
                pc.add(f'missing required key "{key}"', json_pointer(array, i))
            else:
                out[i] = missing_value
        elif v is None and nullable:
            out[i] = missing_value
        else:
            msg = number_problem(v, minimum, maximum, nullable)
            if msg:
                pc.add(msg, p)
            else:
                out[i] = v
        if pc.full:
            break
    return out


def number_problem(v, minimum=None, maximum=None, nullable=False) -> str | None:
    """Why ``v`` is not an acceptable number, or None."""
    what = "a number or null" if nullable else "a number"
    if minimum == 0 and maximum is None:
        what = "a non-negative number" + (" or null" if nullable else "")
    elif minimum is not None and maximum is not None:
        what = f"a number in [{minimum:g}, {maximum:g}]" + (" or null" if nullable else "")
    if not is_number(v):
        return f"expected {what}, got {describe_value(v)}"
    if not math.isfinite(v):
        return f"expected a finite number, got {describe_value(v)}"
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        return f"expected {what}, got {describe_value(v)}"
    return None


def bool_column(col: list, array: str, key: str, pc: ProblemCollector) -> np.ndarray:
    """Boolean column; absent = False; 0/1 accepted as booleans."""
    types = set(map(type, col))
    if types <= {bool, object}:
        return np.array([v is True for v in col], dtype=bool)
    out = np.zeros(len(col), bool)
    for i, v in enumerate(col):
        if v is MISSING or v is False or v is None:
            continue
        if v is True or (type(v) is int and v in (0, 1)):
            out[i] = bool(v)
        else:
            pc.add(f"expected true or false, got {describe_value(v)}", json_pointer(array, i, key))
            if pc.full:
                break
    return out


def str_column(col: list, array: str, key: str, pc: ProblemCollector, *, required=True) -> list[str]:
    if set(map(type, col)) <= {str}:
        return col
    out = []
    for i, v in enumerate(col):
        if type(v) is str:
            out.append(v)
        elif v is MISSING and not required:
            out.append("")
        else:
            out.append("")
            if v is MISSING:
                pc.add(f'missing required key "{key}"', json_pointer(array, i))
            else:
                pc.add(f"expected a string, got {describe_value(v)}", json_pointer(array, i, key))
    return out


def bbox_column(col: list, array: str, pc: ProblemCollector, key: str = "bbox") -> np.ndarray:
    """``[x, y, w, h]`` rows as an (N, 4) float array; w, h must be >= 0, all finite."""
    n = len(col)
    if set(map(type, col)) <= {list} and set(map(len, col)) <= {4}:
        if set(map(type, itertools.chain.from_iterable(col))) <= {int, float}:
            out = np.fromiter(itertools.chain.from_iterable(col), dtype=np.float64, count=4 * n).reshape(n, 4)
            if np.isfinite(out).all() and (out[:, 2:] >= 0).all():
                return out
    out = np.zeros((n, 4))
    for i, v in enumerate(col):
        p = json_pointer(array, i, key)
        if v is MISSING:
            pc.add(f'missing required key "{key}"', json_pointer(array, i))
        elif type(v) is not list or len(v) != 4:
            pc.add(f"expected an array of 4 numbers [x, y, w, h], got {describe_value(v)}", p)
        else:
            for j, x in enumerate(v):
                msg = number_problem(x, 0 if j >= 2 else None)
                if msg:
                    pc.add(msg, json_pointer(array, i, key, j))
                    break
            else:
                out[i] = v
        if pc.full:
            break
    return out


def duplicates(*keys: np.ndarray) -> np.ndarray:
    """Row numbers whose key tuple (one array per key part) already occurred in an earlier row."""
    n = len(keys[0])
    if n < 2:
        return np.zeros(0, np.int64)
    order = np.lexsort(keys[::-1])          # stable: the first occurrence comes first
    same = np.ones(n - 1, bool)
    for k in keys:
        s = k[order]
        same &= s[1:] == s[:-1]
    return np.sort(order[1:][same])
