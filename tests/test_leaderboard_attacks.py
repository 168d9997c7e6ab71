"""A hostile team and careless hosts against the real server: each attack is performed and must be
refused or handled. Real server on a loopback port, real worker processes, the real scorer, SQLite
and (with BOATBENCH_TEST_POSTGRES_URL) PostgreSQL."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import re
import socket
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import httpx
import pytest
from sqlalchemy import select, update

from boatbench.cli import main
from boatbench.leaderboard.service import Board
from boatbench.leaderboard.tables import submissions

from leaderboard_helpers import (BACKENDS, Database, Server, bad_submission, labelled_annotations, make_data_root,
                                 raw_request, setup_challenge, start_worker, wait_status, yaw_submission)


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


@pytest.fixture(scope="module", params=BACKENDS)
def site(request, tmp_path_factory, data_root):
    tmp = tmp_path_factory.mktemp(f"attack-{request.param}")
    d = Database(request.param, tmp)
    info = setup_challenge(d.url, tmp / "files", data_root)
    server = Server(d.url, tmp / "files", workers=2, extra=["--upload-rate", "100"])
    client = httpx.Client(base_url=server.base, timeout=60)
    yield {"client": client, "server": server, "db": d, "storage": tmp / "files", **info}
    client.close()
    server.stop()
    d.drop()


def _auth(tok):
    return {"Authorization": f"Bearer {tok}"}


def _upload(site, tok, phase_id, data, name="sub.json"):
    return site["client"].post(f"/api/phases/{phase_id}/submissions", headers=_auth(tok),
                               files={"file": (name, data, "application/octet-stream")})


class _board(Board):
    """The site's database, opened beside the server (closed on leaving a ``with``)."""

    def __init__(self, site):
        super().__init__(site["db"].url, site["storage"], migrate=False)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _team(site, name: str) -> str:
    b = _board(site)
    b.add_team(name)
    tok = b.issue_token(name)
    b.close()
    return tok


def _blobs(storage: Path) -> set[str]:
    return {p.name for p in (storage / "blobs").rglob("*") if p.is_file() and not p.name.startswith(".")}


#: Times on pages and in the API (submitted/started/finished at: epoch seconds with fractions, or
#: ISO dates) can hold a true value's digits by chance (``1765819729.93`` holds "29.93"): they are
#: masked before looking for leaks.
_TIMESTAMP = re.compile(r"\d{4}-\d\d-\d\d[T ]\d\d:\d\d:\d\d(?:\.\d+)?(?:Z|[+-]\d\d:?\d\d)?"   # ISO
                        r"|\b\d{9,}\.\d+")                                                          # epoch seconds


def _without_times(text: str) -> str:
    return _TIMESTAMP.sub("<time>", text)


def _ground_truth_strings(data_root: Path, split: str) -> list[str]:
    """The test split's true yaw values as the scorer or a page could print them."""
    out = []
    for a in labelled_annotations(data_root, split):
        out += [repr(float(a["yaw"])), f"{float(a['yaw']):.4f}"]
    return out


# ---- 1. hidden ground truth --------------------------------------------------------------------

