"""A cache of parsed ground truth, so that scoring many submissions parses the split once.

Parsing a large ground-truth JSON file (half a million annotations) and checking it takes one to
two seconds, more than the metrics themselves; a challenge server scores many submissions
against the same file. After the first load, the :class:`~boatbench.dataset.model.Dataset` is
kept as one columns file (:data:`SUFFIX`: a JSON header, then every array's raw bytes; no
pickle, no zip, so a load is one read and a view per array) under
``$XDG_CACHE_HOME/boatbench/gt-cache`` (default ``~/.cache/boatbench/gt-cache``), named by the
sha256 of:

* the file's resolved path and its identity and state as the file system reports them (device,
  inode, size, modification and change times in nanoseconds: any write to the file changes its
  change time, which no program can set back),
* the dataset id and split it is loaded as,
* the boatbench version and the source code of the dataset loaders and of the records they
  check rows by (``boatbench/records/``, ``boatbench/userfile.py``; a changed loader never reads
  an old entry).

The entry also keeps the sha256 of the file's bytes (the results' ``gt_sha256``), computed while
the file was first parsed, so a cached load reads nothing of the file itself. File times are
kept in coarse ticks (a few milliseconds), so a file changed less than :data:`RACY_SECONDS` ago
is parsed but not cached (two versions written within one tick would otherwise share a key). A
damaged or unreadable entry is ignored (the file is parsed again).
Only single-file ground truth is cached (COCO-video JSON and other one-file layouts); folders
are loaded as before. ``BOATBENCH_GT_CACHE=off`` turns the cache off; any other value is the
folder to use. The newest :data:`MAX_ENTRIES` entries are kept.

An explicit COCO-video file (``--gt x.json``) is cached as loaded without dataset id and split
(they only name the result, and ``load_split`` sets them afterwards), so its entry does not
depend on the submission.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import tempfile
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

import boatbench.dataset
from boatbench import __version__, records, userfile
from boatbench.camera import Intrinsics
from boatbench.dataset.model import BoxTable, Dataset, FrameTable, Video, VideoInfo
from boatbench.dataset.registry import DATASETS, coco_split_file, dataset_dir, load_path, load_split
from boatbench.hashing import Hasher

MAX_ENTRIES = 8
FORMAT = 2
#: An entry's file name ends so; its layout: :data:`MAGIC`, the header's length (8 bytes, little
#: endian), the header (JSON: format, sha256, the dataset with ``{"$a": name}`` for an array, the
#: arrays' dtype, shape and byte offset, their bytes in all), then the arrays, each at a multiple of
#: :data:`_ALIGN`.
SUFFIX = ".gtcache"
MAGIC = b"boatbench gt cache\n"
_ALIGN = 64
_FORMAT_1_NAME = re.compile(r"[0-9a-f]{40}\.npz")
#: A ground-truth file changed less than this many seconds ago is not cached.
RACY_SECONDS = 2.0
_CLASSES = {c.__name__: c for c in (Dataset, Video, VideoInfo, FrameTable, BoxTable, Intrinsics)}


# --- where -----------------------------------------------------------------------------------------

def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is off."""
    env = os.environ.get("BOATBENCH_GT_CACHE", "").strip()
    if env.lower() in ("0", "off", "no", "false", "none"):
        return None
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "boatbench" / "gt-cache"


def gt_source_file(dataset: str, split: str, data_root=None, gt_file=None) -> Path | None:
    """The single file ``load_split`` would read the ground truth from, or None (a folder, or unknown)."""
    if gt_file is not None:
        p = Path(gt_file)
        return p if p.is_file() else None
    s = DATASETS.get(dataset)
    if s is None or s.layout != "coco-video":
        return None
    f = coco_split_file(dataset_dir(dataset, data_root), split)
    return f if f.is_file() else None


@lru_cache(maxsize=1)
def _code_fingerprint() -> str:
    """sha256 over the dataset loaders' source files, the records they check rows by, the file reader
    and this module's."""
    h = hashlib.sha256(f"{__version__}\0{FORMAT}\0".encode())
    files = (sorted(Path(boatbench.dataset.__file__).parent.glob("*.py"))
             + sorted(Path(records.__file__).parent.glob("*.py")) + [Path(userfile.__file__), Path(__file__)])
    for f in files:
        try:
            h.update(f.name.encode() + b"\0" + f.read_bytes())
        except OSError:
            h.update(f.name.encode() + b"\0?")
    return h.hexdigest()


