"""Shared fixtures: the small synthetic benchmark, built once per test run.

The build is deterministic (seed 0), so parallel test workers that each hold a lock and build it
into one shared folder see identical files.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest
from filelock import FileLock


@pytest.fixture(scope="session")
def synth_root(tmp_path_factory) -> Path:
    """A data root holding ``synth-uav`` and ``synth-usv`` of the small preset (seed 0)."""
    from boatbench.dataset.root import generator_version

    # The folder name carries the generator version and a digest of the generator's source, so a
    # changed generator (also one whose version is not bumped yet) never reuses old data.
    shared = (tmp_path_factory.getbasetemp().parent
              / f"boatbench-synth-small-{generator_version()}-{_synth_source_digest()}")
    with FileLock(str(shared) + ".lock"):
        done = shared / ".complete"
        if not done.exists():
            from boatbench.synth import write_benchmark

            write_benchmark(shared, preset="small", seed=0)
            done.write_text("ok\n")
    return shared


def _synth_source_digest() -> str:
    import boatbench.synth

    h = hashlib.sha256()
    for p in sorted(Path(boatbench.synth.__file__).parent.glob("*.py")):
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:12]


@pytest.fixture(autouse=True)
def _no_user_cache(monkeypatch, tmp_path_factory):
    """Tests never touch the user's cache or data root unless they set one themselves."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "xdg-cache"))
    monkeypatch.delenv("BOATBENCH_DATA", raising=False)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    os.environ.setdefault("OMP_NUM_THREADS", "2")
