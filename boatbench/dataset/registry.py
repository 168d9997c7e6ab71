"""The datasets boatbench knows, and loading a split of one.

``DATASETS`` is the single table of dataset ids; :func:`load_split` finds the files under the data
root (:mod:`boatbench.dataset.root`) or takes an explicit ground-truth file/folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from boatbench.dataset.model import BoxTable, Dataset
from boatbench.dataset.root import data_root_for
from boatbench.errors import InputError


@dataclass(frozen=True)
class DatasetSpec:
    id: str
    layout: str             # "coco-video" | "boarient" | "pascal3d"
    platform: str           # "uav" | "usv" | "still"
    description: str


DATASETS: dict[str, DatasetSpec] = {s.id: s for s in (
    DatasetSpec("seadronessee3d", "coco-video", "uav", "UAV videos: SeaDronesSee-MOT with yaw labels (SeaDronesSee-3D)"),
    DatasetSpec("boarient", "boarient", "usv", "USV videos at 30 FPS with yaw labels and camera metadata (BOArienT)"),
    DatasetSpec("pascal3d", "pascal3d", "still", "PASCAL3D+ boat class: still images with full viewpoints"),
    DatasetSpec("synth-uav", "coco-video", "uav", "rendered UAV sequences from the shipped generator"),
    DatasetSpec("synth-usv", "boarient", "usv", "rendered USV sequences from the shipped generator"),
)}


def spec(dataset_id: str) -> DatasetSpec:
    try:
        return DATASETS[dataset_id]
    except KeyError:
        raise InputError(f'unknown dataset "{dataset_id}" (expected one of {", ".join(DATASETS)})',
                         pointer="dataset") from None


def dataset_dir(dataset_id: str, data_root=None, split: str | None = None, *, every_split: bool = False) -> Path:
    """The folder of ``dataset_id`` under the data root; in the default cache the synth-* split
    ``split`` (or every split) must be current (:func:`data_root_for`)."""
    spec(dataset_id)
    return data_root_for(dataset_id, data_root, split, every_split=every_split) / dataset_id


def _missing(path: Path, dataset_id: str, what: str) -> InputError:
    hint = ("; run `boatbench data synth` or pass --data-root" if dataset_id.startswith("synth-")
            else "; download it into the data root (see docs/formats.md) or pass --data-root/--gt")
    return InputError(f"{what} not found{hint}", file=str(path))


def list_splits(dataset_id: str, data_root=None) -> list[str]:
    """Splits present on disk for a dataset."""
    return splits_on_disk(spec(dataset_id), dataset_dir(dataset_id, data_root, every_split=True))


SPLIT_ORDER = ("all", "train", "val", "test")


def _split_key(name: str):
    return (SPLIT_ORDER.index(name) if name in SPLIT_ORDER else len(SPLIT_ORDER), name)


def splits_on_disk(s: DatasetSpec, d: Path) -> list[str]:
    """Splits found in the dataset folder ``d`` of layout ``s.layout`` (nothing is generated)."""
    d = Path(d)
    if not d.is_dir():
        return []
    if s.layout == "coco-video":
        ann = d / "annotations"
        names = [p.stem[len("instances_"):] for p in ann.glob("instances_*.json")] if ann.is_dir() else []
        return sorted(names, key=_split_key)
    if s.layout == "boarient":
        return sorted((p.name for p in d.iterdir() if p.is_dir() and any(p.glob("*/seqinfo.ini"))), key=_split_key)
    from boatbench.dataset.pascal3d import list_pascal3d_splits

    return list_pascal3d_splits(d)


def detect_layout(path: Path) -> str:
    """Layout of an explicit ground-truth path: coco-video (.json), boarient (folder), mot (.txt), pascal3d."""
    if path.is_file():
        if path.suffix.lower() == ".json":
            return "coco-video"
        if path.suffix.lower() == ".txt":
            return "mot"
        raise InputError("expected a COCO-video .json file, a MOT .txt file or a BOArienT split folder",
                         file=str(path))
    if path.is_dir():
        if (path / "seqinfo.ini").is_file() or any(path.glob("*/seqinfo.ini")):
            return "boarient"
        if (path / "Annotations").is_dir() or any((p / "Annotations").is_dir() for p in path.glob("*/")):
            return "pascal3d"                     # the release folder, or the folder holding it
        if any(path.glob("*.txt")):
            return "mot"
        raise InputError("expected a BOArienT split folder (sequence folders with seqinfo.ini), a PASCAL3D+ "
                         "folder or a folder of MOT .txt files", file=str(path))
    raise InputError("no such file or folder", file=str(path))


def load_path(path, dataset_id: str | None = None, split: str | None = None, *,
              categories: str = "boats", strict: bool = False, carry: bool = False,
              unlisted_videos: str = "keep") -> Dataset:
    """Load a ground-truth file or folder of any supported layout.

    ``categories``, ``strict``, ``carry``, ``unlisted_videos``: see
    :func:`boatbench.dataset.coco_video.load_coco_video` (COCO-video only).
    """
    path = Path(path)
    layout = detect_layout(path)
    if layout == "coco-video":
        from boatbench.dataset.coco_video import load_coco_video

        return load_coco_video(path, dataset_id, split, categories=categories, strict=strict, carry=carry,
                               unlisted_videos=unlisted_videos)
    if layout == "boarient":
        from boatbench.dataset.boarient import load_boarient

        from boatbench.dataset.boarient import mot_split
        from boatbench.dataset.importer import MOT_IMPORTS

        # <root>/<dataset>/<split>: take the dataset id from the folder when it is a known one;
        # else a MOTChallenge split is recorded as "mot", and one as MOTChallenge released it has
        # its classes named as MOTChallenge names them
        parent = path.parent.name if not (path / "seqinfo.ini").is_file() else path.parent.parent.name
        mot = mot_split(path)
        known = parent in DATASETS or parent in MOT_IMPORTS
        ds = load_boarient(path, dataset_id or (parent if known else "mot" if mot else "boarient"), split)
        if mot == "motchallenge":
            ds.categories = mot_categories(ds)
        return ds
    if layout == "pascal3d":
        from boatbench.dataset.pascal3d import load_pascal3d

        return load_pascal3d(path, split or "all", dataset_id or "pascal3d")
    from boatbench.dataset.mot_dataset import load_mot_dataset

    return load_mot_dataset(path, dataset_id or "mot", split or "unknown")


def mot_categories(ds: Dataset) -> list[dict]:
    """The categories of MOTChallenge boxes: every class id present, named as MOTChallenge names it."""
    import numpy as np

    from boatbench.dataset.motchallenge import MOT_CLASS_NAMES

    used = sorted(set(np.concatenate([v.boxes.category_id for v in ds] or [np.zeros(0, np.int64)]).tolist()))
    return [{"id": int(k), "name": MOT_CLASS_NAMES.get(int(k), f"class {k}")} for k in used] or list(ds.categories)


def load_split(dataset_id: str, split: str, data_root=None, gt_file=None, *,
               categories: str = "boats", strict: bool = False, unlisted_videos: str = "keep") -> Dataset:
    """Ground truth of ``dataset_id``/``split`` (from ``gt_file`` if given, else the data root).

    Under the data root a coco-video split is ``annotations/instances_<split>.json`` or, for
    SeaDronesSee-MOT as released, ``annotations/instances_<split>_*.json`` (e.g.
    ``instances_val_objects_in_water.json``; ``--split val_objects_in_water`` names one of several).
    """
    if gt_file is not None:
        ds = load_path(gt_file, dataset_id, split, categories=categories, strict=strict,
                       unlisted_videos=unlisted_videos)
        if dataset_id:
            ds.dataset = dataset_id
        if split:
            ds.split = split
        return ds
    s = spec(dataset_id)
    d = dataset_dir(dataset_id, data_root, split)
    if s.layout == "coco-video":
        from boatbench.dataset.coco_video import load_coco_video

        f = coco_split_file(d, split)
        if not f.is_file():
            raise _split_missing(f, dataset_id, split, data_root)
        return load_coco_video(f, dataset_id, split, categories=categories, strict=strict,
                               unlisted_videos=unlisted_videos)
    if s.layout == "boarient":
        from boatbench.dataset.boarient import load_boarient

        f = d / split
        if not f.is_dir():
            raise _split_missing(f, dataset_id, split, data_root)
        return load_boarient(f, dataset_id, split)
    from boatbench.dataset.pascal3d import load_pascal3d

    if not d.is_dir():
        raise _missing(d, dataset_id, "dataset folder")
    return load_pascal3d(d, split, dataset_id)


def coco_split_file(dataset_folder: Path, split: str) -> Path:
    """``annotations/instances_<split>.json``, else the one ``annotations/instances_<split>_*.json``."""
    ann = Path(dataset_folder) / "annotations"
    f = ann / f"instances_{split}.json"
    if f.is_file() or not ann.is_dir():
        return f
    variants = sorted(ann.glob(f"instances_{glob_escape(split)}_*.json"))
    if len(variants) == 1:
        return variants[0]
    if len(variants) > 1:
        names = ", ".join(p.stem[len("instances_"):] for p in variants)
        raise InputError(f'split "{split}" has {len(variants)} annotation files: pass --split as one of {names}',
                         file=str(ann))
    return f


def glob_escape(text: str) -> str:
    import glob

    return glob.escape(text)


def _split_missing(path: Path, dataset_id: str, split: str, data_root) -> InputError:
    try:
        have = list_splits(dataset_id, data_root)
    except (InputError, OSError):
        have = []
    if have:
        return InputError(f'split "{split}" not found (available: {", ".join(have)})', file=str(path))
    return _missing(path, dataset_id, f'split "{split}"')


def load_public_detections(dataset_id: str, split: str, data_root=None) -> dict[str, BoxTable]:
    """Public detections per video (``extra["score"]`` = detector confidence)."""
    from boatbench.dataset.motchallenge import load_mot_boxes

    s = spec(dataset_id)
    d = dataset_dir(dataset_id, data_root, split)
    if s.layout == "coco-video":
        det_dir = d / "detections" / split
        if not det_dir.is_dir():
            raise _missing(det_dir, dataset_id, f'public detections of split "{split}"')
        out = {}
        for f in sorted(det_dir.glob("*.txt")):
            out[f.stem] = load_mot_boxes(f, kind="det")
        return out
    if s.layout == "boarient":
        from boatbench.dataset.boarient import load_boarient_detections

        if not (d / split).is_dir():
            raise _missing(d / split, dataset_id, f'split "{split}"')
        out = load_boarient_detections(d / split)
        if not out:
            raise _missing(d / split, dataset_id, f'public detections (det/det.txt) of split "{split}"')
        return out
    raise InputError(f'dataset "{dataset_id}" has no public detections (still images)', pointer="dataset")