def test_a_private_phase_never_shows_its_ground_truth(site, data_root):
    c, alpha = site["client"], site["tokens"]["alpha"]
    truth = labelled_annotations(data_root, "test")              # a probe covering the split (the rule)
    doc = {"dataset": "synth-uav", "split": "test", "task": "yaw", "method": {"name": "probe"},
           "predictions": [{"annotation_id": a["id"], "yaw": (a["yaw"] + 5.0) % 360} for a in truth]}
    sid = _upload(site, alpha, site["test"], json.dumps(doc).encode()).json()["id"]
    body = wait_status(c, sid, headers=_auth(alpha))
    assert body["status"] == "finished"
    end = time.monotonic() + 90
    host = c.get(f"/api/submissions/{sid}", headers=_auth(site["admin"])).json()
    while not host["plots"] and time.monotonic() < end:     # the other plots are drawn ...
        time.sleep(0.3)
        host = c.get(f"/api/submissions/{sid}", headers=_auth(site["admin"])).json()
    assert host["plots"] and "tracks" not in host["plots"]   # ... the ground truth's never
    assert c.get(f"/api/submissions/{sid}", headers=_auth(alpha)).json()["plots"] == []   # guarded: none
    with _board(site) as b, b.engine.connect() as conn:
        stored = conn.execute(select(submissions.c.plots).where(submissions.c.id == sid)).scalar()
    assert "tracks" not in stored and stored                 # not even stored
    for who in (alpha, site["admin"]):
        assert c.get(f"/submissions/{sid}/plots/tracks.png", headers=_auth(who)).status_code == 404
    leaks = _ground_truth_strings(data_root, "test")
    page = httpx.get(f"{site['server'].base}/submissions/{sid}", cookies={"bb_token": alpha}).text
    api = c.get(f"/api/submissions/{sid}", headers=_auth(alpha)).text
    assert "gt_sha256" not in api
    page, api = _without_times(page), _without_times(api)
    assert not [v for v in leaks if v in page or v in api]
    # a wrong file: the error lines name no true value either
    bad = {"dataset": "synth-uav", "split": "test", "task": "yaw", "method": {"name": "bad"},
           "predictions": [{"annotation_id": truth[0]["id"], "yaw": 400.0}, {"annotation_id": 10**9, "yaw": 1.0}]}
    bid = _upload(site, alpha, site["test"], json.dumps(bad).encode()).json()["id"]
    failed = wait_status(c, bid, headers=_auth(alpha))
    assert failed["status"] == "failed" and failed["error"]
    assert not [v for v in leaks if v in _without_times(json.dumps(failed["error"]))]
    # revealing the leaderboard does not publish the ground truth
    c.post(f"/api/admin/phases/{site['test']}/reveal", headers=_auth(site["admin"]))
    try:
        seen = c.get(f"/api/submissions/{sid}", headers=_auth(site["tokens"]["bravo"])).json()
        assert "tracks" not in seen["plots"]
        assert c.get(f"/submissions/{sid}/plots/tracks.png").status_code == 404
        csv_text = c.get(f"/phases/{site['test']}/leaderboard.csv").text
        assert not [v for v in leaks if v in _without_times(csv_text)]
    finally:
        c.post(f"/api/admin/phases/{site['test']}/hide", headers=_auth(site["admin"]))


# ---- 3. workers survive bad jobs ---------------------------------------------------------------

def test_a_missing_stored_file_fails_that_job_and_the_worker_goes_on(site, data_root, tmp_path):
    b = _board(site)
    b.create_challenge("lost", "Lost files")
    pid = b.add_phase("lost", "p", dataset="synth-uav", split="val", task="yaw", data_root=str(data_root))
    b.close()
    tok = _team(site, "lostteam")
    data = yaw_submission(data_root, "val", 3.0, "doomed")
    r = _upload(site, tok, pid, data)
    sid = r.json()["id"]
    sha = hashlib.sha256(data).hexdigest()
    blob = site["storage"] / "blobs" / sha[:2] / sha
    blob.unlink(missing_ok=True)          # the file store lost it (before or while a worker looks)
    body = wait_status(site["client"], sid, headers=_auth(site["admin"]))
    if body["status"] == "finished":      # a worker was faster than the unlink: lose the file again
        site["client"].post(f"/api/admin/phases/{pid}/rescore", headers=_auth(site["admin"]))
        blob.unlink(missing_ok=True)
        body = wait_status(site["client"], sid, headers=_auth(site["admin"]))
    assert body["status"] == "failed"
    assert body["error"][0].startswith("internal error") and "stored file" in body["internal_error"]
    team_view = site["client"].get(f"/api/submissions/{sid}", headers=_auth(tok)).json()
    assert "internal_error" not in team_view
    # the workers are still there: the next job is scored
    nxt = _upload(site, tok, pid, yaw_submission(data_root, "val", 4.0, "next")).json()["id"]
    assert wait_status(site["client"], nxt, headers=_auth(tok))["status"] == "finished"


# ---- 4. storage does not fill for free ---------------------------------------------------------

