"""Differential fuzzing of the compiled row decoder against the msgspec / general path, in Python.

    python tests/fuzz/differential.py [SECONDS] [SEED]

Mutates real submissions and COCO-video files (``tests/test_rowjson.py``'s mutations) for SECONDS
and checks that every reading (columns bit for bit, envelope, warnings, error messages) is the same
with and without the compiled path; prints how many files it took, and each disagreement.
"""

import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import test_rowjson as t  # noqa: E402
from boatbench.dataset import coco_video  # noqa: E402
from boatbench.scoring import typed_json  # noqa: E402


def main() -> int:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 60
    rng = random.Random(int(sys.argv[2]) if len(sys.argv) > 2 else 1)
    subs, cocos = t._real_files(), t._coco_files()
    compiled_sub, compiled_coco = typed_json.decode_compiled, coco_video._decode_compiled
    stats = {"submissions": 0, "taken": 0, "coco": 0, "coco taken": 0, "disagree": 0}
    end = time.monotonic() + seconds
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "gt.json"
        while time.monotonic() < end:
            if rng.random() < 0.6:
                data = t._mutate(rng.choice(subs), rng)
                stats["submissions"] += 1
                stats["taken"] += compiled_sub(data) is not None
                fast = t._outcome(data)
                typed_json.decode_compiled = lambda data: None
                try:
                    slow = t._outcome(data)
                finally:
                    typed_json.decode_compiled = compiled_sub
            else:
                data = t._mutate(rng.choice(cocos), rng)
                stats["coco"] += 1
                stats["coco taken"] += compiled_coco(data) not in (None, ...)
                path.write_bytes(data)
                fast = t._coco_outcome(path)
                coco_video._decode_compiled = lambda data: ...
                try:
                    slow = t._coco_outcome(path)
                finally:
                    coco_video._decode_compiled = compiled_coco
            if fast != slow:
                stats["disagree"] += 1
                print("DISAGREE", data[:2000], file=sys.stderr)
    print(stats)
    return 1 if stats["disagree"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
