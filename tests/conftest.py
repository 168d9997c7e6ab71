"""Shared fixtures: the small synthetic benchmark, built once per test run.

The build is deterministic (seed 0), so parallel test workers that each hold a lock and build it
into one shared folder see identical files.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from filelock import FileLock


@pytest.fixture(scope="session")
def synth_root(tmp_path_factory) -> Path:
    """A data root holding ``synth-uav`` and ``synth-usv`` of the small preset (seed 0)."""
    from boatbench.dataset.root import generator_version

    # The folder name carries the generator version, so a changed generator never reuses old data.
    shared = tmp_path_factory.getbasetemp().parent / f"boatbench-synth-small-{generator_version()}"
    with FileLock(str(shared) + ".lock"):
        done = shared / ".complete"
        if not done.exists():
            from boatbench.synth import write_benchmark

            write_benchmark(shared, preset="small", seed=0)
            done.write_text("ok\n")
    return shared


@pytest.fixture(autouse=True)
def _no_user_cache(monkeypatch, tmp_path_factory):
    """Tests never touch the user's cache or data root unless they set one themselves."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "xdg-cache"))
    monkeypatch.delenv("BOATBENCH_DATA", raising=False)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    os.environ.setdefault("OMP_NUM_THREADS", "2")
