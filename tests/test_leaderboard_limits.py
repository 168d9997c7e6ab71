"""Limits a hostile team meets, against the real server: bounded stored results, anonymous reads,
names that look like others or hide characters, and mail (invitations, recovery) that cannot be
turned into a relay or a timing oracle, with the hosts' audit view that a flood cannot push."""

from __future__ import annotations

import json
import socket
import statistics
import time

import httpx
import pytest

from boatbench.cli import main
from boatbench.leaderboard.service import Board

from leaderboard_helpers import Database, Server, make_data_root, setup_challenge, wait_status, yaw_submission


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


def _auth(tok: str) -> dict:
    return {"Authorization": f"Bearer {tok}"}


@pytest.fixture(scope="module")
def site(tmp_path_factory, data_root):
    tmp = tmp_path_factory.mktemp("limits")
    d = Database("sqlite", tmp)
    info = setup_challenge(d.url, tmp / "files", data_root)
    server = Server(d.url, tmp / "files", workers=1,
                    extra=["--no-plots", "--registration", "--anonymous-rate", "20", "--upload-rate", "100"])
    client = httpx.Client(base_url=server.base, timeout=60)
    yield {"client": client, "server": server, "db": ["--db", d.url, "--storage", str(tmp / "files")],
           "data_root": data_root, **info}
    client.close()
    server.stop()
    d.drop()


def _with_method(data_root, method) -> bytes:
    doc = json.loads(yaw_submission(data_root, "val", 0.0))
    doc["method"] = method
    return json.dumps(doc).encode()


def test_the_stored_result_is_bounded_and_method_names_show_as_they_are(site):
    c, tok = site["client"], site["tokens"]["alpha"]
    cases = {"big": ({"name": "m", "notes": "x" * 20_000}, "/method: 20026 bytes of JSON (expected at most 4096"),
             "bidi": ({"name": "abc\u202eexe.txt"}, "U+202E"),
             "nul": ({"name": "a\u0000b"}, "U+0000")}
    for what, (method, line) in cases.items():
        r = c.post(f"/api/phases/{site['dev']}/submissions", headers=_auth(tok),
                   files={"file": ("s.json", _with_method(site["data_root"], method))})
        body = wait_status(c, r.json()["id"], headers=_auth(tok))
        assert body["status"] == "failed" and line in body["error"][0], (what, body["error"])
    r = c.post(f"/api/phases/{site['dev']}/submissions", headers=_auth(tok),
               files={"file": ("s.json", _with_method(site["data_root"], {"name": "fine", "notes": "x" * 1000}))})
    assert wait_status(c, r.json()["id"], headers=_auth(tok))["status"] == "finished"


def test_lookalike_and_invisible_names_are_refused_with_one_line(site, capsys):
    db = site["db"]
    assert main(["leaderboard", "admin", "add-team", "Team A", *db]) == 0
    capsys.readouterr()
    for name, line in (("Team A\u200b", "U+200B (ZERO WIDTH SPACE) is invisible"),
                       ("\u0422eam A", "exists already (as 'Team A'"),          # a Cyrillic TE
                       ("\uff34eam A", "exists already (as 'Team A'"),          # a fullwidth T (NFKC)
                       ("team \u0391", "exists already (as 'Team A'"),          # a Greek ALPHA, lower case
                       ("Team B\u202e", "U+202E (RIGHT-TO-LEFT OVERRIDE)")):
        assert main(["leaderboard", "admin", "add-team", name, *db]) == 2, name
        err = capsys.readouterr().err
        assert err.startswith("error: ") and line in err and len(err.strip().splitlines()) == 1, err
    # the registration form and the owner's name say the same
    c = site["client"]
    r = c.post("/register", data={"name": "Team\u2066 C", "contact": "c@c.example", "owner": "Cy"})
    assert r.status_code == 400 and "U+2066" in r.text
    r = c.post("/register", data={"name": "Team D", "contact": "d@d.example", "owner": "D\u200d"})
    assert r.status_code == 400 and "owner&#39;s name: character U+200D" in r.text
    assert main(["leaderboard", "admin", "add-team", "Team \u00c5", *db]) == 0      # another team, not a look-alike


def test_anonymous_reads_are_rate_limited_per_address_and_tokens_are_not(site):
    """Last of the tests on this server: it spends the address's anonymous requests."""
    c, tok = site["client"], site["tokens"]["bravo"]
    codes = [httpx.get(f"{site['server'].base}/api/challenges").status_code for _ in range(25)]
    assert codes.count(200) <= 20 and codes[-1] == 429
    r = httpx.get(f"{site['server'].base}/api/phases/{site['dev']}/leaderboard")
    assert r.status_code == 429 and "without a token" in r.json()["error"]
    assert c.get(f"/api/phases/{site['dev']}/leaderboard", headers=_auth(tok)).status_code == 200


