"""The records of a submission (docs/evaluation.md, Submission formats): the envelope and the
prediction rows of each task, and the JSON Schema generated from them."""

from __future__ import annotations

from boatbench.records.kinds import Array, Enum, Int, Obj, Probs, Real, Str, Vector
from boatbench.records.record import Key, Record

YAW_PREDICTION = Record("yaw prediction", (
    Key("annotation_id", Int(), description="the ground truth's annotation id"),
    Key("video", Str(), description="video name (keyed the video way)"),
    Key("frame", Int(), description="the ground truth's frame_index"),
    Key("track_id", Int(), description="ground-truth track id"),
    Key("yaw", Real(unit="deg"), required=True, description="degrees"),
    Key("yaw_probs", Probs(), description="probabilities of the yaw_bins bins (non-negative, sum 1 within 1e-3)"),
    Key("elevation", Real(unit="deg"), description="degrees, PASCAL3D+ full viewpoint (optional)"),
    Key("theta", Real(unit="deg"), description="degrees, PASCAL3D+ in-plane rotation (optional)"),
    Key("score", Real()),
), any_of=(("annotation_id",), ("video", "frame", "track_id")), noun="prediction")

TRACKING_PREDICTION = Record("tracking prediction", (
    Key("video", Str(), required=True, description="video name"),
    Key("frame", Int(), required=True, description="the ground truth's frame_index"),
    Key("track_id", Int(), required=True),
    Key("bbox", Vector(4, "[x, y, w, h]"), required=True, description="[x, y, w, h] pixels, w and h > 0"),
    Key("score", Real()),
    Key("yaw", Real(unit="deg"), description="degrees"),
    Key("yaw_probs", Probs(), description="probabilities of the yaw_bins bins (non-negative, sum 1 within 1e-3)"),
), noun="prediction")

#: Prediction rows per task.
PREDICTION = {"yaw": YAW_PREDICTION, "tracking": TRACKING_PREDICTION}
TASKS = tuple(PREDICTION)

METHOD = Record("method", (Key("name", Str()), Key("description", Str()), Key("url", Str())))

SUBMISSION = Record("submission", (
    Key("dataset", Str(min_length=1), required=True, description="dataset id, e.g. synth-uav"),
    Key("split", Str(min_length=1), required=True, description="split name, e.g. val"),
    Key("task", Enum(TASKS), required=True),
    Key("method", Obj(METHOD)),
    Key("yaw_bins", Int(min=2, max=100000),
        description="number of equal yaw bins of yaw_probs; bin i is centred at i * 360 / yaw_bins degrees"),
    Key("predictions", Array(), required=True),
), noun="top-level")


def submission_schema() -> dict:
    """The JSON Schema of a submission (``schemas/submission.schema.json``), from the records above."""
    env = SUBMISSION.json_schema()
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://boatbench.readthedocs.io/schemas/submission.schema.json",
        "title": "boatbench submission",
        "description": "A boatbench submission (docs/evaluation.md, Submission formats). Angles in degrees "
                       "(any real value, wrapped to [0, 360)); boxes [x, y, w, h] in pixels; frame = the ground "
                       "truth's frame_index. Generated from boatbench.records; boatbench checks the envelope "
                       "and the predictions column-wise with the same rules, plus consistency with the ground truth.",
        **env,
        "allOf": [
            {"if": {"properties": {"task": {"const": task}}, "required": ["task"]},
             "then": {"properties": {"predictions": {"items": {"$ref": f"#/$defs/{task}_prediction"}}}}}
            for task in TASKS
        ],
        "$defs": {f"{task}_prediction": rec.json_schema() for task, rec in PREDICTION.items()},
    }

