"""Export a boatbench challenge as a Codabench competition bundle or an EvalAI challenge config zip.

A challenge is a list of :class:`Phase` (dataset, split, task, UTC window, submission limits, the
ranking metric) plus texts (:class:`Texts`, Markdown). :func:`export_codabench` writes a folder
and ``<out>/codabench_bundle.zip`` in Codabench's ``competition.yaml`` version 2 layout;
:func:`export_evalai` writes a folder and ``<out>/evalai_challenge.zip`` in EvalAI-Starters' layout.
Both copy each phase's ground truth into the bundle and a copy of the ``boatbench`` package into
the scoring program, which calls :mod:`boatbench.scoring.adapters.codabench` or ``.evalai``.
Every YAML file is written by PyYAML's safe dumper (never by string concatenation); nothing is written outside ``out``.
Dates are naive UTC datetimes in the YAML (both platforms read them as UTC).
"""

from __future__ import annotations

import datetime as dt
import html
import io
import json
import re
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from boatbench import userfile
from boatbench.errors import InputError
from boatbench.records import TASKS
from boatbench.scoring.registry import HEADLINE, METRICS, RANKING

#: longest title / phase name per platform (Codabench: CharField(max_length=256); EvalAI: 100)
MAX_NAME = {"codabench": 256, "evalai": 100}
MAX_SHORT_DESCRIPTION = 140   # EvalAI's advice for short_description
_SAFE_FILE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")
_TEXT_LIMIT = 1_000_000  # bytes of one Markdown text file


@dataclass
class Phase:
    """One phase: scored against ``dataset``/``split``; ``start``/``end`` are UTC (naive datetimes)."""

    name: str
    dataset: str
    split: str
    task: str = "yaw"
    start: dt.datetime | None = None
    end: dt.datetime | None = None
    max_submissions_per_day: int = 5
    max_submissions: int = 100
    rank_by: str | None = None          # metric key; default RANKING[task][0]
    gt: Path | None = None              # ground-truth file or folder; default from the data root
    description: str = ""
    public_gt: bool = False             # the ground truth is published: a copy goes to Codabench's public_data
    private_videos: list[str] | None = None   # a split test set's private part (kept in boatbench.json)

    @property
    def rank_key(self) -> str:
        return self.rank_by or RANKING[self.task][0][0]


@dataclass
class Texts:
    """The challenge's texts (Markdown)."""

    title: str
    description: str = ""
    evaluation: str = ""
    terms: str = ""
    submission_guidelines: str = ""


#: Codabench's default image for the scoring program: the official Python 3.11 image (boatbench needs
#: Python >= 3.10); the program installs what requirements.txt lists and the image lacks (run.py).
DEFAULT_DOCKER_IMAGE = "python:3.11-slim"


@dataclass
class Challenge:
    texts: Texts
    phases: list[Phase] = field(default_factory=list)
    docker_image: str = DEFAULT_DOCKER_IMAGE
    engine: str = "fast"


# ----------------------------------------------------------------------------- input checks

def parse_utc(value, where: str) -> dt.datetime:
    """ISO 8601 UTC (``2027-01-31T23:59:59Z``, ``+00:00`` or a date) -> naive UTC datetime."""
    if isinstance(value, dt.datetime):
        d = value
    elif isinstance(value, dt.date):
        d = dt.datetime.combine(value, dt.time())
    elif isinstance(value, str) and re.fullmatch(r"\d{4}-\d{2}-\d{2}", value.strip()):
        try:
            d = dt.datetime.fromisoformat(value.strip())
        except ValueError:
            raise InputError(f"not a date: {value!r}", file=where) from None
    elif isinstance(value, str) and len(value) <= 40:
        try:
            d = dt.datetime.fromisoformat(value.strip())
        except ValueError:
            d = None
        if d is None or d.tzinfo is None:
            raise InputError(f"expected an ISO 8601 UTC time such as 2027-01-31T23:59:59Z, got {value[:40]!r}",
                             file=where) from None
    else:
        raise InputError("expected an ISO 8601 UTC time such as 2027-01-31T23:59:59Z", file=where)
    if d.tzinfo is not None:
        if d.utcoffset() != dt.timedelta(0):
            raise InputError(f"expected a UTC time (Z or +00:00), got offset {d.utcoffset()}", file=where)
        d = d.replace(tzinfo=None)
    return d.replace(microsecond=0)


