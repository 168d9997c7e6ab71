"""EvalAI evaluation script: ``evaluate(test_annotation_file, user_submission_file, phase_codename, **kwargs)``.

Put this call in the challenge's ``evaluation_script/__init__.py`` (``from boatbench.scoring.adapters.evalai
import evaluate``). The return value is EvalAI's structure::

    {"result": [{"<dataset split codename>": {"acc30": 71.9, "median_error": 16.7, ...}}],
     "submission_result": {"<dataset split codename>": {...}}}

with one flat dict of the task's metrics (tracking and yaw keys do not collide; ``null`` values
are left out, EvalAI wants numbers). ``test_annotation_file`` is the ground truth (a COCO-video
JSON file, or a BOArienT split folder). Phases map to dataset splits through ``PHASES`` or the
``dataset_split`` keyword; by default the split codename is ``"<split>_split"``. A wrong
submission raises :class:`SubmissionRejected` whose message holds every ``error:`` line, which
EvalAI shows in the submission's stderr file.
"""

from __future__ import annotations

from boatbench.errors import InputError

#: phase codename -> EvalAI dataset split codename (edit for your challenge, or pass dataset_split=).
PHASES: dict[str, str] = {}


class SubmissionRejected(Exception):
    """The participant's submission is invalid (the message lists the problems)."""


def flat_metrics(result: dict) -> dict:
    """The result's metrics as one flat dict (tracking first, then yaw), ``None`` values dropped."""
    out = {}
    for family in ("tracking", "yaw"):
        for k, v in ((result.get("metrics") or {}).get(family) or {}).items():
            if v is not None:
                out[k] = v
    return out


def evaluate(test_annotation_file, user_submission_file, phase_codename, *, dataset: str | None = None,
             split: str | None = None, dataset_split: str | None = None, engine: str = "fast", **kwargs) -> dict:
    """Score one submission the way EvalAI's worker calls an evaluation script."""
    from boatbench.scoring.scorer import evaluate as score

    try:
        result = score(user_submission_file, dataset=dataset, split=split, gt_file=test_annotation_file,
                       engine=engine)
    except InputError as exc:
        raise SubmissionRejected("\n".join(f"error: {line}" for line in exc.lines())) from None
    codename = dataset_split or PHASES.get(phase_codename) or f"{result['split']}_split"
    metrics = flat_metrics(result)
    output = {"result": [{codename: metrics}], "submission_result": {codename: metrics}}
    meta = kwargs.get("submission_metadata")
    if isinstance(meta, dict) and meta.get("method_name"):
        output["submission_metadata"] = {"method_name": meta["method_name"]}
    return output