def entry_path(folder: Path, source: Path, dataset, split, variant: str = "") -> Path:
    """Where the entry of ``source`` (loaded as ``dataset``/``split``, with loader options
    ``variant``, "" = the defaults) lives."""
    st = source.stat()
    state = [st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns]
    parts = [source.resolve(), *state, dataset, split, _code_fingerprint()] + ([variant] if variant else [])
    key = hashlib.sha256("\0".join(map(str, parts)).encode()).hexdigest()
    return folder / f"{key[:40]}{SUFFIX}"


# --- encoding: dataclasses and JSON values, arrays apart ------------------------------------------

#: JSON values that encode as themselves.
_PLAIN = frozenset((str, int, float, bool, type(None)))


def _encode(obj, arrays: dict):
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            raise TypeError("object array")
        name = f"a{len(arrays)}"
        arrays[name] = obj
        return {"$a": name}
    if dataclasses.is_dataclass(obj) and type(obj).__name__ in _CLASSES and type(obj) is _CLASSES[type(obj).__name__]:
        return {"$c": type(obj).__name__,
                "f": [[f.name, _encode(getattr(obj, f.name), arrays)] for f in dataclasses.fields(obj)]}
    if isinstance(obj, dict):
        if not all(type(k) is str for k in obj):
            raise TypeError("non-string key")
        return {"$d": [[k, _encode(v, arrays)] for k, v in obj.items()]}
    if type(obj) is list:
        if set(map(type, obj)) <= _PLAIN:           # (a frame table's file names): one C-level pass
            return {"$l": list(obj)}
        return {"$l": [_encode(v, arrays) for v in obj]}
    if obj is None or type(obj) in (str, int, float, bool):
        return obj
    if isinstance(obj, (np.integer, np.floating, np.bool_)):
        return {"$n": obj.dtype.str, "v": obj.item()}
    raise TypeError(f"cannot cache a {type(obj).__name__}")


def _decode(obj, arrays):
    if type(obj) is not dict:
        return obj
    if "$a" in obj:
        return arrays[obj["$a"]]
    if "$c" in obj:
        return _CLASSES[obj["$c"]](**{k: _decode(v, arrays) for k, v in obj["f"]})
    if "$d" in obj:
        return {k: _decode(v, arrays) for k, v in obj["$d"]}
    if "$l" in obj:
        items = obj["$l"]
        if dict not in set(map(type, items)):       # plain values only: nothing to decode
            return items
        return [_decode(v, arrays) for v in items]
    if "$n" in obj:
        return np.dtype(obj["$n"]).type(obj["v"])
    raise ValueError("bad cache entry")


