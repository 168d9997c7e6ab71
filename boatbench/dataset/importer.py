"""``boatbench data import``: a user's downloaded dataset laid into the data root, no renaming.

Files keep their names; they are linked (default, symbolic links to the absolute source path) or
copied into ``<data root>/<dataset>/`` and listed with their sha256 in
``<data root>/<dataset>/import-manifest.json``. Where each dataset's files go:

- ``seadronessee3d`` (SeaDronesSee-MOT / SeaDronesSee-3D): ``instances_*.json`` into
  ``annotations/``; everything below a folder named ``images`` into ``images/`` with the path
  below it kept (``images/val/410.png``), and so do top-level ``train/``, ``val/``, ``test/``
  folders (``val/410.png`` -> ``images/val/410.png``).
- ``boarient``, ``pascal3d``, ``mot17``: the download's tree is mirrored (``<split>/<seq>/...``,
  ``PASCAL3D+_release1.1/...``, ``train/MOT17-02-DPM/...``).

Refused (exit 2): a source that holds a symbolic link leading outside it, a name with a
separator, a control character or ``..``, a destination already holding a different file.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from boatbench.errors import InputError

IMPORTABLE = ("seadronessee3d", "boarient", "pascal3d", "mot17")
#: Imported datasets of MOTChallenge text that boatbench scores by ``--benchmark`` (no yaw; not in
#: the dataset table): what ``data info`` says of them.
MOT_IMPORTS = {"mot17": "MOTChallenge MOT17 pedestrians (imported): evaluate TRACKS --gt <root>/mot17/train "
                        "--benchmark MOT17"}
ALIASES = {"seadronessee-mot": "seadronessee3d", "seadronessee-3d": "seadronessee3d", "sds-mot": "seadronessee3d"}
MANIFEST = "import-manifest.json"
_SKIP = {".DS_Store", "Thumbs.db"}
#: Top-level folders of a SeaDronesSee download that hold a split's images (without an images/ folder).
SPLIT_FOLDERS = ("train", "val", "test")


@dataclass
class ImportSummary:
    dataset: str
    folder: Path
    files: int = 0
    skipped: list[str] = field(default_factory=list)     # source files that belong nowhere
    unchanged: int = 0                                      # already there, same content


def dataset_of(name: str) -> str:
    key = ALIASES.get(name.lower(), name.lower())
    if key not in IMPORTABLE:
        raise InputError(f'cannot import "{name}" (expected one of {", ".join(IMPORTABLE + tuple(ALIASES))})',
                         pointer="DATASET")
    return key


def check_component(name: str, where: str) -> None:
    """A file or folder name taken over as it is: refuse separators, control characters, ``..``."""
    if name in ("", ".", "..") or "/" in name or "\\" in name or any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise InputError(f"refusing the name {name!r} (separator, control character or '..')", file=where)


def _sources(src: Path) -> list[Path]:
    """Every regular file under ``src`` (or ``src`` itself); symbolic links must stay inside."""
    if src.is_file():
        return [src]
    root = src.resolve()
    out = []
    for d, dirs, files in os.walk(src, followlinks=False):
        for n in dirs + files:
            check_component(n, d)
        for n in list(dirs):
            p = Path(d) / n
            if p.is_symlink() and not p.resolve().is_relative_to(root):
                raise InputError("refusing a symbolic link that leads outside the source folder", file=str(p))
        for n in files:
            p = Path(d) / n
            if p.is_symlink() and not p.resolve().is_relative_to(root):
                raise InputError("refusing a symbolic link that leads outside the source folder", file=str(p))
            if n not in _SKIP:
                out.append(p)
    return sorted(out)


def _destination(dataset: str, src: Path, f: Path) -> PurePosixPath | None:
    """Path of source file ``f`` inside the dataset folder (None: it belongs nowhere)."""
    rel = PurePosixPath(f.relative_to(src).as_posix()) if src.is_dir() else PurePosixPath(f.name)
    if dataset != "seadronessee3d":
        return rel
    parts = rel.parts
    if f.suffix.lower() == ".json" and f.name.startswith("instances_"):
        return PurePosixPath("annotations", f.name)
    if "images" in parts[:-1]:
        return PurePosixPath("images", *parts[parts.index("images") + 1:])
    if len(parts) > 1 and parts[0] in SPLIT_FOLDERS:      # <download>/val/410.png: images of a split
        return PurePosixPath("images", *parts)
    return None


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 22), b""):
            h.update(chunk)
    return h.hexdigest()


def import_dataset(name: str, source, data_root: Path, *, copy: bool = False, progress=None) -> ImportSummary:
    """Lay ``source`` into ``data_root/<dataset>/`` (links or copies) and write the manifest.

    ``progress(iterable, total)``: wraps the file loop (the CLI passes a tqdm bar).
    """
    dataset = dataset_of(name)
    src = Path(source).expanduser()
    if not src.exists():
        raise InputError("no such file or folder", file=str(src))
    folder = Path(data_root) / dataset
    files = _sources(src)
    if not files:
        raise InputError("no files to import", file=str(src))
    summary = ImportSummary(dataset, folder)
    plan = []
    for f in files:
        rel = _destination(dataset, src, f)
        if rel is None:
            summary.skipped.append(str(f))
        else:
            plan.append((f, rel))
    if not plan:
        raise InputError("none of these files belongs to the layout of " + dataset + " (docs/datasets.md)",
                         file=str(src))
    manifest_path = folder / MANIFEST
    manifest = _read_manifest(manifest_path)
    folder.mkdir(parents=True, exist_ok=True)
    loop = progress(plan, len(plan)) if progress else plan
    for f, rel in loop:
        for part in rel.parts:                  # names are taken over as they are, never as paths
            check_component(part, str(f.parent))
        dest = folder.joinpath(*rel.parts)
        digest = sha256_of(f)
        if dest.exists() or dest.is_symlink():
            same = dest.is_file() and (dest.resolve() == f.resolve() or sha256_of(dest) == digest)
            if not same:
                raise InputError(f"already holds a different file (from {f})", file=str(dest))
            summary.unchanged += 1
        else:
            dest.parent.mkdir(parents=True, exist_ok=True)
            if copy:
                shutil.copyfile(f, dest)
            else:
                os.symlink(f.resolve(), dest)
        manifest["files"][rel.as_posix()] = {"sha256": digest, "source": str(f.resolve()),
                                             "mode": "copy" if copy else "link"}
        summary.files += 1
    tmp = manifest_path.with_name(f".{MANIFEST}.tmp")
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, manifest_path)
    return summary


def _read_manifest(path: Path) -> dict:
    if not path.is_file():
        return {"files": {}}
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"invalid JSON: {exc}", file=str(path)) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("files"), dict):
        raise InputError('expected an object with "files"', file=str(path))
    return doc
