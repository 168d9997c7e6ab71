"""`boatbench challenge export`: the Codabench bundle and the EvalAI zip pass the platforms' own checks and score.

The checks are written down from the platforms' sources:

- Codabench: ``codalab/codabench`` ``src/apps/competitions/unpackers/v2.py`` (what the v2 unpacker
  requires: ``pages``, ``terms``, ``image``, ``tasks`` with a unique ``index`` and a
  ``scoring_program``, ``phases`` with ``tasks`` and sequential start/end, ``leaderboards``),
  ``src/apps/competitions/tasks.py`` (``competition.yaml`` at the zip root, ``version`` 2),
  ``src/apps/api/serializers/leaderboards.py`` (at least one column, unique column indexes and
  keys), ``src/apps/leaderboards/models.py`` (title <= 64 / key <= 36 characters, column title and
  key <= 36, ``sorting`` in ``desc``/``asc``), ``compute_worker/compute_worker.py`` (the program's
  ``metadata.yaml`` ``command`` runs in ``/app/program`` with ``/app/input/{ref,res}`` and
  ``/app/output``; ``scores.json`` is read from the output).
- EvalAI: ``Cloud-CV/EvalAI`` ``apps/challenges/challenge_config_utils.py``
  (``validate_challenge_config_util``: one ``challenge_config.yaml``, HTML text files, an
  ``evaluation_script`` that is a ``.zip`` in the zip, start/end dates, leaderboard ``schema`` with
  ``labels`` and a ``default_order_by`` among them, phases with unique ``codename``, an existing
  ``test_annotation_file``, dataset splits with unique codenames, phase splits with the six
  expected keys and valid ids, no duplicate combinations, at most 4 tags),
  ``apps/challenges/models.py`` (title, phase and dataset split names and codenames <= 100
  characters, phase split ``visibility`` 1, 2 or 3), and
  ``Cloud-CV/EvalAI-Starters`` ``challenge_config.yaml`` / ``evaluation_script/main.py`` (layout,
  ``evaluate(test_annotation_file, user_submission_file, phase_codename, **kwargs)``).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import shlex
import subprocess
import sys
import zipfile
from pathlib import Path

import jsonschema
import pytest
import yaml

from boatbench.cli import main as cli_main
from boatbench.scoring import evaluate
from boatbench.scoring.adapters import evalai as evalai_adapter
from scoring_helpers import dumps, grid_dataset, tracking_submission, yaw_submission

WINDOW = ["--start", "2027-01-01T00:00:00Z", "--end", "2027-03-31T23:59:59Z"]


def bundled_python() -> tuple[list[str], dict]:
    """An interpreter that sees the third-party packages but not this checkout's boatbench.

    ``-S`` skips site (and with it the editable install's path hook); PYTHONPATH gives back the
    site-packages folders, whose ``.pth`` files are not read. ``boatbench`` then comes only from
    the bundle (the current folder for ``-m``, or the path the script adds).
    """
    import site

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(site.getsitepackages()))
    return [sys.executable, "-S"], env

# --------------------------------------------------------------------------- Codabench's constraints

_NAME = {"type": "string", "minLength": 1}
CODABENCH_V2_SCHEMA = {
    "type": "object",
    "required": ["version", "title", "image", "terms", "pages", "tasks", "phases", "leaderboards"],
    "properties": {
        "version": {"enum": [2, "2"]},
        "title": {"type": "string", "minLength": 1, "maxLength": 256},
        "docker_image": {"type": "string", "maxLength": 128},
        "image": _NAME, "terms": _NAME,
        "registration_auto_approve": {"type": "boolean"},
        "pages": {"type": "array", "items": {"type": "object", "required": ["title", "file"],
                                             "properties": {"title": _NAME, "file": _NAME}}},
        "tasks": {"type": "array", "minItems": 1, "items": {
            "type": "object", "required": ["index", "scoring_program"],
            "properties": {"index": {"type": "integer", "minimum": 0}, "name": {"type": "string", "maxLength": 256},
                           "scoring_program": _NAME, "reference_data": _NAME}}},
        "phases": {"type": "array", "minItems": 1, "items": {
            "type": "object", "required": ["name", "start", "tasks"],
            "properties": {"name": {"type": "string", "minLength": 1, "maxLength": 256},
                           "index": {"type": "integer", "minimum": 0},
                           "tasks": {"type": "array", "minItems": 1, "items": {"type": "integer"}},
                           "max_submissions_per_day": {"type": "integer", "minimum": 0},
                           "max_submissions": {"type": "integer", "minimum": 0}}}},
        "leaderboards": {"type": "array", "minItems": 1, "items": {
            "type": "object", "required": ["title", "key", "columns"],
            "properties": {
                "title": {"type": "string", "maxLength": 64}, "key": {"type": "string", "maxLength": 36},
                "primary_index": {"type": "integer", "minimum": 0},
                "submission_rule": {"enum": ["Add", "Add_And_Delete", "Add_And_Delete_Multiple",
                                             "Force_Last", "Force_Latest_Multiple", "Force_Best"]},
                "columns": {"type": "array", "minItems": 1, "items": {
                    "type": "object", "required": ["title", "key", "index"],
                    "properties": {"title": {"type": "string", "maxLength": 36},
                                   "key": {"type": "string", "maxLength": 36},
                                   "index": {"type": "integer", "minimum": 0},
                                   "sorting": {"enum": ["desc", "asc"]},
                                   "hidden": {"type": "boolean"}, "precision": {"type": "integer"}}}}}}},
    },
}


def check_codabench_bundle(zip_path: Path, root: Path) -> dict:
    """Unzip the bundle into ``root`` and apply the v2 unpacker's checks; return the yaml."""
    with zipfile.ZipFile(zip_path) as z:
        assert "competition.yaml" in z.namelist()          # at the zip root
        z.extractall(root)
    comp = yaml.safe_load((root / "competition.yaml").read_text())
    jsonschema.validate(comp, CODABENCH_V2_SCHEMA)
    assert str(comp["version"]) == "2"
    for page in comp["pages"] + [{"file": comp["terms"]}]:
        assert (root / page["file"]).read_text().strip(), page       # exists, not empty
    assert (root / comp["image"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    indexes = [t["index"] for t in comp["tasks"]]
    assert len(set(indexes)) == len(indexes)
    for t in comp["tasks"]:
        for kind in ("scoring_program", "reference_data", "ingestion_program", "input_data"):
            if kind in t:
                assert (root / t[kind]).exists(), t[kind]
        assert (root / t["scoring_program"] / "metadata.yaml").is_file()
    phases = sorted(comp["phases"], key=lambda p: p.get("index", 0))
    for p in phases:
        assert set(p["tasks"]) <= set(indexes)
        for k in ("start", "end"):
            assert p.get(k) is None or isinstance(p[k], (dt.date, dt.datetime))
    for a, b in zip(phases, phases[1:]):
        assert a.get("end") is not None and b["start"] >= a["end"]           # sequential
    for lb in comp["leaderboards"]:
        cols = lb["columns"]
        assert len({c["index"] for c in cols}) == len(cols) and len({c["key"] for c in cols}) == len(cols)
        assert lb.get("primary_index", 0) in {c["index"] for c in cols}
    return comp


def run_codabench_program(root: Path, task: dict, submission: Path, work: Path) -> tuple[subprocess.CompletedProcess, Path]:
    """Run the scoring program as the compute worker does: cwd = the program, input/ref, input/res, output."""
    program = root / task["scoring_program"]
    command = yaml.safe_load((program / "metadata.yaml").read_text())["command"]
    inp, out = work / "input", work / "output"
    (inp / "res").mkdir(parents=True)
    out.mkdir()
    import shutil

    shutil.copytree(root / task["reference_data"], inp / "ref")
    shutil.copy(submission, inp / "res" / submission.name)
    argv = shlex.split(command.replace("/app/input", str(inp)).replace("/app/output", str(out)))
    assert argv[0] == "python3"
    py, env = bundled_python()
    proc = subprocess.run(py + argv[1:], cwd=program, capture_output=True, text=True, timeout=300, env=env)
    return proc, out


# --------------------------------------------------------------------------- EvalAI's checks

def check_evalai_zip(zip_path: Path, root: Path) -> list[str]:
    """EvalAI's validate_challenge_config_util, as far as it checks the files; returns the error list."""
    errors: list[str] = []
    with zipfile.ZipFile(zip_path) as z:
        names = [n for n in z.namelist() if n in ("challenge_config.yaml", "challenge_config.yml")]
        if len(names) != 1:
            return [f"{len(names)} challenge config YAML files"]
        z.extractall(root)
    cfg = yaml.safe_load((root / names[0]).read_text())
    if not cfg.get("title") or len(cfg["title"]) > 100:                     # Challenge.title max_length=100
        errors.append("title")
    for key in ("description", "evaluation_details", "terms_and_conditions", "submission_guidelines"):
        v = cfg.get(key)
        if not v or not (root / v).is_file() or not v.endswith(".html"):
            errors.append(f"{key}: no HTML file")
    script = cfg.get("evaluation_script")
    if not script or not script.endswith(".zip") or not (root / script).is_file():
        errors.append("evaluation_script: no zip")
    if not cfg.get("start_date") or not cfg.get("end_date") or cfg["start_date"] > cfg["end_date"]:
        errors.append("challenge dates")
    leaderboard_ids = []
    for lb in cfg.get("leaderboard") or errors.append("no leaderboard") or []:
        schema = lb.get("schema") or {}
        if "id" not in lb or "labels" not in schema or schema.get("default_order_by") not in schema.get("labels", []):
            errors.append(f"leaderboard {lb.get('id')}")
        else:
            leaderboard_ids.append(lb["id"])
    phase_ids, codenames = [], []
    for ph in cfg.get("challenge_phases") or errors.append("no phases") or []:
        if len(ph.get("name", "")) > 100 or len(ph.get("codename", "")) > 100:  # ChallengePhase CharFields
            errors.append(f"phase {ph.get('id')}: name or codename over 100 characters")
        if "codename" not in ph or ph["codename"] in codenames:
            errors.append(f"phase {ph.get('id')}: codename")
        codenames.append(ph.get("codename"))
        ann = ph.get("test_annotation_file")
        if ann and not (root / ann).is_file():
            errors.append(f"phase {ph.get('id')}: no test annotation file")
        if not ph.get("description"):
            errors.append(f"phase {ph.get('id')}: description")
        if ph.get("is_submission_public") and ph.get("is_restricted_to_select_one_submission"):
            errors.append(f"phase {ph.get('id')}: is_submission_public")
        if not ph.get("start_date") or not ph.get("end_date") or ph["start_date"] > ph["end_date"]:
            errors.append(f"phase {ph.get('id')}: dates")
        for k in ("max_submissions_per_day", "max_submissions"):
            if not isinstance(ph.get(k), int) or ph[k] < 0:
                errors.append(f"phase {ph.get('id')}: {k}")
        phase_ids.append(ph.get("id"))
    split_ids, split_codes = [], []
    for sp in cfg.get("dataset_splits") or errors.append("no dataset splits") or []:
        if (not sp.get("name") or "codename" not in sp or sp["codename"] in split_codes
                or len(sp["name"]) > 100 or len(sp["codename"]) > 100):
            errors.append(f"dataset split {sp.get('id')}")
        split_codes.append(sp.get("codename"))
        split_ids.append(sp.get("id"))
    seen = set()
    expected = {"is_leaderboard_order_descending", "leaderboard_decimal_precision", "visibility",
                "dataset_split_id", "leaderboard_id", "challenge_phase_id"}
    for ps in cfg.get("challenge_phase_splits") or errors.append("no phase splits") or []:
        if not expected <= set(ps):
            errors.append(f"phase split keys {expected - set(ps)}")
            continue
        combo = (ps["leaderboard_id"], ps["challenge_phase_id"], ps["dataset_split_id"])
        if combo in seen:
            errors.append(f"duplicate phase split {combo}")
        seen.add(combo)
        if (ps["leaderboard_id"] not in leaderboard_ids or ps["challenge_phase_id"] not in phase_ids
                or ps["dataset_split_id"] not in split_ids):
            errors.append(f"phase split {combo}: invalid id")
        if ps["visibility"] not in (1, 2, 3):
            errors.append(f"phase split {combo}: visibility")
    if len(cfg.get("tags", [])) > 4:
        errors.append("tags")
    return errors


def run_evalai_script(root: Path, cfg: dict, phase: dict, submission: Path, work: Path) -> dict:
    """Import the unzipped evaluation_script package in a fresh interpreter and call evaluate()."""
    pkg = work / "evaluation_script"
    with zipfile.ZipFile(root / cfg["evaluation_script"]) as z:
        z.extractall(pkg)
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import evaluation_script as e, boatbench; "
            "out = e.evaluate(sys.argv[2], sys.argv[3], sys.argv[4], submission_metadata={'method_name': 'm'}); "
            "print(json.dumps({'out': out, 'boatbench': boatbench.__file__}))")
    py, env = bundled_python()
    proc = subprocess.run(py + ["-c", code, str(work), str(root / phase["test_annotation_file"]),
                                str(submission), phase["codename"]], capture_output=True, text=True, timeout=300,
                          cwd=work, env=env)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- fixtures and helpers

@pytest.fixture(scope="module")
def data(tmp_path_factory):
    from boatbench.dataset.boarient import save_boarient
    from boatbench.dataset.coco_video import save_coco_video

    d = tmp_path_factory.mktemp("challenge")
    ds = grid_dataset(num_videos=2, num_tracks=3, num_frames=6, split="test")
    save_coco_video(ds, d / "instances_test.json")
    (d / "yaw.json").write_bytes(dumps(yaw_submission(ds, lambda y, i: y + 40 * (i % 2))))
    usv = grid_dataset(num_videos=2, num_tracks=2, num_frames=5, split="test", dataset="synth-usv", seed=3)
    save_boarient(usv, d / "test")
    (d / "track.json").write_bytes(dumps(tracking_submission(usv, yaw_fn=lambda y: (y + 10) % 360)))
    return d


def export(args, capsys) -> tuple[int, str, str]:
    rc = cli_main(["challenge", "export"] + [str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("usage:")]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


def _phases_file(d: Path, tmp_path: Path) -> Path:
    phases = [
        {"name": "Development", "dataset": "synth-uav", "split": "test", "task": "yaw",
         "start": "2027-01-01T00:00:00Z", "end": "2027-02-01T00:00:00+00:00", "max_submissions_per_day": 3,
         "max_submissions": 30, "gt": str(d / "instances_test.json")},
        {"name": "USV tracking", "dataset": "synth-usv", "split": "test", "task": "tracking", "rank_by": "acc30",
         "start": "2027-02-01", "end": "2027-03-01T12:00:00Z", "gt": str(d / "test")},
    ]
    f = tmp_path / "phases.json"
    f.write_text(json.dumps(phases))
    return f


# --------------------------------------------------------------------------- Codabench

def test_codabench_bundle_passes_unpacker_checks_and_scores(data, tmp_path, capsys):
    title = 'Boats: {{ yaw }} & "quotes" # not a comment'
    desc = tmp_path / "overview.md"
    desc.write_text("# Boat yaw\n\nEstimate the heading of boats.\n")
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "out", "--phases", _phases_file(data, tmp_path),
                           "--title", title, "--description-md", desc], capsys)
    assert rc == 0, err
    summary = json.loads(out)
    comp = check_codabench_bundle(Path(summary["zip"]), tmp_path / "unzipped")
    assert comp["title"] == title                                   # no YAML injection: the text round-trips
    assert [p["name"] for p in comp["phases"]] == ["Development", "USV tracking"]
    assert comp["phases"][0]["start"] == dt.datetime(2027, 1, 1) and comp["phases"][1]["end"] == dt.datetime(2027, 3, 1, 12)
    assert comp["phases"][0]["max_submissions_per_day"] == 3 and comp["phases"][1]["max_submissions"] == 100
    cols = comp["leaderboards"][0]["columns"]
    assert cols[0]["key"] == "acc30" and cols[0]["sorting"] == "desc"
    assert {c["key"]: c["sorting"] for c in cols}["median_error"] == "asc"
    assert {"HOTA", "MOTA", "IDSW"} <= {c["key"] for c in cols}
    assert (tmp_path / "unzipped" / "pages" / "overview.md").read_text().startswith("# Boat yaw")

    root = tmp_path / "unzipped"
    # phase 0: a COCO-video ground truth and a task-yaw submission
    proc, outdir = run_codabench_program(root, comp["tasks"][0], data / "yaw.json", tmp_path / "run0")
    assert proc.returncode == 0, proc.stderr
    scores = json.loads((outdir / "scores.json").read_text())
    assert scores["acc30"] == 50.0                                            # errors 0 and 40 deg, half each
    assert scores == evalai_adapter.flat_metrics(evaluate(data / "yaw.json", gt_file=data / "instances_test.json"))
    # every leaderboard column of the phase's task is in scores.json, a flat dict of numbers (the worker's
    # push_scores posts it as is; upload_submission_scores keeps the keys that are columns)
    assert {"acc30", "median_error"} <= set(scores)
    assert all(type(v) in (int, float) for v in scores.values())
    # phase 1: a BOArienT split folder and a tracking submission
    proc, outdir = run_codabench_program(root, comp["tasks"][1], data / "track.json", tmp_path / "run1")
    assert proc.returncode == 0, proc.stderr
    scores = json.loads((outdir / "scores.json").read_text())
    ref = evaluate(data / "track.json", dataset="synth-usv", split="test", gt_file=data / "test")
    assert scores == evalai_adapter.flat_metrics(ref) and scores["HOTA"] == pytest.approx(100.0)
    assert scores["median_error"] == pytest.approx(10.0)


def test_codabench_program_uses_its_own_boatbench(data, tmp_path, capsys):
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "out", "--dataset", "synth-uav", "--split", "test",
                           "--gt", data / "instances_test.json", "--title", "T"] + WINDOW, capsys)
    assert rc == 0, err
    program = Path(json.loads(out)["folder"]) / "scoring_program"
    py, env = bundled_python()
    code = ("import boatbench.scoring.adapters.codabench as m, boatbench.records as s; "
            "s.load_schema('submission'); print(m.__file__)")
    proc = subprocess.run(py + ["-c", code], cwd=program, capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()).resolve().is_relative_to(program.resolve()), proc.stdout + proc.stderr
    assert (program / "boatbench" / "schemas" / "submission.schema.json").is_file()
    assert "numpy" in (program / "requirements.txt").read_text()


