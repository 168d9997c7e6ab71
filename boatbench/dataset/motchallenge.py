"""MOTChallenge text boxes: ground truth (``gt.txt``), public detections (``det.txt``) and tracker
results, one box per line, comma separated (or whitespace separated when a file has no comma).

This is the one parser of MOT text in boatbench (files, and the members of submission zips).

Column layouts (the single place that names them; adapt here):

* gt, MOT16/17/20 (MOTChallenge devkit): ``frame,id,x,y,w,h,conf,class,visibility``
  (:data:`GT_MOT16`); conf 0 = ignore, 1 = counts; class as in MOTChallenge (1 = pedestrian).
* gt, MOT15 (MOTChallenge devkit): ``frame,id,x,y,w,h,conf,x3d,y3d,z3d`` (:data:`GT_MOT15`);
  columns 8-10 are world coordinates (``-1`` = none), not class, visibility or yaw.
* gt, BOArienT: ``frame,id,x,y,w,h,conf,class,visibility,yaw[,heading,distance]``
  (:data:`GT_BOARIENT`); yaw/heading in degrees, ``nan`` = unknown; visibility -1 = unknown.
  A yaw column is read only where the layout is *declared*: ``gtColumns=`` in the sequence's
  ``seqinfo.ini``, or a header line ``# columns=...`` in the file. Without a declaration a gt
  file is read by the devkit's definitions: 9 columns = MOT16/17/20, 10 columns = MOT15.
* ``det``:    ``frame,-1,x,y,w,h,conf,-1,-1,-1`` (conf = detector score).
* ``result``: ``frame,id,x,y,w,h[,conf[,yaw]]``; the 9-column ``frame,id,x,y,w,h,conf,class,visibility``
  (the MOT16 gt shape, as trackers' MOT writers and CVAT's MOT 1.1 export write it, e.g.
  ``...,0.87,0,-1``) or the 10-column MOTChallenge form ``frame,id,x,y,w,h,conf,x3d,y3d,z3d``:
  as in TrackEval, columns 1-7 are read and the others ignored (``evaluate --benchmark`` reads the
  8th as the tracker's class, as TrackEval's MOTChallenge evaluation does).

Frame numbers on disk are 1-based (TrackEval refuses frame 0): a writer given 0-based frame
indices adds ``frameOffset = 1 - first frame`` and records it; readers subtract it again, so
round trips are exact. The text files themselves stay plain MOTChallenge lines, which TrackEval
and py-motmetrics read: the declarations (``frameOffset``, ``gtColumns``) go into the sequence's
``seqinfo.ini``, or for a file on its own into a side file ``<stem>.ini`` beside it
(:func:`side_file`, ``[Sequence]`` section, the same keys). ``#`` lines (``# frameOffset=N``,
``# columns=...``), which earlier versions wrote into the file, are still read.

Errors name the file and the line: ``gt.txt: line 12: column 3 (x): expected a number, got "abc"``.
"""

from __future__ import annotations

import configparser
import math
import re
from pathlib import Path

import numpy as np

from boatbench import userfile
from boatbench.dataset.model import BoxTable
from boatbench.errors import InputError, ProblemCollector

GT_BOARIENT = ("frame", "id", "x", "y", "w", "h", "conf", "class", "visibility", "yaw", "heading", "distance")
GT_MOT16 = GT_BOARIENT[:9]
GT_MOT15 = ("frame", "id", "x", "y", "w", "h", "conf", "x3d", "y3d", "z3d")
GT_COLUMNS = GT_BOARIENT
GT_MIN_COLUMNS = 9
DET_COLUMNS = ("frame", "id", "x", "y", "w", "h", "conf", "x3d", "y3d", "z3d")
RESULT_COLUMNS = ("frame", "id", "x", "y", "w", "h", "conf", "yaw")
RESULT_READ_COLUMNS = RESULT_COLUMNS[:7] + ("yaw, class or x3d", "visibility or y3d", "z3d")
#: Column counts a tracker result line may have (8 = boatbench's yaw; 9 and 10: extra columns ignored).
RESULT_COUNTS = (6, 7, 8, 9, 10)
INTEGER_COLUMNS = {"frame", "id", "class"}
#: The classes of MOTChallenge gt (MOT16/17/20), by id, as TrackEval names them.
MOT_CLASS_NAMES = {1: "pedestrian", 2: "person_on_vehicle", 3: "car", 4: "bicycle", 5: "motorbike",
                   6: "non_mot_vehicle", 7: "static_person", 8: "distractor", 9: "occluder", 10: "occluder_on_ground",
                   11: "occluder_full", 12: "reflection", 13: "crowd"}