# ---- mail -------------------------------------------------------------------------------------------

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def mail_site(tmp_path, data_root):
    aiosmtpd = pytest.importorskip("aiosmtpd.controller")
    got: list = []

    class Collect:
        async def handle_DATA(self, server, session, envelope):
            got.append((envelope.rcpt_tos, envelope.content.decode()))
            return "250 OK"

    smtp = aiosmtpd.Controller(Collect(), hostname="127.0.0.1", port=_free_port())
    smtp.start()
    port = _free_port()
    d = Database("sqlite", tmp_path)
    setup_challenge(d.url, tmp_path / "files", data_root)
    b = Board(d.url, tmp_path / "files")
    b.add_team("Crew", contact="skipper@crew.example", owner="Skipper")
    owner = b.issue_token("Crew")
    b.add_member("Crew", "Bob", "bob@crew.example")
    admin = b.issue_token(admin=True)
    b.record("cli", "add-phase", phase=1)            # a host action, before any flood
    server = Server(d.url, tmp_path / "files", workers=0,
                    extra=["--port", str(port), "--smtp-host", "127.0.0.1", "--smtp-port", str(smtp.port),
                           "--smtp-from", "hosts@challenge.example", "--public-url", f"http://127.0.0.1:{port}/",
                           "--upload-rate", "200"])
    yield {"base": server.base, "got": got, "owner": owner, "admin": admin, "board": b}
    server.stop()
    smtp.stop()
    b.close()
    d.drop()


def _outbox_empty(board: Board, timeout: float = 30.0) -> None:
    from sqlalchemy import func, select

    from boatbench.leaderboard.tables import mail_outbox

    end = time.monotonic() + timeout
    while True:
        with board.engine.connect() as c:
            if not c.execute(select(func.count()).where(mail_outbox.c.done_at.is_(None))).scalar_one():
                return
        assert time.monotonic() < end, "the outbox was not emptied"
        time.sleep(0.2)


def test_recovery_answers_in_the_same_time_and_floods_are_capped(mail_site):
    from boatbench.leaderboard import mail

    got, board = mail_site["got"], mail_site["board"]
    times = {"member": [], "nobody": []}
    with httpx.Client(base_url=mail_site["base"], timeout=30) as c:
        c.post("/recover", data={"name": "x", "email": "warm@up.example"})
        for i in range(12):
            pair = [("member", "bob@crew.example"), ("nobody", "nobody@crew.example")]
            for who, email in (pair if i % 2 else pair[::-1]):
                started = time.perf_counter()
                r = c.post("/recover", data={"name": "Crew", "email": email})
                times[who].append(time.perf_counter() - started)
                assert r.status_code == 200 and 'id="sent"' in r.text
    _outbox_empty(board)
    member, nobody = statistics.median(times["member"]), statistics.median(times["nobody"])
    # the request only queues: the same work either way (noise of a shared machine aside)
    assert abs(member - nobody) < max(0.010, 0.25 * min(member, nobody)), times
    # twelve requests for Bob: the mails he gets are capped per recipient
    to_bob = [m for to, m in got if to == ["bob@crew.example"]]
    assert len(to_bob) == mail.MAILS_PER_RECIPIENT_DAY
    assert not [to for to, _ in got if to != ["bob@crew.example"]]


def test_invitations_are_capped_per_team_and_the_audit_view_keeps_host_actions(mail_site):
    from boatbench.leaderboard import mail

    base, owner = mail_site["base"], mail_site["owner"]
    with httpx.Client(base_url=base, timeout=30, cookies={"bb_token": owner}) as c:
        codes = [c.post("/team/invite", data={"name": f"M{i}", "email": f"m{i}@crew.example"}).status_code
                 for i in range(mail.INVITES_PER_TEAM_DAY + 3)]
        assert codes[:mail.INVITES_PER_TEAM_DAY] == [200] * mail.INVITES_PER_TEAM_DAY
        r = c.post("/team/invite", data={"name": "Late", "email": "late@crew.example"})
        assert r.status_code == 429 and "limit reached: your team mailed 20 invitations" in r.text
    _outbox_empty(mail_site["board"])
    assert len(mail_site["got"]) == mail.INVITES_PER_TEAM_DAY
    with httpx.Client(base_url=base, timeout=30, cookies={"bb_token": mail_site["admin"]}) as host:
        page = host.get("/admin").text          # default: the hosts' actions, whatever the teams did
        assert "add-phase" in page and "M1" not in page.split('id="audit"')[1]
        teams = host.get("/admin", params={"audit": "teams"}).text.split('id="audit"')[1]
        assert teams.count("<td>invite</td>") == mail.INVITES_PER_TEAM_DAY
        older = host.get("/admin", params={"audit": "all", "page": 2}).text
        assert 'id="audit-pages">page 2' in older
        assert host.get("/admin", params={"audit": "all", "action": "add-phase"}).text.count("<td>add-phase</td>") == 1
