"""Trackers scored by a MOTChallenge benchmark's own protocol (``boatbench evaluate --benchmark``).

The numbers are TrackEval 1.3.0's ``MotChallenge2DBox`` for that benchmark (HOTA, CLEAR and
Identity, per sequence and combined), from

* a split folder ``SPLIT_DIR/<seq>/gt/gt.txt`` + ``SPLIT_DIR/<seq>/seqinfo.ini`` (every
  sequence folder of it is evaluated; ``seqLength`` gives the time steps 1 .. seqLength, so
  frames without boxes count), gt read by the MOTChallenge devkit's columns
  ``frame,id,x,y,w,h,conf,class,...`` (MOT15: ``...,conf,x3d,y3d,z3d``, no class);
* tracker results as a zip or a folder of ``<seq>.txt`` (or TrackEval's ``<tracker>/data/<seq>.txt``),
  6 to 10 columns
  ``frame,id,x,y,w,h[,conf[,class[,...]]]``.

Preprocessing: :func:`boatbench.scoring.tracking_prep.build_motchallenge_sequence`. Where
TrackEval stops with an exception boatbench reports an input error with file and line (frames
outside 1 .. seqLength, an id twice in one frame, a tracker class above 1, a gt class outside
1..13); one difference: a sequence without a tracker file is scored as an empty file, with a
warning (TrackEval refuses to run).
"""

from __future__ import annotations

import configparser
import hashlib
from pathlib import Path

import numpy as np

from boatbench import __version__
from boatbench.dataset.motchallenge import check_track_ids, empty_lines, parse_mot_text, read_text
from boatbench.errors import InputError, ProblemCollector
from boatbench.scoring.tracking_prep import (MOT_BENCHMARKS, MOT_PEDESTRIAN, MOT_VALID_CLASSES,
                                             build_motchallenge_sequence)

SEQINFO = "seqinfo.ini"
#: Longest sequence accepted (MOTChallenge's are a few thousand frames), frames.
MAX_SEQ_LENGTH = 1_000_000
GT_FILE = Path("gt") / "gt.txt"
_GT_NAMES = ("frame", "id", "x", "y", "w", "h", "conf", "class", "visibility", "column 10")
_GT15_NAMES = ("frame", "id", "x", "y", "w", "h", "conf", "x3d", "y3d", "z3d")
_TRACKER_NAMES = ("frame", "id", "x", "y", "w", "h", "conf", "tracker class", "column 9", "column 10")


def check_benchmark(benchmark: str) -> str:
    if benchmark not in MOT_BENCHMARKS:
        raise InputError(f'unknown benchmark "{benchmark}" (expected one of {", ".join(MOT_BENCHMARKS)})',
                         pointer="--benchmark")
    return benchmark


def sequence_length(seq_dir: Path) -> int:
    """``[Sequence] seqLength`` of a sequence folder's seqinfo.ini."""
    label = f"{seq_dir.name}/{SEQINFO}"
    cp = configparser.ConfigParser()
    try:
        cp.read_string(read_text(seq_dir / SEQINFO, label))
    except (configparser.Error, UnicodeDecodeError) as exc:
        raise InputError(f"cannot parse: {str(exc).splitlines()[0]}", file=label) from None
    if not cp.has_option("Sequence", "seqLength"):
        raise InputError('missing key "seqLength"', pointer="[Sequence]", file=label)
    raw = cp["Sequence"]["seqLength"].strip()
    try:
        n = int(raw)
    except ValueError:
        raise InputError(f'expected an integer, got "{raw[:40]}"', pointer="[Sequence] seqLength", file=label) from None
    if not 0 <= n <= MAX_SEQ_LENGTH:
        raise InputError(f"expected an integer in 0..{MAX_SEQ_LENGTH}, got {n}", pointer="[Sequence] seqLength",
                         file=label)
    return n