#: The gt layouts a declaration may name (``gtColumns=`` / ``# columns=``): BOArienT with 10, 11
#: or 12 columns, and the two devkit layouts.
DECLARABLE_GT = (GT_BOARIENT[:10], GT_BOARIENT[:11], GT_BOARIENT, GT_MOT16, GT_MOT15)
_HEADER = re.compile(r"^#\s*(columns|frameOffset)\s*=\s*(\S*)\s*$")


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


def parse_gt_columns(text: str, where: str, label: str) -> tuple[str, ...]:
    """A declared gt layout (``frame,id,...,yaw``) as a tuple of column names; InputError otherwise."""
    cols = tuple(c.strip() for c in text.split(","))
    if cols not in DECLARABLE_GT:
        allowed = "; ".join(",".join(c) for c in (GT_BOARIENT, GT_MOT16, GT_MOT15))
        raise InputError(f'unknown gt columns "{text[:120]}" (expected one of: {allowed}, or the BOArienT '
                         f"columns up to yaw or heading)", pointer=where, file=label)
    return cols


def read_text(path: Path, label: str | None = None) -> str:
    """A MOTChallenge text file's text (UTF-8, a byte-order mark dropped); InputError naming ``label``."""
    return userfile.read_text(path, label=label or str(path))


def read_header(text: str, label: str) -> dict:
    """Declarations in ``#`` lines before the data: ``{"columns": tuple, "frame_offset": int}`` (those present)."""
    out: dict = {}
    for ln, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s:
            continue
        if not s.startswith("#"):
            break
        m = _HEADER.match(s)
        if not m:
            continue
        if m.group(1) == "columns":
            out["columns"] = parse_gt_columns(m.group(2), f"line {ln}", label)
        else:
            try:
                out["frame_offset"] = int(m.group(2))
            except ValueError:
                raise InputError(f'expected an integer frameOffset, got "{m.group(2)[:40]}"', pointer=f"line {ln}",
                                 file=label) from None
    return out


def side_file(path) -> Path:
    """The side file holding a MOT text file's declarations: ``video00.txt`` -> ``video00.ini``."""
    path = Path(path)
    return path.with_name(path.stem + ".ini")


def read_side_file(path: Path) -> dict:
    """Declarations of ``path``'s side file (``{"columns": tuple, "frame_offset": int}``, those
    present; empty without a side file)."""
    side = side_file(path)
    if not side.is_file():
        return {}
    label = side.name
    cp = configparser.ConfigParser(interpolation=None)
    cp.optionxform = str
    try:
        cp.read_string(side.read_text(encoding="utf-8-sig"), source=label)
    except (configparser.Error, UnicodeDecodeError, OSError) as exc:
        raise InputError(f"not a readable INI file ({str(exc).splitlines()[0][:120]})", file=label) from None
    sec = cp["Sequence"] if cp.has_section("Sequence") else {}
    out: dict = {}
    if "gtColumns" in sec:
        out["columns"] = parse_gt_columns(sec["gtColumns"].strip(), "[Sequence] gtColumns", label)
    if "frameOffset" in sec:
        try:
            out["frame_offset"] = int(sec["frameOffset"].strip())
        except ValueError:
            raise InputError(f'expected an integer, got "{sec["frameOffset"].strip()[:40]}"',
                             pointer="[Sequence] frameOffset", file=label) from None
    return out


def declarations(path, text: str | None = None, label: str | None = None) -> dict:
    """What a MOT text file declares about itself: its ``#`` lines over its side file's keys
    (``{"columns": tuple, "frame_offset": int}``, those present)."""
    path = Path(path)
    label = label or path.name
    text = read_text(path, label) if text is None else text
    return {**read_side_file(path), **read_header(text, label)}


