"""A folder of scored results kept between regenerations of docs/results.md (``results/`` in the
repository): one JSON file per unit of work (a run group of ``scripts/make_results.py``, a tracker
or box row of ``scripts/make_tracker_table.py``), stamped with the synthetic generator's version,
the commit and the date. Only records of the current generator are read back, so a regeneration
that takes CPU-hours can be spread over several runs and machines without mixing benchmarks.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The repository's short commit, or ``"?"`` outside a git checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True)
    except OSError:
        return "?"
    return out.stdout.strip() or "?"


def stamp() -> dict:
    """``{"generator", "commit", "date"}`` for a new record."""
    from boatbench.dataset.root import generator_version

    return {"generator": generator_version(), "commit": commit(), "date": time.strftime("%Y-%m-%d")}


def load_records(folder) -> dict:
    """``{file stem: record}`` of the folder's records of the current generator (others are left out;
    a missing folder holds none)."""
    from boatbench.dataset.root import generator_version

    out = {}
    for f in sorted(Path(folder).glob("*.json")) if folder else []:
        rec = json.loads(f.read_text())
        if isinstance(rec, dict) and rec.get("generator") == generator_version():
            out[f.stem] = rec
    return out


def write_record(folder, name: str, record: dict) -> Path:
    """Write ``<folder>/<name>.json`` atomically (a half-written file never replaces a whole one)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{name}.json.tmp"
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    return tmp.replace(folder / f"{name}.json")


def add_store_arguments(ap, datasets, unit: str) -> None:
    """``--datasets``, ``--store`` and ``--rerun`` of a script that keeps its ``unit``s (groups,
    rows) in a store; the store defaults to the repository's ``results/``."""
    ap.add_argument("--datasets", nargs="+", choices=datasets, default=list(datasets),
                    help=f"run only these datasets' {unit}s (the others come from --store)")
    ap.add_argument("--store", default=str(REPO / "results"),
                    help=f"folder of {unit}s kept between runs, one JSON file each ('' for none): stored {unit}s "
                         f"of the current generator are not run again, {unit}s computed now are added")
    ap.add_argument("--rerun", action="store_true", help=f"run the {unit}s of --datasets even if stored")
