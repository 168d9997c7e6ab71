"""The leaderboard's storage layer on a real database: schema, tokens, queue, limits, ranking."""

from __future__ import annotations

import hashlib
import io
import json
import threading
import time
import zipfile

import pytest
from sqlalchemy import inspect, select, text

from boatbench.leaderboard import db, jobs, security
from boatbench.leaderboard.service import Board, LimitReached, ServiceError
from boatbench.leaderboard.tables import metadata, submissions, tokens

from leaderboard_helpers import BACKENDS, Database


@pytest.fixture(params=BACKENDS)
def board(request, tmp_path):
    d = Database(request.param, tmp_path)
    b = Board(d.url, tmp_path / "files")
    yield b
    b.close()
    d.drop()


def _j(n) -> bytes:
    """A small JSON object: the service stores anything that starts like a submission."""
    return json.dumps({"n": n}).encode()


def _phase(b: Board, **kw) -> int:
    b.create_challenge("c", "C")
    args = dict(dataset="synth-uav", split="val", task="yaw", max_per_day=None, max_total=None, max_attempts=None)
    args.update(kw)
    return b.add_phase("c", "dev", **args)


def test_migration_matches_tables_and_is_idempotent(board):
    db.upgrade(board.engine)                      # a second upgrade changes nothing
    assert db.current_revision(board.engine) == db.head_revision()
    insp = inspect(board.engine)
    for table in metadata.sorted_tables:
        have = {c["name"] for c in insp.get_columns(table.name)}
        assert have == {c.name for c in table.columns}, table.name


def test_sqlite_runs_in_wal_mode(tmp_path):
    b = Board(f"sqlite:///{tmp_path / 'x.db'}", tmp_path / "f")
    with b.engine.connect() as c:
        assert c.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert c.exec_driver_sql("PRAGMA busy_timeout").scalar() == db.SQLITE_BUSY_TIMEOUT_MS


def test_tokens_are_stored_hashed_and_checked(board):
    board.add_team("alpha")
    tok = board.issue_token("alpha")
    with board.engine.connect() as c:
        rows = c.execute(select(tokens.c.token_hash)).all()
    assert [r[0] for r in rows] == [hashlib.sha256(tok.encode()).hexdigest()]
    who = board.authenticate(tok)
    assert who.team_name == "alpha" and not who.admin
    assert board.authenticate(tok[:-1] + ("A" if tok[-1] != "A" else "B")) is None
    assert board.authenticate("") is None
    admin = board.authenticate(board.issue_token(admin=True))
    assert admin.admin and admin.team_id is None
    board.revoke_tokens("alpha")
    assert board.authenticate(tok) is None


def test_content_addressed_storage(board):
    pid = _phase(board)
    t = board.add_team("alpha")
    data = b'{"x": 1}'
    s1 = board.submit(pid, t, "../../etc/passwd", data)
    s2 = board.submit(pid, t, "C:\\evil\\sub.json", data)
    a, b2 = board.submission(s1), board.submission(s2)
    assert a.sha256 == b2.sha256 == hashlib.sha256(data).hexdigest()
    assert board.files.path(a.sha256).read_bytes() == data
    assert (a.filename, b2.filename) == ("passwd", "sub.json")   # labels only, never paths


def test_claim_gives_each_job_to_one_worker(board):
    pid = _phase(board)
    t = board.add_team("alpha")
    ids = {board.submit(pid, t, "s.json", f'{{"n": {i}}}'.encode()) for i in range(30)}
    claimed: list[int] = []
    lock = threading.Lock()

    def work(k):
        eng = db.make_engine(board.url)        # an engine per worker, as separate processes have
        while True:
            job = jobs.claim(eng, f"w{k}", lease_s=30)
            if job is None:
                break
            with lock:
                claimed.append(job.submission_id)
        eng.dispose()

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(60)
    assert sorted(claimed) == sorted(ids)          # every job once, none twice


def test_expired_lease_is_taken_over_and_the_stale_worker_cannot_write(board):
    pid = _phase(board)
    t = board.add_team("alpha")
    sid = board.submit(pid, t, "s.json", b"{}")
    first = jobs.claim(board.engine, "a", lease_s=0.3)
    assert first.submission_id == sid and jobs.claim(board.engine, "b", lease_s=0.3) is None
    assert jobs.heartbeat(board.engine, first, lease_s=0.3)
    time.sleep(0.5)
    second = jobs.claim(board.engine, "b", lease_s=30)
    assert second.submission_id == sid and second.lease_token != first.lease_token and second.attempt == 2
    assert not jobs.heartbeat(board.engine, first)
    assert not jobs.finish(board.engine, first, {"metrics": {}}, {}, {})
    assert not jobs.fail(board.engine, first, ["late"])
    assert jobs.finish(board.engine, second, {"metrics": {"yaw": {"acc30": 50.0}}}, {"yaw.acc30": 50.0}, {})
    assert not jobs.finish(board.engine, second, {"metrics": {}}, {}, {})   # only once
    row = board.submission(sid)
    assert (row.status, row.scored_count, row.worker, row.attempts) == ("finished", 1, "b", 2)


