"""Generating synthetic splits into a data root on first use (the command line's first-use step).

Lazy and per split: a command that needs ``synth-uav``/``val`` renders only that split (its
images, annotations, public detections and track table), under a lock of its own
(``<root>/.<dataset>-<split>.lock``, e.g. ``.synth-uav-val.lock``), into a temporary folder in
the root whose files are then renamed into place; the split's marker
(:func:`boatbench.dataset.root.write_split_marker`) is written last. A split's files are
byte-identical to those of a whole-benchmark render (``write_benchmark``).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from boatbench.dataset.root import (SYNTH_DATASETS, SYNTH_SPLITS, split_is_current, split_marker,
                                    split_on_disk, write_split_marker)
from boatbench.synth.generate import PRESETS, split_paths, write_benchmark

try:
    import fcntl
except ImportError:          # pragma: no cover - Windows: best effort without a lock
    fcntl = None


def missing_splits(root: Path, datasets=SYNTH_DATASETS, splits=SYNTH_SPLITS) -> list[tuple[str, str]]:
    """The ``(dataset, split)`` pairs of ``datasets`` x ``splits`` not current in ``root``."""
    return [(d, s) for d in datasets for s in splits if not split_is_current(Path(root), d, s)]


def ensure_synthetic(root: Path, *, datasets=SYNTH_DATASETS, splits=SYNTH_SPLITS, preset: str = "default",
                     seed: int = 0, announce=None, progress: bool = False,
                     workers: int | None = None) -> list[tuple[str, str]]:
    """Generate each split of ``datasets`` x ``splits`` that is not current in ``root``.

    ``announce(text)`` is called before a split is rendered (e.g. ``"generating synth-uav val
    (first use) ..."``); ``progress``: a progress bar per split. Returns the ``(dataset, split)``
    pairs rendered by this call (a split another process rendered meanwhile is not among them).
    """
    root = Path(root)
    for d in datasets:
        if d not in SYNTH_DATASETS:
            raise ValueError(f"unknown synthetic dataset {d!r}")
    for s in splits:
        if s not in SYNTH_SPLITS:
            raise ValueError(f"unknown synthetic split {s!r}")
    rendered = []
    for d, s in missing_splits(root, datasets, splits):
        if _ensure_split(root, d, s, preset, seed, announce, progress, workers):
            rendered.append((d, s))
    return rendered


def _ensure_split(root, dataset, split, preset, seed, announce, progress, workers) -> bool:
    root.mkdir(parents=True, exist_ok=True)
    with open(root / f".{dataset}-{split}.lock", "w") as lock:
        if fcntl is not None:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
        try:
            if split_is_current(root, dataset, split):
                return False                    # another process rendered it while we waited
            if announce is not None:
                why = "outdated" if split_on_disk(root, dataset, split) else "first use"
                announce(f"generating {dataset} {split} ({why}; {preset} preset, seed {seed}) in {root} ...")
            for left in root.glob(f".tmp-synth-{dataset}-{split}-*"):     # of a process that died
                shutil.rmtree(left, ignore_errors=True)                   # (we hold the split's lock)
            tmp = root / f".tmp-synth-{dataset}-{split}-{os.getpid()}"
            try:
                write_benchmark(tmp, preset=preset, seed=seed, datasets=(dataset,), splits=(split,),
                                progress=progress, workers=workers)
                _move_split(tmp / dataset, root / dataset, dataset, split)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            write_split_marker(root, dataset, split, preset, seed, PRESETS[preset][dataset].video_effects)
            return True
        finally:
            if fcntl is not None:
                fcntl.flock(lock.fileno(), fcntl.LOCK_UN)


def _move_split(src: Path, dst: Path, dataset: str, split: str) -> None:
    """Replace ``dst``'s files of the split by ``src``'s, one rename each (same file system);
    the split's marker goes first, so a half-moved split is never current."""
    split_marker(dst.parent, dataset, split).unlink(missing_ok=True)
    for old in split_paths(dst, dataset, split):
        shutil.rmtree(old) if old.is_dir() else old.unlink()
    for new in split_paths(src, dataset, split):
        target = dst / new.relative_to(src)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(new, target)
