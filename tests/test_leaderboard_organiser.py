"""What hosts run a challenge with, against the real server: the phase's window, editing a phase,
a leaderboard freeze, the submission a team chooses, and the audit log."""

from __future__ import annotations

import re
import time

import httpx
import pytest

from boatbench.cli import main
from boatbench.leaderboard.service import Board

from leaderboard_helpers import (BACKENDS, Database, Server, make_data_root, setup_challenge, wait_status,
                                 yaw_submission)


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


@pytest.fixture(scope="module", params=BACKENDS)
def site(request, tmp_path_factory, data_root):
    tmp = tmp_path_factory.mktemp(f"host-{request.param}")
    d = Database(request.param, tmp)
    info = setup_challenge(d.url, tmp / "files", data_root)
    server = Server(d.url, tmp / "files", workers=1, extra=["--no-plots", "--upload-rate", "100"])
    client = httpx.Client(base_url=server.base, timeout=60)
    yield {"client": client, "db": ["--db", d.url, "--storage", str(tmp / "files")], "url": d.url,
           "storage": tmp / "files", **info}
    client.close()
    server.stop()
    d.drop()


def _auth(tok):
    return {"Authorization": f"Bearer {tok}"}


def _up(site, team, pid, offset, name="m"):
    return site["client"].post(f"/api/phases/{pid}/submissions", headers=_auth(site["tokens"][team]),
                               files={"file": ("s.json", yaw_submission(site["data_root"], "val", offset, name))})


@pytest.fixture
def phase(site, data_root, request):
    """A fresh public phase on val for one test."""
    b = Board(site["url"], site["storage"], migrate=False)
    slug = re.sub(r"[^a-z0-9]+", "-", request.node.name.lower())[:60]
    pid = b.add_phase("boats", slug, dataset="synth-uav", split="val", task="yaw", data_root=str(data_root),
                      max_per_day=None, opens_at=time.time() + 3600)
    b.close()
    site["data_root"] = data_root
    return pid


def test_the_phase_window_is_enforced_shown_and_edited(site, phase, capsys):
    c = site["client"]
    r = _up(site, "alpha", phase, 0.0)
    assert r.status_code == 403 and r.json()["error"].startswith("this phase opens at ")
    page = c.get(f"/phases/{phase}").text
    assert re.search(r"opens \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", page)
    assert main(["leaderboard", "admin", "edit-phase", str(phase), "--opens", "now",
                 "--closes", "2099-12-31T23:59:59Z", "--title", "Final round", "--max-per-day", "7", *site["db"]]) == 0
    info = c.get(f"/api/phases/{phase}").json()
    assert (info["title"], info["max_per_day"], info["closes_at"]) == ("Final round", 7, "2099-12-31 23:59:59 UTC")
    assert "closes 2099-12-31 23:59:59 UTC" in c.get(f"/phases/{phase}").text
    assert _up(site, "alpha", phase, 0.0).status_code == 201
    assert main(["leaderboard", "admin", "edit-phase", str(phase), "--closes", "now", *site["db"]]) == 0
    r = _up(site, "alpha", phase, 0.0)
    assert r.status_code == 403 and r.json()["error"].startswith("this phase closed at ")
    assert "closed " in c.get(f"/phases/{phase}").text
    # a host's mistake is one line and exit 2
    capsys.readouterr()
    assert main(["leaderboard", "admin", "edit-phase", str(phase), "--opens", "2030-01-01",
                 "--closes", "2029-01-01", *site["db"]]) == 2
    assert "must close after it opens" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["leaderboard", "admin", "edit-phase", str(phase), "--closes", "next friday", *site["db"]])
    assert "expected an ISO 8601 time" in capsys.readouterr().err
    assert main(["leaderboard", "admin", "audit", *site["db"]]) == 0
    assert re.search(rf"cli edit-phase: phase {phase}, closes_at \d{{4}}-\d\d-\d\dT\d\d:\d\d:\d\dZ$",
                     capsys.readouterr().out, re.M)                    # a readable time, not an epoch


def test_a_frozen_leaderboard_ranks_only_earlier_submissions(site, phase):
    c = site["client"]
    assert main(["leaderboard", "admin", "edit-phase", str(phase), "--opens", "now", *site["db"]]) == 0
    first = _up(site, "alpha", phase, 40.0, "before").json()["id"]
    wait_status(c, first, headers=_auth(site["tokens"]["alpha"]))
    assert main(["leaderboard", "admin", "edit-phase", str(phase), "--freeze", "now", *site["db"]]) == 0
    time.sleep(0.05)
    later = _up(site, "alpha", phase, 0.0, "after").json()["id"]
    assert wait_status(c, later, headers=_auth(site["tokens"]["alpha"]))["status"] == "finished"
    rows = c.get(f"/api/phases/{phase}/leaderboard").json()["rows"]
    assert [(r["team"], r["submission_id"]) for r in rows] == [("alpha", first)]
    assert "leaderboard frozen at" in c.get(f"/phases/{phase}").text
    assert main(["leaderboard", "admin", "edit-phase", str(phase), "--unfreeze", *site["db"]]) == 0
    rows = c.get(f"/api/phases/{phase}/leaderboard").json()["rows"]
    assert [(r["team"], r["submission_id"]) for r in rows] == [("alpha", later)]