def parse_mot_text(text: str, names: tuple[str, ...], min_cols: int, label: str,
                   counts: tuple[int, ...] | None = None) -> tuple[np.ndarray, int, list[int]]:
    """Parse MOT text into ``(array (N, ncols) float64, ncols, line numbers)``.

    Every data line has the same number of columns, ``min_cols .. len(names)`` (or one of
    ``counts``); blank lines and ``#`` lines are skipped; one trailing comma ends a line
    without adding a column; a file without a comma is whitespace separated. Cells of ``names`` in :data:`INTEGER_COLUMNS` must be integers, the first seven
    finite, w and h non-negative; an empty cell after the seventh is NaN (unknown).
    """
    lines = text.splitlines()
    lineno = [i for i, line in enumerate(lines, 1) if line.strip() and not line.lstrip().startswith("#")]
    if not lineno:
        return np.zeros((0, min_cols)), min_cols, []
    data = [lines[i - 1].rstrip() for i in lineno]
    if "," not in data[0]:
        data = [",".join(d.split()) for d in data]
    else:                                   # one trailing comma is no column (as in TrackEval)
        data = [d[:-1] if d.endswith(",") else d for d in data]
    pc = ProblemCollector(file=label)
    ncols = data[0].count(",") + 1
    if (counts is not None and ncols not in counts) or ncols < min_cols or ncols > len(names):
        want = (", ".join(map(str, counts[:-1])) + f" or {counts[-1]}") if counts else f"{min_cols} to {len(names)}"
        raise InputError(f"expected {want} comma-separated columns ({','.join(names)}), got {ncols}",
                         pointer=f"line {lineno[0]}", file=label)
    n_cells = np.fromiter((d.count(",") for d in data), np.int64, len(data)) + 1
    for k in np.nonzero(n_cells != ncols)[0]:
        pc.add(f"expected {ncols} columns like line {lineno[0]}, got {n_cells[k]}", f"line {lineno[k]}")
        if pc.full:
            break
    pc.raise_if_any()
    arr = _parse_fast(data)
    if arr is not None and arr.shape == (len(data), ncols):
        if np.isfinite(arr[:, :min(ncols, 7)]).all() and not np.isinf(arr[:, 7:]).any() and \
                (arr[:, 4:6] >= 0).all():
            ints = [j for j, n in enumerate(names[:ncols]) if n in INTEGER_COLUMNS]
            if all((arr[:, j] == np.round(arr[:, j])).all() and (np.abs(arr[:, j]) < 2.0 ** 62).all() for j in ints):
                return arr, ncols, lineno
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
                pc.add(f"expected a finite number, got {cell[:40]}", where)
                break
            if what in ("w", "h") and v < 0:
                pc.add(f"expected a non-negative number, got {cell[:40]}", where)
                break
            if what in INTEGER_COLUMNS and (v != round(v) or abs(v) >= 2.0 ** 62):
                pc.add(f"expected an integer, got {cell[:40]}", where)
                break
            out[k, j] = v
        if pc.full:
            break
    pc.raise_if_any()
    return out, ncols, lineno


def check_track_ids(a: np.ndarray, lineno: list[int], label: str) -> None:
    """A tracker's lines carry track ids >= 0; InputError naming the file and every line (the first
    20) that does not. TrackEval indexes its id relabelling table by the id, so a negative id takes
    another track's entry (merging the two tracks) or fails; boatbench refuses it instead."""
    bad = np.flatnonzero(a[:, 1] < 0) if len(a) else np.zeros(0, np.int64)
    if not bad.size:
        return
    pc = ProblemCollector(file=label)
    for k in bad[:pc.limit].tolist():
        pc.add(f"expected a track id >= 0, got {int(a[k, 1])} (a negative id is no track)",
               f"line {lineno[k]}: column 2 (id)")
    pc.total += max(0, bad.size - pc.limit)
    pc.raise_if_any()


def empty_lines(text: str) -> list[int]:
    """Line numbers of the empty (or whitespace-only) lines before the last data line: skipped by
    :func:`parse_mot_text`; TrackEval refuses a file that has them."""
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    return [i for i, line in enumerate(lines, 1) if not line.strip()]


def _parse_fast(data: list[str]) -> np.ndarray | None:
    """All lines as floats with pandas' C parser, or None if some cell is not a number."""
    import io

    import pandas as pd

    try:
        return pd.read_csv(io.StringIO("\n".join(data)), header=None, dtype=np.float64, skipinitialspace=True,
                           engine="c").to_numpy()
    except (ValueError, pd.errors.ParserError):
        return None


def first_line_columns(text: str) -> int:
    """Columns of the first data line, counted as :func:`parse_mot_text` counts them."""
    for line in text.splitlines():
        s = line.strip()
        if s and not s.startswith("#"):
            return (s[:-1] if s.endswith(",") else s).count(",") + 1 if "," in s else len(s.split())
    return 0


