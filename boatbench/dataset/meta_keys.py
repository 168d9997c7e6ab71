"""Per-frame metadata: the keys of ``records.COCO_META`` mapped onto ``FRAME_META_COLUMNS``.

The record (:data:`boatbench.records.COCO_META`) lists the keys of images[].meta with their other
spellings (the first present wins), kinds and units; adapt a new source by adding its spellings
there. Here: which frame column each key fills, and which key gives a coordinate's hemisphere.
"""

from __future__ import annotations

#: COCO_META key -> FRAME_META_COLUMNS column.
META_COLUMN: dict[str, str] = {
    "altitude": "altitude",
    "gimbal_pitch": "gimbal_pitch",
    "gimbal_heading": "gimbal_heading",
    "gimbal_roll": "gimbal_roll",
    "compass_heading": "compass_heading",
    "gps_latitude": "latitude",
    "gps_longitude": "longitude",
    "speed": "speed",
    "timestamp": "timestamp",
}

#: Keys written by :func:`boatbench.dataset.coco_video.save_coco_video` (SeaDronesSee-MOT family).
WRITE_KEYS: dict[str, str] = {column: key for key, column in META_COLUMN.items()}

#: Coordinate key -> the key of its hemisphere (``S``/``W`` negate; a number there stands in for
#: the value where the coordinate key is absent, as in some released SeaDronesSee images).
HEMISPHERE: dict[str, str] = {"gps_latitude": "gps_latitude_ref", "gps_longitude": "gps_longitude_ref"}
