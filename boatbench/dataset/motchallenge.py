"""MOTChallenge text boxes: ground truth (``gt.txt``), public detections (``det.txt``) and tracker
results, one box per line, comma separated, ``frame`` = the ground truth's frame_index.

Column layouts (the single place that names them; adapt here):

* ``gt``:     ``frame,id,x,y,w,h,conf,class,visibility[,yaw[,heading,distance]]``;
  conf 0 = ignore, 1 = counts; visibility -1 = unknown; yaw/heading in degrees, ``nan`` = unknown.
* ``det``:    ``frame,-1,x,y,w,h,conf,-1,-1,-1`` (conf = detector score).
* ``result``: ``frame,id,x,y,w,h[,conf[,yaw]]`` or the 10-column MOTChallenge form
  ``frame,id,x,y,w,h,conf,x3d,y3d,z3d`` (the 3D columns are ignored).

Errors name the file and the line: ``gt.txt: line 12: column 3 (x): expected a number, got "abc"``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from boatbench.dataset.model import BoxTable
from boatbench.errors import InputError, ProblemCollector

GT_COLUMNS = ("frame", "id", "x", "y", "w", "h", "conf", "class", "visibility", "yaw", "heading", "distance")
GT_MIN_COLUMNS = 9
DET_COLUMNS = ("frame", "id", "x", "y", "w", "h", "conf", "x3d", "y3d", "z3d")
RESULT_COLUMNS = ("frame", "id", "x", "y", "w", "h", "conf", "yaw")
RESULT_READ_COLUMNS = RESULT_COLUMNS[:7] + ("yaw or x3d", "y3d", "z3d")
INTEGER_COLUMNS = {"frame", "id", "class"}


def fmt_num(v) -> str:
    """Shortest text that reads back to the same float (``10`` for 10.0, ``nan`` for NaN)."""
    f = float(v)
    if f != f:
        return "nan"
    if f.is_integer() and abs(f) < 1e15:
        return str(int(f))
    return repr(f)


def kind_of(path: Path) -> str:
    name = path.name.lower()
    return "gt" if name.startswith("gt") else ("det" if name.startswith("det") else "result")


def read_table(path: Path, names: tuple[str, ...], min_cols: int, label: str | None = None) -> tuple[np.ndarray, int]:
    """Read a comma-separated numeric table; returns (array (N, ncols) float64, ncols)."""
    label = label or path.name
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError("no such file", file=str(path)) from None
    except UnicodeDecodeError:
        raise InputError("expected a UTF-8 text file", file=label) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=str(path)) from None
    lines = text.splitlines()
    lineno = [i for i, line in enumerate(lines, 1) if line.strip() and not line.lstrip().startswith("#")]
    if not lineno:
        return np.zeros((0, min_cols)), min_cols
    data = [lines[i - 1] for i in lineno]
    pc = ProblemCollector(file=label)
    ncols = data[0].count(",") + 1
    if ncols < min_cols or ncols > len(names):
        raise InputError(f"expected {min_cols} to {len(names)} comma-separated columns "
                         f"({','.join(names)}), got {ncols}", pointer=f"line {lineno[0]}", file=label)
    counts = np.fromiter((d.count(",") for d in data), np.int64, len(data)) + 1
    for k in np.nonzero(counts != ncols)[0]:
        pc.add(f"expected {ncols} columns like line {lineno[0]}, got {counts[k]}", f"line {lineno[k]}")
        if pc.full:
            break
    pc.raise_if_any()
    arr = _parse_fast(data)
    if arr is not None and arr.shape == (len(data), ncols):
        if np.isfinite(arr[:, :min(ncols, 7)]).all() and not np.isinf(arr[:, 7:]).any() and \
                (arr[:, 4:6] >= 0).all():
            ints = [j for j, n in enumerate(names[:ncols]) if n in INTEGER_COLUMNS]
            if all((arr[:, j] == np.round(arr[:, j])).all() for j in ints):
                return arr, ncols
    # slow path: name the offending cells
    out = np.zeros((len(data), ncols))
    for k, (d, ln) in enumerate(zip(data, lineno)):
        for j, cell in enumerate(c.strip() for c in d.split(",")):
            what = names[j]
            where = f"line {ln}: column {j + 1} ({what})"
            if j >= 7 and cell == "":
                out[k, j] = np.nan           # an empty optional cell is unknown
                continue
            try:
                v = float(cell)
            except ValueError:
                pc.add(f'expected a number, got "{cell[:40]}"', where)
                break
            if (j < 7 and not math.isfinite(v)) or math.isinf(v):
                pc.add(f"expected a finite number, got {cell}", where)
                break
            if what in ("w", "h") and v < 0:
                pc.add(f"expected a non-negative number, got {cell}", where)
                break
            if what in INTEGER_COLUMNS and v != round(v):
                pc.add(f"expected an integer, got {cell}", where)
                break
            out[k, j] = v
        if pc.full:
            break
    pc.raise_if_any()
    return out, ncols


def _parse_fast(data: list[str]) -> np.ndarray | None:
    """All lines as floats with pandas' C parser, or None if some cell is not a number."""
    import io

    import pandas as pd

    try:
        return pd.read_csv(io.StringIO("\n".join(data)), header=None, dtype=np.float64, skipinitialspace=True,
                           engine="c").to_numpy()
    except (ValueError, pd.errors.ParserError):
        return None


