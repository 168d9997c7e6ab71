"""Codabench / CodaLab scoring program: ``python -m boatbench.scoring.adapters.codabench INPUT OUTPUT``.

``INPUT/ref`` holds the ground truth (a COCO-video JSON file or a BOArienT split folder) and,
optionally, ``boatbench.json`` = ``{"dataset": ..., "split": ..., "engine": ...}``; ``INPUT/res``
holds the participant's upload, unzipped by the platform: one ``.json`` submission, or the
``<video>.txt`` files of a MOTChallenge tracking result (then ``dataset`` and ``split`` must be in
``boatbench.json``), or the ``.zip`` itself. Writes ``OUTPUT/scores.json`` (flat metrics, as the
leaderboard columns), ``OUTPUT/scores.txt`` (``key: value`` lines, CodaLab's format) and
``OUTPUT/results.json`` (the full results object). Exit 0 scored, 2 bad submission (``error:``
lines on stderr, shown to the participant), 1 internal fault.
"""

from __future__ import annotations

import io
import json
import sys
import zipfile
from pathlib import Path

from boatbench.errors import InputError

CONFIG_NAME = "boatbench.json"


def _ground_truth(ref: Path):
    files = [p for p in sorted(ref.iterdir()) if p.name != CONFIG_NAME and not p.name.startswith(".")]
    jsons = [p for p in files if p.suffix.lower() == ".json"]
    if len(jsons) == 1:
        return jsons[0]
    dirs = [p for p in files if p.is_dir()]
    if len(dirs) == 1 and not jsons:
        return dirs[0]
    return ref


def _submission(res: Path) -> bytes | Path:
    files = [p for p in sorted(res.rglob("*")) if p.is_file() and not p.name.startswith(".")
             and "__MACOSX" not in p.parts]
    for suffix in (".json", ".zip"):
        chosen = [p for p in files if p.suffix.lower() == suffix]
        if len(chosen) == 1:
            return chosen[0]
        if len(chosen) > 1:
            raise InputError(f"expected one {suffix} submission, found {len(chosen)}: "
                             + ", ".join(p.name for p in chosen[:5]), file="res")
    txt = [p for p in files if p.suffix.lower() == ".txt"]
    if txt:
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            for p in txt:
                z.write(p, p.name)
        return buf.getvalue()
    raise InputError("no submission found (expected a .json file, a .zip, or <video>.txt files)", file="res")


def score_folder(input_dir, output_dir) -> dict:
    """Score ``input_dir/res`` against ``input_dir/ref``; write the outputs; return scores.json's dict."""
    from boatbench.scoring.adapters.evalai import flat_metrics
    from boatbench.scoring.scorer import evaluate
    from boatbench.scoring.report import results_json

    input_dir, output_dir = Path(input_dir), Path(output_dir)
    ref, res = input_dir / "ref", input_dir / "res"
    if not ref.is_dir():
        raise InputError("no ref folder (the ground truth)", file=str(ref))
    if not res.is_dir():
        raise InputError("no res folder (the submission)", file=str(res))
    cfg_path = ref / CONFIG_NAME
    cfg = json.loads(cfg_path.read_text()) if cfg_path.is_file() else {}
    sub = _submission(res)
    result = evaluate(sub, dataset=cfg.get("dataset"), split=cfg.get("split"), gt_file=_ground_truth(ref),
                      engine=cfg.get("engine", "fast"))
    scores = flat_metrics(result)
    output_dir.mkdir(parents=True, exist_ok=True)
    (output_dir / "scores.json").write_text(json.dumps(scores, sort_keys=True, indent=2) + "\n")
    (output_dir / "scores.txt").write_text("".join(f"{k}: {v}\n" for k, v in sorted(scores.items())))
    (output_dir / "results.json").write_text(results_json(result))
    return scores


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2:
        sys.stderr.write("error: usage: python -m boatbench.scoring.adapters.codabench INPUT OUTPUT\n")
        return 2
    try:
        score_folder(argv[0], argv[1])
    except InputError as exc:
        for line in exc.lines():
            sys.stderr.write(f"error: {line}\n")
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
