"""Nothing lost, nothing scored twice: a worker killed mid-job, 50 concurrent uploads, a restart."""

from __future__ import annotations

import concurrent.futures
import signal
import time

import httpx
import pytest
from sqlalchemy import func, select

from boatbench.leaderboard.service import Board
from boatbench.leaderboard.tables import submissions

from leaderboard_helpers import (BACKENDS, Database, Server, make_data_root, setup_challenge, start_worker,
                                 wait_status, yaw_submission)


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


@pytest.fixture(params=BACKENDS)
def database(request, tmp_path):
    d = Database(request.param, tmp_path)
    yield d
    d.drop()


def _auth(tok):
    return {"Authorization": f"Bearer {tok}"}


def _wait_running(client, sid, worker, headers, timeout=180):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        body = client.get(f"/api/submissions/{sid}", headers=headers).json()
        if body["status"] == "running" and body.get("worker") == worker:
            return body
        time.sleep(0.1)
    raise AssertionError(f"worker {worker} never took submission {sid}")


def _lease_expires(url: str, sid: int) -> float | None:
    from boatbench.leaderboard import db

    engine = db.make_engine(url)
    try:
        with engine.connect() as c:
            return c.execute(select(submissions.c.lease_expires).where(submissions.c.id == sid)).scalar()
    finally:
        engine.dispose()


def _wait_renewed(url: str, sid: int, first: float, timeout: float = 60) -> float:
    """The lease's end once a heartbeat has moved it past ``first``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        now = _lease_expires(url, sid)
        if now is not None and now > first:
            return now
        time.sleep(0.1)
    raise AssertionError(f"the lease of submission {sid} was never renewed in {timeout} s")


def test_killed_worker_job_is_requeued_after_the_lease_and_scored_once(database, tmp_path, data_root):
    info = setup_challenge(database.url, tmp_path / "files", data_root)
    server = Server(database.url, tmp_path / "files", workers=0)
    admin = _auth(info["admin"])
    slow = start_worker(database.url, tmp_path / "files", "slow", "--lease", "1.5", "--hold", "120")
    other = None
    try:
        with httpx.Client(base_url=server.base, timeout=60) as c:
            r = c.post(f"/api/phases/{info['dev']}/submissions", headers=_auth(info["tokens"]["alpha"]),
                       files={"file": ("s.json", yaw_submission(data_root, "val", 10.0))})
            sid = r.json()["id"]
            _wait_running(c, sid, "slow", admin)
            first = _lease_expires(database.url, sid)
            _wait_renewed(database.url, sid, first)          # the heartbeat renews the 1.5 s lease
            assert c.get(f"/api/submissions/{sid}", headers=admin).json()["status"] == "running"
            slow.send_signal(signal.SIGKILL)     # mid-scoring (it would hold 120 s): no clean-up, the lease runs out
            slow.wait(60)
            other = start_worker(database.url, tmp_path / "files", "rescuer", "--lease", "1.5")
            body = wait_status(c, sid, headers=admin, timeout=300)
            assert body["status"] == "finished"
            assert (body["worker"], body["attempts"], body["scored_count"]) == ("rescuer", 2, 1)
            # every error 10 deg -> acc30 100 %, median 10
            assert body["metrics"]["yaw.acc30"] == 100.0 and body["metrics"]["yaw.median_error"] == pytest.approx(10.0)
    finally:
        for p in (slow, other):
            if p is not None and p.poll() is None:
                p.terminate()
                p.wait(30)
        server.stop()


def test_fifty_concurrent_uploads_all_scored_exactly_once(database, tmp_path, data_root):
    info = setup_challenge(database.url, tmp_path / "files", data_root, max_per_day=None)
    b = Board(database.url, tmp_path / "files")
    for n in ("charlie", "delta", "echo"):
        b.add_team(n)
        info["tokens"][n] = b.issue_token(n)
    # plots off: this test is about the queue, and drawing them is most of a worker's time
    server = Server(database.url, tmp_path / "files", workers=2, extra=["--upload-rate", "100", "--no-plots"])
    extra = start_worker(database.url, tmp_path / "files", "extra", "--no-plots")   # a third worker competes
    teams = sorted(info["tokens"])                                     # 5 teams x 10 uploads
    uploads = [(teams[i % len(teams)], float(i % 7) * 5.0) for i in range(50)]
    try:
        with httpx.Client(base_url=server.base, timeout=60,
                          limits=httpx.Limits(max_connections=50, max_keepalive_connections=50)) as c:
            def send(item):
                team, offset = item
                r = c.post(f"/api/phases/{info['dev']}/submissions", headers=_auth(info["tokens"][team]),
                           files={"file": (f"{team}.json", yaw_submission(data_root, "val", offset, team))})
                assert r.status_code == 201, r.text
                return r.json()["id"]

            with concurrent.futures.ThreadPoolExecutor(50) as pool:
                ids = list(pool.map(send, uploads))
            assert len(set(ids)) == 50
            end = time.monotonic() + 120
            while time.monotonic() < end:
                with b.engine.connect() as conn:
                    left = conn.execute(select(func.count()).where(submissions.c.status.in_(("queued", "running")))).scalar()
                if left == 0:
                    break
                time.sleep(0.5)
            assert left == 0
        with b.engine.connect() as conn:
            rows = conn.execute(select(submissions.c.id, submissions.c.status, submissions.c.scored_count,
                                       submissions.c.attempts, submissions.c.metrics, submissions.c.worker)).all()
        assert sorted(r.id for r in rows) == sorted(ids)
        assert all((r.status, r.scored_count, r.attempts) == ("finished", 1, 1) for r in rows)
        assert len({r.worker for r in rows}) >= 2        # the work was shared
        board = b.leaderboard(info["dev"])
        assert sorted(r["team"] for r in board["rows"]) == teams
    finally:
        extra.terminate()
        extra.wait(10)
        server.stop()
        b.close()


def test_restart_keeps_everything(database, tmp_path, data_root):
    info = setup_challenge(database.url, tmp_path / "files", data_root)
    server = Server(database.url, tmp_path / "files", workers=1)
    try:
        with httpx.Client(base_url=server.base, timeout=30) as c:
            sid = c.post(f"/api/phases/{info['dev']}/submissions", headers=_auth(info["tokens"]["bravo"]),
                         files={"file": ("s.json", yaw_submission(data_root, "val", 0.0))}).json()["id"]
            before = wait_status(c, sid, headers=_auth(info["tokens"]["bravo"]))
    finally:
        server.stop()
    server = Server(database.url, tmp_path / "files", workers=0)
    try:
        with httpx.Client(base_url=server.base, timeout=30) as c:
            after = c.get(f"/api/submissions/{sid}", headers=_auth(info["tokens"]["bravo"])).json()
            assert after["metrics"] == before["metrics"] and after["status"] == "finished"
            assert c.get(f"/submissions/{sid}/file", headers=_auth(info["tokens"]["bravo"])).status_code == 200
            assert [r["team"] for r in c.get(f"/api/phases/{info['dev']}/leaderboard").json()["rows"]] == ["bravo"]
    finally:
        server.stop()