def test_codabench_bad_submission_exit_2(data, tmp_path, capsys):
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "out", "--dataset", "synth-uav", "--split", "test",
                           "--gt", data / "instances_test.json", "--title", "T"] + WINDOW, capsys)
    root = Path(json.loads(out)["folder"])
    comp = yaml.safe_load((root / "competition.yaml").read_text())
    bad = tmp_path / "bad.json"
    bad.write_text('{"dataset": "synth-uav", "split": "test", "task": "yaw", "predictions": [{"yaw": "x"}]}')
    proc, outdir = run_codabench_program(root, comp["tasks"][0], bad, tmp_path / "run")
    assert proc.returncode == 2 and "error: bad.json: /predictions/0" in proc.stderr
    assert not (outdir / "scores.json").exists()


# --------------------------------------------------------------------------- EvalAI

def test_evalai_zip_passes_config_checks_and_scores(data, tmp_path, capsys):
    title = "Boat yaw: {{ challenge }}"
    rc, out, err = export(["--to", "evalai", "--out", tmp_path / "out", "--phases", _phases_file(data, tmp_path),
                           "--title", title], capsys)
    assert rc == 0, err
    root = tmp_path / "unzipped"
    assert check_evalai_zip(Path(json.loads(out)["zip"]), root) == []
    cfg = yaml.safe_load((root / "challenge_config.yaml").read_text())
    assert cfg["title"] == title
    assert cfg["start_date"] == dt.datetime(2027, 1, 1) and cfg["end_date"] == dt.datetime(2027, 3, 1, 12)
    dev, usv = cfg["challenge_phases"]
    assert dev["codename"] == "development" and usv["codename"] == "usv_tracking"
    assert dev["max_submissions_per_day"] == 3 and dev["max_submissions"] == 30
    lb = {x["id"]: x["schema"] for x in cfg["leaderboard"]}
    assert lb[1]["default_order_by"] == "acc30" and lb[1]["metadata"]["median_error"]["sort_ascending"] is True
    assert lb[2]["default_order_by"] == "acc30" and "HOTA" in lb[2]["labels"]
    assert (root / "templates" / "description.html").read_text().count("<h1>") == 1

    # the yaw phase: results keyed by the phase's dataset split codename, numbers from boatbench itself
    res = run_evalai_script(root, cfg, dev, data / "yaw.json", tmp_path / "run0")
    assert Path(res["boatbench"]).resolve().is_relative_to((tmp_path / "run0").resolve())   # the bundled copy
    split = cfg["dataset_splits"][0]["codename"]
    expected = evalai_adapter.evaluate(str(data / "instances_test.json"), str(data / "yaw.json"), "development",
                                       dataset_split=split, submission_metadata={"method_name": "m"})
    assert res["out"] == expected and res["out"]["result"][0][split]["acc30"] == 50.0
    assert set(lb[1]["labels"]) <= set(res["out"]["result"][0][split])          # every label has a value
    # the tracking phase: the BOArienT split folder travels as a zip and is unpacked by main.py,
    # also when the platform stores it under another name (EvalAI's workers use the stored file's name)
    assert usv["test_annotation_file"].endswith(".zip")
    renamed = root / "annotations" / "stored_annotation_file"
    renamed.write_bytes((root / usv["test_annotation_file"]).read_bytes())
    res = run_evalai_script(root, cfg, dict(usv, test_annotation_file="annotations/stored_annotation_file"),
                            data / "track.json", tmp_path / "run1")
    split = cfg["dataset_splits"][1]["codename"]
    m = res["out"]["result"][0][split]
    ref = evalai_adapter.flat_metrics(evaluate(data / "track.json", dataset="synth-usv", split="test",
                                               gt_file=data / "test"))
    assert m == ref and m["HOTA"] == pytest.approx(100.0)


