"""The load test script (benchmarks/load_leaderboard.py) at a tiny scale: real web and worker
processes, the exactly-once check, the report's shape, and its refusals of wrong flags."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from leaderboard_helpers import BACKENDS, PG_ENV, make_data_root

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "load_leaderboard.py"


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


def _run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != PG_ENV}
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.mark.parametrize("backend", BACKENDS)
def test_tiny_load_run_scores_each_upload_exactly_once(backend, data_root):
    if backend == "sqlite":
        db = "sqlite"
    else:
        db = os.environ.get(PG_ENV) or pytest.skip(f"PostgreSQL tests need {PG_ENV} (unset)")
    p = _run("--db", db, "--uploads", "10", "--teams", "2", "--web", "1", "--workers", "1",
             "--data-root", str(data_root), "--timeout", "300", "--json")
    assert p.returncode == 0, p.stderr[-3000:]
    rep = json.loads(p.stdout)
    assert set(rep) == {"config", "machine", "uploads", "queue", "pages", "memory_mib", "exactly_once"}
    assert rep["config"]["database"] == ("sqlite" if backend == "sqlite" else "postgresql")
    assert len(rep["config"]["upload_sizes_kib"]) >= 3            # a mix of sizes
    e = rep["exactly_once"]
    assert e == {"ok": True, "submissions": 10, "finished_once": 10, "workers_used": 1, "problems": []}
    u = rep["uploads"]
    assert (u["accepted"], u["refused"]) == (10, 0)
    assert 0 < u["p50_ms"] <= u["p95_ms"] <= u["max_ms"]
    assert rep["queue"]["empty_after_s"] >= u["all_sent_s"] > 0
    q = rep["queue"]                       # plots on: every result gets them, after the queue empties at the latest
    assert q["all_plots_after_s"] >= q["empty_after_s"] and 0 <= q["plots_after_result_p50_s"] <= q["plots_after_result_p95_s"]
    assert rep["config"]["max_pending_plots"] == 8
    pg = rep["pages"]
    assert pg["requests"] > 0 and pg["errors"] == 0, pg["error_examples"]
    assert 0 < pg["p50_ms"] <= pg["p95_ms"]
    m = rep["memory_mib"]
    assert m["web_peak_rss"] > 20 and m["worker_peak_rss"] > 20       # a Python process with the service loaded
    assert m["worker_peak_rss_with_scoring_child"] >= m["worker_peak_rss"] * 0.5


@pytest.mark.parametrize("args, where", [
    (["--uploads", "0"], "--uploads"),
    (["--workers", "100"], "--workers"),
    (["--max-pending-plots", "-1"], "--max-pending-plots"),
    (["--timeout", "-5"], "--timeout"),
    (["--db", "postgresql+psycopg://u:p@db.example.org/x"], "--db"),      # loopback only
    (["--db", "mysql://u:p@127.0.0.1/x"], "--db"),
    (["--data-root", "../../etc"], "--data-root"),
    (["--db", "postgresql+psycopg://u:p@127.0.0.1:1/x"], "--db"),           # no server there
])
def test_wrong_flags_give_one_error_line_and_exit_2(args, where):
    p = _run(*(args if "--db" in args else ["--db", "sqlite", *args]), timeout=60)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {where}: "), p.stderr
    assert "Traceback" not in p.stderr and p.stdout == ""


def test_no_database_is_refused():
    p = _run(timeout=60)
    assert p.returncode == 2 and p.stderr.startswith("error: --db: "), p.stderr


def test_timeout_stops_the_run_and_its_processes(data_root, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != PG_ENV}
    env["TMPDIR"] = str(tmp_path)
    # the script's own watchdog ends it 30 s after --timeout; the generous limit is for a loaded machine
    p = subprocess.run([sys.executable, str(SCRIPT), "--db", "sqlite", "--uploads", "50", "--teams", "2",
                        "--web", "1", "--workers", "1", "--data-root", str(data_root), "--timeout", "4"],
                       capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 1, p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith("error: --timeout: "), p.stderr
    assert "Traceback" not in p.stderr
    # every subprocess stopped (a killed worker's scoring child may take a moment to see it) ...
    assert _wait_until_empty(lambda: _processes_naming(tmp_path), timeout=60) == []
    assert list(tmp_path.glob("bb-load-*")) == []       # ... and its files removed


def _processes_naming(folder: Path) -> list[str]:
    """The command lines of the live processes that name ``folder`` (zombies have exited)."""
    left = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if str(folder).encode() in cmd and state != "Z":
            left.append(cmd.replace(b"\0", b" ").decode(errors="replace"))
    return left


def _wait_until_empty(probe, timeout: float) -> list:
    """``probe()`` until it is empty or ``timeout`` seconds have passed; its last answer."""
    end = time.monotonic() + timeout
    while True:
        got = probe()
        if not got or time.monotonic() > end:
            return got
        time.sleep(0.2)