def check_text(value, where: str, *, limit: int = 256, one_line: bool = True) -> str:
    """A title or name: a non-empty string without control characters (no newlines), <= ``limit`` chars."""
    if not isinstance(value, str) or not value.strip():
        raise InputError("expected a non-empty text", file=where)
    if one_line and _CONTROL.search(value):
        raise InputError("must be one line without control characters", file=where)
    if len(value) > limit:
        raise InputError(f"longer than {limit} characters ({len(value)})", file=where)
    return value.strip()


def codename(name: str) -> str:
    """EvalAI codename from a phase name: lower-case letters, digits and ``_`` only."""
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")[:40] or "phase"


def default_gt(dataset: str, split: str, data_root=None) -> Path:
    """The ground-truth file (COCO-video) or folder (BOArienT) of ``dataset``/``split`` under the data root."""
    from boatbench.dataset.registry import dataset_dir, spec

    s = spec(dataset)
    d = dataset_dir(dataset, data_root, split)
    path = d / "annotations" / f"instances_{split}.json" if s.layout == "coco-video" else d / split
    if s.layout not in ("coco-video", "boarient"):
        raise InputError(f'dataset "{dataset}" ({s.layout}) cannot be exported; pass the phase\'s "gt"',
                         file="phases")
    if not path.exists():
        raise InputError("ground truth not found (pass the phase's gt, or --data-root)", file=str(path))
    return path


def check_challenge(ch: Challenge, platform: str, *, data_root=None) -> None:
    """Check names, dates, limits, metrics and ground truth for ``platform``; fill in defaults. Raises InputError."""
    from boatbench.dataset.registry import spec

    limit = MAX_NAME[platform]
    ch.texts.title = check_text(ch.texts.title, "--title", limit=limit)
    if not ch.phases:
        raise InputError("no phase (give --dataset/--split or --phases)", file="phases")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._/:@-]{0,127}", ch.docker_image or ""):
        raise InputError(f"not a docker image name: {str(ch.docker_image)[:60]!r}", file="--docker-image")
    names, codes = set(), set()
    for i, p in enumerate(ch.phases):
        where = f"phases[{i}]"
        p.name = check_text(p.name, f"{where}.name", limit=limit)
        if p.name in names or codename(p.name) in codes:
            raise InputError(f"duplicate phase name {p.name!r}", file=f"{where}.name")
        names.add(p.name)
        codes.add(codename(p.name))
        spec(p.dataset)
        if not isinstance(p.split, str) or not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", p.split):
            raise InputError(f"not a split name: {str(p.split)[:40]!r}", file=f"{where}.split")
        if p.task not in TASKS:
            raise InputError(f'unknown task {str(p.task)[:40]!r} (expected "yaw" or "tracking")', file=f"{where}.task")
        key = p.rank_key
        m = METRICS.get(key) if isinstance(key, str) else None
        if m is None or m.higher_is_better is None or (m.family != p.task and p.task == "yaw"):
            raise InputError(f"cannot rank by {str(key)[:40]!r} (expected a {p.task} metric with a direction, "
                             f"e.g. {RANKING[p.task][0][0]})", file=f"{where}.rank_by")
        for attr in ("max_submissions_per_day", "max_submissions"):
            v = getattr(p, attr)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 100_000:
                raise InputError(f"expected an integer 1..100000, got {str(v)[:20]!r}", file=f"{where}.{attr}")
        if p.max_submissions_per_day > p.max_submissions:
            raise InputError("max_submissions_per_day exceeds max_submissions", file=where)
        if p.start is None or p.end is None:
            raise InputError("start and end are required (ISO 8601 UTC)", file=where)
        p.start = parse_utc(p.start, f"{where}.start")
        p.end = parse_utc(p.end, f"{where}.end")
        if p.end <= p.start:
            raise InputError("end is not after start", file=where)
        if i and p.start < ch.phases[i - 1].end:
            raise InputError(f"starts before phase {ch.phases[i - 1].name!r} ends (phases must be sequential)",
                             file=f"{where}.start")
        p.gt = Path(p.gt) if p.gt is not None else default_gt(p.dataset, p.split, data_root)
        _check_gt(p.gt, f"{where}.gt")
        if not isinstance(p.description, str):
            raise InputError("expected a text", file=f"{where}.description")


