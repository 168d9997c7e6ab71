"""COCO-video JSON (docs/formats.md): loader and writer.

A superset of SeaDronesSee-MOT, so its files load unchanged: the misspelt ``videos[]`` key
``"name:"``, ``images[].meta`` null or in either key family (``records.COCO_META``),
``speed = -1`` as unknown, images without ``video_id``/``frame_index`` (derived, see
docs/formats.md), ``yaw: null`` = not labelled. The quirks of the released files (video ids
missing from ``videos[]``, repeated track boxes, partial ``source.frame_no``, GPS values in the
``*_ref`` keys) are tolerated by documented rules and reported in ``Dataset.warnings``.

Validation: the top level and every row of ``videos``, ``images``, ``annotations`` and
``categories`` by the records of :mod:`boatbench.records` (the rules that
``schemas/annotations.schema.json`` is generated from), column-wise, then the consistency rules
(unique ids, known image ids, ...). Problems raise :class:`~boatbench.errors.InputError` naming
the file and a JSON pointer.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path, PurePosixPath

import msgspec
import numpy as np
import orjson

from boatbench.camera import Intrinsics
from boatbench.dataset.carried import TOP_KEYS, box_extra, image_extra
from boatbench.dataset.meta_keys import HEMISPHERE, META_COLUMN, WRITE_KEYS
from boatbench.dataset.model import FRAME_META_COLUMNS, BoxTable, Dataset, FrameTable, Video, VideoInfo
from boatbench.errors import InputError, Problem, ProblemCollector, describe_value, json_pointer
from boatbench.records import (COCO_ANNOTATION, COCO_BOX_NUMBERS, COCO_CATEGORY, COCO_DOCUMENT, COCO_IMAGE, COCO_META,
                               COCO_VIDEO, Columns, check_envelope, decode_typed, repeated_rows)
from boatbench.userfile import parse_json, read_bytes

PITCH_CONVENTION_KEY = "gimbal_pitch_convention"
#: Without info.gimbal_pitch_convention, a file whose pitches are all <= 0 and reach below -10 deg
#: is read as DJI-style negative-down (-90 = nadir) and negated.
PITCH_AUTO_FLIP_BELOW = 10.0


# --- schema ---------------------------------------------------------------------------------------

def _check_top_level(doc, label: str) -> None:
    if not isinstance(doc, dict):
        raise InputError(f"expected a JSON object at the top level, got {describe_value(doc)}", file=label)
    check_envelope(doc, COCO_DOCUMENT, label)


@lru_cache(maxsize=None)
def _typed_decoder(structs: tuple):
    """msgspec decoder of a whole document: the rows of images[] and annotations[] as ``structs``
    (the records' structs; unknown row keys refused), the small arrays as plain JSON; unknown
    top-level keys skipped."""
    image, annotation = structs
    fields = [("info", object, msgspec.UNSET), ("videos", object, msgspec.UNSET),
              ("images", list[image]), ("annotations", list[annotation]),
              ("categories", object, msgspec.UNSET)]
    return msgspec.json.Decoder(msgspec.defstruct("_coco_video_document", fields, kw_only=True, gc=False))


_TOP_KEYS = ("info", "videos", "categories")


def _decode_typed(data: bytes, label: str):
    """The typed path: (top level without the rows, image columns, annotation columns), or None where
    msgspec does not take the file exactly or a rule needs the rows as JSON objects (derived video
    ids or frame indices); the general path then reads it."""
    doc = decode_typed(data, _typed_decoder, ((COCO_IMAGE, b'"images"'), (COCO_ANNOTATION, b'"annotations"')))
    if doc is None:
        return None
    im = COCO_IMAGE.struct_columns(doc.images)
    if im is None or not (im.present["video_id"].all() and im.present["frame_index"].all()):
        return None
    an = COCO_ANNOTATION.struct_columns(doc.annotations)
    if an is None:
        return None
    top = {k: getattr(doc, k) for k in _TOP_KEYS if getattr(doc, k) is not msgspec.UNSET}
    check_envelope({**top, "images": [], "annotations": []}, COCO_DOCUMENT, label)
    return top, im, an


# --- reading --------------------------------------------------------------------------------------

def load_coco_video(path, dataset_id: str | None = None, split: str | None = None, *,
                    categories: str = "boats", strict: bool = False, carry: bool = False,
                    unlisted_videos: str = "keep") -> Dataset:
    """Load a COCO-video JSON file into a :class:`Dataset` (raises InputError on bad data).

    ``categories``: ``"boats"`` (default, the SeaDronesSee-3D protocol) keeps the annotations of
    categories named ``boat`` or with supercategory ``boat``; ``"all"`` keeps every annotation.
    The quirks of the released SeaDronesSee files are tolerated by the rules of docs/formats.md
    and listed in ``Dataset.warnings``; ``strict=True`` makes them errors. ``carry=True`` also
    reads the keys without a column into ``Dataset.extra`` (:mod:`boatbench.dataset.carried`).
    ``unlisted_videos``: images whose video id is missing from ``videos[]`` are a video of their
    own (``"keep"``, default) or left out with their annotations (``"drop"``, what community
    SeaDronesSee-MOT -> MOTChallenge converters do).
    """
    if unlisted_videos not in UNLISTED_CHOICES:
        raise InputError(f'unknown choice "{unlisted_videos}" (expected one of {", ".join(UNLISTED_CHOICES)})',
                         pointer="--unlisted-videos")
    if categories not in CATEGORY_CHOICES:
        raise InputError(f'unknown category choice "{categories}" (expected one of {", ".join(CATEGORY_CHOICES)})',
                         pointer="--categories")
    path = Path(path)
    label = path.name
    data = read_bytes(path, what="a JSON file")
    typed = None if carry else _decode_typed(data, label)      # carrying needs the rows as JSON objects
    parse_notes: list[str] = []
    if typed is None:
        doc, im, an = parse_json(data, label, parse_notes), None, None
        _check_top_level(doc, label)
        images, anns = doc["images"], doc.get("annotations")
    else:
        doc, im, an = typed
        images = anns = None
    del data
    pc = ProblemCollector(file=label)
    warnings: list[str] = parse_notes
    if anns is None and an is None:             # a split released without labels (a test split)
        anns = []
        warnings.append(f'{label}: no "annotations": a split without labels, read without boxes')
    info = dict(doc.get("info") or {})
    videos_raw = doc.get("videos")
    vrows = None if videos_raw is None else COCO_VIDEO.check_rows(videos_raw, file=label, pointer="videos")
    categories_raw = doc.get("categories") or [{"id": 1, "name": "boat"}]
    COCO_CATEGORY.check_rows(categories_raw, file=label, pointer="categories")
    category_list = [{k: v for k, v in c.items()} for c in categories_raw]
    counted = _counted_categories(categories_raw, categories, warnings, label)

    # ---- images ----
    im = im or COCO_IMAGE.check_rows(images, file=label, pointer="images")
    img_id, file_name = im.columns["id"], im.columns["file_name"]
    width_col, height_col = im.columns["width"], im.columns["height"]
    for i in repeated_rows(img_id)[:5]:
        pc.add(f"duplicate image id {img_id[i]}", json_pointer("images", int(i), "id"))
    pc.raise_if_any()

    # videos
    derived_names: dict[int, str] = {}
    if im.present["video_id"].all():
        img_video = im.columns["video_id"]
    else:
        img_video = _derive_video_ids(images, anns, img_id, file_name, vrows, derived_names)

    video_infos = _video_infos(vrows, videos_raw, img_video, width_col, height_col, pc, derived_names)
    pc.raise_if_any()
    known_vid = np.array(sorted(video_infos), dtype=np.int64)
    unknown = ~np.isin(img_video, known_vid)
    if unknown.any():
        ids = sorted(set(img_video[unknown].tolist()))
        what = (f"{label}: {int(unknown.sum())} images name {len(ids)} video ids missing from videos[] "
                f"({', '.join(map(str, ids[:5]))}{', ...' if len(ids) > 5 else ''})")
        if unlisted_videos == "keep":
            _add_unlisted_videos(video_infos, images, img_video, unknown, width_col, height_col)
            warnings.append(f"{what}: each is read as its own video, named after the images' source.video or "
                            f"video_<id> (--unlisted-videos drop leaves them out)")
        else:
            warnings.append(f"{what}: left out with their annotations (--unlisted-videos drop)")

    if im.present["frame_index"].all():
        frame_index = im.columns["frame_index"]
    else:
        frame_index = _derive_frame_index(images, img_id, img_video, warnings, label)
    for i in repeated_rows(img_video, frame_index)[:5]:
        pc.add(f"duplicate frame_index {frame_index[i]} in video {img_video[i]}",
               json_pointer("images", int(i), "frame_index"))
    pc.raise_if_any()

    meta = _meta_columns(im.columns["meta"], info, label, warnings)

    # ---- annotations ----
    an = an or COCO_ANNOTATION.check_rows(anns, file=label, pointer="annotations")
    ann_id, ann_img, bbox = an.columns["id"], an.columns["image_id"], an.columns["bbox"]
    if bbox is None:
        bbox = np.zeros((0, 4))
    for i in repeated_rows(ann_id)[:5]:
        pc.add(f"duplicate annotation id {ann_id[i]}", json_pointer("annotations", int(i), "id"))
    order_img = np.argsort(img_id, kind="stable")
    sorted_ids = img_id[order_img]
    pos = np.searchsorted(sorted_ids, ann_img)
    pos_c = np.minimum(pos, max(len(sorted_ids) - 1, 0))
    found = (len(sorted_ids) > 0) & (sorted_ids[pos_c] == ann_img) if len(sorted_ids) else np.zeros(an.n, bool)
    for i in np.nonzero(~found)[0][:5]:
        pc.add(f"unknown image id {ann_img[i]} (not in images[])", json_pointer("annotations", int(i), "image_id"))
    pc.raise_if_any()
    row = order_img[pos_c]                          # image row of every annotation
    ann_video = img_video[row]
    ann_frame = frame_index[row]

    has_vid = an.present["video_id"]
    for i in np.nonzero(has_vid & (an.columns["video_id"] != ann_video))[0][:5]:
        pc.add(f"video id {an.columns['video_id'][i]} disagrees with its image's video id {ann_video[i]}",
               json_pointer("annotations", int(i), "video_id"))
    pc.raise_if_any()

    has_tracks = an.present["track_id"].all() and an.n > 0
    track_id = an.columns["track_id"] if has_tracks else ann_id.copy()
    category_id = an.columns["category_id"]
    yaw, heading = an.columns["yaw"], an.columns["heading"]
    ignore = an.columns["ignore"] | an.columns["iscrowd"]
    extra = {k.name: an.columns[k.name] for k in COCO_BOX_NUMBERS if an.present[k.name].any()}
    keep = np.isin(category_id, np.array(sorted(counted), dtype=np.int64)) if counted is not None else \
        np.ones(an.n, bool)
    note = _left_out_by_category(category_id, keep, categories_raw, label)
    if note:
        warnings.append(note)
    left_out = [int(np.count_nonzero(~keep)), int(an.n)] if note else []
    keep &= np.isin(ann_video, np.array(sorted(video_infos), dtype=np.int64))   # unlisted videos dropped
    if has_tracks and len(repeated_rows(ann_video[keep], ann_frame[keep], track_id[keep])):
        area = an.columns["area"]
        area = np.where(np.isfinite(area), area, bbox[:, 2] * bbox[:, 3])
        dup = _smaller_duplicates(ann_video, ann_frame, track_id, area, keep)
        if dup.any():
            keep &= ~dup
            warnings.append(f"{label}: {int(dup.sum())} boxes repeat a track in a frame that already has a box "
                            f"of it: the largest (by area, else w*h; the first on ties) is kept, the others dropped")
    ann_rows = np.nonzero(keep)[0]
    if not keep.all():
        ann_id, ann_img, bbox, ann_video, ann_frame, track_id, category_id, yaw, heading, ignore = (
            a[keep] for a in (ann_id, ann_img, bbox, ann_video, ann_frame, track_id, category_id, yaw, heading, ignore))
        extra = {k: v[keep] for k, v in extra.items()}

    # ---- assemble per video ----
    videos: dict[str, Video] = {}
    img_order = np.lexsort((frame_index, img_video))
    img_v_sorted = img_video[img_order]
    ann_order = np.argsort(ann_video, kind="stable")
    ann_v_sorted = ann_video[ann_order]
    for vid in sorted(video_infos, key=lambda v: video_infos[v].id):
        vi = video_infos[vid]
        lo, hi = np.searchsorted(img_v_sorted, [vid, vid + 1])
        rows = img_order[lo:hi]
        frames = FrameTable(frame_index=frame_index[rows], image_id=img_id[rows],
                            file_name=[file_name[r] for r in rows],
                            meta={k: v[rows] for k, v in meta.items()})
        lo, hi = np.searchsorted(ann_v_sorted, [vid, vid + 1])
        a = ann_order[lo:hi]
        boxes = BoxTable.from_columns(frame=ann_frame[a], track_id=track_id[a], bbox=bbox[a], yaw=yaw[a],
                                      heading=heading[a], ignore=ignore[a], ann_id=ann_id[a],
                                      category_id=category_id[a], extra={k: v[a] for k, v in extra.items()})
        videos[vi.name] = Video(vi, frames, boxes)

    in_layout = path.parent.name == "annotations"
    ds_id = dataset_id or info.get("dataset") or (path.parent.parent.name if in_layout else "unknown")
    sp = split or info.get("split") or _split_from_name(path.name) or "unknown"
    image_root = path.parent.parent / "images" if in_layout else path.parent
    # SeaDronesSee-MOT as released: images/<split>/<file_name> beside annotations/instances_<split>_*.json
    split_dir = image_root / str(sp).split("_")[0]
    if in_layout and split_dir.is_dir() and len(file_name) and not (image_root / file_name[0]).exists():
        image_root = split_dir
    if strict and warnings:
        raise InputError(problems=[Problem(f"{w.split(': ', 1)[-1]} (--strict)", file=label) for w in warnings])
    extra = {}
    if carry:
        from boatbench.dataset.carried import from_coco

        vname = {vid: vi.name for vid, vi in video_infos.items()}
        extra = from_coco(doc, images, [vname.get(v) for v in img_video.tolist()], frame_index, anns, ann_rows,
                          [vname[v] for v in ann_video.tolist()], ann_frame, track_id,
                          columns={k.name for k in COCO_BOX_NUMBERS})
    return Dataset(dataset=str(ds_id), split=str(sp), videos=videos, categories=category_list, info=info,
                   source=str(path), image_root=str(image_root), warnings=warnings, extra=extra,
                   left_out_by_category=left_out)


#: ``--unlisted-videos`` choices (images whose video id is missing from videos[]).
UNLISTED_CHOICES = ("keep", "drop")

#: ``--categories`` choices: the SeaDronesSee-3D protocol scores boats only.
CATEGORY_CHOICES = ("boats", "all")
BOAT_CATEGORY = "boat"


def _counted_categories(categories_raw, choice: str, warnings: list[str], label: str) -> set[int] | None:
    """Ids of the categories that count (None = all)."""
    if choice == "all":
        return None
    ids = {c["id"] for c in categories_raw
           if str(c.get("name", "")).strip().lower() == BOAT_CATEGORY
           or str(c.get("supercategory", "")).strip().lower() == BOAT_CATEGORY}
    if not ids:
        warnings.append(f"{label}: no category is named or has the supercategory \"boat\": every category is kept")
        return None
    return ids


def declared_categories(ds: Dataset) -> list[dict]:
    """``categories[]`` of a written file: the dataset's, and every other category id its boxes use
    (named ``category <id>``), so no annotation's category is undeclared."""
    out = [{**c, "id": int(c["id"]), "name": c["name"]} for c in ds.categories]
    known = {c["id"] for c in out}
    used = sorted(set(np.concatenate([v.boxes.category_id for v in ds] or [np.zeros(0, np.int64)]).tolist()))
    out += [{"id": int(k), "name": f"category {k}"} for k in used if k not in known]
    return out


def _left_out_by_category(category_id, keep, categories_raw, label: str) -> str | None:
    """The warning that counts the annotations ``--categories boats`` leaves out (None: none)."""
    dropped = int(np.count_nonzero(~keep))
    if not dropped:
        return None
    other = sorted(set(category_id[~keep].tolist()))
    names = {c["id"]: str(c.get("name")) for c in categories_raw}
    shown = ", ".join(names.get(k, f"id {k}, not in categories[]") for k in other[:6]) + (", ..." if len(other) > 6 else "")
    return (f"{label}: {dropped} of {len(keep)} annotations left out: their categories are not boats ({shown}; "
            f"--categories all keeps them)")


def _smaller_duplicates(video, frame, track, area, keep) -> np.ndarray:
    """Mask of the boxes that share (video, frame, track) with a larger kept box (first wins ties)."""
    n = len(frame)
    out = np.zeros(n, bool)
    if n == 0:
        return out
    idx = np.nonzero(keep)[0]
    order = idx[np.lexsort((idx, -area[idx], track[idx], frame[idx], video[idx]))]
    same = ((video[order][1:] == video[order][:-1]) & (frame[order][1:] == frame[order][:-1])
            & (track[order][1:] == track[order][:-1]))
    out[order[1:][same]] = True
    return out


def _add_unlisted_videos(video_infos, images, img_video, unknown, width_col, height_col) -> None:
    """VideoInfo for the video ids images carry but videos[] lacks (name: source.video, else video_<id>)."""
    names = {vi.name for vi in video_infos.values()}
    for i in np.nonzero(unknown)[0]:
        vid = int(img_video[i])
        if vid in video_infos:
            continue
        src = images[i].get("source") if images is not None and isinstance(images[i].get("source"), dict) else {}
        name = src.get("video") if isinstance(src.get("video"), str) and src.get("video") not in names else None
        name = name or (f"video_{vid}" if f"video_{vid}" not in names else f"video_{vid}_{i}")
        names.add(name)
        video_infos[vid] = VideoInfo(id=vid, name=name, width=max(int(width_col[i]), 0),
                                     height=max(int(height_col[i]), 0))


def _split_from_name(name: str) -> str | None:
    stem = Path(name).stem
    return stem[len("instances_"):] if stem.startswith("instances_") else None


def _derive_video_ids(images, anns, img_id, file_name, vrows: Columns | None, derived_names: dict) -> np.ndarray:
    """video_id of images that lack it: from their annotations, else ``source.video`` or the folder."""
    n = len(images)
    out = np.full(n, -1, np.int64)
    by_img: dict[int, int] = {}
    for a in anns:
        if isinstance(a, dict) and type(a.get("video_id")) is int and type(a.get("image_id")) is int:
            by_img.setdefault(a["image_id"], a["video_id"])
    for i in range(n):
        v = by_img.get(int(img_id[i]))
        if v is not None:
            out[i] = v
    if (out >= 0).all():
        return out
    # No annotation says: group by source video / folder, in order of first appearance.
    names = {}
    if vrows is not None:
        names = dict(zip(vrows.columns["name"], vrows.columns["id"].tolist()))
    next_id = max(list(names.values()) + [int(out.max()) if n else 0, 0]) + 1
    for i, im in enumerate(images):
        if out[i] >= 0:
            continue
        src = im.get("source") if isinstance(im.get("source"), dict) else {}
        group = src.get("video") or src.get("folder_name")
        if not isinstance(group, str):
            parent = str(PurePosixPath(file_name[i]).parent)
            group = parent if parent not in ("", ".") else "video"
        if group not in names:
            names[group] = next_id
            next_id += 1
        out[i] = names[group]
    derived_names.update({v: k for k, v in names.items()})
    return out


def _derive_frame_index(images, img_id, img_video, warnings: list[str], label: str) -> np.ndarray:
    """frame_index of images that lack it: ``source.frame_no``, else rank by id.

    Where only some images of a video have a usable ``source.frame_no``, they keep it and the others
    get the next free numbers after the video's largest, in image-id order (a warning says how many).
    """
    src = [im.get("source") if isinstance(im.get("source"), dict) else {} for im in images]
    fno = [s.get("frame_no") for s in src]
    ok = np.array([type(f) is int and f >= 0 for f in fno], bool)
    if len(fno) and ok.all():
        return np.array(fno, dtype=np.int64)
    if ok.any():
        out = np.array([f if good else -1 for f, good in zip(fno, ok)], dtype=np.int64)
        missing = np.nonzero(~ok)[0]
        for vid in np.unique(img_video[missing]):
            rows = missing[img_video[missing] == vid]
            rows = rows[np.argsort(img_id[rows], kind="stable")]
            used = out[(img_video == vid) & ok]
            start = int(used.max()) + 1 if len(used) else 0
            out[rows] = np.arange(start, start + len(rows))
        warnings.append(f"{label}: {len(missing)} of {len(fno)} images have no source.frame_no: the others keep "
                        f"theirs, these get the next numbers after their video's last")
        return out
    out = np.zeros(len(images), np.int64)
    order = np.lexsort((img_id, img_video))
    v_sorted = img_video[order]
    starts = np.r_[0, np.nonzero(v_sorted[1:] != v_sorted[:-1])[0] + 1] if len(order) else np.zeros(0, np.int64)
    rank = np.arange(len(order)) - np.repeat(starts, np.diff(np.r_[starts, len(order)]))
    out[order] = rank
    return out


#: The keys of videos[] rows that have a VideoInfo field; the others are carried in VideoInfo.extra.
_VIDEO_KEYS = {k.name for k in COCO_VIDEO.keys} | COCO_VIDEO.alias_names


def _video_infos(vrows: Columns | None, videos_raw, img_video, width_col, height_col, pc,
                 derived_names) -> dict[int, VideoInfo]:
    """VideoInfo per video id: from the checked videos[] rows, sizes from their first image where absent."""
    out: dict[int, VideoInfo] = {}
    first_img: dict[int, int] = {}
    for i, v in enumerate(img_video.tolist()):
        first_img.setdefault(v, i)

    def size_of(vid, given, col):
        if given >= 0:
            return int(given)
        i = first_img.get(vid)
        return max(int(col[i]), 0) if i is not None else 0

    if vrows is None:
        for vid in sorted(first_img):
            out[vid] = VideoInfo(id=vid, name=derived_names.get(vid, str(vid)), width=size_of(vid, -1, width_col),
                                 height=size_of(vid, -1, height_col))
        return out
    c = vrows.columns
    seen_names: dict[str, int] = {}
    for i, (vid, name) in enumerate(zip(c["id"].tolist(), c["name"])):
        if vid in out:
            pc.add(f"duplicate video id {vid}", json_pointer("videos", i, "id"))
            continue
        if name in seen_names:
            pc.add(f'duplicate video name "{name}" (also video {seen_names[name]})', json_pointer("videos", i, "name"))
            continue
        seen_names[name] = vid
        cam, fps = c["camera"][i], float(c["fps"][i])
        extra = {k: val for k, val in videos_raw[i].items() if k not in _VIDEO_KEYS}
        out[vid] = VideoInfo(id=vid, name=name, width=size_of(vid, c["width"][i], width_col),
                             height=size_of(vid, c["height"][i], height_col), fps=None if fps != fps else fps,
                             camera=Intrinsics(float(cam["fx"]), float(cam["fy"]), float(cam["cx"]), float(cam["cy"]))
                             if cam else None, extra=extra)
    return out


def _meta_columns(metas: list, info, label: str, warnings: list[str] | None = None) -> dict[str, np.ndarray]:
    """images[].meta (the record ``COCO_META``, either key family) -> FRAME_META_COLUMNS (float64,
    NaN = unknown); raises :class:`InputError` naming each bad value.

    A ``gps_latitude_ref``/``gps_longitude_ref`` that holds a number where the coordinate is absent
    (some released SeaDronesSee images) is read as the value; ``S``/``W`` there negate it.
    """
    n = len(metas)
    cols = {k: np.full(n, np.nan) for k in FRAME_META_COLUMNS}
    if all(m is None for m in metas):
        return cols
    got = COCO_META.check_rows([m if type(m) is dict else {} for m in metas], file=label, pointer="images",
                               inner=("meta",))
    for key, col in META_COLUMN.items():
        cols[col] = got.columns[key]
    pc = ProblemCollector(file=label)
    stand_ins = 0
    for key, ref_key in HEMISPHERE.items():
        value, ref, has = cols[META_COLUMN[key]], got.columns[ref_key], got.present[key]
        for i, r in enumerate(ref):
            if r is None:
                continue
            if not has[i] and type(r) in (int, float):
                if not math.isfinite(r):
                    pc.add(f"expected a finite number or null, got {describe_value(r)}",
                           json_pointer("images", i, "meta", ref_key))
                    continue
                value[i] = r
                stand_ins += 1
            elif has[i] and isinstance(r, str) and r.strip().upper() in ("S", "W"):
                value[i] = -abs(value[i])
    pc.raise_if_any()
    if stand_ins and warnings is not None:
        warnings.append(f"{label}: {stand_ins} latitude/longitude values stand in gps_latitude_ref/"
                        f"gps_longitude_ref (no value key): read as the values")
    # DJI logs write gimbal pitch negative-down (-90 = nadir); boatbench is positive-down.
    conv = info.get(PITCH_CONVENTION_KEY)
    p = cols["gimbal_pitch"]
    fin = p[np.isfinite(p)]
    if conv == "negative-down" or (conv is None and len(fin) and fin.max() <= 0 and fin.min() < -PITCH_AUTO_FLIP_BELOW):
        cols["gimbal_pitch"] = -p
    return cols


# --- writing --------------------------------------------------------------------------------------

def _num(v: float):
    """A float for JSON: integral values as int, NaN as None."""
    if v != v:
        return None
    f = float(v)
    return int(f) if f.is_integer() and abs(f) < 1 << 53 else f


def coco_video_document(ds: Dataset) -> dict:
    """The COCO-video JSON document of a dataset (plain Python objects)."""
    info = dict(ds.info)
    info.update({"dataset": ds.dataset, "split": ds.split, PITCH_CONVENTION_KEY: "positive-down"})
    info.setdefault("version", "1.0")
    videos, images, anns = [], [], []
    used_img = {int(i) for v in ds for i in v.frames.image_id if i >= 0}
    used_ann = {int(i) for v in ds for i in v.boxes.ann_id if i >= 0}
    next_img = max(used_img, default=0) + 1
    next_ann = max(used_ann, default=0) + 1
    used_vid: set[int] = set()
    for vi_n, video in enumerate(ds):
        vi = video.info
        vid = int(vi.id)
        if vid in used_vid:
            vid = max(used_vid) + 1
        used_vid.add(vid)
        entry = {"id": vid, "name": vi.name, "width": int(vi.width), "height": int(vi.height)}
        if vi.fps is not None:
            entry["fps"] = _num(vi.fps)
        if vi.camera is not None:
            entry["camera"] = {k: _num(x) for k, x in vi.camera.to_dict().items()}
        entry.update(vi.extra)
        videos.append(entry)
        fr = video.frames
        ids, next_img = _assign_missing_ids(fr.image_id, used_img, next_img)
        metas = {c: fr.column(c) for c in FRAME_META_COLUMNS}
        frame_to_img = dict(zip(fr.frame_index.tolist(), ids.tolist()))
        for j in range(len(fr)):
            carried = image_extra(ds, vi.name, fr.frame_index[j])
            meta = {WRITE_KEYS[c]: _num(metas[c][j]) for c in FRAME_META_COLUMNS if metas[c][j] == metas[c][j]}
            raw = carried.get("meta")
            if isinstance(raw, dict):                   # the source's own keys, our values over them
                meta = {**raw, **meta}
            image = {"id": int(ids[j]), "video_id": vid, "frame_index": int(fr.frame_index[j]),
                     "file_name": fr.file_name[j], "width": int(vi.width), "height": int(vi.height),
                     "meta": meta or None}
            images.append({**carried, **image})
        b = video.boxes
        aid, next_ann = _assign_missing_ids(b.ann_id, used_ann, next_ann)
        missing = set(b.frame.tolist()) - set(frame_to_img)
        if missing:
            raise ValueError(f"video {vi.name}: boxes in frames without an image: {sorted(missing)[:5]}")
        bb = b.bbox.tolist()
        extra_keys = [k for k in b.extra if k != "score" and np.isfinite(b.extra[k]).any()]
        for j in range(len(b)):
            a = {"id": int(aid[j]), "image_id": frame_to_img[int(b.frame[j])], "video_id": vid,
                 "track_id": int(b.track_id[j]), "category_id": int(b.category_id[j]),
                 "bbox": [_num(x) for x in bb[j]], "area": _num(bb[j][2] * bb[j][3]),
                 "yaw": _num(b.yaw[j]), "heading": _num(b.heading[j]), "ignore": bool(b.ignore[j])}
            for k in extra_keys:
                a[k] = _num(b.extra[k][j])
            anns.append({**box_extra(ds, vi.name, b.frame[j], b.track_id[j]), **a})
    top = {k: v for k, v in ((ds.extra or {}).get("top") or {}).items() if k not in TOP_KEYS}
    return {"info": info, **top, "videos": videos, "images": images, "annotations": anns,
            "categories": declared_categories(ds)}


def save_coco_video(ds: Dataset, path) -> Path:
    """Write ``ds`` as COCO-video JSON (SeaDronesSee-MOT meta key family, ``yaw: null`` = unlabelled)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(orjson.dumps(coco_video_document(ds)))
    return path


def _assign_missing_ids(ids: np.ndarray, used: set, next_id: int) -> tuple[np.ndarray, int]:
    """A copy of ``ids`` where each -1 gets the next id not in ``used`` (which is updated)."""
    out = ids.copy()
    for j in np.nonzero(out < 0)[0]:
        while next_id in used:
            next_id += 1
        out[j] = next_id
        used.add(next_id)
    return out, next_id
