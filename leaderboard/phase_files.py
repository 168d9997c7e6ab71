"""What a phase offers a newcomer besides its leaderboard: the sample submission, the names of its
videos, and, where the ground truth is public, the ground truth itself.

Each is made from the phase's ground truth (its ``--gt`` file or its data root's split), loaded at
most once per phase and scoring version by the web process and kept in memory. The ground truth's
path is never taken from a request; the download is offered only while the phase's ground truth is
public (checked at every request by the caller).
"""

from __future__ import annotations

import io
import threading
import zipfile
from pathlib import Path


class PhaseFiles:
    """A cache of the phases' video names and sample submissions (keyed by phase id and scoring version)."""

    def __init__(self, max_phases: int = 16):
        self._lock = threading.Lock()
        self._videos: dict[tuple, list[str]] = {}
        self._samples: dict[tuple, bytes] = {}
        self.max_phases = max_phases

    @staticmethod
    def _key(ph) -> tuple:
        return (ph.id, ph.score_version, ph.dataset, ph.split, ph.data_root, ph.gt_file)

    @staticmethod
    def _load(ph):
        from boatbench.dataset.registry import load_split

        return load_split(ph.dataset, ph.split, data_root=ph.data_root, gt_file=ph.gt_file)

    def _remember(self, table: dict, key: tuple, value):
        with self._lock:
            if len(table) >= self.max_phases:
                table.pop(next(iter(table)))
            table[key] = value
        return value

    def videos(self, ph) -> list[str] | None:
        """The phase's video names in the split's order (None when its ground truth cannot be read here)."""
        key = self._key(ph)
        if key not in self._videos:
            try:
                ds = self._load(ph)
            except Exception:  # noqa: BLE001 - the web process may not reach the ground truth; pages say less
                return None
            self._remember(self._videos, key, list(ds.videos))
        return self._videos[key]

    def sample(self, ph) -> bytes:
        """The phase's sample submission (:mod:`boatbench.scoring.sample`); raises InputError when
        the ground truth cannot be read."""
        from boatbench.scoring.sample import sample_submission

        key = self._key(ph)
        if key not in self._samples:
            ds = self._load(ph)
            self._remember(self._videos, key, list(ds.videos))
            self._remember(self._samples, key, sample_submission(ds, ph.task))
        return self._samples[key]


def ground_truth_path(ph) -> Path:
    """The phase's ground-truth file or split folder (raises InputError when there is none)."""
    from boatbench.scoring.adapters.bundle import default_gt

    return Path(ph.gt_file) if ph.gt_file else default_gt(ph.dataset, ph.split, ph.data_root)


#: the files of a split folder (BOArienT layout) that are its labels; images are not part of the download
LABEL_SUFFIXES = (".txt", ".ini", ".csv", ".json")


def folder_labels_zip(path: Path) -> bytes:
    """A split folder's label files (not its images) as a zip, named below the folder's name."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(path.rglob("*")):
            if f.is_file() and not f.is_symlink() and f.suffix.lower() in LABEL_SUFFIXES:
                z.write(f, f.relative_to(path.parent).as_posix())
    return buf.getvalue()