def test_junk_is_refused_before_storage_and_failed_uploads_are_capped_and_purged(site, data_root):
    b = _board(site)
    b.create_challenge("fill", "Fill the disk")
    pid = b.add_phase("fill", "p", dataset="synth-uav", split="val", task="yaw", data_root=str(data_root),
                      max_per_day=2, max_failed_per_day=2)
    b.close()
    tok = _team(site, "filler")
    junk = [bytes([i + 1]) * (1 << 20) for i in range(5)]
    for data in junk:                                    # junk: nothing like a submission
        r = _upload(site, tok, pid, data, name="junk.bin")
        assert r.status_code == 400 and "not a submission" in r.json()["error"]
    stored = _blobs(site["storage"])                     # nothing of it stored, not even half
    assert not {hashlib.sha256(d).hexdigest() for d in junk} & stored
    assert not [p for p in (site["storage"] / "blobs").rglob(".tmp-*")]
    ids = []
    for i in range(2):                                   # JSON that the scorer refuses
        ids.append(_upload(site, tok, pid, bad_submission(data_root)).json()["id"])
    for sid in ids:
        assert wait_status(site["client"], sid, headers=_auth(tok))["status"] == "failed"
    r = _upload(site, tok, pid, bad_submission(data_root))
    assert r.status_code == 429 and "2 of 2 failed uploads today" in r.json()["error"]
    # the files of failed uploads are deleted after the retention period
    with _board(site) as b:
        with b.engine.begin() as conn:
            conn.execute(update(submissions).where(submissions.c.id.in_(ids))
                         .values(finished_at=time.time() - 8 * 86400))
        sha = b.submission(ids[0]).sha256
    assert sha in _blobs(site["storage"])
    assert main(["leaderboard", "admin", "purge", "--retention-days", "7", "--db", site["db"].url,
                 "--storage", str(site["storage"])]) == 0
    assert sha not in _blobs(site["storage"])
    r = site["client"].get(f"/submissions/{ids[0]}/file", headers=_auth(tok))
    assert r.status_code == 404 and "deleted" in r.text


# ---- 5. CSV formula injection ------------------------------------------------------------------

def test_csv_cells_are_never_formulas(site, data_root):
    b = _board(site)
    b.create_challenge("csvinj", "CSV")
    pid = b.add_phase("csvinj", "p", dataset="synth-uav", split="val", task="yaw", data_root=str(data_root))
    b.close()
    evil = {"=cmd|' /C calc'!A0": '=HYPERLINK("http://evil.example/?x="&A1,"click")',
            "+plus": "@SUM(A1:A9)", "-minus": "-1+1", "@at": "@at", "\uff1dfull-width": "\uff20full-width"}
    ids = []
    for team, method in evil.items():
        ids.append(_upload(site, _team(site, team), pid, yaw_submission(data_root, "val", 2.0, method)).json()["id"])
    for sid in ids:
        assert wait_status(site["client"], sid, headers=_auth(site["admin"]))["status"] == "finished"
    # a method name starting with a tab or a carriage return is not stored at all: control characters
    # are refused in every displayed name (the CSV rule would quote it; the page could not show it)
    tok = _team(site, "controls")
    for method, code in (("\tTAB", "U+0009"), ("\rCR", "U+000D")):
        sid = _upload(site, tok, pid, yaw_submission(data_root, "val", 2.0, method)).json()["id"]
        failed = wait_status(site["client"], sid, headers=_auth(tok))
        assert failed["status"] == "failed" and code in failed["error"][0]
    rows = list(csv.reader(io.StringIO(site["client"].get(f"/phases/{pid}/leaderboard.csv").text)))
    got = {r[1]: r[3] for r in rows[1:]}
    assert got == {"'" + t: "'" + m for t, m in evil.items()}
    for r in rows[1:]:
        assert not any(cell.lstrip(" ")[:1] in ("=", "+", "-", "@", "\t", "\r", "\n", "\uff1d") for cell in r
                       if not _is_number(cell))


def _is_number(cell: str) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False


# ---- 6. out-of-range ids -----------------------------------------------------------------------

