"""Seed inputs of the row decoder's fuzzer: small real submissions and the fast-path edge cases."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from scoring_helpers import dumps, grid_dataset, tracking_submission, yaw_submission  # noqa: E402
from test_scoring_fastpaths import TYPED_CASES  # noqa: E402

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
ds = grid_dataset(num_videos=1, num_tracks=2, num_frames=3)
seeds = dict(TYPED_CASES)
seeds["tracking"] = dumps(tracking_submission(ds, jitter=2.0))
seeds["yaw"] = dumps(yaw_submission(ds, lambda y, i: y + 0.1 * i))
seeds["yaw keyed video"] = dumps(yaw_submission(ds, lambda y, i: -y / 7, keyed="video"))
for x in ("0.1", "-0.0", "1234.5678901234567", "1e-19", "12345678901234567890.5", "4.9e-324", "1e23"):
    seeds["number " + x] = x.encode()
for name, data in seeds.items():
    (out / name.replace(" ", "_")).write_bytes(data)
from boatbench.dataset.coco_video import coco_video_document  # noqa: E402
import orjson  # noqa: E402

doc = coco_video_document(grid_dataset(num_videos=1, num_tracks=2, num_frames=2, ignore_every=2))
(out / "coco").write_bytes(orjson.dumps(doc))
doc["annotations"][0]["yaw"] = None
doc["annotations"][0]["iscrowd"] = 1
(out / "coco_nulls").write_bytes(orjson.dumps(doc))
from test_dataset_coco import sds_mot_doc  # noqa: E402

(out / "coco_sds").write_bytes(orjson.dumps(sds_mot_doc()))