def load_mot_boxes(path, kind: str = "auto") -> BoxTable:
    """Read MOTChallenge text boxes into a BoxTable.

    ``kind``: ``"gt"``, ``"det"``, ``"result"``, or ``"auto"`` (by file name: ``gt*``, ``det*``,
    else result). gt: conf 0 -> ``ignore``; class -> ``category_id``; visibility/distance in
    ``extra``. det/result: conf -> ``extra["score"]``; an 8th column is yaw (degrees).
    """
    path = Path(path)
    kind = kind_of(path) if kind == "auto" else kind
    if kind == "gt":
        a, n = read_table(path, GT_COLUMNS, GT_MIN_COLUMNS)
        extra = {"visibility": np.where(a[:, 8] < 0, np.nan, a[:, 8])}
        if n > 11:
            extra["distance"] = a[:, 11]
        _check_duplicates(path, a)
        return BoxTable.from_columns(frame=a[:, 0], track_id=a[:, 1], bbox=a[:, 2:6],
                                     yaw=a[:, 9] if n > 9 else None, heading=a[:, 10] if n > 10 else None,
                                     ignore=a[:, 6] == 0, category_id=a[:, 7], extra=extra)
    a, n = read_table(path, DET_COLUMNS if kind == "det" else RESULT_READ_COLUMNS, 6)
    if n == 9:
        raise InputError("expected 6, 7, 8 or 10 columns (frame,id,x,y,w,h[,conf[,yaw]]), got 9",
                         pointer="line 1", file=path.name)
    score = a[:, 6] if n > 6 else np.ones(len(a))
    yaw = a[:, 7] if (n == 8 and kind != "det") else None
    if kind != "det":
        _check_duplicates(path, a)
    return BoxTable.from_columns(frame=a[:, 0], track_id=a[:, 1], bbox=a[:, 2:6], yaw=yaw,
                                 extra={"score": score})


def _check_duplicates(path: Path, a: np.ndarray) -> None:
    """A track id may appear once per frame (id -1 = no track is exempt)."""
    if not len(a):
        return
    o = np.lexsort((a[:, 1], a[:, 0]))
    s = a[o]
    same = (s[1:, 0] == s[:-1, 0]) & (s[1:, 1] == s[:-1, 1]) & (s[1:, 1] >= 0)
    if same.any():
        i = int(np.nonzero(same)[0][0])
        raise InputError(f"id {int(s[i, 1])} appears twice in frame {int(s[i, 0])}",
                         pointer=f"line {_line_of(path, int(o[i + 1]))}", file=path.name)


def _line_of(path: Path, data_row: int) -> int:
    n = -1
    for i, line in enumerate(path.read_text(encoding="utf-8-sig").splitlines(), 1):
        s = line.strip()
        if s and not s.startswith("#"):
            n += 1
            if n == data_row:
                return i
    return data_row + 1


def mot_lines(boxes: BoxTable, kind: str = "det", yaw: bool = False) -> list[str]:
    """Text lines (without newlines) of a BoxTable in one of the layouts above."""
    n = len(boxes)
    cols: list[list[str]] = [
        [str(int(v)) for v in boxes.frame],
        [str(int(v)) for v in boxes.track_id],
    ] + [[fmt_num(v) for v in boxes.bbox[:, j]] for j in range(4)]
    if kind == "gt":
        vis = boxes.extra.get("visibility", np.full(n, np.nan))
        cols += [["0" if ig else "1" for ig in boxes.ignore], [str(int(v)) for v in boxes.category_id],
                 ["-1" if v != v else fmt_num(v) for v in vis], [fmt_num(v) for v in boxes.yaw]]
        dist = boxes.extra.get("distance")
        has_dist = dist is not None and np.isfinite(dist).any()
        if has_dist or np.isfinite(boxes.heading).any():
            cols.append([fmt_num(v) for v in boxes.heading])
        if has_dist:
            cols.append([fmt_num(v) for v in dist])
    else:
        score = boxes.extra.get("score", np.ones(n))
        cols.append([fmt_num(v) for v in score])
        if yaw:
            cols.append([fmt_num(v) for v in boxes.yaw])
        else:
            cols += [["-1"] * n] * 3
    return [",".join(r) for r in zip(*cols)]


def save_mot_boxes(path, boxes: BoxTable, yaw: bool = False, kind: str = "auto") -> Path:
    """Write MOTChallenge text boxes.

    ``kind="auto"``: ``gt`` layout if the file is named ``gt*.txt``, else the 10-column
    ``frame,id,x,y,w,h,conf,-1,-1,-1`` (det and result files; conf from ``extra["score"]``, 1 if
    absent) or, with ``yaw=True``, ``frame,id,x,y,w,h,conf,yaw``.
    """
    path = Path(path)
    kind = kind_of(path) if kind == "auto" else kind
    if kind == "gt":
        lines = mot_lines(boxes, "gt")
    else:
        lines = mot_lines(boxes, "det", yaw=yaw)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(line + "\n" for line in lines))
    return path