@pytest.mark.parametrize("bad", [str(2**31), str(2**63), str(2**64), "0", "-1", "1e3", "abc"])
def test_out_of_range_ids_are_404_with_security_headers(site, bad):
    c, alpha = site["client"], _auth(site["tokens"]["alpha"])
    routes = [("GET", f"/api/submissions/{bad}", alpha), ("GET", f"/submissions/{bad}", None),
              ("GET", f"/submissions/{bad}/file", alpha), ("GET", f"/submissions/{bad}/plots/tracks.png", alpha),
              ("GET", f"/phases/{bad}", None), ("GET", f"/api/phases/{bad}", None),
              ("GET", f"/phases/{bad}/leaderboard.csv", None), ("GET", f"/phases/{bad}/leaderboard.json", None),
              ("GET", f"/api/phases/{bad}/leaderboard", None), ("GET", f"/api/phases/{bad}/submissions", alpha),
              ("POST", f"/api/admin/phases/{bad}/reveal", _auth(site["admin"])),
              ("POST", f"/api/phases/{bad}/submissions", alpha)]
    for method, path, headers in routes:
        kw = {"files": {"file": ("a.json", b"{}")}} if path.endswith("/submissions") and method == "POST" else {}
        r = c.request(method, path, headers=headers, **kw)
        assert r.status_code == 404, (path, r.status_code, r.text[:200])
        assert r.headers.get("x-content-type-options") == "nosniff", path
        assert "default-src 'none'" in r.headers.get("content-security-policy", ""), path


# ---- 7. hosts' tools and request handling ------------------------------------------------------

def test_admin_tokens_can_be_revoked(site, capsys):
    b = _board(site)
    temp = b.issue_token(admin=True, label="temp")
    b.close()
    c = site["client"]
    assert c.post(f"/api/admin/phases/{site['dev']}/reveal", headers=_auth(temp)).status_code == 200
    db = ["--db", site["db"].url, "--storage", str(site["storage"])]
    assert main(["leaderboard", "admin", "revoke", "--admin", "--label", "temp", *db]) == 0
    assert "1 admin tokens labelled 'temp' revoked" in capsys.readouterr().out
    assert c.post(f"/api/admin/phases/{site['dev']}/reveal", headers=_auth(temp)).status_code == 401
    assert c.post(f"/api/admin/phases/{site['dev']}/reveal", headers=_auth(site["admin"])).status_code == 200


def _raw(site, head: bytes, body_chunks, timeout: float = 15.0) -> bytes:
    """Send a request head, then body chunks (``raw_request``), to the site's server."""
    return raw_request(site["server"].base, head, body_chunks, timeout)


def _head(site, path: str, token: str, extra: str) -> bytes:
    host = site["server"].base.split("//")[1]
    return (f"POST {path} HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {token}\r\n"
            f"Content-Type: multipart/form-data; boundary=xx\r\n{extra}\r\n").encode()


def test_the_token_and_limits_are_checked_before_the_body_is_read(site, data_root):
    path = f"/api/phases/{site['dev']}/submissions"
    started = time.monotonic()
    # 20 MB announced, 1 KB sent, then silence: the answer comes without waiting for the rest
    answer = _raw(site, _head(site, path, "bbt_wrong", "Content-Length: 20000000\r\n"), [b"--xx\r\n" + b"a" * 1000])
    assert answer.startswith(b"HTTP/1.1 401"), answer[:100]
    assert time.monotonic() - started < 10
    b = _board(site)
    b.create_challenge("closed", "Closed")
    pid = b.add_phase("closed", "p", dataset="synth-uav", split="val", task="yaw", data_root=str(data_root),
                      opens_at=time.time() - 7200, closes_at=time.time() - 3600)
    b.close()
    answer = _raw(site, _head(site, f"/api/phases/{pid}/submissions", site["tokens"]["alpha"],
                              "Content-Length: 20000000\r\n"), [b"--xx\r\n"])
    assert answer.startswith(b"HTTP/1.1 403") and b"closed at" in answer


def test_chunked_over_size_uploads_get_413(site, data_root):
    b = _board(site)
    b.create_challenge("chunky", "Chunked")
    pid = b.add_phase("chunky", "p", dataset="synth-uav", split="val", task="yaw", data_root=str(data_root),
                      max_bytes=1 << 20)
    b.close()
    part = (b'--xx\r\nContent-Disposition: form-data; name="file"; filename="a.json"\r\n'
            b"Content-Type: application/json\r\n\r\n{")

    def chunks():
        for piece in [part] + [b" " * 65536] * 40 + [b"}\r\n--xx--\r\n"]:
            yield f"{len(piece):x}\r\n".encode() + piece + b"\r\n"
        yield b"0\r\n\r\n"

    answer = _raw(site, _head(site, f"/api/phases/{pid}/submissions", site["tokens"]["bravo"],
                              "Transfer-Encoding: chunked\r\n"), chunks())
    assert answer.startswith(b"HTTP/1.1 413"), answer[:200]
    assert not [p for p in (site["storage"] / "blobs").rglob(".tmp-*")]


