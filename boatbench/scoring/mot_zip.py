"""Tracking submissions as a zip of MOTChallenge text files (the format SeaDronesSee's server took).

One member ``<video>.txt`` per video (optionally inside one top-level folder), lines
``frame,id,x,y,w,h[,conf[,yaw]]`` (6 to 8 columns); the 9-column ``frame,id,x,y,w,h,conf,class,visibility``
that trackers' MOT writers produce and the standard 10-column MOT result line
``frame,id,x,y,w,h,conf,-1,-1,-1`` are accepted too (as in TrackEval, only columns 1-7 are read).
``frame`` is the ground truth's frame_index, yaw in degrees. Lines are read by MOT text's one
parser (:func:`boatbench.dataset.motchallenge.parse_mot_text`: one column count per member,
comma or whitespace separated, messages with member and line). Members are matched to the ground
truth's videos by name or by video id (:func:`match_members_to_videos`). The zip names no dataset
or split: the caller passes them, or they come from an explicit ground-truth file. Guards: at
most :data:`MAX_MEMBERS` members, no absolute or ``..``
paths, the uncompressed total within the byte limit, and no member that expands more than
:data:`MAX_RATIO` times (zip bombs).
"""

from __future__ import annotations

import io
import zipfile
from pathlib import PurePosixPath

import numpy as np

from boatbench.errors import InputError, ProblemCollector
from boatbench.scoring.submission_model import Submission

MAX_MEMBERS = 10_000
MAX_RATIO = 200
_IGNORED_PREFIXES = ("__MACOSX/",)


def _member_video(name: str) -> str | None:
    """Video name of a member, or None for members that are not result files."""
    if name.endswith("/") or any(name.startswith(p) for p in _IGNORED_PREFIXES):
        return None
    p = PurePosixPath(name)
    if p.name.startswith(".") or p.suffix.lower() != ".txt":
        return None
    return p.stem