# --------------------------------------------------------------------------- hostile inputs

@pytest.mark.parametrize("args, where", [
    (["--title", "two\nlines"], "--title"),
    (["--title", "x" * 300], "--title"),
    (["--title", "T", "--start", "2027-13-01T00:00:00Z"], "start"),
    (["--title", "T", "--start", "01/02/2027"], "start"),
    (["--title", "T", "--start", "2027-01-01T00:00:00"], "start"),            # no time zone
    (["--title", "T", "--start", "2027-01-01T00:00:00+02:00"], "start"),      # not UTC
    (["--title", "T", "--end", "2026-01-01T00:00:00Z"], "phases[0]"),         # ends before it starts
    (["--title", "T", "--phase-name", "dev\n- injected: 1"], "name"),
    (["--title", "T", "--per-day", "0"], "max_submissions_per_day"),
    (["--title", "T", "--per-day", "50", "--total", "10"], "phases[0]"),
    (["--title", "T", "--rank-by", "HOTA"], "rank_by"),                       # a tracking metric for task yaw
    (["--title", "T", "--rank-by", "n"], "rank_by"),                          # no direction
    (["--title", "T", "--docker-image", "img; rm -rf /"], "--docker-image"),
])
def test_hostile_flags_one_line_exit_2(data, tmp_path, capsys, args, where):
    base = ["--to", "codabench", "--out", tmp_path / "out", "--dataset", "synth-uav", "--split", "test",
            "--gt", data / "instances_test.json", "--start", "2027-01-01T00:00:00Z", "--end", "2027-03-31T23:59:59Z"]
    rc, out, err = export(base + args, capsys)
    assert rc == 2
    assert where in one_error_line(err)
    assert not (tmp_path / "out").exists()                                    # nothing written