def test_a_job_that_keeps_crashing_fails_after_max_tries(board):
    pid = _phase(board)
    sid = board.submit(pid, board.add_team("alpha"), "s.json", b"{}")
    for _ in range(jobs.MAX_TRIES):
        assert jobs.claim(board.engine, "w", lease_s=0.05).submission_id == sid
        time.sleep(0.1)
    assert jobs.claim(board.engine, "w", lease_s=0.05) is None
    row = board.submission(sid)
    assert row.status == "failed" and "did not finish in 3 tries" in row.error[0]


def test_limits_failed_uploads_count_only_as_attempts(board):
    pid = _phase(board, max_per_day=2, max_total=3, max_attempts=4)
    t = board.add_team("alpha")
    a = board.submit(pid, t, "a.json", _j("1"))
    board.submit(pid, t, "b.json", _j("2"))
    with pytest.raises(LimitReached, match="2 of 2 submissions today"):
        board.submit(pid, t, "c.json", _j("3"))
    job = jobs.claim(board.engine, "w")
    assert job.submission_id == a and jobs.fail(board.engine, job, ["bad"])
    board.submit(pid, t, "c.json", _j("3"))          # the failed one was given back to the day
    assert board.usage(pid, t) == {"today": 2, "total": 2, "attempts": 3, "failed_today": 1, "max_per_day": 2,
                                   "max_total": 3, "max_attempts": 4, "max_failed_per_day": 5}
    # attempts: 3 so far, the 4th upload is the last one allowed
    with pytest.raises(LimitReached):             # daily limit still 2 of 2
        board.submit(pid, t, "d.json", _j("4"))
    other = board.add_team("bravo")               # limits are per team
    board.submit(pid, other, "x.json", _j("1"))


def test_attempt_cap_includes_failed(board):
    pid = _phase(board, max_attempts=2)
    t = board.add_team("alpha")
    for _ in range(2):
        board.submit(pid, t, "a.json", _j("x"))
        jobs.fail(board.engine, jobs.claim(board.engine, "w"), ["bad"])
    with pytest.raises(LimitReached, match="2 of 2 uploads"):
        board.submit(pid, t, "a.json", _j("x"))


def test_upload_checks(board):
    pid = _phase(board, max_bytes=1000)
    t = board.add_team("alpha")
    with pytest.raises(ServiceError, match="at most 1000") as e:
        board.submit(pid, t, "big.json", b" " * 1001)
    assert e.value.status == 413
    with pytest.raises(ServiceError, match="empty"):
        board.submit(pid, t, "e.json", b"")


def _zip(entries) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries:
            z.writestr(name, data)
    return buf.getvalue()


def test_zip_checks():
    security.check_zip(_zip([("uav-val-000.txt", b"1,1,0,0,1,1,1\n")]))
    with pytest.raises(security.UploadRejected, match="unsafe path"):
        security.check_zip(_zip([("../x.txt", _j("1"))]))
    with pytest.raises(security.UploadRejected, match="unsafe path"):
        security.check_zip(_zip([("/etc/x.txt", _j("1"))]))
    bomb = _zip([("a.txt", b"\0" * (20 << 20))])          # 20 MiB of zeros -> ~20 KiB
    assert len(bomb) < 100_000
    with pytest.raises(security.UploadRejected, match="expands"):
        security.check_zip(bomb)
    with pytest.raises(security.UploadRejected, match="expands to"):
        security.check_zip(_zip([("a.txt", b"x" * 5000)]), max_uncompressed=4000)
    with pytest.raises(security.UploadRejected, match="not a readable zip"):
        security.check_zip(b"PK\x03\x04garbage")


def test_rate_limiter_window():
    rl = security.RateLimiter(3, window=0.3)
    assert [rl.hit("t") for _ in range(3)] == [0.0, 0.0, 0.0]
    assert rl.hit("t") > 0 and rl.hit("other") == 0.0
    time.sleep(0.35)
    assert rl.hit("t") == 0.0