def save(path: Path, ds: Dataset, digest: str | None = None) -> bool:
    """Write ``ds`` (and its source's sha256) to ``path`` (atomically); False if it cannot be cached."""
    arrays: dict = {}
    try:
        tree = _encode(ds, arrays)
    except (TypeError, ValueError, OverflowError):
        return False
    table, offset = {}, 0
    blobs = [np.ascontiguousarray(a) for a in arrays.values()]
    for name, a in zip(arrays, blobs):
        table[name] = [a.dtype.str, list(a.shape), offset]
        offset += -(-a.nbytes // _ALIGN) * _ALIGN
    try:
        header = json.dumps({"format": FORMAT, "sha256": digest, "dataset": tree, "arrays": table, "bytes": offset},
                            allow_nan=True).encode("utf-8")
    except (TypeError, ValueError, OverflowError):
        return False
    start = -(-(len(MAGIC) + 8 + len(header)) // _ALIGN) * _ALIGN
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=SUFFIX)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(MAGIC + len(header).to_bytes(8, "little") + header)
                f.write(bytes(start - f.tell()))
                for a in blobs:
                    f.write(memoryview(a).cast("B") if a.nbytes else b"")
                    f.write(bytes(-a.nbytes % _ALIGN))
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        _prune(path.parent)
    except OSError:
        return False
    return True


def load(path: Path) -> tuple[Dataset, str | None] | None:
    """The dataset stored at ``path`` and its source's sha256, or None (absent, damaged, other format).
    The arrays are views of one buffer read at once (writable, as a parsed dataset's)."""
    try:
        with open(path, "rb") as f:
            buf = bytearray(os.fstat(f.fileno()).st_size)
            if f.readinto(buf) != len(buf) or buf[:len(MAGIC)] != MAGIC:
                return None
        at = len(MAGIC) + 8
        size = int.from_bytes(buf[len(MAGIC):at], "little")
        doc = json.loads(bytes(buf[at:at + size]).decode("utf-8"))
        if doc.get("format") != FORMAT:
            return None
        start = -(-(at + size) // _ALIGN) * _ALIGN
        if len(buf) != start + doc["bytes"]:
            return None                 # cut short (or grown): damaged
        arrays = {}
        for name, (dtype, shape, offset) in doc["arrays"].items():
            dt = np.dtype(dtype)
            if dt.hasobject:
                return None
            count = int(np.prod(shape, dtype=np.int64))
            arrays[name] = np.frombuffer(buf, dt, count, start + offset).reshape(shape)
        ds = _decode(doc["dataset"], arrays)
        digest = doc.get("sha256")
        return (ds, digest) if isinstance(ds, Dataset) and (digest is None or isinstance(digest, str)) else None
    except Exception:  # noqa: BLE001  (a damaged entry is parsed again from the source)
        return None


def _prune(folder: Path) -> None:
    entries = sorted((p for p in folder.glob(f"*{SUFFIX}") if not p.name.startswith(".")),
                     key=lambda p: p.stat().st_mtime, reverse=True)
    stale = [p for p in folder.glob(f".tmp-*{SUFFIX}") if p.stat().st_mtime < time.time() - 600]
    stale += [p for p in folder.glob("*.npz") if _FORMAT_1_NAME.fullmatch(p.name)]    # entries of format 1
    for old in entries[MAX_ENTRIES:] + stale:
        try:
            old.unlink()
        except OSError:
            pass


# --- the entry point -------------------------------------------------------------------------------

def _explicit_json(source: Path, gt_file) -> bool:
    """An explicit COCO-video file: cached without dataset id and split (see the module docstring)."""
    return gt_file is not None and source.suffix.lower() == ".json"


def _load_source(source: Path, dataset, split, data_root, gt_file, categories: str = "boats") -> Dataset:
    if _explicit_json(source, gt_file):
        return load_path(source, categories=categories)
    return load_split(dataset, split, data_root=data_root, gt_file=gt_file, categories=categories)


def _settled(source: Path) -> bool:
    """Whether ``source`` last changed long enough ago for its times to tell versions apart."""
    try:
        return time.time() - source.stat().st_ctime > RACY_SECONDS
    except OSError:
        return False


def cached_entry(gt_file) -> Path | None:
    """The existing cache entry of an explicit ground-truth JSON file, if any (no hashing needed then)."""
    folder = cache_dir()
    try:
        source = Path(gt_file)
        if folder is None or not _explicit_json(source, gt_file) or not source.is_file():
            return None
        entry = entry_path(folder, source, None, None)
        return entry if entry.is_file() else None
    except OSError:
        return None


def load_split_cached(dataset: str, split: str, *, data_root=None, gt_file=None,
                      hasher: Hasher | None = None, categories: str = "boats") -> tuple[Dataset, str | None]:
    """``load_split(dataset, split, data_root, gt_file, categories=...)`` through the cache.

    Returns the dataset and the sha256 of its source file (None for a folder). ``hasher``: a
    :class:`Hasher` already running on the source file.
    """
    source = gt_source_file(dataset, split, data_root, gt_file)
    if source is None:
        return load_split(dataset, split, data_root=data_root, gt_file=gt_file, categories=categories), None
    variant = "" if categories == "boats" else f"categories={categories}"
    folder = cache_dir()
    explicit = _explicit_json(source, gt_file)
    entry = None
    if folder is not None:
        try:
            entry = entry_path(folder, source, None if explicit else dataset, None if explicit else split, variant)
        except OSError:
            entry = None
    got = load(entry) if entry is not None and entry.is_file() else None
    if got is not None and got[1] is not None:
        ds, digest = got
        try:
            os.utime(entry)            # most recently used: kept longest
        except OSError:
            pass
    else:
        if hasher is None or Path(hasher.source) != Path(source):
            hasher = Hasher(source)
        ds = _load_source(source, dataset, split, data_root, gt_file, categories) if entry is not None \
            else load_split(dataset, split, data_root=data_root, gt_file=gt_file, categories=categories)
        try:
            digest = hasher.result()
        except OSError:
            digest = None
        if entry is not None and digest is not None and _settled(source):
            save(entry, ds, digest)
    if explicit and entry is not None:  # as load_split names an explicit file's dataset
        if dataset:
            ds.dataset = dataset
        if split:
            ds.split = split
    return ds, digest