def test_admin_submit_does_not_use_the_teams_quota(site, data_root, tmp_path, capsys):
    b = _board(site)
    b.create_challenge("quota", "Quota")
    pid = b.add_phase("quota", "p", dataset="synth-uav", split="val", task="yaw", data_root=str(data_root),
                      max_per_day=1, max_total=1)
    b.close()
    tok = _team(site, "quota-team")
    f = tmp_path / "baseline.json"
    f.write_bytes(yaw_submission(data_root, "val", 1.0, "host-entry"))
    db = ["--db", site["db"].url, "--storage", str(site["storage"])]
    for _ in range(2):
        assert main(["leaderboard", "admin", "submit", "quota/p", "--team", "quota-team", str(f), *db]) == 0
    r = _upload(site, tok, pid, yaw_submission(data_root, "val", 2.0, "team-entry"))
    assert r.status_code == 201, r.text
    assert _upload(site, tok, pid, yaw_submission(data_root, "val", 2.5)).status_code == 429


def test_team_names_are_unique_ignoring_case_and_phases_are_checked_at_once(site, capsys, data_root):
    db = ["--db", site["db"].url, "--storage", str(site["storage"]), "--data-root", str(data_root)]
    assert main(["leaderboard", "admin", "add-team", "ALPHA", *db[:4]]) == 2
    assert "exists already (as 'alpha'" in capsys.readouterr().err
    assert main(["leaderboard", "admin", "add-phase", "boats", "nosuch", "--dataset", "synth-uav",
                 "--split", "nosuchsplit", "--task", "yaw", *db]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ground truth of the phase:") and "nosuchsplit" in err
    with _board(site) as b:
        assert "nosuch" not in [p.slug for p in b.phases(b.challenge("boats").id)]
    for bad, says in (("-5", "expected a positive size"), ("0", "expected a positive size"),
                      ("500", "above the service's hard limit of 200 MiB"), ("nan", "positive")):
        with pytest.raises(SystemExit) as e:
            main(["leaderboard", "admin", "add-phase", "boats", "x", "--dataset", "synth-uav", "--split", "val",
                  "--task", "yaw", "--max-mb", bad, *db])
        assert e.value.code == 2 and says in capsys.readouterr().err


def test_the_zip_member_limit_is_the_scorers_and_the_docs(site):
    from boatbench.scoring.mot_zip import MAX_MEMBERS

    docs = (Path(__file__).resolve().parents[1] / "docs" / "evaluation.md").read_text()
    assert f"<= {MAX_MEMBERS:,}".replace(",", " ") + " members" in docs
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for i in range(MAX_MEMBERS + 1):
            z.writestr(f"v{i}.txt", b"")
    r = _upload(site, site["tokens"]["bravo"], site["dev"], buf.getvalue(), name="many.zip")
    assert r.status_code == 400 and f"expected at most {MAX_MEMBERS}" in r.json()["error"]


def test_bad_bearer_tokens_are_rate_limited_on_every_route(tmp_path, data_root):
    d = Database("sqlite", tmp_path)
    info = setup_challenge(d.url, tmp_path / "files", data_root)
    server = Server(d.url, tmp_path / "files", workers=0)
    try:
        with httpx.Client(base_url=server.base, timeout=30) as c:
            codes = [c.get("/submissions/1/file", headers=_auth(f"bbt_guess{i}")).status_code for i in range(30)]
            assert set(codes) == {401}
            for path in ("/submissions/1/file", "/submissions/1/plots/tracks.png",
                         f"/phases/{info['dev']}/leaderboard.csv", f"/phases/{info['dev']}/leaderboard.json",
                         "/api/submissions/1"):
                assert c.get(path, headers=_auth("bbt_guess-more")).status_code == 429, path
            # a guessed sign-in cookie counts the same
            assert httpx.get(f"{server.base}/phases/{info['dev']}",
                             cookies={"bb_token": "bbt_guess-cookie"}).status_code == 429
    finally:
        server.stop()


# ---- 8. per-job limits -------------------------------------------------------------------------

def _mot_zip(n_boxes: int, videos=("uav-val-000", "uav-val-001"), frames: int = 30) -> bytes:
    """A MOTChallenge tracking zip (frame,id,x,y,w,h,conf,yaw lines) with ``n_boxes`` boxes."""
    buf = io.BytesIO()
    per = n_boxes // len(videos)
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for v in videos:
            z.writestr(f"{v}.txt", "".join(f"{i % frames},{i // frames + 1},{(i * 7) % 400}.5,{(i * 3) % 200}.25,"
                                           f"20,10,0.9,{(i * 13) % 360}\n" for i in range(per)))
    return buf.getvalue()


def test_workers_cap_the_memory_and_time_of_one_job_and_go_on(tmp_path, data_root):
    d = Database("sqlite", tmp_path)
    info = setup_challenge(d.url, tmp_path / "files", data_root)
    b = Board(d.url, tmp_path / "files")
    trk = b.add_phase("boats", "trk", dataset="synth-uav", split="val", task="tracking", data_root=str(data_root),
                      gt_public=True)
    b.close()
    server = Server(d.url, tmp_path / "files", workers=0)
    tok = _auth(info["tokens"]["alpha"])
    worker = start_worker(d.url, tmp_path / "files", "capped", "--job-memory-mb", "100", "--no-plots")
    try:
        with httpx.Client(base_url=server.base, timeout=60) as c:
            big = _mot_zip(400_000)                # ~2.4 MB zipped; scoring it takes ~300 MB
            sid = c.post(f"/api/phases/{trk}/submissions", headers=tok,
                         files={"file": ("big.zip", big)}).json()["id"]
            body = wait_status(c, sid, headers=tok, timeout=120)
            assert body["status"] == "failed"
            assert body["error"] == ["scoring needed more than 100 MiB of memory, the workers' limit per submission "
                                     "(the hosts set it with 'worker --job-memory-mb'); submit fewer boxes"]
            ok = c.post(f"/api/phases/{info['dev']}/submissions", headers=tok,
                        files={"file": ("s.json", yaw_submission(data_root, "val", 5.0))}).json()["id"]
            assert wait_status(c, ok, headers=tok)["status"] == "finished"
            assert worker.poll() is None
            worker.terminate()
            worker.wait(20)
            worker = start_worker(d.url, tmp_path / "files", "timed", "--job-timeout", "1", "--hold", "30",
                                  "--no-plots")
            slow = c.post(f"/api/phases/{info['dev']}/submissions", headers=tok,
                          files={"file": ("s.json", yaw_submission(data_root, "val", 6.0))}).json()["id"]
            body = wait_status(c, slow, headers=tok, timeout=60)
            assert body["status"] == "failed" and body["error"][0].startswith("scoring took longer than 1 s")
            assert worker.poll() is None
    finally:
        worker.terminate()
        worker.wait(20)
        server.stop()


def test_a_jobs_parts_and_intervals_are_computed_under_its_limits(data_root):
    """The whole job (the file, a split test set's two parts, the intervals and per-video scores
    that are stored) runs in the one limited child: what comes back is final, and a job over the
    memory or time limit fails with the limit's line."""
    from boatbench.leaderboard.uncertainty import load_scores
    from boatbench.leaderboard.worker import TooCostly, load_ground_truth, score_file, score_limited
    from boatbench.scoring import intervals as iv

    # a split tracking phase's big zip, from a fresh process as a worker is (the address-space limit
    # counts from the parent's size: free heap a long test process has kept would blur it)
    big = Path(str(data_root) + "-big.zip")
    big.write_bytes(_mot_zip(400_000))
    script = ("import sys; from pathlib import Path; from boatbench.leaderboard import worker as w\n"
              "gt = w.load_ground_truth('synth-uav', 'val', sys.argv[1])\n"
              "try:\n"
              "    w.score_limited(Path(sys.argv[2]).read_bytes(), 'big.zip', 'zip', timeout_s=120, memory_mb=100,"
              " dataset='synth-uav', split='val', task='tracking', gt=gt, private_videos=['uav-val-001'])\n"
              "except w.TooCostly as exc:\n"
              "    print(exc.lines[0])\n")
    out = subprocess.run([sys.executable, "-c", script, str(data_root), str(big)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0 and out.stdout.startswith("scoring needed more than 100 MiB of memory"), out.stderr[-2000:]
    gt = load_ground_truth("synth-uav", "test", str(data_root))
    data = yaw_submission(data_root, "test", 20.0)
    kw = dict(dataset="synth-uav", split="test", task="yaw", gt=gt)
    done = score_limited(data, "s.json", "json", timeout_s=120, memory_mb=1024, private_videos=["uav-test-001"], **kw)
    for results, scores, names in ((done.results, done.scores, ["uav-test-000"]),
                                   (done.private[0], done.private[1], ["uav-test-001"])):
        subset = gt.subset(names)       # the reference: the public scorer on the part's boxes, intervals from it
        ids = {int(a) for n in names for a in subset.videos[n].boxes.ann_id.tolist()}
        doc = json.loads(data)
        doc["predictions"] = [p for p in doc["predictions"] if p["annotation_id"] in ids]
        ref_details: dict = {}
        ref = score_file(json.dumps(doc).encode(), "s.json", "json", dataset="synth-uav",
                         split="test", task="yaw", gt=subset, details=ref_details)
        assert results["metrics"] == ref["metrics"] and results["per_video"] == ref["per_video"]
        assert results["intervals"] == iv.bootstrap_intervals(iv.video_scores(ref, ref_details), resamples=2000, seed=0)
        assert load_scores(scores).names == names
    assert "yaw_stats" in done.details
    plain = score_limited(data, "s.json", "json", timeout_s=120, memory_mb=1024, **kw)
    assert plain.private is None and load_scores(plain.scores).names == ["uav-test-000", "uav-test-001"]
    started = time.monotonic()
    with pytest.raises(TooCostly, match="longer than 1 s"):
        score_limited(data, "s.json", "json", timeout_s=1, memory_mb=1024, hold_s=30, private_videos=["uav-test-001"], **kw)
    assert time.monotonic() - started < 10


# ---- 3. workers survive a database outage (PostgreSQL through a loopback proxy) ----------------

class Outage:
    """A TCP proxy to the database that the test can cut (every connection closed, new ones refused
    at once) and restore."""

    def __init__(self, target: tuple[str, int]):
        self.target = target
        self.down = threading.Event()
        self.lsock = socket.socket()
        self.lsock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.lsock.bind(("127.0.0.1", 0))
        self.lsock.listen(64)
        self.port = self.lsock.getsockname()[1]
        self.pairs: list[tuple[socket.socket, socket.socket]] = []
        self.lock = threading.Lock()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            try:
                conn, _ = self.lsock.accept()
            except OSError:
                return
            if self.down.is_set():
                conn.close()
                continue
            up = socket.create_connection(self.target)
            with self.lock:
                self.pairs.append((conn, up))
            for a, b in ((conn, up), (up, conn)):
                threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    @staticmethod
    def _pipe(a, b):
        try:
            while True:
                data = a.recv(65536)
                if not data:
                    break
                b.sendall(data)
        except OSError:
            pass
        for s in (a, b):
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def cut(self):
        self.down.set()
        with self.lock:
            for a, b in self.pairs:
                for s in (a, b):
                    try:
                        s.shutdown(socket.SHUT_RDWR)
                        s.close()
                    except OSError:
                        pass
            self.pairs.clear()

    def restore(self):
        self.down.clear()

    def close(self):
        self.cut()
        self.lsock.close()


@pytest.mark.postgres
def test_a_worker_survives_a_database_outage(tmp_path, data_root):
    from sqlalchemy.engine import make_url

    d = Database("postgres", tmp_path)
    info = setup_challenge(d.url, tmp_path / "files", data_root)
    url = make_url(d.url)
    proxy = Outage((url.host, url.port or 5432))
    via_proxy = url.set(host="127.0.0.1", port=proxy.port).render_as_string(hide_password=False)
    server = Server(d.url, tmp_path / "files", workers=0)
    tok = _auth(info["tokens"]["alpha"])
    worker = start_worker(via_proxy, tmp_path / "files", "survivor", "--lease", "60", "--hold", "3", "--no-plots")
    try:
        with httpx.Client(base_url=server.base, timeout=60) as c:
            sid = c.post(f"/api/phases/{info['dev']}/submissions", headers=tok,
                         files={"file": ("s.json", yaw_submission(data_root, "val", 7.0))}).json()["id"]
            end = time.monotonic() + 30
            while c.get(f"/api/submissions/{sid}", headers=tok).json()["status"] != "running":
                assert time.monotonic() < end, "the worker never took the job"
                time.sleep(0.1)
            proxy.cut()                      # mid-job: heartbeat and result write meet no database
            time.sleep(8)
            assert worker.poll() is None, worker.log_path.read_text()
            proxy.restore()
            body = wait_status(c, sid, headers=tok, timeout=90)
            assert (body["status"], body["metrics"]["yaw.median_error"]) == ("finished", pytest.approx(7.0))
            proxy.cut()                      # while idle: claiming fails for a while
            time.sleep(5)
            proxy.restore()
            nxt = c.post(f"/api/phases/{info['dev']}/submissions", headers=tok,
                         files={"file": ("s.json", yaw_submission(data_root, "val", 8.0))}).json()["id"]
            assert wait_status(c, nxt, headers=tok, timeout=90)["status"] == "finished"
            assert worker.poll() is None
    finally:
        worker.terminate()
        worker.wait(20)
        server.stop()
        proxy.close()
        d.drop()


def test_wrong_tokens_behind_a_shared_proxy_never_lock_out_a_valid_token(tmp_path, data_root):
    """Every client behind one reverse proxy (or NAT) has its address: an attacker's wrong tokens
    get 429 past the limit, a valid team or admin token from that address never does (API,
    sign-in cookie, upload)."""
    d = Database("sqlite", tmp_path)
    info = setup_challenge(d.url, tmp_path / "files", data_root)
    server = Server(d.url, tmp_path / "files", workers=0)
    host, port = server.base.split("//")[1].split(":")
    proxy = Outage((host, int(port)))            # a plain TCP proxy on loopback, never cut here
    base = f"http://127.0.0.1:{proxy.port}"
    alpha, admin = info["tokens"]["alpha"], info["admin"]
    try:
        with httpx.Client(base_url=base, timeout=30) as c:
            codes = [c.get("/api/submissions/1", headers=_auth(f"bbt_guess{i}")).status_code for i in range(40)]
            assert codes[:30] == [401] * 30 and set(codes[30:]) == {429}
            for tok in (alpha, admin):
                assert c.get(f"/api/phases/{info['dev']}/submissions", headers=_auth(tok)).status_code == 200
            r = c.post(f"/api/phases/{info['dev']}/submissions", headers=_auth(alpha),
                       files={"file": ("s.json", yaw_submission(data_root, "val", 0.0))})
            assert r.status_code == 201, r.text
            assert c.get("/api/submissions/1", headers=_auth("bbt_still-guessing")).status_code == 429
        with httpx.Client(base_url=base, timeout=30, cookies={"bb_token": alpha}) as team:
            assert team.get("/team").status_code == 200
        with httpx.Client(base_url=base, timeout=30, cookies={"bb_token": "bbt_guess-cookie"}) as guess:
            assert guess.get(f"/phases/{info['dev']}").status_code == 429
    finally:
        proxy.close()
        server.stop()


@pytest.mark.parametrize("backend", BACKENDS)
def test_rate_limits_hold_across_two_web_processes(backend, tmp_path, data_root):
    d = Database(backend, tmp_path)
    info = setup_challenge(d.url, tmp_path / "files", data_root)
    a = Server(d.url, tmp_path / "files", workers=0, extra=["--upload-rate", "3"])
    b = Server(d.url, tmp_path / "files", workers=0, extra=["--upload-rate", "3"])
    try:
        with httpx.Client(base_url=a.base, timeout=30) as ca, httpx.Client(base_url=b.base, timeout=30) as cb:
            tok = _auth(info["tokens"]["alpha"])

            def up(c):
                return c.post(f"/api/phases/{info['dev']}/submissions", headers=tok,
                              files={"file": ("s.json", yaw_submission(data_root, "val", 1.0))})

            assert [up(c).status_code for c in (ca, cb, ca)] == [201, 201, 201]
            r = up(cb)
            assert r.status_code == 429 and "upload rate limit" in r.json()["error"]
            codes = [(ca if i % 2 else cb).get("/api/submissions/1", headers=_auth(f"bbt_guess{i}")).status_code
                     for i in range(30)]
            assert set(codes) == {401}
            for c in (ca, cb):       # the 31st guess, on either process
                assert c.get("/api/submissions/1", headers=_auth("bbt_guess-more")).status_code == 429
    finally:
        a.stop()
        b.stop()
        d.drop()