def _check_rows(a: np.ndarray, lineno: list[int], num_frames: int, label: str, what: str) -> None:
    """Frames within 1 .. num_frames and no id twice in one frame (TrackEval refuses both)."""
    pc = ProblemCollector(file=label)
    if len(a):
        bad = np.flatnonzero((a[:, 0] < 1) | (a[:, 0] > num_frames))
        for k in bad[:pc.limit]:
            pc.add(f"frame {int(a[k, 0])} is outside the sequence (1..{num_frames}, seqinfo.ini seqLength)",
                   f"line {lineno[k]}")
        pc.raise_if_any()
        o = np.lexsort((a[:, 1], a[:, 0]))
        same = (a[o[1:], 0] == a[o[:-1], 0]) & (a[o[1:], 1] == a[o[:-1], 1])
        if same.any():
            i = int(np.flatnonzero(same)[0])
            raise InputError(f"{what} id {int(a[o[i], 1])} appears twice in frame {int(a[o[i], 0])}",
                             pointer=f"line {lineno[int(o[i + 1])]}", file=label)


def load_benchmark_gt(split_dir, benchmark: str) -> dict[str, tuple[int, np.ndarray]]:
    """``{sequence: (seqLength, gt rows in file order)}`` of every sequence folder of ``split_dir``."""
    split_dir = Path(split_dir)
    if not split_dir.is_dir():
        raise InputError("no such folder (expected a MOTChallenge split folder of <seq>/gt/gt.txt)",
                         file=str(split_dir))
    seqs = sorted(p for p in split_dir.iterdir() if p.is_dir() and (p / SEQINFO).is_file())
    if not seqs:
        raise InputError(f"expected sequence folders with {SEQINFO} and {GT_FILE.as_posix()}, found none",
                         file=str(split_dir))
    out = {}
    for seq in seqs:
        n = sequence_length(seq)
        label = f"{seq.name}/{GT_FILE.as_posix()}"
        if not (seq / GT_FILE).is_file():
            raise InputError("no such file (every sequence needs its ground truth)", file=label)
        names = _GT15_NAMES if benchmark == "MOT15" else _GT_NAMES
        a, _, lineno = parse_mot_text(read_text(seq / GT_FILE, label), names, 8, label)
        _check_rows(a, lineno, n, label, "gt")
        if benchmark != "MOT15" and len(a):
            bad = np.flatnonzero(~np.isin(a[:, 7], MOT_VALID_CLASSES))
            if bad.size:
                k = int(bad[0])
                raise InputError(f"expected a MOTChallenge class 1..13, got {int(a[k, 7])} ({benchmark} "
                                 f"preprocessing needs the classes; MOT15 has none)",
                                 pointer=f"line {lineno[k]}: column 8 (class)", file=label)
        out[seq.name] = (n, a)
    return out


def _tracker_texts(tracks, max_bytes: int) -> tuple[list[tuple[str, str, str]], str, str]:
    """``([(file label, sequence, text)], display name, sha256)`` of a zip or a folder of <seq>.txt."""
    path = Path(tracks)
    if path.is_dir() and not any(path.glob("*.txt")) and (path / "data").is_dir():
        path = path / "data"                 # TrackEval's layout: <tracker>/data/<seq>.txt
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() == ".txt"
                       and not p.name.startswith("."))
        if not files:
            raise InputError("folder holds no <seq>.txt tracker files", file=str(path))
        h = hashlib.sha256()
        out = []
        total = 0
        for f in files:
            total += f.stat().st_size
            if total > max_bytes:
                raise InputError(f"tracker files exceed the limit of {max_bytes} bytes (--max-bytes)", file=str(path))
            text = read_text(f, f"{path.name}/{f.name}")
            h.update(f.name.encode() + b"\0" + hashlib.sha256(text.encode()).digest())
            out.append((f"{path.name}/{f.name}", f.stem, text))
        return out, path.name, h.hexdigest()
    from boatbench.scoring.mot_zip import zip_members
    from boatbench.scoring.submission import read_bytes

    data, name = read_bytes(path, max_bytes=max_bytes)
    members = zip_members(data, name=name, max_bytes=max_bytes)
    return [(f"{name}:{m}", video, text) for m, video, text in members], name, hashlib.sha256(data).hexdigest()