def _check_gt(path: Path, where: str) -> None:
    if path.is_symlink() or not path.exists():
        raise InputError("not found (or a symbolic link)", file=str(path))
    if not _SAFE_FILE.match(path.name):
        raise InputError(f"file name {path.name[:60]!r} has characters other than letters, digits, '.', '_', '-'",
                         file=where)
    if path.is_dir():
        for f in path.rglob("*"):
            if f.is_symlink():
                raise InputError("symbolic link inside the ground-truth folder", file=str(f))


# ----------------------------------------------------------------------------- writing

class _PlainSafeDumper(yaml.SafeDumper):
    """``yaml.safe_dump``'s dumper without anchors/aliases (a date used twice is written twice)."""

    def ignore_aliases(self, data):
        return True


def dump_yaml(obj) -> str:
    """YAML text of plain data (dicts, lists, str, int, bool, None, datetime), as ``yaml.safe_dump`` writes it."""
    return yaml.dump(obj, Dumper=_PlainSafeDumper, sort_keys=False, allow_unicode=True, width=100)


class _Bundle:
    """Writes files under one root and refuses any path that would leave it."""

    def __init__(self, root: Path):
        self.root = root.resolve()

    def path(self, rel: str) -> Path:
        p = (self.root / rel).resolve()
        if p != self.root and self.root not in p.parents:
            raise InputError(f"path {rel!r} leaves the output folder", file="--out")
        return p

    def write(self, rel: str, data: str | bytes) -> Path:
        p = self.path(rel)
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            p.write_text(data, encoding="utf-8")
        else:
            p.write_bytes(data)
        return p

    def yaml(self, rel: str, obj) -> Path:
        return self.write(rel, dump_yaml(obj))

    def copy(self, src: Path, rel: str) -> Path:
        dst = self.path(rel)
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst, symlinks=False)
        else:
            shutil.copyfile(src, dst)
        return dst

    def vendor_boatbench(self, rel: str) -> Path:
        """A copy of the installed ``boatbench`` package (pure Python) at ``rel/boatbench``."""
        import boatbench
        import boatbench.schemas

        skip = shutil.ignore_patterns("__pycache__", "*.pyc")
        dst = shutil.copytree(Path(boatbench.__file__).resolve().parent, self.path(f"{rel}/boatbench"), ignore=skip)
        # boatbench.schemas is installed from its own folder (pyproject's package-dir): copy it in place
        schemas = Path(boatbench.schemas.__file__).resolve().parent
        if schemas != dst / "schemas":
            shutil.copytree(schemas, dst / "schemas", ignore=skip, dirs_exist_ok=True)
        return dst

    def zip(self, rel_dir: str, zip_path: Path) -> Path:
        """Zip the folder ``rel_dir`` (its contents at the zip root)."""
        base = self.path(rel_dir)
        with zipfile.ZipFile(zip_path, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(base.rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(base).as_posix())
        return zip_path


def _prepare_out(out) -> tuple[Path, bool]:
    """Create ``out`` (new or empty); returns it and whether it existed."""
    out = Path(out)
    existed = out.exists()
    if existed and (not out.is_dir() or any(out.iterdir())):
        raise InputError("exists and is not an empty folder", file=str(out))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder ({exc.strerror})", file=str(out)) from None
    return out, existed


def _discard(out: Path, existed: bool) -> None:
    """Remove what a failed export wrote (the folder itself if the export created it)."""
    if not existed:
        shutil.rmtree(out, ignore_errors=True)
        return
    for p in out.iterdir():
        shutil.rmtree(p, ignore_errors=True) if p.is_dir() and not p.is_symlink() else p.unlink(missing_ok=True)


def _logo_png() -> bytes:
    """A small plain logo (both platforms want an image)."""
    from PIL import Image, ImageDraw

    im = Image.new("RGB", (200, 200), (16, 62, 110))
    d = ImageDraw.Draw(im)
    d.polygon([(40, 120), (160, 120), (140, 150), (60, 150)], fill=(240, 240, 240))
    d.polygon([(100, 40), (100, 115), (150, 115)], fill=(255, 200, 60))
    buf = io.BytesIO()
    im.save(buf, "PNG")
    return buf.getvalue()


def _requirements() -> str:
    """The scoring path's third-party requirements (boatbench's own, without extras)."""
    from importlib.metadata import PackageNotFoundError, requires

    try:
        reqs = [r for r in (requires("boatbench") or []) if "extra ==" not in r]
    except PackageNotFoundError:  # pragma: no cover - always installed here
        reqs = []
    return "".join(r.split(";")[0].strip() + "\n" for r in reqs)


def _columns(phases: list[Phase]) -> list[str]:
    """Leaderboard metric keys: the ranking metrics first, then the tasks' headline metrics."""
    keys: list[str] = []
    for p in phases:
        for k in [p.rank_key] + [k for _, k in HEADLINE[p.task]]:
            if k not in keys:
                keys.append(k)
    return keys


def column_title(key: str) -> str:
    """A leaderboard column's title: the metric's key, direction and unit (``acc30 ↑ (%)``), at most 36
    characters (Codabench's field)."""
    m = METRICS[key]
    return f"{key} {m.arrow} ({m.unit})".replace("  ", " ")[:36]


def _phase_md(p: Phase) -> str:
    m = METRICS[p.rank_key]
    lines = [f"Scored on {p.dataset} / {p.split} (task {p.task}), ranked by {p.rank_key} "
             f"({'higher' if m.higher_is_better else 'lower'} is better).",
             f"Open {p.start:%Y-%m-%d %H:%M} to {p.end:%Y-%m-%d %H:%M} UTC; "
             f"{p.max_submissions_per_day} submissions a day, {p.max_submissions} in all."]
    if p.description:
        lines.insert(0, p.description)
    return "\n\n".join(lines) + "\n"


def _default_evaluation(phases: list[Phase]) -> str:
    out = ["Submissions are scored with boatbench (see its docs/metrics.md); angles are degrees.", ""]
    for k in _columns(phases):
        m = METRICS[k]
        out.append(f"- {k} ({m.unit}{', ' + m.arrow if m.arrow else ''}): {m.description}")
    return "\n".join(out) + "\n"


_DEFAULT_GUIDELINES = ("Upload one boatbench submission .json (see boatbench's docs/formats.md), or for task "
                       "tracking a .zip of MOTChallenge <video>.txt files. Check it first with "
                       "`boatbench validate FILE --split SPLIT`.\n")
_DEFAULT_TERMS = "Participants agree to publish a short description of their method.\n"


def _markdown_to_html(text: str) -> str:
    """Minimal, escaped Markdown: '#' headings, '- ' lists, blank-line paragraphs; no raw HTML passes."""
    out = []
    for block in re.split(r"\n\s*\n", text.strip()):
        lines = block.splitlines()
        if all(ln.lstrip().startswith("- ") for ln in lines):
            items = "".join(f"<li>{_escape(ln.lstrip()[2:])}</li>" for ln in lines)
            out.append(f"<ul>{items}</ul>")
        elif lines and re.match(r"#{1,6} ", lines[0]):
            level = len(lines[0]) - len(lines[0].lstrip("#"))
            out.append(f"<h{level}>{_escape(lines[0].lstrip('#').strip())}</h{level}>")
            if lines[1:]:
                out.append("<p>" + _escape(" ".join(lines[1:])) + "</p>")
        elif block.strip():
            out.append("<p>" + _escape(" ".join(ln.strip() for ln in lines)) + "</p>")
    return "\n".join(out) + "\n"


def _escape(text: str) -> str:
    """HTML-escaped text; braces too, so that no template engine of the platform's pages evaluates ``{{ }}``."""
    return html.escape(text).replace("{", "&#123;").replace("}", "&#125;")


def _short(text: str, title: str) -> str:
    first = next((ln.strip().lstrip("#").strip() for ln in text.splitlines() if ln.strip()), "") or title
    first = _CONTROL.sub(" ", first)
    return first if len(first) <= MAX_SHORT_DESCRIPTION else first[:MAX_SHORT_DESCRIPTION - 3] + "..."


def _gt_name(p: Phase) -> str:
    return p.gt.name


# ----------------------------------------------------------------------------- Codabench

CODABENCH_ZIP = "codabench_bundle.zip"


def codabench_yaml(ch: Challenge) -> dict:
    """The ``competition.yaml`` (version 2) dict of a checked challenge."""
    ranks = {p.rank_key for p in ch.phases}
    if len(ranks) > 1:
        raise InputError(f"Codabench has one leaderboard ordering; the phases rank by {', '.join(sorted(ranks))}",
                         file="phases")
    keys = _columns(ch.phases)
    columns = []
    for i, k in enumerate(keys):
        m = METRICS[k]
        columns.append({"title": column_title(k), "key": k, "index": i,
                        "sorting": "asc" if m.higher_is_better is False else "desc",
                        "computation": None, "computation_indexes": None, "hidden": False, "precision": 2})
    return {
        "version": 2,
        "title": ch.texts.title,
        "description": _short(ch.texts.description, ch.texts.title),
        "image": "logo.png",
        "registration_auto_approve": False,
        "docker_image": ch.docker_image,
        "terms": "pages/terms.md",
        "pages": [{"title": "Overview", "file": "pages/overview.md"},
                  {"title": "Evaluation", "file": "pages/evaluation.md"},
                  {"title": "Submission", "file": "pages/submission.md"}],
        "tasks": [{"index": i, "name": f"{p.name} ({p.dataset}/{p.split})"[:MAX_NAME["codabench"]],
                   "description": f"boatbench task {p.task} on {p.dataset}/{p.split}",
                   "scoring_program": "scoring_program", "reference_data": f"reference_data/phase_{i}"}
                  for i, p in enumerate(ch.phases)],
        "solutions": [],
        "phases": [{"index": i, "name": p.name, "description": _phase_md(p).strip(),
                    "start": p.start, "end": p.end,
                    "max_submissions_per_day": p.max_submissions_per_day, "max_submissions": p.max_submissions,
                    "tasks": [i], "solutions": [], "starting_kit": f"starting_kit/phase_{i}",
                    **({"public_data": f"public_data/phase_{i}"} if p.public_gt else {})}
                   for i, p in enumerate(ch.phases)],
        "leaderboards": [{"index": 0, "title": "Results", "key": "main", "primary_index": 0,
                          "submission_rule": "Add_And_Delete_Multiple", "columns": columns}],
    }


def export_codabench(ch: Challenge, out, *, data_root=None) -> dict:
    """Write the Codabench bundle folder under ``out/codabench`` and ``out/codabench_bundle.zip``."""
    check_challenge(ch, "codabench", data_root=data_root)
    comp = codabench_yaml(ch)
    out, existed = _prepare_out(out)
    try:
        return _write_codabench(ch, comp, out)
    except BaseException:
        _discard(out, existed)
        raise


def _write_codabench(ch: Challenge, comp: dict, out: Path) -> dict:
    b = _Bundle(out / "codabench")
    b.yaml("competition.yaml", comp)
    b.write("logo.png", _logo_png())
    t = ch.texts
    b.write("pages/overview.md", (t.description or f"# {t.title}\n").rstrip() + "\n\n"
            + "\n".join(f"## {p.name}\n\n{_phase_md(p)}" for p in ch.phases))
    b.write("pages/evaluation.md", t.evaluation or _default_evaluation(ch.phases))
    b.write("pages/submission.md", t.submission_guidelines or _DEFAULT_GUIDELINES)
    b.write("pages/terms.md", t.terms or _DEFAULT_TERMS)
    b.yaml("scoring_program/metadata.yaml", {
        "command": "python3 run.py /app/input /app/output",
        "description": "boatbench scoring program (boat yaw estimation); writes scores.json"})
    b.write("scoring_program/run.py", CODABENCH_RUN)
    b.write("scoring_program/requirements.txt", _requirements())
    b.vendor_boatbench("scoring_program")
    for i, p in enumerate(ch.phases):
        b.copy(p.gt, f"reference_data/phase_{i}/{_gt_name(p)}")
        b.write(f"reference_data/phase_{i}/boatbench.json",
                json.dumps({"dataset": p.dataset, "split": p.split, "engine": ch.engine,
                            **({"private_videos": p.private_videos} if p.private_videos else {})}, indent=2) + "\n")
        if p.public_gt:
            b.copy(p.gt, f"public_data/phase_{i}/{_gt_name(p)}")
        _starting_kit(b, p, f"starting_kit/phase_{i}")
    zip_path = b.zip(".", out / CODABENCH_ZIP)
    return {"platform": "codabench", "folder": str(b.root), "zip": str(zip_path.resolve()),
            "phases": [p.name for p in ch.phases], "columns": [c["key"] for c in comp["leaderboards"][0]["columns"]]}


#: scoring_program/run.py: installs the requirements the image lacks (into ./deps, once), then scores.
CODABENCH_RUN = '''"""Codabench scoring program of a boatbench challenge (written by `boatbench challenge export`).

Installs what requirements.txt lists and the image lacks into ./deps (pip; needs the network once),
then runs boatbench.scoring.adapters.codabench INPUT OUTPUT with the copy of boatbench beside it.
"""

import importlib.util
import os
import re
import runpy
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DEPS = os.path.join(HERE, "deps")
sys.path[:0] = [HERE, DEPS]
IMPORT_NAMES = {"pyyaml": "yaml", "pillow": "PIL", "av": "av"}


def missing():
    with open(os.path.join(HERE, "requirements.txt"), encoding="utf-8") as f:
        reqs = [r.strip() for r in f if r.strip() and not r.startswith("#")]
    out = []
    for r in reqs:
        name = re.split(r"[<>=!~ \\[]", r, maxsplit=1)[0]
        module = IMPORT_NAMES.get(name.lower(), name.replace("-", "_").lower())
        if importlib.util.find_spec(module) is None:
            out.append(r)
    return out


if __name__ == "__main__":
    need = missing()
    if need:
        subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", "--no-cache-dir",
                               "--target", DEPS, *need])
        importlib.invalidate_caches()
    sys.argv = ["boatbench.scoring.adapters.codabench", *sys.argv[1:]]
    runpy.run_module("boatbench.scoring.adapters.codabench", run_name="__main__")
'''


def _starting_kit(b: "_Bundle", p: Phase, rel: str) -> None:
    """A phase's starting kit: a sample submission the scorer accepts and a README (format, check, baseline)."""
    from boatbench.dataset.registry import load_split
    from boatbench.scoring.sample import FILE_NAMES, baseline_command, example, sample_submission

    ds = load_split(p.dataset, p.split, gt_file=str(p.gt))
    name = FILE_NAMES[p.task]
    b.write(f"{rel}/{name}", sample_submission(ds, p.task))
    b.write(f"{rel}/README.md", "\n".join([
        f"# Starting kit: {p.name}", "",
        f"Task `{p.task}` on `{p.dataset}` / `{p.split}`. `{name}` is a valid submission that shows the "
        "format (its predictions are constant: it scores badly).", "",
        "The format, in short:", "", "```", example(p.task, p.dataset, p.split), "```", "",
        "Check a file before uploading it (`pip install boatbench`):", "",
        "```", f"boatbench validate --dataset {p.dataset} --split {p.split} {name}", "```", "",
        "A real submission from a bundled baseline:", "", "```", baseline_command(p.task, p.dataset, p.split), "```", ""]))


# ----------------------------------------------------------------------------- EvalAI

EVALAI_ZIP = "evalai_challenge.zip"

#: evaluation_script/__init__.py: EvalAI imports the package and calls its ``evaluate``.
EVALAI_INIT = "from .main import evaluate  # noqa: F401\n"

#: evaluation_script/main.py (static; the phases come from phases.json next to it).
EVALAI_MAIN = '''"""EvalAI evaluation script of a boatbench challenge (written by `boatbench challenge export`).

phases.json maps each phase codename to its dataset, split and dataset split codename; the
scoring is boatbench.scoring.adapters.evalai (a copy of boatbench sits next to this file).
A ground truth that is a zip (a BOArienT split folder) is unpacked to a temporary folder.
"""

import json
import os
import sys
import tempfile
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from boatbench.scoring.adapters import evalai as _adapter  # noqa: E402

with open(os.path.join(HERE, "phases.json"), encoding="utf-8") as _f:
    PHASES = json.load(_f)


def _unpack(zip_path, target):
    with zipfile.ZipFile(zip_path) as z:
        for name in z.namelist():
            parts = name.replace("\\\\", "/").split("/")
            if name.startswith("/") or ".." in parts or ":" in parts[0]:
                raise ValueError("unsafe member name in the annotation zip: " + name)
        z.extractall(target)
    entries = [e for e in os.listdir(target) if not e.startswith(".")]
    return os.path.join(target, entries[0]) if len(entries) == 1 else target


def evaluate(test_annotation_file, user_submission_file, phase_codename, **kwargs):
    phase = PHASES[phase_codename]
    options = dict(dataset=phase["dataset"], split=phase["split"], dataset_split=phase["dataset_split"],
                   engine=phase.get("engine", "fast"))
    if zipfile.is_zipfile(test_annotation_file):   # by content: EvalAI may rename the stored file
        with tempfile.TemporaryDirectory() as tmp:
            gt = _unpack(test_annotation_file, tmp)
            return _adapter.evaluate(gt, user_submission_file, phase_codename, **options, **kwargs)
    return _adapter.evaluate(test_annotation_file, user_submission_file, phase_codename, **options, **kwargs)
'''


def evalai_yaml(ch: Challenge, annotation_files: list[str]) -> dict:
    """The ``challenge_config.yaml`` dict of a checked challenge (one leaderboard per phase)."""
    leaderboards, phases, splits, phase_splits = [], [], [], []
    for i, p in enumerate(ch.phases, start=1):
        keys = _columns([p])
        leaderboards.append({"id": i, "schema": {
            "labels": keys, "default_order_by": p.rank_key,
            "metadata": {k: {"sort_ascending": METRICS[k].higher_is_better is False,
                             "description": METRICS[k].description} for k in keys}}})
        code = codename(p.name)
        phases.append({
            "id": i, "name": p.name, "description": f"templates/challenge_phase_{i}_description.html",
            "leaderboard_public": True, "is_public": True, "is_submission_public": True,
            "start_date": p.start, "end_date": p.end,
            "test_annotation_file": annotation_files[i - 1], "codename": code,
            "max_submissions_per_day": p.max_submissions_per_day,
            "max_submissions_per_month": p.max_submissions, "max_submissions": p.max_submissions,
            "is_restricted_to_select_one_submission": False, "is_partial_submission_evaluation_enabled": False})
        splits.append({"id": i, "name": f"{p.dataset} {p.split}"[:MAX_NAME["evalai"]], "codename": f"{code}_split"})
        phase_splits.append({"challenge_phase_id": i, "leaderboard_id": i, "dataset_split_id": i,
                             "visibility": 3, "leaderboard_decimal_precision": 2,
                             "is_leaderboard_order_descending": METRICS[p.rank_key].higher_is_better is not False})
    return {
        "title": ch.texts.title,
        "short_description": _short(ch.texts.description, ch.texts.title),
        "description": "templates/description.html",
        "evaluation_details": "templates/evaluation_details.html",
        "terms_and_conditions": "templates/terms_and_conditions.html",
        "image": "logo.png",
        "submission_guidelines": "templates/submission_guidelines.html",
        "leaderboard_description": "Ranked by " + ", ".join(dict.fromkeys(p.rank_key for p in ch.phases)) + ".",
        "evaluation_script": "evaluation_script.zip",
        "remote_evaluation": False,
        "is_docker_based": False,
        "start_date": min(p.start for p in ch.phases),
        "end_date": max(p.end for p in ch.phases),
        "published": False,
        "leaderboard": leaderboards,
        "challenge_phases": phases,
        "dataset_splits": splits,
        "challenge_phase_splits": phase_splits,
    }


def export_evalai(ch: Challenge, out, *, data_root=None) -> dict:
    """Write the EvalAI challenge folder under ``out/evalai`` and ``out/evalai_challenge.zip``."""
    check_challenge(ch, "evalai", data_root=data_root)
    out, existed = _prepare_out(out)
    try:
        return _write_evalai(ch, out)
    except BaseException:
        _discard(out, existed)
        raise


def _write_evalai(ch: Challenge, out: Path) -> dict:
    b = _Bundle(out / "evalai")
    annotations = []
    for i, p in enumerate(ch.phases, start=1):
        rel = f"annotations/phase_{i}/{_gt_name(p)}"
        if p.gt.is_dir():   # EvalAI wants one test annotation file: zip the split folder
            rel += ".zip"
            target = b.path(rel)
            target.parent.mkdir(parents=True, exist_ok=True)
            with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
                for f in sorted(p.gt.rglob("*")):
                    if f.is_file():
                        z.write(f, (Path(p.gt.name) / f.relative_to(p.gt)).as_posix())
        else:
            b.copy(p.gt, rel)
        annotations.append(rel)
    cfg = evalai_yaml(ch, annotations)
    b.yaml("challenge_config.yaml", cfg)
    b.write("logo.png", _logo_png())
    t = ch.texts
    b.write("templates/description.html", _markdown_to_html(t.description or f"# {t.title}"))
    b.write("templates/evaluation_details.html", _markdown_to_html(t.evaluation or _default_evaluation(ch.phases)))
    b.write("templates/terms_and_conditions.html", _markdown_to_html(t.terms or _DEFAULT_TERMS))
    b.write("templates/submission_guidelines.html", _markdown_to_html(t.submission_guidelines or _DEFAULT_GUIDELINES))
    for i, p in enumerate(ch.phases, start=1):
        b.write(f"templates/challenge_phase_{i}_description.html", _markdown_to_html(_phase_md(p)))
    b.write("evaluation_script/__init__.py", EVALAI_INIT)
    b.write("evaluation_script/main.py", EVALAI_MAIN)
    b.write("evaluation_script/requirements.txt", _requirements())
    b.write("evaluation_script/phases.json", json.dumps(
        {codename(p.name): {"dataset": p.dataset, "split": p.split, "dataset_split": f"{codename(p.name)}_split",
                            "engine": ch.engine} for p in ch.phases}, indent=2) + "\n")
    b.vendor_boatbench("evaluation_script")
    b.zip("evaluation_script", b.path("evaluation_script.zip"))
    zip_path = out / EVALAI_ZIP
    base = b.root
    with zipfile.ZipFile(zip_path, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(base.rglob("*")):
            rel = f.relative_to(base)
            if f.is_file() and rel.parts[0] != "evaluation_script":   # the script travels as evaluation_script.zip
                z.write(f, rel.as_posix())
    return {"platform": "evalai", "folder": str(b.root), "zip": str(zip_path.resolve()),
            "phases": [codename(p.name) for p in ch.phases], "columns": _columns(ch.phases)}


# ----------------------------------------------------------------------------- phases file

_PHASE_KEYS = {"name", "dataset", "split", "task", "start", "end", "max_submissions_per_day", "max_submissions",
               "rank_by", "gt", "description", "public_gt"}


def phases_from_json(path) -> list[Phase]:
    """Read a phases file: a JSON list of objects with :class:`Phase`'s keys (``gt`` relative to the file)."""
    path = Path(path)
    data = userfile.parse_json(userfile.read_bytes(path, what="a JSON file", max_bytes=_TEXT_LIMIT), str(path))
    if not isinstance(data, list) or not data:
        raise InputError("expected a non-empty JSON list of phase objects", file=str(path))
    phases = []
    for i, obj in enumerate(data):
        if not isinstance(obj, dict):
            raise InputError("expected an object", file=str(path), pointer=f"/{i}")
        unknown = set(obj) - _PHASE_KEYS
        if unknown:
            raise InputError(f"unknown keys {', '.join(sorted(map(str, unknown)))[:80]}", file=str(path),
                             pointer=f"/{i}")
        for k in ("name", "dataset", "split"):
            if not isinstance(obj.get(k), str):
                raise InputError(f'"{k}" (a string) is required', file=str(path), pointer=f"/{i}")
        kw = dict(obj)
        if not isinstance(kw.get("public_gt", False), bool):
            raise InputError('"public_gt" must be true or false', file=str(path), pointer=f"/{i}/public_gt")
        if "gt" in kw:
            if not isinstance(kw["gt"], str):
                raise InputError('"gt" must be a path', file=str(path), pointer=f"/{i}/gt")
            kw["gt"] = (path.parent / kw["gt"])
        phases.append(Phase(**kw))
    return phases


def read_text_file(path, where: str) -> str:
    """A Markdown text file (UTF-8, at most 1 MB)."""
    p = Path(path)
    return userfile.read_text(p, what="a Markdown file", max_bytes=_TEXT_LIMIT, label=f"{where} {p}")