def test_hostile_names_stay_inside_out(data, tmp_path, capsys):
    """Phase names that look like paths or YAML are only names; files land under --out only."""
    work = tmp_path / "w"
    work.mkdir()
    phases = [{"name": "../../escape", "dataset": "synth-uav", "split": "test", "gt": str(data / "instances_test.json"),
               "start": "2027-01-01T00:00:00Z", "end": "2027-01-02T00:00:00Z"},
              {"name": "/etc/passwd: {{x}}", "dataset": "synth-uav", "split": "test",
               "gt": str(data / "instances_test.json"), "start": "2027-01-02T00:00:00Z", "end": "2027-01-03T00:00:00Z"}]
    (work / "phases.json").write_text(json.dumps(phases))
    before = sorted(p for p in tmp_path.rglob("*"))
    for to in ("codabench", "evalai"):
        rc, out, err = export(["--to", to, "--out", work / to, "--phases", work / "phases.json", "--title", "T"], capsys)
        assert rc == 0, err
    after = sorted(p for p in tmp_path.rglob("*"))
    new = [p for p in after if p not in before]
    assert new and all(p.resolve().is_relative_to((work / "codabench").resolve())
                       or p.resolve().is_relative_to((work / "evalai").resolve()) for p in new)
    comp = yaml.safe_load((work / "codabench" / "codabench" / "competition.yaml").read_text())
    assert [p["name"] for p in comp["phases"]] == ["../../escape", "/etc/passwd: {{x}}"]
    assert check_evalai_zip(work / "evalai" / "evalai_challenge.zip", tmp_path / "unz") == []
    cfg = yaml.safe_load((tmp_path / "unz" / "challenge_config.yaml").read_text())
    assert [p["codename"] for p in cfg["challenge_phases"]] == ["escape", "etc_passwd_x"]