def gt_layout(text: str, declared: tuple[str, ...] | None, label: str) -> tuple[str, ...]:
    """The column names of a gt file: the declared ones, else the MOTChallenge devkit's by count."""
    if declared:
        return declared
    n = first_line_columns(text)
    if n in (0, 9):
        return GT_MOT16
    if n == 10:
        return GT_MOT15
    raise InputError(f"expected 9 comma-separated columns ({','.join(GT_MOT16)}; MOT16/17/20) or 10 "
                     f"({','.join(GT_MOT15)}; MOT15), got {n}; a BOArienT gt with yaw columns declares them "
                     f"(gtColumns= in seqinfo.ini, or a '# columns=' line)", pointer="line 1", file=label)


def load_mot_boxes(path, kind: str = "auto", *, columns: tuple[str, ...] | None = None,
                   frame_offset: int | None = None, label: str | None = None) -> BoxTable:
    """Read MOTChallenge text boxes into a BoxTable.

    ``kind``: ``"gt"``, ``"det"``, ``"result"``, or ``"auto"`` (by file name: ``gt*``, ``det*``,
    else result). gt: conf 0 -> ``ignore``; class -> ``category_id`` (1 where the layout has no
    class: MOT15); visibility, distance and MOT15's x3d/y3d/z3d in ``extra``; yaw/heading only
    from a declared BOArienT layout (``columns``, else the file's ``# columns=`` line).
    det/result: conf -> ``extra["score"]``; a result's 8th column is yaw (degrees) when it has
    8 columns; the 8th-10th of a 9- or 10-column line are ignored. Frames are the file's
    numbers minus ``frame_offset`` (else the file's ``# frameOffset=`` line, else its side file's
    ``frameOffset``, else 0); ``columns`` likewise (argument, ``# columns=`` line, side file's
    ``gtColumns``).
    """
    path = Path(path)
    label = label or path.name
    kind = kind_of(path) if kind == "auto" else kind
    text = read_text(path, label)
    head = declarations(path, text, label) if columns is None or frame_offset is None else {}
    offset = int(frame_offset if frame_offset is not None else head.get("frame_offset", 0))
    if kind == "gt":
        names = gt_layout(text, columns or head.get("columns"), label)
        a, n, lineno = parse_mot_text(text, names, len(names), label, counts=(len(names),))
        col = {c: a[:, j] for j, c in enumerate(names)}
        extra = {}
        if "visibility" in col:
            extra["visibility"] = np.where(col["visibility"] < 0, np.nan, col["visibility"])
        for key in ("distance", "x3d", "y3d", "z3d"):
            if key in col:
                extra[key] = col[key]
        _check_duplicates(label, a, lineno)
        return BoxTable.from_columns(frame=a[:, 0] - offset, track_id=a[:, 1], bbox=a[:, 2:6],
                                     yaw=col.get("yaw"), heading=col.get("heading"), ignore=a[:, 6] == 0,
                                     category_id=col["class"] if "class" in col else None, extra=extra)
    a, n, lineno = parse_mot_text(text, DET_COLUMNS if kind == "det" else RESULT_READ_COLUMNS, 6, label)
    score = a[:, 6] if n > 6 else np.ones(len(a))
    yaw = a[:, 7] if (n == 8 and kind != "det") else None
    if kind != "det":
        _check_duplicates(label, a, lineno)
    return BoxTable.from_columns(frame=a[:, 0] - offset, track_id=a[:, 1], bbox=a[:, 2:6], yaw=yaw,
                                 extra={"score": score})


def _check_duplicates(label: str, a: np.ndarray, lineno: list[int]) -> None:
    """A track id may appear once per frame (id -1 = no track is exempt)."""
    if not len(a):
        return
    o = np.lexsort((a[:, 1], a[:, 0]))
    s = a[o]
    same = (s[1:, 0] == s[:-1, 0]) & (s[1:, 1] == s[:-1, 1]) & (s[1:, 1] >= 0)
    if same.any():
        i = int(np.nonzero(same)[0][0])
        raise InputError(f"id {int(s[i, 1])} appears twice in frame {int(s[i, 0])}",
                         pointer=f"line {lineno[int(o[i + 1])]}", file=label)


