"""The records of COCO-video ground truth (docs/formats.md), a superset of SeaDronesSee-MOT, and
the JSON Schema generated from them."""

from __future__ import annotations

from boatbench.records.kinds import Array, Bool, Enum, Int, Label, Obj, Real, Str, Time, Value, Vector
from boatbench.records.record import Alias, Key, Record

COCO_CAMERA = Record("camera", (
    Key("fx", Real(unit="px", min=0, min_exclusive=True, finite=True), required=True),
    Key("fy", Real(unit="px", min=0, min_exclusive=True, finite=True), required=True),
    Key("cx", Real(unit="px", finite=True), required=True),
    Key("cy", Real(unit="px", finite=True), required=True),
))

COCO_VIDEO = Record("video", (
    Key("id", Int(), required=True),
    Key("name", Str(min_length=1), required=True,
        aliases=(Alias("name:", "SeaDronesSee's misspelling"),)),
    Key("width", Int(min=0), description="pixels"),
    Key("height", Int(min=0), description="pixels"),
    Key("fps", Real(min=0, min_exclusive=True, nullable=True, finite=True)),
    Key("camera", Obj(COCO_CAMERA, nullable=True)),
), noun="video", open=True)

def _meta_number(unit: str, **kw) -> Real:
    return Real(unit=unit, nullable=True, finite=True, text=True, **kw)


def _spelt(*names: str) -> tuple:
    """The other key families of images[].meta (SeaDronesSee detection v2 / DJI flight logs, plain names)."""
    return tuple(Alias(n, "another metadata key family", warn=False) for n in names)


#: images[].meta of COCO-video: per-frame camera metadata in either SeaDronesSee key family (the
#: first spelling present wins; numbers, numbers written as strings, or null). The keys are the
#: SeaDronesSee-MOT family's; ``boatbench.dataset.meta_keys`` maps them onto the frame columns.
COCO_META = Record("frame metadata", (
    Key("altitude", _meta_number("m"), aliases=_spelt("height_above_takeoff(meter)", "altitude(m)", "height"),
        description="metres, camera height above the water plane"),
    Key("gimbal_pitch", _meta_number("deg"), aliases=_spelt("gimbal_pitch(degrees)", "pitch"),
        description="degrees, positive down (90 = nadir) unless info.gimbal_pitch_convention says otherwise"),
    Key("gimbal_heading", _meta_number("deg"), aliases=_spelt("gimbal_heading(degrees)", "camera_heading"),
        description="degrees, compass direction the camera looks in"),
    Key("gimbal_roll", _meta_number("deg"), aliases=_spelt("gimbal_roll(degrees)", "roll"), description="degrees"),
    Key("compass_heading", _meta_number("deg"), aliases=_spelt("compass_heading(degrees)", "heading"),
        description="degrees, the platform's own heading"),
    Key("gps_latitude", _meta_number("deg"), aliases=_spelt("latitude", "lat"), description="degrees"),
    Key("gps_longitude", _meta_number("deg"), aliases=_spelt("longitude", "lon"), description="degrees"),
    Key("speed", _meta_number("m/s", unknown=-1.0), aliases=_spelt("speed(m/s)"),
        description="m/s of the platform; -1 = unknown"),
    Key("timestamp", Time(), aliases=_spelt("time", "date_time", "datetime(utc)", "datetime"),
        description="seconds, or an ISO-8601 string read as UTC epoch seconds"),
    Key("gps_latitude_ref", Value(), aliases=_spelt("latitude_ref"),
        description='"N" or "S" (S negates gps_latitude); a number where gps_latitude is absent is the value'),
    Key("gps_longitude_ref", Value(), aliases=_spelt("longitude_ref"),
        description='"E" or "W" (W negates gps_longitude); a number where gps_longitude is absent is the value'),
), noun="meta", open=True)


COCO_IMAGE = Record("image", (
    Key("id", Int(), required=True),
    Key("video_id", Int(), all_or_none=True,
        description="in every image or in none (some images without it: an error naming how many); derived when "
                    "absent from every image (docs/formats.md)"),
    Key("frame_index", Int(min=0), all_or_none=True,
        description="in every image or in none; derived when absent from every image (docs/formats.md)"),
    Key("file_name", Str(), required=True),
    Key("width", Int(min=0), description="pixels"),
    Key("height", Int(min=0), description="pixels"),
    Key("meta", Obj(COCO_META, nullable=True, apart=True),
        description="per-frame camera metadata in either SeaDronesSee key family (the record frame metadata)"),
), noun="image", open=True)


def _box_number(lo=None, hi=None, unit=""):
    return Real(unit=unit, min=lo, max=hi, nullable=True, finite=True)