def test_hostile_files_and_phases_json(data, tmp_path, capsys):
    ok = {"name": "A", "dataset": "synth-uav", "split": "test", "gt": str(data / "instances_test.json"),
          "start": "2027-01-01T00:00:00Z", "end": "2027-02-01T00:00:00Z"}
    odd = tmp_path / "gt file;$(x).json"
    odd.write_bytes((data / "instances_test.json").read_bytes())
    link = tmp_path / "link.json"
    link.symlink_to(data / "instances_test.json")
    cases = [
        ("[]", "non-empty"),
        ("{", "not valid JSON"),
        (json.dumps([dict(ok, evil=1)]), "unknown keys"),
        (json.dumps([dict(ok, gt=str(odd))]), "file name"),
        (json.dumps([dict(ok, gt=str(link))]), "symbolic link"),
        (json.dumps([dict(ok, gt=str(tmp_path / "missing.json"))]), "not found"),
        (json.dumps([dict(ok, split="../test")]), "split"),
        (json.dumps([dict(ok, dataset="nosuch")]), "unknown dataset"),
        (json.dumps([ok, dict(ok, name="B")]), "sequential"),                       # B overlaps A
        (json.dumps([ok, dict(ok, name="a")]), "duplicate"),                         # same codename
        (json.dumps([dict(ok, max_submissions=True)]), "max_submissions"),
        (json.dumps([dict(ok, start=None)]), "start and end"),
    ]
    for i, (text, needle) in enumerate(cases):
        f = tmp_path / f"p{i}.json"
        f.write_text(text)
        rc, out, err = export(["--to", "evalai", "--out", tmp_path / f"o{i}", "--phases", f, "--title", "T"], capsys)
        assert rc == 2, (text, err)
        assert needle in one_error_line(err), (needle, err)
        assert not (tmp_path / f"o{i}").exists()
    # a non-empty --out is refused, its files untouched
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("x")
    f = tmp_path / "okay.json"
    f.write_text(json.dumps([ok]))
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "full", "--phases", f, "--title", "T"], capsys)
    assert rc == 2 and "not an empty folder" in one_error_line(err)
    assert os.listdir(tmp_path / "full") == ["keep.txt"]
    # --out below a file; a phases file over 1 MB
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "full" / "keep.txt" / "x", "--phases", f,
                           "--title", "T"], capsys)
    assert rc == 2 and "cannot create" in one_error_line(err)
    big = tmp_path / "big.json"
    big.write_text(json.dumps([dict(ok, description="x" * 1_100_000)]))
    rc, out, err = export(["--to", "evalai", "--out", tmp_path / "o_big", "--phases", big, "--title", "T"], capsys)
    assert rc == 2 and "more than the limit of 1000000" in one_error_line(err)
    # a binary description file
    bin_md = tmp_path / "d.md"
    bin_md.write_bytes(b"\xff\xfe\x00")
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "o_md", "--phases", f, "--title", "T",
                           "--description-md", bin_md], capsys)
    assert rc == 2 and "UTF-8" in one_error_line(err)


