"""A sample submission for a split: a file ``boatbench validate`` accepts, to show the format.

Task ``yaw``: a submission JSON that predicts yaw 0 for every box of the split (keyed by
``annotation_id`` where the layout has ids, else by ``video`` + ``frame`` + ``track_id``). It names
every box, labelled or not, so it says nothing of which boxes are labelled or ignored; the
boxes themselves are what a team predicts for. Task ``tracking``: a zip of MOTChallenge text
files, one ``<video>.txt`` per video holding one box (``frame,id,x,y,w,h,conf``) on the video's
first frame. Neither is a good submission: they show the format; the baselines make real ones.
"""

from __future__ import annotations

import io
import json
import zipfile

#: the file name a sample is offered under, per task
FILE_NAMES = {"yaw": "sample-submission.json", "tracking": "sample-submission.zip"}


def sample_submission(ds, task: str) -> bytes:
    """The sample's bytes for the split ``ds`` (a :class:`boatbench.dataset.model.Dataset`)."""
    if task == "tracking":
        return _tracking_zip(ds)
    preds = []
    for v in ds:
        b = v.boxes
        for i in range(len(b)):
            if b.ann_id[i] >= 0:
                preds.append({"annotation_id": int(b.ann_id[i]), "yaw": 0.0})
            else:
                preds.append({"video": v.name, "frame": int(b.frame[i]), "track_id": int(b.track_id[i]),
                              "yaw": 0.0})
    doc = {"dataset": ds.dataset, "split": ds.split, "task": "yaw",
           "method": {"name": "sample", "description": "yaw 0 for every box: shows the format only"},
           "predictions": preds}
    return json.dumps(doc, indent=None).encode()


def _tracking_zip(ds) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for v in ds:
            frames = v.frames.frame_index
            if not len(frames):
                continue
            w, h = max(v.info.width // 10, 1), max(v.info.height // 10, 1)
            z.writestr(f"{v.name}.txt", f"{int(frames[0])},1,0,0,{w},{h},1\n")
    return buf.getvalue()


#: a minimal example of each task's format, as the phase page and the starting kit show it
EXAMPLES = {
    "yaw": ('{"dataset": "DATASET", "split": "SPLIT", "task": "yaw",\n'
            ' "method": {"name": "my-method"},\n'
            ' "predictions": [{"annotation_id": 17, "yaw": 93.5},\n'
            '                 {"video": "VIDEO", "frame": 4, "track_id": 2, "yaw": 271.0}]}'),
    "tracking": ("a zip with one <video>.txt per video, one line per box:\n"
                 "frame,id,x,y,w,h,conf[,yaw]\n"
                 "1,1,1363,569,103,241,0.87,45.0"),
}


def example(task: str, dataset: str, split: str) -> str:
    """The minimal example of ``task``'s format for ``dataset``/``split``."""
    return EXAMPLES[task].replace("DATASET", dataset).replace("SPLIT", split)


def baseline_command(task: str, dataset: str, split: str) -> str:
    """The command that makes a real submission for ``task`` on ``dataset``/``split`` with a bundled
    baseline (``boatbench baseline run``), and the file to upload."""
    return (f"boatbench baseline run --task {task} --method trajectory --dataset {dataset} --split {split} "
            f"--out runs   # then upload runs/{task}/trajectory.json")