def _finish(board, sid, acc30, median):
    job = jobs.claim(board.engine, "w")
    assert job.submission_id == sid
    m = {"yaw.acc30": acc30, "yaw.median_error": median}
    jobs.finish(board.engine, job, {"metrics": {"yaw": {"acc30": acc30, "median_error": median}}}, m, {},
                method=f"m{sid}")


@pytest.mark.parametrize("rule", ["best", "latest"])
def test_leaderboard_rule_ranking_and_ties(board, rule):
    pid = _phase(board, rule=rule)
    a, b_, base = board.add_team("alpha"), board.add_team("bravo"), board.add_team("base", baseline=True)
    sa1 = board.submit(pid, a, "1.json", _j("1"))
    _finish(board, sa1, 80.0, 12.0)
    sa2 = board.submit(pid, a, "2.json", _j("2"))
    _finish(board, sa2, 60.0, 20.0)                 # alpha's later, worse entry
    sb = board.submit(pid, b_, "3.json", _j("3"))
    _finish(board, sb, 70.0, 15.0)
    sc = board.submit(pid, base, "4.json", _j("4"))
    _finish(board, sc, 70.0, 14.0)                  # same acc30 as bravo, lower median error wins
    lb = board.leaderboard(pid)
    rows = [(r["rank"], r["team"], r["submission_id"], r["baseline"]) for r in lb["rows"]]
    if rule == "best":
        assert rows == [(1, "alpha", sa1, False), (2, "base", sc, True), (3, "bravo", sb, False)]
    else:
        assert rows == [(1, "base", sc, True), (2, "bravo", sb, False), (3, "alpha", sa2, False)]
    assert lb["columns"][:2] == ["yaw.acc30", "yaw.median_error"]
    assert lb["rows"][0]["n_submissions"] == (2 if rule == "best" else 1)


def test_rescore_requeues_everything_and_blocks_in_flight_writes(board):
    pid = _phase(board)
    t = board.add_team("alpha")
    s1 = board.submit(pid, t, "1.json", _j("1"))
    _finish(board, s1, 50.0, 30.0)
    s2 = board.submit(pid, t, "2.json", _j("2"))
    in_flight = jobs.claim(board.engine, "w")
    assert in_flight.submission_id == s2
    assert board.rescore(pid) == 2
    assert not jobs.finish(board.engine, in_flight, {"metrics": {}}, {}, {})
    assert {board.submission(s).status for s in (s1, s2)} == {"queued"}
    assert board.phase(pid).score_version == 2 and board.submission(s1).score_version == 2
    assert board.leaderboard(pid)["rows"] == []


def test_postgres_claim_uses_skip_locked(board):
    if board.engine.dialect.name != "postgresql":
        pytest.skip("PostgreSQL only")
    pid = _phase(board)
    t = board.add_team("alpha")
    s1 = board.submit(pid, t, "1.json", _j("1"))
    s2 = board.submit(pid, t, "2.json", _j("2"))
    # Another transaction holds s1's row lock: a claim skips it instead of waiting.
    with board.engine.connect() as other:
        tx = other.begin()
        other.execute(select(submissions.c.id).where(submissions.c.id == s1).with_for_update())
        job = jobs.claim(board.engine, "w")
        assert job.submission_id == s2
        tx.rollback()
    assert jobs.claim(board.engine, "w").submission_id == s1
    with board.engine.connect() as c:
        assert c.execute(text("select count(*) from submissions where status='running'")).scalar() == 2