def test_a_team_chooses_which_submission_is_ranked(site, phase):
    c = site["client"]
    assert main(["leaderboard", "admin", "edit-phase", str(phase), "--opens", "now", *site["db"]]) == 0
    good = _up(site, "bravo", phase, 0.0, "good").json()["id"]
    worse = _up(site, "bravo", phase, 40.0, "worse").json()["id"]
    for sid in (good, worse):
        wait_status(c, sid, headers=_auth(site["tokens"]["bravo"]))

    def ranked():
        return [r["submission_id"] for r in c.get(f"/api/phases/{phase}/leaderboard").json()["rows"]
                if r["team"] == "bravo"]

    assert ranked() == [good]                     # the phase's rule: best
    assert c.post(f"/api/submissions/{worse}/select", headers=_auth(site["tokens"]["alpha"])).status_code == 404
    r = c.post(f"/api/submissions/{worse}/select", headers=_auth(site["tokens"]["bravo"]))
    assert r.status_code == 200
    assert ranked() == [worse]                    # the team's choice, even though it scores worse
    assert c.get(f"/api/submissions/{worse}", headers=_auth(site["tokens"]["bravo"])).json()["selected"] is True
    assert c.post(f"/api/submissions/{good}/select", headers=_auth(site["tokens"]["bravo"])).status_code == 200
    assert ranked() == [good]
    assert main(["leaderboard", "admin", "edit-phase", str(phase), "--closes", "now", *site["db"]]) == 0
    r = c.post(f"/api/submissions/{worse}/select", headers=_auth(site["tokens"]["bravo"]))
    assert r.status_code == 403 and "the choice is final" in r.json()["error"]
    assert ranked() == [good]


def _per_video_submission(data_root, split: str, offsets: dict[str, float]) -> bytes:
    """Every labelled box predicted at truth + the offset of its video (degrees)."""
    import json

    doc = json.loads((data_root / "synth-uav" / "annotations" / f"instances_{split}.json").read_text())
    video_of_image = {im["id"]: {v["id"]: v["name"] for v in doc["videos"]}[im["video_id"]] for im in doc["images"]}
    preds = [{"annotation_id": a["id"], "yaw": (a["yaw"] + offsets[video_of_image[a["image_id"]]]) % 360}
             for a in doc["annotations"] if a.get("yaw") is not None and not a.get("ignore")]
    return json.dumps({"dataset": "synth-uav", "split": split, "task": "yaw", "method": {"name": "split"},
                       "predictions": preds}).encode()


def test_a_split_test_set_ranks_the_public_part_until_the_final_reveal(site, data_root, capsys):
    c = site["client"]
    db = site["db"]
    assert main(["leaderboard", "admin", "add-phase", "boats", "final", "--dataset", "synth-uav", "--split", "test",
                 "--task", "yaw", "--private", "--data-root", str(data_root), "--private-videos", "uav-test-001",
                 "--reveal", "board", *db]) == 0
    pid = int(re.search(r"\(id (\d+)\)", capsys.readouterr().out).group(1))
    assert main(["leaderboard", "admin", "add-phase", "boats", "final2", "--dataset", "synth-uav", "--split", "test",
                 "--task", "yaw", "--data-root", str(data_root), "--private-videos", "uav-test-009", *db]) == 2
    assert "private videos uav-test-009: not in synth-uav/test" in capsys.readouterr().err
    # exact on the public video, 40 deg off on the private one
    data = _per_video_submission(data_root, "test", {"uav-test-000": 0.0, "uav-test-001": 40.0})
    sid = c.post(f"/api/phases/{pid}/submissions", headers=_auth(site["tokens"]["alpha"]),
                 files={"file": ("s.json", data)}).json()["id"]
    mine = wait_status(c, sid, headers=_auth(site["tokens"]["alpha"]))
    assert mine["status"] == "finished", mine
    assert (mine["metrics"]["yaw.acc30"], mine["metrics"]["yaw.median_error"]) == (100.0, 0.0)
    # hidden ground truth: the team sees the aggregates only, the hosts the public part's videos
    assert "private_metrics" not in mine and "per_video" not in mine["results"] and mine["per_video_withheld"]
    host = c.get(f"/api/submissions/{sid}", headers=_auth(site["admin"])).json()
    assert set(host["results"]["per_video"]) == {"uav-test-000"}
    assert host["private_metrics"]["yaw.acc30"] == 0.0
    assert host["private_metrics"]["yaw.median_error"] == pytest.approx(40.0)
    assert main(["leaderboard", "admin", "reveal", str(pid), *db]) == 0
    lb = c.get(f"/api/phases/{pid}/leaderboard").json()
    assert lb["part"] == "public" and lb["rows"][0]["metrics"]["yaw.acc30"] == 100.0
    # the hosts' reveal rule 'board': the ranking is public, other teams' result pages are not
    assert c.get(f"/api/submissions/{sid}", headers=_auth(site["tokens"]["bravo"])).status_code == 404
    assert main(["leaderboard", "admin", "reveal", str(pid), "--final", *db]) == 0
    lb = c.get(f"/api/phases/{pid}/leaderboard").json()
    assert lb["part"] == "private" and lb["rows"][0]["metrics"]["yaw.acc30"] == 0.0
    assert "final: ranked on the private part" in c.get(f"/phases/{pid}").text
    mine = c.get(f"/api/submissions/{sid}", headers=_auth(site["tokens"]["alpha"])).json()
    assert mine["private_metrics"]["yaw.median_error"] == pytest.approx(40.0)