#: Optional numbers of an annotation read into ``BoxTable.extra`` (null or absent = NaN): the model's
#: visibility/distance, PASCAL3D+'s viewpoint, flags and camera (pixels, degrees), and MOT15's
#: world coordinates (gt columns 8-10).
COCO_BOX_NUMBERS = (
    Key("visibility", _box_number(0, 1), description="fraction of the boat visible, in [0, 1]"),
    Key("distance", _box_number(0, unit="m"), description="metres"),
    Key("elevation", _box_number(unit="deg"), description="degrees, PASCAL3D+ viewpoint"),
    Key("theta", _box_number(unit="deg"), description="degrees, PASCAL3D+ in-plane rotation"),
    Key("truncated", _box_number(0, 1)),
    Key("occluded", _box_number(0, 1)),
    Key("difficult", _box_number(0, 1)),
    Key("focal", _box_number(), description="PASCAL3D+ camera"),
    Key("px", _box_number(unit="px"), description="PASCAL3D+ principal point, pixels"),
    Key("py", _box_number(unit="px"), description="PASCAL3D+ principal point, pixels"),
    Key("viewport", _box_number(), description="PASCAL3D+ camera"),
    Key("cad_index", _box_number(), description="PASCAL3D+ CAD model"),
    Key("x3d", _box_number(), description="MOT15 world x (-1 = none)"),
    Key("y3d", _box_number(), description="MOT15 world y (-1 = none)"),
    Key("z3d", _box_number(), description="MOT15 world z (-1 = none)"),
)

COCO_ANNOTATION = Record("annotation", (
    Key("id", Int(), required=True),
    Key("image_id", Int(), required=True),
    Key("video_id", Int(), description="where absent: its image's video id"),
    Key("track_id", Int(), all_or_none=True, description="in every annotation or in none (then: the annotation id)"),
    Key("category_id", Int(), default=1),
    Key("bbox", Vector(4, "[x, y, w, h]", position_min=(None, None, 0, 0), finite=True), required=True,
        description="[x, y, w, h] pixels"),
    Key("area", Real(unit="px^2", nullable=True, finite=True),
        description="pixels^2; ranks repeated boxes of a track in a frame (else w * h)"),
    Key("yaw", Real(unit="deg", nullable=True, finite=True), description="degrees; null = not labelled"),
    Key("heading", Real(unit="deg", nullable=True, finite=True), description="degrees"),
    Key("ignore", Bool(integers=True)),
    Key("iscrowd", Bool(integers=True), description="read as ignore"),
    *COCO_BOX_NUMBERS,
), noun="annotation", open=True)

COCO_CATEGORY = Record("category", (Key("id", Int(), required=True), Key("name", Str(), required=True)),
                       noun="category", open=True)

#: The rows of a COCO-video file, by the array they stand in.
COCO_ROWS = {"videos": COCO_VIDEO, "images": COCO_IMAGE, "annotations": COCO_ANNOTATION, "categories": COCO_CATEGORY}

COCO_INFO = Record("info", (
    Key("dataset", Str()),
    Key("split", Str()),
    Key("version", Label()),
    Key("gimbal_pitch_convention", Enum(("positive-down", "negative-down")),
        description="positive-down: 90 = nadir (boatbench); negative-down: DJI's -90 = nadir"),
))

#: The top level of a COCO-video file (its arrays' rows are the records of COCO_ROWS).
COCO_DOCUMENT = Record("COCO-video document", (
    Key("info", Obj(COCO_INFO)),
    Key("videos", Array()),
    Key("images", Array(), required=True),
    Key("annotations", Array(), description="absent: a split released without labels (a test split), read "
                                            "without boxes, with a warning"),
    Key("categories", Array()),
), noun="top-level", open=True)


def annotations_schema() -> dict:
    """The JSON Schema of COCO-video ground truth (``schemas/annotations.schema.json``), from the records above."""
    top = COCO_DOCUMENT.json_schema()
    for array, rec in COCO_ROWS.items():
        top["properties"][array] = {"type": "array", "items": {"$ref": f"#/$defs/{rec.name}"}}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://boatbench.readthedocs.io/schemas/annotations.schema.json",
        "title": "boatbench COCO-video annotations",
        "description": "Ground truth of one split (docs/formats.md, COCO-video JSON): a superset of SeaDronesSee-MOT, "
                       "so its files load unchanged. Angles in degrees, boxes [x, y, w, h] in pixels. Generated from "
                       "boatbench.records; the loader checks the rows column-wise with the same rules, plus the "
                       "consistency rules of docs/formats.md (unique ids, known image ids, ...).",
        **top,
        "$defs": {rec.name: rec.json_schema() for rec in COCO_ROWS.values()},
    }