def load_tracker(tracks, gt: dict[str, tuple[int, np.ndarray]], *, max_bytes: int
                 ) -> tuple[dict[str, np.ndarray], list[str], str, str]:
    """``({sequence: tracker rows}, warnings, display name, sha256)``; missing sequences are empty."""
    texts, name, sha = _tracker_texts(tracks, max_bytes)
    out: dict[str, np.ndarray] = {}
    warnings = []
    pc = ProblemCollector()
    for label, seq, text in texts:
        if seq not in gt:
            warnings.append(f"{label}: no sequence \"{seq}\" in the ground truth: ignored")
            continue
        try:
            a, n, lineno = parse_mot_text(text, _TRACKER_NAMES, 6, label)
            check_track_ids(a, lineno, label)
            _check_rows(a, lineno, gt[seq][0], label, "tracker")
            blank = empty_lines(text)
            if blank:
                warnings.append(f"{label}: {len(blank)} empty line(s) skipped (line {blank[0]}"
                                f"{', ...' if len(blank) > 1 else ''}); TrackEval refuses such a file")
            if n >= 8 and len(a):
                bad = np.flatnonzero(a[:, 7].astype(np.int64) > MOT_PEDESTRIAN)
                if bad.size:
                    k = int(bad[0])
                    raise InputError(f"TrackEval's MOTChallenge evaluation takes pedestrians only: the 8th column "
                                     f"(class) must be 1 or less (-1 = none), got {a[k, 7]:g}",
                                     pointer=f"line {lineno[k]}", file=label)
        except InputError as exc:
            pc.problems.extend(exc.problems[:max(0, pc.limit - len(pc.problems))])
            pc.total += exc.total
            continue
        out[seq] = a
    pc.raise_if_any()
    missing = [s for s in gt if s not in out]
    if missing:
        warnings.append(f"{name}: no tracker file for {len(missing)} sequence(s) ({', '.join(missing[:5])}"
                        f"{', ...' if len(missing) > 5 else ''}): scored as empty")
    for s in missing:
        out[s] = np.zeros((0, 6))
    return out, warnings, name, sha


def validate_benchmark(tracks, split_dir, benchmark: str, *, max_bytes: int = 1 << 30) -> list[str]:
    """Every check of :func:`evaluate_benchmark`, no metrics; returns the warnings."""
    check_benchmark(benchmark)
    gt = load_benchmark_gt(split_dir, benchmark)
    return load_tracker(tracks, gt, max_bytes=max_bytes)[1]


def evaluate_benchmark(tracks, split_dir, benchmark: str, *, engine: str = "fast",
                       max_bytes: int = 1 << 30) -> dict:
    """The results object of ``boatbench evaluate TRACKS --gt SPLIT_DIR --benchmark ...``.

    Shaped like :func:`boatbench.scoring.scorer.evaluate`'s (``metrics.tracking``,
    ``per_video[seq].tracking``), with ``protocol`` = the benchmark and no yaw metrics.
    """
    from boatbench.scoring.scorer import _plain, _tracking_engine, gt_fingerprint

    check_benchmark(benchmark)
    compute = _tracking_engine(engine)
    gt = load_benchmark_gt(split_dir, benchmark)
    tracker, warnings, name, sha = load_tracker(tracks, gt, max_bytes=max_bytes)
    seqs = [build_motchallenge_sequence(s, n, g, tracker[s], benchmark) for s, (n, g) in gt.items()]
    combined, per_seq, _ = compute(seqs)
    return _plain({
        "boatbench": __version__,
        "dataset": benchmark,
        "split": Path(split_dir).name,
        "task": "tracking",
        "protocol": benchmark,
        "method": {"name": Path(name).stem},
        "gt_sha256": gt_fingerprint(None, split_dir),
        "submission_sha256": sha,
        "metrics": {"tracking": dict(combined)},
        "per_video": {s: {"tracking": dict(v)} for s, v in per_seq.items()},
        "warnings": warnings,
        "engine": engine,
    })