def test_baseline_team_has_one_entry_per_method_and_equal_keys_share_a_rank(board):
    pid = _phase(board)
    base, a = board.add_team("base", baseline=True), board.add_team("alpha")
    s1 = board.submit(pid, base, "1.json", _j("1"))
    _finish(board, s1, 50.0, 30.0)                # method "m<id>" per submission
    s2 = board.submit(pid, base, "2.json", _j("2"))
    _finish(board, s2, 40.0, 35.0)
    s3 = board.submit(pid, a, "3.json", _j("3"))
    _finish(board, s3, 50.0, 30.0)
    rows = [(r["rank"], r["team"], r["submission_id"]) for r in board.leaderboard(pid)["rows"]]
    assert rows == [(1, "base", s1), (1, "alpha", s3), (3, "base", s2)]


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_database_of_text_json_upgrades_to_json_columns(backend, tmp_path):
    """A database at 0006, its JSON payloads in text columns as the service wrote them (NaN
    included, which PostgreSQL's ``json`` refuses; one audit detail that is no JSON): after the
    upgrade every payload reads back as the same Python value, NaN as None, and the phase ranks."""
    import sqlalchemy as sa

    d = Database(backend, tmp_path)
    try:
        engine = db.make_engine(db.normalize_url(d.url))
        db.upgrade(engine, "0006")
        now = time.time()
        texts = {"results": '{"metrics": {"yaw": {"acc30": 80.0, "mean_error": NaN}}, "method": {"name": "m"}}',
                 "metrics": '{"yaw.acc30": 80.0, "yaw.median_error": NaN}', "plots": "{}",
                 "private_results": '{"metrics": {"yaw": {"acc30": Infinity}}}', "private_metrics": '{"yaw.acc30": 50.0}'}
        raw = {name: sa.table(name, *(sa.column(c) for c in cols)) for name, cols in {
            "challenges": ("id", "slug", "title", "description", "created_at"),
            "phases": ("id", "challenge_id", "slug", "title", "description", "dataset", "split", "task", "created_at",
                       "private_videos", "rule", "public", "final", "reveal", "max_bytes", "score_version", "gt_public"),
            "teams": ("id", "name", "created_at", "baseline", "approved"),
            "submissions": ("id", "phase_id", "team_id", "created_at", "filename", "sha256", "size", "kind", "status",
                            "method", "attempts", "scored_count", "score_version", "by_host", "selected", "error",
                            *texts),
            "audit": ("at", "actor", "action", "detail"),
            "mail_outbox": ("kind", "created_at", "request")}.items()}
        with engine.begin() as c:
            c.execute(sa.insert(raw["challenges"]).values(id=1, slug="old", title="Old", description="", created_at=now))
            c.execute(sa.insert(raw["phases"]).values(
                id=1, challenge_id=1, slug="test", title="test", description="", dataset="synth-uav", split="test",
                task="yaw", created_at=now, private_videos='["uav-test-001"]', rule="best", public=True, final=False,
                reveal="results", max_bytes=1 << 20, score_version=1, gt_public=True))
            c.execute(sa.insert(raw["teams"]).values(id=1, name="alpha", created_at=now, baseline=False, approved=True))
            common = dict(phase_id=1, team_id=1, created_at=now, filename="a.json", sha256="0" * 64, size=1, kind="json",
                          method="m", attempts=1, scored_count=1, score_version=1, by_host=False, selected=False)
            c.execute(sa.insert(raw["submissions"]).values(id=1, status="finished", **common, **texts))
            c.execute(sa.insert(raw["submissions"]).values(id=2, status="failed", error='["/predictions/0/yaw: bad"]',
                                                           **common))
            # no ids given where the service adds rows later (a PostgreSQL sequence would not know them)
            c.execute(sa.insert(raw["audit"]).values(at=now, actor="cli", action="add-team",
                                                     detail='{"team": "alpha", "baseline": false}'))
            c.execute(sa.insert(raw["audit"]).values(at=now, actor="cli", action="odd", detail="not json"))
            c.execute(sa.insert(raw["mail_outbox"]).values(kind="recovery", created_at=now,
                                                           request='{"team": "alpha", "email": ""}'))
        engine.dispose()
        b = Board(d.url, tmp_path / "files")
        try:
            assert db.current_revision(b.engine) == db.head_revision()
            if backend == "postgres":
                types = {c["name"]: str(c["type"]) for c in inspect(b.engine).get_columns("submissions")}
                assert types["results"] == types["metrics"] == types["error"] == "JSON"
            ok, failed = b.submission(1), b.submission(2)
            assert ok.results == {"metrics": {"yaw": {"acc30": 80.0, "mean_error": None}}, "method": {"name": "m"}}
            assert ok.metrics == {"yaw.acc30": 80.0, "yaw.median_error": None} and ok.plots == {}
            assert ok.private_results == {"metrics": {"yaw": {"acc30": None}}}
            assert ok.private_metrics == {"yaw.acc30": 50.0}
            assert failed.error == ["/predictions/0/yaw: bad"] and failed.results is None
            assert b.phase(1).private_videos == ["uav-test-001"]
            assert [(r.action, r.detail) for r in b.audit_log(10)] == [
                ("odd", "not json"), ("add-team", {"team": "alpha", "baseline": False})]
            with b.engine.connect() as c:
                assert c.execute(text("select request from mail_outbox")).scalar() in (
                    {"team": "alpha", "email": ""}, '{"team":"alpha","email":""}')
            assert [r["metrics"] for r in b.leaderboard(1)["rows"]] == [{"yaw.acc30": 80.0, "yaw.median_error": None}]
            # new writes go through the JSON columns; NaN is stored as null there too
            b.record("cli", "nan", value=float("nan"))
            assert b.audit_log(1)[0].detail == {"value": None}
        finally:
            b.close()
    finally:
        d.drop()
