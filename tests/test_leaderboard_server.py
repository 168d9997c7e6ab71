"""The leaderboard service over HTTP: the real server on a loopback port, real workers, real scorer."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import time
import zipfile

import httpx
import pytest

from leaderboard_helpers import (BACKENDS, Database, Server, bad_submission, labelled_annotations,
                                 make_data_root, setup_challenge, wait_status, yaw_submission)


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


@pytest.fixture(scope="module", params=BACKENDS)
def site(request, tmp_path_factory, data_root):
    tmp = tmp_path_factory.mktemp(f"site-{request.param}")
    d = Database(request.param, tmp)
    info = setup_challenge(d.url, tmp / "files", data_root)
    server = Server(d.url, tmp / "files", workers=2, extra=["--upload-rate", "12"])
    client = httpx.Client(base_url=server.base, timeout=30)
    yield {"client": client, "server": server, "db": d, **info}
    client.close()
    server.stop()
    d.drop()


def _auth(tok):
    return {"Authorization": f"Bearer {tok}"}


def _upload(site, team, data, phase="dev", name="sub.json"):
    return site["client"].post(f"/api/phases/{site[phase]}/submissions", headers=_auth(site["tokens"][team]),
                               files={"file": (name, data, "application/json")})


def test_upload_is_scored_with_the_real_scorer(site, data_root):
    r = _upload(site, "alpha", yaw_submission(data_root, "val", 40.0, "plus40"))
    assert r.status_code == 201, r.text
    body = wait_status(site["client"], r.json()["id"], headers=_auth(site["tokens"]["alpha"]))
    assert body["status"] == "finished", body
    n = len(labelled_annotations(data_root, "val"))
    yaw = body["results"]["metrics"]["yaw"]
    # every error is 40 deg: none <= 30 -> acc30 = 0 / n = 0 %; median = mean = 40
    assert yaw["acc30"] == 0.0 and yaw["median_error"] == pytest.approx(40.0)
    assert yaw["n"] <= n and yaw["n_missing"] == 0
    assert body["method"] == "plus40" and set(body["results"]["per_video"]) == {"uav-val-000", "uav-val-001"}
    # the plots follow the result (drawn by the worker once the queue is empty)
    end = time.monotonic() + 60
    while not body["plots"] and time.monotonic() < end:
        time.sleep(0.3)
        body = site["client"].get(f"/api/submissions/{body['id']}", headers=_auth(site["tokens"]["alpha"])).json()
    assert body["plots"] == ["per_video", "error_histogram", "accuracy_curve", "tracks"]
    png = site["client"].get(f"/submissions/{body['id']}/plots/tracks.png", headers=_auth(site["tokens"]["alpha"]))
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_file_shows_the_same_lines_as_boatbench_validate(site, data_root, tmp_path):
    data = bad_submission(data_root)
    r = _upload(site, "alpha", data, name="bad.json")
    body = wait_status(site["client"], r.json()["id"], headers=_auth(site["tokens"]["alpha"]))
    assert body["status"] == "failed"
    (tmp_path / "bad.json").write_bytes(data)
    cli = subprocess.run([sys.executable, "-m", "boatbench", "validate", "bad.json", "--data-root", str(data_root)],
                         cwd=tmp_path, capture_output=True, text=True)
    assert cli.returncode == 2
    expected = [line[len("error: "):] for line in cli.stderr.splitlines() if line.startswith("error: ")]
    assert expected and body["error"] == expected
    assert "/predictions/0/yaw" in body["error"][0]
    assert str(tmp_path) not in " ".join(body["error"])        # no server paths leak


def test_authentication_and_privacy(site, data_root):
    c = site["client"]
    assert c.post(f"/api/phases/{site['dev']}/submissions", files={"file": ("a.json", b"{}")}).status_code == 401
    r = c.post(f"/api/phases/{site['dev']}/submissions", headers=_auth("bbt_wrong"), files={"file": ("a.json", b"{}")})
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
    # a test-phase submission of alpha: bravo, anonymous users and the public leaderboard see nothing
    sid = _upload(site, "alpha", yaw_submission(data_root, "test", 0.0, "exact"), phase="test").json()["id"]
    mine = wait_status(c, sid, headers=_auth(site["tokens"]["alpha"]))
    assert mine["status"] == "finished" and mine["results"]["metrics"]["yaw"]["acc30"] == 100.0
    assert c.get(f"/api/submissions/{sid}", headers=_auth(site["tokens"]["bravo"])).status_code == 404
    assert c.get(f"/api/submissions/{sid}").status_code == 404
    assert c.get(f"/submissions/{sid}").status_code == 404
    assert c.get(f"/submissions/{sid}/plots/per_video.png").status_code == 404
    assert c.get(f"/submissions/{sid}/file", headers=_auth(site["tokens"]["bravo"])).status_code == 404
    assert c.get(f"/submissions/{sid}/file", headers=_auth(site["tokens"]["alpha"])).status_code == 200
    assert c.get(f"/api/phases/{site['test']}/leaderboard").status_code == 403
    assert c.get(f"/phases/{site['test']}/leaderboard.csv").status_code == 403
    assert "private until the hosts reveal" in c.get(f"/phases/{site['test']}").text
    listing = c.get(f"/api/phases/{site['test']}/submissions", headers=_auth(site["tokens"]["bravo"])).json()
    assert listing == []
    # admin actions need the admin token
    assert c.post(f"/api/admin/phases/{site['test']}/reveal", headers=_auth(site["tokens"]["alpha"])).status_code == 403
    assert c.post(f"/api/admin/phases/{site['test']}/reveal").status_code == 401
    assert c.post(f"/api/admin/phases/{site['test']}/reveal", headers=_auth(site["admin"])).status_code == 200
    lb = c.get(f"/api/phases/{site['test']}/leaderboard").json()
    assert [(r["team"], r["submission_id"]) for r in lb["rows"]] == [("alpha", sid)]
    assert c.get(f"/api/submissions/{sid}", headers=_auth(site["tokens"]["bravo"])).status_code == 200
    assert c.get(f"/submissions/{sid}/file", headers=_auth(site["tokens"]["bravo"])).status_code == 404
    c.post(f"/api/admin/phases/{site['test']}/hide", headers=_auth(site["admin"]))
    assert c.get(f"/api/phases/{site['test']}/leaderboard").status_code == 403


def test_upload_refusals(site, data_root):
    big = b" " * (50 << 20) + b"{}"
    assert _upload(site, "bravo", big).status_code == 413
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("uav-val-000.txt", b"\0" * (30 << 20))
    r = _upload(site, "bravo", buf.getvalue(), name="bomb.zip")
    assert r.status_code == 400 and "expands" in r.json()["error"]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("../../uav-val-000.txt", b"1,1,0,0,1,1,1\n")
    r = _upload(site, "bravo", buf.getvalue(), name="evil.zip")
    assert r.status_code == 400 and "unsafe path" in r.json()["error"]


def test_nothing_outside_the_pages_is_served(site, data_root):
    c = site["client"]
    for path in ("/static/../tables.py", "/static/%2e%2e/db.py", "/static/..%2f..%2fservice.py",
                 "/synth-uav/annotations/instances_val.json", "/data/synth-uav/annotations/instances_test.json",
                 "/files/", "/blobs/", "/api/docs"):
        r = c.get(path)
        assert r.status_code == 404, path
        assert b"annotations" not in r.content or path.encode() in r.content


def test_security_headers(site):
    r = site["client"].get("/")
    assert r.status_code == 200
    assert r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["x-frame-options"] == "DENY"
    assert "frame-ancestors 'none'" in r.headers["content-security-policy"]
    assert r.headers["cache-control"] == "no-store"
    assert "server" not in r.headers


def test_exports_and_rescore(site, data_root):
    c = site["client"]
    sid = _upload(site, "bravo", yaw_submission(data_root, "val", 20.0, "plus20")).json()["id"]
    first = wait_status(c, sid, headers=_auth(site["tokens"]["bravo"]))
    # every error 20 deg: all <= 30 -> acc30 100 %, median 20
    assert first["metrics"]["yaw.acc30"] == 100.0 and first["metrics"]["yaw.median_error"] == pytest.approx(20.0)
    lb = c.get(f"/phases/{site['dev']}/leaderboard.json").json()
    teams = [r["team"] for r in lb["rows"]]
    assert teams[0] == "bravo" and lb["ranking"][0] == {"metric": "yaw.acc30", "order": "desc"}
    csv_text = c.get(f"/phases/{site['dev']}/leaderboard.csv").text.splitlines()
    assert csv_text[0].startswith("rank,team,baseline,method,submission_id,submitted_at,part,yaw.acc30,yaw.median_error")
    assert csv_text[1].startswith(f"1,bravo,0,plus20,{sid},")
    r = c.post(f"/api/admin/phases/{site['dev']}/rescore", headers=_auth(site["admin"]))
    assert r.status_code == 200 and r.json()["queued"] >= 1
    again = wait_status(c, sid, headers=_auth(site["admin"]))
    assert again["metrics"] == first["metrics"] and again["scored_count"] == 1


def test_daily_limit_and_rate_limit(site, data_root, tmp_path):
    from boatbench.leaderboard.service import Board

    b = Board(site["db"].url, tmp_path / "unused")
    b.create_challenge("limits", "Limits")
    pid = b.add_phase("limits", "p", dataset="synth-uav", split="val", task="yaw", max_per_day=2,
                      data_root=str(data_root))
    b.add_team("charlie")
    tok = b.issue_token("charlie")
    b.close()
    c = site["client"]
    bad = bad_submission(data_root)

    def up(data):
        return c.post(f"/api/phases/{pid}/submissions", headers=_auth(tok), files={"file": ("s.json", data)})

    good = yaw_submission(data_root, "val", 0.0)
    g1 = up(good).json()["id"]
    b1 = up(bad).json()["id"]
    # the bad upload may fail before the next upload arrives (then its slot is back): wait for it,
    # so the order of events is fixed
    assert wait_status(c, b1, headers=_auth(tok))["status"] == "failed"
    g2 = up(good)                        # the failed upload gave its daily slot back
    assert g2.status_code == 201
    r = up(good)
    assert r.status_code == 429 and "2 of 2 submissions today" in r.json()["error"]
    # 4 uploads so far; the token may make 12 a minute, then the rate limit answers
    messages = [up(good).json()["error"] for _ in range(9)]
    assert "upload rate limit" in messages[-1] and "submissions today" in messages[0]
    for i in (g1, g2.json()["id"]):
        wait_status(c, i, headers=_auth(tok))


def test_a_broken_phase_ground_truth_is_the_hosts_problem(site, data_root, tmp_path):
    from boatbench.leaderboard.service import Board

    b = Board(site["db"].url, tmp_path / "unused")
    b.create_challenge("broken", "Broken")
    pid = b.add_phase("broken", "p", dataset="synth-uav", split="val", task="yaw",
                      data_root=str(tmp_path / "nowhere"))
    b.close()
    r = site["client"].post(f"/api/phases/{pid}/submissions", headers=_auth(site["tokens"]["alpha"]),
                            files={"file": ("s.json", yaw_submission(data_root, "val", 0.0))})
    body = wait_status(site["client"], r.json()["id"], headers=_auth(site["admin"]))
    assert body["status"] == "failed" and "could not be loaded" in body["error"][0]
    assert str(tmp_path) not in body["error"][0] and str(tmp_path / "nowhere") in body["internal_error"]
    team_view = site["client"].get(f"/api/submissions/{body['id']}", headers=_auth(site["tokens"]["alpha"])).json()
    assert "internal_error" not in team_view