def zip_members(data: bytes, *, name: str, max_bytes: int) -> list[tuple[str, str, str]]:
    """The result files of a zip as ``(member name, video, text)``, sorted by member name, after the guards."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
        infos = zf.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, EOFError, OSError) as exc:
        raise InputError(f"not a readable zip file ({exc})", file=name) from None
    if len(infos) > MAX_MEMBERS:
        raise InputError(f"zip has {len(infos)} members, more than {MAX_MEMBERS}", file=name)
    total = 0
    pc = ProblemCollector(file=name)
    members = []
    for info in infos:
        n = info.filename
        parts = PurePosixPath(n.replace("\\", "/")).parts
        if n.startswith("/") or "\\" in n or ".." in parts or (parts and parts[0].endswith(":")) or "\0" in n:
            pc.add(f"unsafe member name {n!r} (absolute path, '..' or backslash)")
            continue
        total += info.file_size
        if info.file_size > MAX_RATIO * max(info.compress_size, 1) and info.file_size > (1 << 20):
            pc.add(f"member {n!r} expands {info.file_size} bytes from {info.compress_size} (zip bomb?)")
        video = _member_video(n)
        if video is not None:
            members.append((info, video))
    if total > max_bytes:
        pc.add(f"zip expands to {total} bytes, more than the limit of {max_bytes} (--max-bytes)")
    pc.raise_if_any()
    if not members:
        raise InputError("zip holds no <video>.txt files", file=name)
    seen: dict[str, str] = {}
    for info, video in members:
        if video in seen:
            pc.add(f"video \"{video}\" has two files: {seen[video]} and {info.filename}")
        seen[video] = info.filename
    pc.raise_if_any()
    out = []
    for info, video in sorted(members, key=lambda m: m[0].filename):
        try:
            with zf.open(info) as f:
                raw = f.read(max_bytes + 1)
        except (zipfile.BadZipFile, OSError, RuntimeError, NotImplementedError, EOFError) as exc:
            raise InputError(f"cannot read member ({exc})", file=f"{name}:{info.filename}") from None
        if len(raw) > max_bytes:
            raise InputError("member larger than the byte limit", file=f"{name}:{info.filename}")
        if raw[:3] == b"\xef\xbb\xbf":
            raw = raw[3:]
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise InputError("not UTF-8 text", file=f"{name}:{info.filename}") from None
        out.append((info.filename, video, text))
    return out


def read_mot_zip(data: bytes, *, name: str, sha256: str, dataset: str | None, split: str | None,
                 max_bytes: int) -> Submission:
    """Parse a MOTChallenge zip into a task-``tracking`` :class:`Submission`."""
    from boatbench.dataset.motchallenge import RESULT_COUNTS, RESULT_READ_COLUMNS, check_track_ids, parse_mot_text

    pc = ProblemCollector(file=name)
    frames, ids, boxes, confs, yaws, videos, origin = [], [], [], [], [], [], []
    for member, video, text in zip_members(data, name=name, max_bytes=max_bytes):
        try:
            a, n, lineno = parse_mot_text(text, RESULT_READ_COLUMNS, 6, f"{name}:{member}", counts=RESULT_COUNTS)
            check_track_ids(a, lineno, f"{name}:{member}")
        except InputError as exc:
            pc.problems.extend(exc.problems[:max(0, pc.limit - len(pc.problems))])
            pc.total += exc.total
            continue
        frames.append(a[:, 0])
        ids.append(a[:, 1])
        boxes.append(a[:, 2:6])
        confs.append(a[:, 6] if n > 6 else np.full(len(a), np.nan))
        yaws.append(a[:, 7] if n == 8 else np.full(len(a), np.nan))
        videos += [video] * len(a)
        origin += [(member, ln) for ln in lineno]
    pc.raise_if_any()
    n = len(videos)

    def cat(parts, shape=(0,)):
        return np.concatenate(parts) if parts else np.zeros(shape)

    return Submission(
        task="tracking", dataset=dataset, split=split, method={"name": PurePosixPath(name).stem}, yaw_bins=None,
        n=n, name=name, sha256=sha256, kind="mot-zip", video=videos, frame=cat(frames).astype(np.int64),
        track_id=cat(ids).astype(np.int64), bbox=cat(boxes, (0, 4)).reshape(n, 4).astype(np.float64),
        score=cat(confs).astype(np.float64), yaw=cat(yaws).astype(np.float64), elevation=np.full(n, np.nan),
        theta=np.full(n, np.nan), origin=origin)


def match_members_to_videos(sub: Submission, ds) -> None:
    """Rename the zip members' videos to the ground truth's video names, in place.

    A member ``<stem>.txt`` is the video whose name is ``stem``; else whose ``videos[].id`` is
    ``stem`` (the SeaDronesSee server's ``<video_id>.txt``); else whose name's last path segment
    is ``stem``, as is, with its extension removed or with its dots as ``_`` (``DJI_0057.MP4.txt``,
    ``DJI_0057.txt``, ``DJI_0057_MP4.txt`` -- the sequence name community SeaDronesSee-MOT ->
    MOTChallenge converters give -- for ``/data/input/recordings/mavic/DJI_0057.MP4``), or whose safe file name
    (:func:`boatbench.safe_names.safe_name`) is ``stem``. A stem that fits two videos by the first
    rule that fits, or two members for one video, is an input error. Stems that fit nothing stay as
    they are (reported as unknown videos later).
    """
    from boatbench.safe_names import safe_name

    if sub.kind != "mot-zip" or not sub.n:
        return
    names = list(ds.videos)
    rules = [
        {n: n for n in names},
        {str(int(v.info.id)): v.name for v in ds},
    ]
    tails: dict[str, set] = {}
    for n in names:
        tail = PurePosixPath(n.replace("\\", "/")).name or n
        for key in {tail, PurePosixPath(tail).stem, tail.replace(".", "_"), safe_name(n)}:
            tails.setdefault(key, set()).add(n)
    stems = list(dict.fromkeys(sub.video))
    mapping: dict[str, str] = {}
    pc = ProblemCollector(file=sub.name)
    for stem in stems:
        for rule in rules:
            if stem in rule:
                mapping[stem] = rule[stem]
                break
        else:
            hit = tails.get(stem, set())
            if len(hit) == 1:
                mapping[stem] = next(iter(hit))
            elif len(hit) > 1:
                pc.add(f'member "{stem}.txt" fits {len(hit)} videos ({", ".join(sorted(hit)[:3])}): '
                       f"name it by the video id")
    by_video: dict[str, str] = {}
    for stem, video in mapping.items():
        if video in by_video and by_video[video] != stem:
            pc.add(f'video "{video}" has two files: {by_video[video]}.txt and {stem}.txt')
        by_video.setdefault(video, stem)
    pc.raise_if_any()
    sub.video = [mapping.get(v, v) for v in sub.video]