def gt_columns_of(boxes: BoxTable) -> tuple[str, ...]:
    """The gt columns :func:`mot_lines` writes for ``boxes``: MOT15's for boxes with world
    coordinates (``extra`` x3d, y3d, z3d) and no yaw, heading, distance or class other than 1,
    else BOArienT's up to yaw, heading or distance."""
    dist = boxes.extra.get("distance")
    if all(k in boxes.extra for k in ("x3d", "y3d", "z3d")) and not np.isfinite(boxes.yaw).any() and \
            not np.isfinite(boxes.heading).any() and dist is None and (boxes.category_id == 1).all():
        return GT_MOT15
    if dist is not None and np.isfinite(dist).any():
        return GT_BOARIENT
    if np.isfinite(boxes.heading).any():
        return GT_BOARIENT[:11]
    return GT_BOARIENT[:10]


def default_frame_offset(frames) -> int:
    """The offset that makes frame numbers on disk start at 1 or later: ``1 - first`` if first < 1, else 0."""
    frames = np.asarray(frames)
    return int(1 - frames.min()) if frames.size and frames.min() < 1 else 0


def mot_lines(boxes: BoxTable, kind: str = "det", yaw: bool = False, frame_offset: int = 0) -> list[str]:
    """Text lines (without newlines) of a BoxTable in one of the layouts above (frames + ``frame_offset``)."""
    n = len(boxes)
    cols: list[list[str]] = [
        [str(int(v) + frame_offset) for v in boxes.frame],
        [str(int(v)) for v in boxes.track_id],
    ] + [[fmt_num(v) for v in boxes.bbox[:, j]] for j in range(4)]
    if kind == "gt" and gt_columns_of(boxes) == GT_MOT15:
        cols += [["0" if ig else "1" for ig in boxes.ignore]]
        cols += [[fmt_num(v) for v in boxes.extra[k]] for k in ("x3d", "y3d", "z3d")]
    elif kind == "gt":
        vis = boxes.extra.get("visibility", np.full(n, np.nan))
        cols += [["0" if ig else "1" for ig in boxes.ignore], [str(int(v)) for v in boxes.category_id],
                 ["-1" if v != v else fmt_num(v) for v in vis], [fmt_num(v) for v in boxes.yaw]]
        ncols = len(gt_columns_of(boxes))
        if ncols > 10:
            cols.append([fmt_num(v) for v in boxes.heading])
        if ncols > 11:
            cols.append([fmt_num(v) for v in boxes.extra["distance"]])
    else:
        score = boxes.extra.get("score", np.ones(n))
        cols.append([fmt_num(v) for v in score])
        if yaw:
            cols.append([fmt_num(v) for v in boxes.yaw])
        else:
            cols += [["-1"] * n] * 3
    return [",".join(r) for r in zip(*cols)]


def save_mot_boxes(path, boxes: BoxTable, yaw: bool = False, kind: str = "auto", *,
                   frame_offset: int | None = None, header: bool | None = None) -> Path:
    """Write MOTChallenge text boxes, frame numbers 1-based on disk.

    ``kind="auto"``: the BOArienT ``gt`` layout if the file is named ``gt*.txt``, else the
    10-column ``frame,id,x,y,w,h,conf,-1,-1,-1`` (det and result files; conf from
    ``extra["score"]``, 1 if absent) or, with ``yaw=True``, ``frame,id,x,y,w,h,conf,yaw``.
    ``frame_offset`` (default :func:`default_frame_offset`) is added to every frame. The file
    holds plain MOTChallenge lines; the declarations (gt: ``gtColumns``; any kind: ``frameOffset``
    when not 0) go by default (``header=None``) into the side file ``<stem>.ini``
    (:func:`side_file`; removed where there is nothing to declare); ``header=True`` writes them as
    ``#`` lines into the file instead (earlier versions' form, which other tools cannot read);
    ``header=False`` writes neither (the caller records them, e.g. in seqinfo.ini).
    """
    path = Path(path)
    kind = kind_of(path) if kind == "auto" else kind
    offset = default_frame_offset(boxes.frame) if frame_offset is None else int(frame_offset)
    declare = {}
    if kind == "gt":
        declare["gtColumns"] = ",".join(gt_columns_of(boxes))
    if offset:
        declare["frameOffset"] = str(offset)
    head = []
    if header:
        head = ([f"# columns={declare['gtColumns']}"] if "gtColumns" in declare else []) + \
            ([f"# frameOffset={offset}"] if offset else [])
    lines = head + mot_lines(boxes, "gt" if kind == "gt" else "det", yaw=yaw and kind != "gt", frame_offset=offset)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(line + "\n" for line in lines))
    side = side_file(path)
    if header is None and declare:
        side.write_text("[Sequence]\n" + "".join(f"{k}={v}\n" for k, v in declare.items()))
    elif header is None and side.is_file():
        side.unlink()
    return path