def test_markdown_is_escaped_in_evalai_html(data, tmp_path, capsys):
    md = tmp_path / "d.md"
    md.write_text("# Title <script>alert(1)</script>\n\n- item <b>\n- two\n\nplain & text\n")
    rc, out, err = export(["--to", "evalai", "--out", tmp_path / "o", "--dataset", "synth-uav", "--split", "test",
                           "--gt", data / "instances_test.json", "--title", "T", "--description-md", md] + WINDOW, capsys)
    assert rc == 0, err
    page = (Path(json.loads(out)["folder"]) / "templates" / "description.html").read_text()
    assert "<script>" not in page and "&lt;script&gt;" in page and "<li>item &lt;b&gt;</li>" in page
    assert "plain &amp; text" in page


def test_ground_truth_from_the_data_root(data, tmp_path, capsys):
    root = tmp_path / "root"
    (root / "synth-uav" / "annotations").mkdir(parents=True)
    (root / "synth-uav" / "annotations" / "instances_test.json").write_bytes((data / "instances_test.json").read_bytes())
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "o", "--dataset", "synth-uav", "--split", "test",
                           "--data-root", root, "--title", "T"] + WINDOW, capsys)
    assert rc == 0, err
    ref = Path(json.loads(out)["folder"]) / "reference_data" / "phase_0"
    assert (ref / "instances_test.json").read_bytes() == (data / "instances_test.json").read_bytes()
    assert json.loads((ref / "boatbench.json").read_text()) == {"dataset": "synth-uav", "split": "test",
                                                                "engine": "fast"}
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "o2", "--dataset", "synth-uav", "--split", "val",
                           "--data-root", root, "--title", "T"] + WINDOW, capsys)
    assert rc == 2 and "ground truth not found" in one_error_line(err)