def test_the_hosts_page_acts_and_logs(site):
    base = site["client"].base_url
    with httpx.Client(base_url=base, timeout=30) as host, httpx.Client(base_url=base, timeout=30) as team:
        assert host.post("/login", data={"token": site["admin"], "next": "/admin"}).status_code == 303
        page = host.get("/admin")
        assert page.status_code == 200 and "boats/test" in page.text and 'id="audit"' in page.text
        assert team.post("/login", data={"token": site["tokens"]["alpha"]}).status_code == 303
        assert team.get("/admin").status_code == 404                      # teams do not see it
        assert team.post(f"/admin/phases/{site['test']}/reveal").status_code == 404
        # a cross-site form post with the host's cookie is refused
        r = host.post(f"/admin/phases/{site['test']}/reveal", headers={"Origin": "http://evil.example"})
        assert r.status_code == 403
        assert host.get(f"/api/phases/{site['test']}").json()["public"] is False
        r = host.post(f"/admin/phases/{site['test']}/reveal", headers={"Origin": str(base).rstrip("/")})
        assert r.status_code == 303 and host.get(f"/api/phases/{site['test']}").json()["public"] is True
        assert host.post(f"/admin/phases/{site['test']}/hide").status_code == 303
        assert host.get(f"/api/phases/{site['test']}").json()["public"] is False
        log = host.get("/admin").text
        assert "(web)</td><td>reveal</td>" in log and "(web)</td><td>hide</td>" in log


def test_a_lost_token_is_recovered_by_e_mail(tmp_path, data_root):
    """Against a real SMTP server on loopback (aiosmtpd)."""
    import socket

    aiosmtpd = pytest.importorskip("aiosmtpd.controller")
    got = []

    class Collect:
        async def handle_DATA(self, server, session, envelope):
            got.append((envelope.rcpt_tos, envelope.content.decode()))
            return "250 OK"

    def free_port() -> int:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    smtp = aiosmtpd.Controller(Collect(), hostname="127.0.0.1", port=free_port())
    smtp.start()
    port = free_port()
    d = Database("sqlite", tmp_path)
    info = setup_challenge(d.url, tmp_path / "files", data_root)
    db = ["--db", d.url, "--storage", str(tmp_path / "files")]
    assert main(["leaderboard", "admin", "add-team", "Mail Team", "--contact", "crew@mail.example", *db]) == 0
    assert main(["leaderboard", "admin", "token", "--team", "Mail Team", *db]) == 0
    server = Server(d.url, tmp_path / "files", workers=0,
                    extra=["--port", str(port), "--smtp-host", "127.0.0.1", "--smtp-port", str(smtp.port),
                           "--smtp-from", "hosts@challenge.example", "--public-url", f"http://127.0.0.1:{port}/"])
    try:
        with httpx.Client(base_url=server.base, timeout=30) as c:
            r = c.post("/recover", data={"name": "nobody"})
            assert r.status_code == 200 and 'id="sent"' in r.text and got == []      # same answer, no mail
            r = c.post("/recover", data={"name": "mail team"})
            assert 'id="sent"' in r.text
            end = time.monotonic() + 10
            while not got and time.monotonic() < end:
                time.sleep(0.1)
            (to, message), = got
            assert to == ["crew@mail.example"] and "From: hosts@challenge.example" in message
            link = re.search(rf"http://127\.0\.0\.1:{port}/recover/[A-Za-z0-9_-]+", message).group(0)
            path = link.split(str(port), 1)[1]
            assert "Get a new token" in c.get(path).text            # opening the link changes nothing
            new = re.search(r'<pre id="token">(bbt_[^<]+)</pre>', c.post(path).text).group(1)
            assert c.get(f"/api/phases/{info['dev']}/submissions", headers=_auth(new)).status_code == 200
            assert c.post(path).status_code == 404                  # once only
            assert c.post(path, headers={"Origin": "http://evil.example"}).status_code == 403
    finally:
        server.stop()
        smtp.stop()
        d.drop()