def test_bundle_writer_refuses_paths_that_leave_it(tmp_path):
    from boatbench.scoring.adapters.bundle import _Bundle
    from boatbench.errors import InputError

    b = _Bundle(tmp_path / "b")
    for rel in ("../x.txt", "/etc/x.txt", "a/../../x.txt"):
        with pytest.raises(InputError, match="leaves the output folder"):
            b.write(rel, "x")
    assert not (tmp_path / "x.txt").exists()
    assert b.write("a/b.txt", "ok").read_text() == "ok"


def test_title_length_follows_the_platform(data, tmp_path, capsys):
    title = "T" * 150                                  # Codabench allows 256 characters, EvalAI 100
    base = ["--dataset", "synth-uav", "--split", "test", "--gt", data / "instances_test.json", "--title", title] + WINDOW
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "c"] + base, capsys)
    assert rc == 0, err
    rc, out, err = export(["--to", "evalai", "--out", tmp_path / "e"] + base, capsys)
    assert rc == 2 and "longer than 100 characters" in one_error_line(err)


def test_evalai_script_refuses_an_unsafe_annotation_zip(data, tmp_path, capsys):
    rc, out, err = export(["--to", "evalai", "--out", tmp_path / "out", "--dataset", "synth-uav", "--split", "test",
                           "--gt", data / "instances_test.json", "--title", "T"] + WINDOW, capsys)
    assert rc == 0, err
    root = tmp_path / "unzipped"
    assert check_evalai_zip(Path(json.loads(out)["zip"]), root) == []
    cfg = yaml.safe_load((root / "challenge_config.yaml").read_text())
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(evil, "w") as z:
        z.writestr("../escaped.txt", "x")
    pkg = tmp_path / "run" / "evaluation_script"
    with zipfile.ZipFile(root / cfg["evaluation_script"]) as z:
        z.extractall(pkg)
    py, env = bundled_python()
    code = "import sys; sys.path.insert(0, sys.argv[1]); import evaluation_script as e; e.evaluate(*sys.argv[2:])"
    proc = subprocess.run(py + ["-c", code, str(tmp_path / "run"), str(evil), str(data / "yaw.json"),
                                cfg["challenge_phases"][0]["codename"]],
                          capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path / "run")
    assert proc.returncode != 0 and "unsafe member name" in proc.stderr
    assert not list(tmp_path.rglob("escaped.txt"))


def test_export_from_the_leaderboard_database(data, tmp_path, capsys):
    """`--from-leaderboard SLUG`: phases, windows, limits, public ground truth and the private split
    come from the leaderboard's database; the bundle has public_data and a starting kit whose sample
    submission the scorer accepts, readable column titles and an image with Python >= 3.10."""
    from boatbench.dataset.registry import load_path
    from boatbench.leaderboard.service import Board

    gt = data / "instances_test.json"
    videos = list(load_path(str(gt), "synth-uav", "test").videos)
    db = ["--db", f"sqlite:///{tmp_path / 'lb.db'}", "--storage", str(tmp_path / "files")]
    b = Board(db[1], tmp_path / "files")
    b.create_challenge("boats", "Boat yaw 2027", "Estimate the **yaw** of boats.")
    t0 = dt.datetime(2027, 1, 1, tzinfo=dt.timezone.utc).timestamp()
    b.add_phase("boats", "dev", title="Development", dataset="synth-uav", split="test", task="yaw", gt_file=str(gt),
                gt_public=True, max_per_day=3, max_total=None, opens_at=t0, closes_at=t0 + 31 * 86400)
    b.add_phase("boats", "final", title="Final", dataset="synth-uav", split="test", task="yaw", gt_file=str(gt),
                private_videos=videos[1:], max_per_day=2, max_total=10, opens_at=t0 + 31 * 86400,
                closes_at=t0 + 45 * 86400)
    b.add_phase("boats", "open-ended", dataset="synth-uav", split="test", task="yaw", gt_file=str(gt))
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "nope", "--from-leaderboard", "boats", *db], capsys)
    assert rc == 2 and one_error_line(err) == ("error: phase boats/open-ended: has no closing time; the platforms need "
                                                "one (admin edit-phase boats/open-ended --closes TIME)")
    b.edit_phase(b.find_phase("boats/open-ended").id, opens_at=t0 + 45 * 86400, closes_at=t0 + 60 * 86400)
    b.close()
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "out", "--from-leaderboard", "boats", *db], capsys)
    assert rc == 0, err
    root = tmp_path / "unzipped"
    comp = check_codabench_bundle(Path(json.loads(out)["zip"]), root)
    assert comp["title"] == "Boat yaw 2027" and comp["docker_image"] == "python:3.11-slim"
    dev, final, _ = comp["phases"]
    assert (dev["name"], dev["start"], dev["end"]) == ("Development", dt.datetime(2027, 1, 1), dt.datetime(2027, 2, 1))
    assert (dev["max_submissions_per_day"], dev["max_submissions"]) == (3, 100000)     # no total limit: the largest
    assert (final["max_submissions_per_day"], final["max_submissions"]) == (2, 10)
    assert (root / dev["public_data"] / gt.name).read_bytes() == gt.read_bytes()       # the public ground truth
    assert "public_data" not in final                                                   # hidden stays hidden
    ref = json.loads((root / comp["tasks"][1]["reference_data"] / "boatbench.json").read_text())
    assert ref["private_videos"] == sorted(videos[1:])
    assert [c["title"] for c in comp["leaderboards"][0]["columns"]][:2] == ["acc30 ↑ (%)", "median_error ↓ (deg)"]
    kit = root / final["starting_kit"]
    readme = (kit / "README.md").read_text()
    assert "boatbench validate --dataset synth-uav --split test sample-submission.json" in readme
    assert "boatbench baseline run --task yaw --method trajectory --dataset synth-uav --split test" in readme
    cli = subprocess.run([sys.executable, "-m", "boatbench", "validate", str(kit / "sample-submission.json"),
                          "--gt", str(gt)], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    proc, outdir = run_codabench_program(root, comp["tasks"][0], kit / "sample-submission.json", tmp_path / "run")
    assert proc.returncode == 0, proc.stderr                           # the program scores the kit's sample
    assert "acc30" in json.loads((outdir / "scores.json").read_text())
    rc, out, err = export(["--to", "codabench", "--out", tmp_path / "o2", "--from-leaderboard", "ghost", *db], capsys)
    assert rc == 2 and "no challenge 'ghost'" in one_error_line(err)
