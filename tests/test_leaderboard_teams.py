"""Teams with members, the per-team storage quota, the plot backlog of workers, and what a team
sees per video of a phase with hidden ground truth; the hosts' page adds and removes members;
self-registration names the team's owner: against the real server, real workers and
the real scorer (SQLite; PostgreSQL with BOATBENCH_TEST_POSTGRES_URL), token recovery and
invitations through a real SMTP server on loopback (aiosmtpd), the team page in Chromium."""

from __future__ import annotations

import html
import json
import re
import socket
import time

import httpx
import pytest
from sqlalchemy import select

from boatbench.cli import main
from boatbench.leaderboard.security import hash_token
from boatbench.leaderboard.service import Board, ServiceError
from boatbench.leaderboard.tables import submissions

from leaderboard_helpers import (BACKENDS, Database, Server, launch_chromium, make_data_root, raw_request, setup_challenge,
                                 start_worker, wait_status, yaw_submission)

QUOTA_MB = 1


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


@pytest.fixture(scope="module", params=BACKENDS)
def site(request, tmp_path_factory, data_root):
    tmp = tmp_path_factory.mktemp(f"teams-{request.param}")
    d = Database(request.param, tmp)
    info = setup_challenge(d.url, tmp / "files", data_root)
    server = Server(d.url, tmp / "files", workers=1,
                    extra=["--upload-rate", "200", "--team-storage-mb", str(QUOTA_MB), "--registration"])
    client = httpx.Client(base_url=server.base, timeout=60)
    yield {"client": client, "server": server, "url": d.url, "storage": tmp / "files",
           "db": ["--db", d.url, "--storage", str(tmp / "files")], "data_root": data_root, **info}
    client.close()
    server.stop()
    d.drop()


def _auth(tok):
    return {"Authorization": f"Bearer {tok}"}


def _cookie(tok):
    return {"Cookie": f"bb_token={tok}"}


def _upload(site, tok, pid, data, name="sub.json"):
    return site["client"].post(f"/api/phases/{pid}/submissions", headers=_auth(tok),
                               files={"file": (name, data, "application/octet-stream")})


def _phase(site, slug, **kw):
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        args = dict(dataset="synth-uav", split="val", task="yaw", data_root=str(site["data_root"]),
                    max_per_day=None, max_failed_per_day=None, gt_public=True)
        args.update(kw)
        return b.add_phase("boats", slug, **args)
    finally:
        b.close()


def _cli(capsys, *args) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = main(["leaderboard", "admin", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


# ---- members -------------------------------------------------------------------------------------

def test_members_have_their_own_tokens_and_the_limits_stay_the_teams(site, capsys):
    c, db = site["client"], site["db"]
    rc, out, _ = _cli(capsys, "add-member", "--team", "alpha", "--name", "Ann", "--email", "ann@alpha.example", *db)
    assert rc == 0
    ann = out.strip().splitlines()[-1]
    assert ann.startswith("bbt_") and ann != site["tokens"]["alpha"]
    owner = site["tokens"]["alpha"]
    pid = _phase(site, "members", max_per_day=2)
    first = _upload(site, owner, pid, yaw_submission(site["data_root"], "val", 5.0, "owner-run"))
    second = _upload(site, ann, pid, yaw_submission(site["data_root"], "val", 6.0, "ann-run"))
    assert first.status_code == 201 and second.status_code == 201
    third = _upload(site, ann, pid, yaw_submission(site["data_root"], "val", 7.0))
    assert third.status_code == 429 and "2 of 2 submissions today" in third.json()["error"]   # the team's limit
    first, second = first.json()["id"], second.json()["id"]
    assert wait_status(c, second, headers=_auth(ann))["member"] == "Ann"
    assert wait_status(c, first, headers=_auth(ann))["member"] == "alpha"       # the owner, named after the team
    # another team sees the public result, but not who of alpha uploaded it
    other = c.get(f"/api/submissions/{second}", headers=_auth(site["tokens"]["bravo"])).json()
    assert other["status"] == "finished" and "member" not in other
    assert "Ann" not in c.get(f"/submissions/{second}", headers=_cookie(site["tokens"]["bravo"])).text
    team_page = c.get("/team", headers=_cookie(ann)).text
    assert re.search(rf'<a href="/submissions/{second}">{second}</a>.*?<td class="member">Ann</td>', team_page, re.S)
    assert 'id="me">Ann<' in team_page and "Invite a member" not in team_page           # not the owner
    assert "Ann" not in c.get("/team", headers=_cookie(site["tokens"]["bravo"])).text
    admin_page = c.get("/admin", headers=_cookie(site["admin"])).text
    assert "Ann &lt;ann@alpha.example&gt;" in admin_page
    # only the owner invites; a member's post is refused
    r = c.post("/team/invite", data={"name": "Eve", "email": "eve@x.example"}, headers=_cookie(ann))
    assert r.status_code == 403 and "only the team" in r.text
    # removing Ann revokes her token at once; the owner's keeps working, her submission stays the team's
    rc, out, _ = _cli(capsys, "remove-member", "--team", "alpha", "--email", "ANN@alpha.example", *db)
    assert rc == 0 and "removed" in out
    assert c.get(f"/api/phases/{pid}/submissions", headers=_auth(ann)).status_code == 401
    mine = c.get(f"/api/phases/{pid}/submissions", headers=_auth(owner))
    assert mine.status_code == 200 and {s["id"] for s in mine.json()} == {first, second}
    assert c.get(f"/api/submissions/{second}", headers=_auth(owner)).json()["member"] == "Ann"
    rc, out, _ = _cli(capsys, "members", "--team", "alpha", *db)
    assert re.search(r"Ann <ann@alpha\.example>: removed", out) and re.search(r"alpha <>: owner", out)
    rc, out, _ = _cli(capsys, "audit", *db)
    assert "cli add-member" in out and "remove-member" in out and "ann@alpha.example" in out


@pytest.mark.parametrize("args, message", [
    (["add-member", "--team", "alpha", "--name", "X", "--email", "not-an-address"], "expected an e-mail address"),
    (["add-member", "--team", "nosuchteam", "--name", "X", "--email", "x@y.example"], "no team"),
    (["add-member", "--team", "alpha", "--name", "", "--email", "x@y.example"], "member name"),
    (["remove-member", "--team", "alpha", "--email", "nobody@x.example"], "no member"),
    (["remove-member", "--team", "bravo", "--member-id", "999999"], "no member"),
])
def test_member_commands_refuse_mistakes_with_one_line(site, capsys, args, message):
    rc, _, err = _cli(capsys, *args, *site["db"])
    assert rc == 2 and err.startswith("error: ") and message in err and len(err.strip().splitlines()) == 1


def test_the_owner_cannot_be_removed_and_an_e_mail_joins_a_team_once(site, capsys):
    db = site["db"]
    rc, _, err = _cli(capsys, "add-team", "Owned", "--contact", "boss@owned.example", "--owner", "Boss", *db)
    assert rc == 0
    rc, out, _ = _cli(capsys, "members", "--team", "Owned", *db)
    assert "Boss <boss@owned.example>: owner" in out
    owner_id = re.search(r"member (\d+) Boss", out).group(1)
    rc, _, err = _cli(capsys, "remove-member", "--team", "Owned", "--member-id", owner_id, *db)
    assert rc == 2 and "owner and cannot be removed" in err
    assert _cli(capsys, "add-member", "--team", "Owned", "--name", "A", "--email", "a@owned.example", *db)[0] == 0
    rc, _, err = _cli(capsys, "add-member", "--team", "Owned", "--name", "A2", "--email", "A@OWNED.example", *db)
    assert rc == 2 and "is a member of this team already" in err


def test_the_team_page_refuses_hostile_input(site):
    c = site["client"]
    owner = _cookie(site["tokens"]["bravo"])
    r = c.post("/team/invite", data={"name": "x", "email": "not an address"}, headers=owner)
    assert r.status_code == 400 and "expected an e-mail address" in r.text
    r = c.post("/team/invite", data={"name": "<script>alert(1)</script>", "email": "s@bravo.example"}, headers=owner)
    assert r.status_code == 200 and "<script>alert" not in r.text and "&lt;script&gt;alert(1)" in r.text
    r = c.post("/team/invite", data={"name": "n" * 101, "email": "long@bravo.example"}, headers=owner)
    assert r.status_code == 400 and "1 to 100 characters" in r.text
    # another team's member, the owner, unknown and out-of-range ids: nothing is removed
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        other = b.members(b.team("alpha").id)[0].id
        me = b.members(b.team("bravo").id)[0]
        for mid, status in ((other, 404), (me.id, 400), (999999, 404), (2**40, 404), ("abc", 404)):
            assert c.post(f"/team/members/{mid}/remove", headers=owner).status_code == status
        assert b.members(b.team("alpha").id)[0].id == other and b.find_member("bravo", me.id).owner
    finally:
        b.close()
    # a member leaves (as EvalAI's participants can); the owner cannot: a team always has its contact
    b = Board(site["url"], site["storage"], migrate=False)
    _, leaver = b.add_member("bravo", "Lee", "lee@bravo.example")
    b.close()
    assert 'id="leave"' in c.get("/team", headers=_cookie(leaver)).text
    assert c.post("/team/leave", headers=_cookie(leaver) | {"Origin": "http://evil.example"}).status_code == 403
    r = c.post("/team/leave", headers=_cookie(leaver))
    assert r.status_code == 303 and 'bb_token=""' in r.headers["set-cookie"]
    assert c.get(f"/api/phases/{site['dev']}/submissions", headers=_auth(leaver)).status_code == 401
    assert c.post("/team/leave", headers=owner).status_code == 400
    assert c.post("/team/invite", data={"name": "x", "email": "x@y.example"}).status_code == 401   # signed out
    assert c.get("/invite/nosuchcode").status_code == 200                 # a page with a button ...
    assert c.post("/invite/nosuchcode").status_code == 404                # ... that gives nothing


def test_the_hosts_page_adds_and_removes_members_and_refuses_hostile_input(site):
    c = site["client"]
    host = _cookie(site["admin"])
    b = Board(site["url"], site["storage"], migrate=False)
    tid = b.add_team("Herons", contact="boss@herons.example", owner="Boss")
    other_tid = b.team("alpha").id
    owner_id = b.members(tid)[0].id
    b.close()

    def add(name, email, team=tid, headers=host):
        return c.post(f"/admin/teams/{team}/members", data={"name": name, "email": email}, headers=headers)

    # a team's owner, a signed-out visitor and a cross-site page cannot use the form
    assert add("Mole", "mole@herons.example", headers=_cookie(site["tokens"]["alpha"])).status_code == 404
    assert add("Mole", "mole@herons.example", headers={}).status_code == 404
    assert add("Mole", "mole@herons.example", headers=host | {"Origin": "http://evil.example"}).status_code == 403
    assert add("Mole", "mole@herons.example", headers=host | {"Sec-Fetch-Site": "cross-site"}).status_code == 403
    # unknown, out-of-range and malformed team ids name nothing
    for bad in (999999, 2**31, 2**40, "abc", "-1", "..%2F1"):
        assert add("Mole", "mole@herons.example", team=bad).status_code == 404, bad
    # bad names and addresses are one line on the page, the form keeps what was typed (escaped)
    r = add("n" * 101, "long@herons.example")
    assert r.status_code == 400 and "team Herons: member name: expected 1 to 100 characters" in r.text
    r = add("x", "not an address")
    assert r.status_code == 400 and "expected an e-mail address" in r.text
    r = add("   ", "blank@herons.example")
    assert r.status_code == 400 and "member name" in r.text
    r = add("<img src=x onerror=alert(1)>", '"><script>alert(2)</script> @herons.example')
    assert r.status_code == 400 and "<script>alert(2)" not in r.text and "<img src=x" not in r.text
    assert "&#34;&gt;&lt;script&gt;" in r.text or "&quot;&gt;&lt;script&gt;" in r.text
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        assert [m.name for m in b.members(tid)] == ["Boss"]                # nothing was added so far
    finally:
        b.close()
    # a hostile but valid name is stored as typed and shown escaped; the token is shown once
    r = add("<script>alert(3)</script>", '"><svg/onload=alert(4)>@herons.example')
    assert r.status_code == 200 and "<script>alert(3)" not in r.text and "&lt;script&gt;alert(3)" in r.text
    assert "<svg/onload" not in r.text and "&lt;svg/onload=alert(4)&gt;@herons.example" in r.text
    token = re.search(r'id="new-token">(bbt_[^<]+)<', r.text).group(1)
    assert c.get(f"/api/phases/{site['dev']}/submissions", headers=_auth(token)).status_code == 200
    assert token not in c.get("/admin", headers=host).text
    r = add("Twice", '"><SVG/onload=alert(4)>@HERONS.example')
    assert r.status_code == 400 and "is a member of this team already" in r.text
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        new = b.find_member("Herons", '"><svg/onload=alert(4)>@herons.example')
        assert new.name == "<script>alert(3)</script>" and not new.owner
        alpha_member = b.members(other_tid)[0].id
    finally:
        b.close()

    def remove(team, member, headers=host):
        return c.post(f"/admin/teams/{team}/members/{member}/remove", headers=headers)

    # the owner stays; another team's member, unknown and hostile ids are 404; nothing is removed
    assert remove(tid, owner_id).status_code == 400
    for team, member in ((tid, alpha_member), (tid, 999999), (tid, 2**40), (tid, "abc"), (999999, new.id)):
        assert remove(team, member).status_code == 404, (team, member)
    assert remove(tid, new.id, headers=_cookie(site["tokens"]["alpha"])).status_code == 404
    assert remove(tid, new.id, headers=host | {"Origin": "http://evil.example"}).status_code == 403
    assert c.get(f"/api/phases/{site['dev']}/submissions", headers=_auth(token)).status_code == 200
    # the host removes the member: their token stops at once; both actions are in the audit log
    assert remove(tid, new.id).status_code == 303
    assert c.get(f"/api/phases/{site['dev']}/submissions", headers=_auth(token)).status_code == 401
    assert remove(tid, new.id).status_code == 404                         # removed once
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        assert [m.name for m in b.members(tid)] == ["Boss"]
        assert alpha_member in [m.id for m in b.members(other_tid)]     # the other team's is untouched
        log = [(r.actor, r.action, r.detail) for r in b.audit_log(20)]
    finally:
        b.close()
    mine = [(actor, action, d["member_id"]) for actor, action, d in log
            if action in ("add-member", "remove-member") and d.get("team") == "Herons"]
    assert all(actor.endswith("(web)") for actor, _, _ in mine)
    assert [(a, m) for _, a, m in mine] == [("remove-member", new.id), ("add-member", new.id)]


def test_registration_names_the_owner(site):
    c = site["client"]

    def register(name, contact, owner=None):
        data = {"name": name, "contact": contact} | ({} if owner is None else {"owner": owner})
        return c.post("/register", data=data)

    for owner, message in ((None, "owner's name: expected 1 to 100 characters"),
                           ("  ", "owner's name: expected 1 to 100 characters"),
                           ("o" * 101, "owner's name: expected 1 to 100 characters")):
        r = register("Terns", "t@terns.example", owner)
        assert r.status_code == 400 and message in html.unescape(r.text) and 'id="token"' not in r.text
    r = register("Terns", "t@terns.example", "<b onmouseover=alert(1)>Ola</b>")
    assert r.status_code == 200 and "<b onmouseover" not in r.text and "&lt;b onmouseover=alert(1)&gt;Ola" in r.text
    token = re.search(r'id="token">(bbt_[^<]+)<', r.text).group(1)
    r = register("Petrels", "p@petrels.example", "Ana Petrel")
    assert r.status_code == 200 and '<b id="owner">Ana Petrel</b>' in r.text
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        assert b.team("Terns") and not b.team("Terns").approved
        owners = [(m.name, m.email) for m in b.members(b.team("Terns").id) if m.owner]
        assert owners == [("<b onmouseover=alert(1)>Ola</b>", "t@terns.example")]
        assert [m.name for m in b.members(b.team("Petrels").id)] == ["Ana Petrel"]
        b.approve_team("Terns")
        who = b.authenticate(token)
        assert who.owner and who.member_name == "<b onmouseover=alert(1)>Ola</b>"
        detail = next(r for r in b.audit_log(20) if r.action == "register").detail
        assert detail["owner"] == "Ana Petrel"
    finally:
        b.close()
    page = c.get("/admin", headers=_cookie(site["admin"])).text
    assert "&lt;b onmouseover=alert(1)&gt;Ola&lt;/b&gt; &lt;t@terns.example&gt; (owner)" in page
    assert "<b onmouseover" not in page
    team = c.get("/team", headers=_cookie(token)).text
    assert '<b id="me">&lt;b onmouseover=alert(1)&gt;Ola&lt;/b&gt;</b>' in team


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_database_of_the_old_schema_keeps_its_tokens_as_the_owners(backend, tmp_path):
    """A database at 0003 (teams with single tokens): after the upgrade each team has one member,
    its owner, who holds the old tokens and the old submissions, and can recover by e-mail."""
    from sqlalchemy import insert

    from boatbench.leaderboard import db, tables

    d = Database(backend, tmp_path)
    try:
        engine = db.make_engine(db.normalize_url(d.url))
        db.upgrade(engine, "0003")
        now = time.time()
        old = {"alpha": "bbt_old-alpha-token", "bravo": "bbt_old-bravo-token"}
        with engine.begin() as c:
            c.execute(insert(tables.challenges).values(id=1, slug="old", title="Old", description="", created_at=now))
            c.execute(insert(tables.phases).values(id=1, challenge_id=1, slug="dev", title="dev", description="",
                                                   dataset="synth-uav", split="val", task="yaw", created_at=now))
            for tid, name in ((1, "alpha"), (2, "bravo")):
                c.execute(insert(tables.teams).values(id=tid, name=name, created_at=now,
                                                      contact=f"{name}@old.example" if tid == 1 else None))
                c.execute(insert(tables.tokens).values(team_id=tid, role="team", token_hash=hash_token(old[name]),
                                                       label="", created_at=now))
                c.execute(insert(tables.submissions).values(
                    id=tid, phase_id=1, team_id=tid, created_at=now, filename="a.json", sha256=f"{tid}" * 64,
                    size=10, kind="json", status="queued"))
        engine.dispose()
        board = Board(d.url, tmp_path / "files")
        try:
            assert db.current_revision(board.engine) == db.head_revision()
            for tid, name in ((1, "alpha"), (2, "bravo")):
                who = board.authenticate(old[name])
                (m,) = board.members(tid)
                assert (who.team_id, who.member_id, who.member_name, who.owner) == (tid, m.id, name, True)
                assert (m.email, m.owner) == ((f"{name}@old.example" if tid == 1 else ""), True)
                assert board.submission(tid).member_name == name
            assert board.recovery_member("alpha")[1].email == "alpha@old.example"
            assert board.recovery_member("bravo") is None          # no e-mail: nothing to mail
            assert board.phase(1).show_per_video is False
            # the old team works as a team of members now
            mid, tok = board.add_member("bravo", "Bea", "bea@bravo.example")
            assert board.authenticate(tok).member_name == "Bea"
            board.remove_member("bravo", mid)
            assert board.authenticate(tok) is None and board.authenticate(old["bravo"]) is not None
        finally:
            board.close()
    finally:
        d.drop()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_recovery_and_invitations_go_to_each_members_own_address(tmp_path, data_root):
    """Against a real SMTP server on loopback (aiosmtpd): a member recovers their own token (the
    others keep theirs), and the owner's invitation is mailed to the new member."""
    aiosmtpd = pytest.importorskip("aiosmtpd.controller")
    got = []

    class Collect:
        async def handle_DATA(self, server, session, envelope):
            got.append((envelope.rcpt_tos, envelope.content.decode()))
            return "250 OK"

    def next_mail() -> tuple[list, str]:
        end = time.monotonic() + 10
        while not got and time.monotonic() < end:
            time.sleep(0.1)
        return got.pop(0)

    smtp = aiosmtpd.Controller(Collect(), hostname="127.0.0.1", port=_free_port())
    smtp.start()
    port = _free_port()
    d = Database("sqlite", tmp_path)
    info = setup_challenge(d.url, tmp_path / "files", data_root)
    b = Board(d.url, tmp_path / "files")
    b.add_team("Crew", contact="skipper@crew.example", owner="Skipper")
    owner = b.issue_token("Crew")
    _, bob = b.add_member("Crew", "Bob", "bob@crew.example")
    b.close()
    server = Server(d.url, tmp_path / "files", workers=0,
                    extra=["--port", str(port), "--smtp-host", "127.0.0.1", "--smtp-port", str(smtp.port),
                           "--smtp-from", "hosts@challenge.example", "--public-url", f"http://127.0.0.1:{port}/"])
    list_url = f"/api/phases/{info['dev']}/submissions"
    try:
        with httpx.Client(base_url=server.base, timeout=30) as c:
            r = c.post("/recover", data={"name": "crew", "email": "nobody@crew.example"})
            assert 'id="sent"' in r.text and got == []                     # same answer, no mail
            r = c.post("/recover", data={"name": "crew", "email": "BOB@crew.example"})
            assert 'id="sent"' in r.text
            to, message = next_mail()
            assert to == ["bob@crew.example"] and "From: hosts@challenge.example" in message
            path = re.search(rf"http://127\.0\.0\.1:{port}(/recover/[A-Za-z0-9_-]+)", message).group(1)
            page = c.post(path).text
            new = re.search(r'<pre id="token">(bbt_[^<]+)</pre>', page).group(1)
            assert "Bob" in page
            assert c.get(list_url, headers=_auth(bob)).status_code == 401       # Bob's old token: revoked
            assert c.get(list_url, headers=_auth(owner)).status_code == 200     # the owner's: untouched
            assert 'id="me">Bob<' in c.get("/team", headers=_cookie(new)).text
            # the owner invites Cleo: the link is mailed to her, not shown on the page
            r = c.post("/team/invite", data={"name": "Cleo", "email": "cleo@crew.example"}, headers=_cookie(owner))
            assert r.status_code == 200 and 'id="invited"' in r.text and "/invite/" not in r.text
            to, message = next_mail()
            assert to == ["cleo@crew.example"] and "Skipper invites you to team 'Crew'" in message
            path = re.search(rf"http://127\.0\.0\.1:{port}(/invite/[A-Za-z0-9_-]+)", message).group(1)
            assert "Join the team" in c.get(path).text                          # opening the link changes nothing
            assert c.post(path, headers={"Origin": "http://evil.example"}).status_code == 403
            cleo = re.search(r'<pre id="token">(bbt_[^<]+)</pre>', c.post(path).text).group(1)
            assert c.post(path).status_code == 404                              # once only
            assert 'id="me">Cleo<' in c.get("/team", headers=_cookie(cleo)).text
            # a cross-site page cannot make the owner invite someone
            r = c.post("/team/invite", data={"name": "Mallory", "email": "m@evil.example"},
                       headers=_cookie(owner) | {"Origin": "http://evil.example"})
            assert r.status_code == 403 and got == []
    finally:
        server.stop()
        smtp.stop()
        d.drop()


# ---- storage quota -------------------------------------------------------------------------------

def _junk(i: int, size: int) -> bytes:
    """JSON the service stores (it starts like a submission) and the scorer refuses."""
    return b'{"junk": "' + bytes([97 + i % 26]) * size + b'", "n": ' + str(i).encode() + b"}"


def _head(site, path: str, token: str, extra: str) -> bytes:
    host = site["server"].base.split("//")[1]
    return (f"POST {path} HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {token}\r\n"
            f"Content-Type: multipart/form-data; boundary=xx\r\n{extra}\r\n").encode()


def test_a_team_cannot_fill_the_store_with_junk_across_phases(site, capsys):
    c = site["client"]
    quota = QUOTA_MB << 20
    rc, out, _ = _cli(capsys, "add-team", "filler", *site["db"])
    rc, out, _ = _cli(capsys, "token", "--team", "filler", *site["db"])
    tok = out.strip()
    pids = [_phase(site, f"fill-{i}", gt_public=False) for i in range(3)]
    accepted, refused = [], None
    for i in range(12):                                    # 300 KB of junk at a time, phase after phase
        data = _junk(i, 300_000)
        r = _upload(site, tok, pids[i % 3], data)
        if r.status_code != 201:
            refused = (i, r)
            break
        accepted.append(r.json()["id"])
    assert refused is not None and len(accepted) == 3      # 3 x 300 KB fit in 1 MiB, a 4th does not
    i, r = refused
    assert r.status_code == 413 and r.json()["error"].startswith("storage quota: your team stores 0.9 MiB of its 1.0 MiB")
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        team_id = b.team("filler").id
        used = b.team_storage(team_id)
        assert used <= quota
        with b.engine.connect() as conn:        # the refused file was not kept
            shas = set(conn.execute(select(submissions.c.sha256).where(submissions.c.team_id == team_id)).scalars())
        assert len(shas) == 3
        assert not list((site["storage"] / "blobs").rglob(".tmp-*"))
    finally:
        b.close()
    # a large Content-Length is refused before the body is read (1 KB sent, then silence)
    started = time.monotonic()
    answer = raw_request(site["server"].base, _head(site, f"/api/phases/{pids[0]}/submissions", tok,
                                                    "Content-Length: 5000000\r\n"), [b"--xx\r\n" + b"a" * 1000])
    assert answer.startswith(b"HTTP/1.1 413") and b"storage quota" in answer and time.monotonic() - started < 10
    # a chunked body (no length) is counted as it arrives and cut off at the room left
    part = (b'--xx\r\nContent-Disposition: form-data; name="file"; filename="a.json"\r\n'
            b"Content-Type: application/json\r\n\r\n{")

    def chunks():
        for piece in [part] + [b" " * 65536] * 12 + [b"}\r\n--xx--\r\n"]:
            yield f"{len(piece):x}\r\n".encode() + piece + b"\r\n"
        yield b"0\r\n\r\n"

    answer = raw_request(site["server"].base, _head(site, f"/api/phases/{pids[1]}/submissions", tok,
                                                    "Transfer-Encoding: chunked\r\n"), chunks())
    assert answer.startswith(b"HTTP/1.1 413") and b"storage quota" in answer, answer[:300]
    # the page's upload form says the same
    r = c.post(f"/phases/{pids[2]}/submit", headers=_cookie(tok),
               files={"file": ("j.json", _junk(50, 200_000), "application/json")})
    assert r.status_code == 413 and "storage quota" in r.text
    assert re.search(r'id="storage">0\.9 MiB stored of the team\S+ 1\.0 MiB quota', c.get("/team", headers=_cookie(tok)).text)
    # other teams keep their own room
    assert _upload(site, site["tokens"]["bravo"], pids[0], _junk(60, 300_000)).status_code == 201
    # the junk fails; once retention deletes the failed files, the room is back
    for sid in accepted:
        assert wait_status(c, sid, headers=_auth(tok))["status"] == "failed"
    assert _cli(capsys, "purge", "--retention-days", "0.000001", *site["db"])[0] == 0
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        assert b.team_storage(team_id) == 0
    finally:
        b.close()
    assert _upload(site, tok, pids[0], _junk(70, 300_000)).status_code == 201
    # the hosts' own submissions for a team are outside its quota
    big = site["storage"].parent / "host.json"
    big.write_bytes(_junk(80, 900_000))
    assert _cli(capsys, "submit", str(pids[0]), "--team", "filler", str(big), *site["db"])[0] == 0


def _junk_of(i: int, total: int) -> bytes:
    """Junk of exactly ``total`` bytes (as :func:`_junk`)."""
    head, tail = b'{"junk": "', b'", "n": ' + str(i).encode() + b"}"
    return head + bytes([97 + i % 26]) * (total - len(head) - len(tail)) + tail


def test_the_quota_is_exact_and_a_file_uploaded_again_counts_again(site, capsys):
    """One rule before and after reading the body: accepted when the team's counted bytes plus the
    upload are at most the quota; every upload counts, the same file again included (each one is
    a submission whose results are stored)."""
    quota = QUOTA_MB << 20
    c = site["client"]
    _cli(capsys, "add-team", "edge", *site["db"])
    tok = _cli(capsys, "token", "--team", "edge", *site["db"])[1].strip()
    pid = _phase(site, "edge", gt_public=False)
    a = _junk_of(1, 400_000)
    assert _upload(site, tok, pid, a).status_code == 201
    over = _junk_of(2, quota - len(a) + 1)                       # one byte over the quota
    r = _upload(site, tok, pid, over)
    assert r.status_code == 413 and "storage quota" in r.json()["error"]
    exact = _junk_of(2, quota - len(a))                          # exactly at the quota
    assert _upload(site, tok, pid, exact).status_code == 201
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        team_id = b.team("edge").id
        assert b.team_storage(team_id) == quota
    finally:
        b.close()
    # full: the same file again is refused like a new one (API, page form, the library)
    for data in (a, _junk_of(3, 100)):
        r = _upload(site, tok, pid, data)
        assert r.status_code == 413 and "your team stores 1.0 MiB of its 1.0 MiB" in r.json()["error"]
    r = c.post(f"/phases/{pid}/submit", headers=_cookie(tok), files={"file": ("again.json", exact, "application/json")})
    assert r.status_code == 413 and "storage quota" in r.text
    b = Board(site["url"], site["storage"], migrate=False)
    try:
        member = b.members(team_id)[0].id
        with pytest.raises(ServiceError, match="storage quota") as exc:
            b.submit(pid, team_id, "lib.json", a, member_id=member, storage_quota=quota)
        assert exc.value.status == 413
        assert b.team_storage(team_id) == quota
        with b.engine.connect() as conn:                         # refused files were not kept
            shas = list(conn.execute(select(submissions.c.sha256).where(submissions.c.team_id == team_id)).scalars())
        assert len(shas) == 2
    finally:
        b.close()


@pytest.mark.parametrize("value", ["0", "-5", "abc", "inf"])
def test_a_wrong_storage_quota_is_one_line(value, capsys, tmp_path):
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["leaderboard", "serve", "--db", f"sqlite:///{tmp_path / 'x.db'}", "--team-storage-mb", value])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--team-storage-mb" in err and "Traceback" not in err


# ---- per-video scores of hidden ground truth -----------------------------------------------------

def _wait_plots(c, sid, admin, timeout=90.0) -> dict:
    end = time.monotonic() + timeout
    while True:
        body = c.get(f"/api/submissions/{sid}", headers=_auth(admin)).json()
        if body["plots"]:
            return body
        assert time.monotonic() < end, f"no plots for submission {sid}"
        time.sleep(0.3)


def test_hidden_ground_truth_shows_teams_aggregates_only(site, capsys):
    c, db = site["client"], site["db"]
    tok = site["tokens"]["bravo"]
    pid = site["test"]                                   # private, ground truth hidden
    sid = _upload(site, tok, pid, yaw_submission(site["data_root"], "test", 12.0, "probe")).json()["id"]
    wait_status(c, sid, headers=_auth(tok))
    host = _wait_plots(c, sid, site["admin"])
    assert host["results"]["per_video"] and "per_video" in host["plots"] and not host["per_video_withheld"]
    assert c.get(f"/submissions/{sid}/plots/per_video.png", headers=_auth(site["admin"])).status_code == 200

    def team_view():
        body = c.get(f"/api/submissions/{sid}", headers=_auth(tok)).json()
        page = c.get(f"/submissions/{sid}", headers=_cookie(tok)).text
        plot = c.get(f"/submissions/{sid}/plots/per_video.png", headers=_auth(tok)).status_code
        return body, page, plot

    body, page, plot = team_view()
    assert body["metrics"]["yaw.median_error"] == pytest.approx(12.0)     # the ranking metrics stay, rounded
    assert "per_video" not in body["results"] and body["per_video_withheld"] is True
    assert body["plots"] == [] and plot == 404                           # guarded: no plot at all
    assert 'id="per-video-withheld"' in page and 'id="per-video"' not in page
    videos = list(host["results"]["per_video"])
    assert not any(v in page or v in json.dumps(body) for v in videos)
    # the hosts may show them during the phase ...
    assert _cli(capsys, "edit-phase", str(pid), "--show-per-video", *db)[0] == 0
    body, page, plot = team_view()
    assert body["results"]["per_video"] == host["results"]["per_video"] and plot == 200 and 'id="per-video"' in page
    assert c.get(f"/api/phases/{pid}").json()["show_per_video"] is True
    assert _cli(capsys, "edit-phase", str(pid), "--hide-per-video", *db)[0] == 0
    assert team_view()[0]["per_video_withheld"] is True
    # ... revealing the board keeps the guard; the final reveal (the phase's reveal rule is
    # "results") shows them to everyone
    assert _cli(capsys, "reveal", str(pid), *db)[0] == 0
    try:
        assert team_view()[0]["per_video_withheld"] is True
        assert _cli(capsys, "reveal", str(pid), "--final", *db)[0] == 0
        body, page, plot = team_view()
        assert body["results"]["per_video"] == host["results"]["per_video"] and plot == 200
        anyone = c.get(f"/api/submissions/{sid}").json()
        assert anyone["results"]["per_video"] and "member" not in anyone
        # with the reveal rule "board" only the ranking becomes public: per-video stays withheld
        assert _cli(capsys, "edit-phase", str(pid), "--reveal", "board", *db)[0] == 0
        assert team_view()[0]["per_video_withheld"] is True
    finally:
        assert _cli(capsys, "edit-phase", str(pid), "--reveal", "results", *db)[0] == 0
        assert _cli(capsys, "reveal", str(pid), "--hide", *db)[0] == 0


# ---- plot backlog --------------------------------------------------------------------------------

def _statuses(board, ids) -> dict:
    with board.engine.connect() as c:
        rows = c.execute(select(submissions.c.id, submissions.c.status, submissions.c.plots)
                         .where(submissions.c.id.in_(ids))).all()
    return {r.id: (r.status, bool(r.plots)) for r in rows}


def _watch_plots(board, ids, ordered, timeout=600.0) -> None:
    """Poll the database until every submission has its plots, asserting ``ordered(snapshot)`` of
    each snapshot (``{id: (status, has plots)}``, read in one statement). What a snapshot must show
    holds at every instant, so a poll slowed by a loaded machine sees less often, never wrongly."""
    end = time.monotonic() + timeout
    while True:
        now = _statuses(board, ids)
        ordered(now)
        if all(has for _, has in now.values()):
            return
        if time.monotonic() > end:
            raise AssertionError(f"not every submission had its plots after {timeout} s: {now}")
        time.sleep(0.05)


def _each_plotted_before_the_next_starts(ids):
    """--max-pending-plots 0: a job is claimed only once the previous result's plots are stored."""
    def check(now):
        for prev, nxt in zip(ids, ids[1:]):
            assert now[nxt][0] == "queued" or now[prev][1], now
    return check


def _all_scored_before_any_plot(ids):
    """The default backlog: three queued jobs are all scored before the first plots are drawn."""
    def check(now):
        if any(has for _, has in now.values()):
            assert all(status == "finished" for status, _ in now.values()), now
    return check


@pytest.mark.parametrize("backlog, ordered", [("0", _each_plotted_before_the_next_starts),
                                              (None, _all_scored_before_any_plot)])
def test_the_plot_backlog_is_a_worker_option(tmp_path, data_root, backlog, ordered):
    """--max-pending-plots 0 draws each result's plots before the next job; the default (8) draws
    them only once the queue is empty, so three queued jobs are all scored first."""
    d = Database("sqlite", tmp_path)
    info = setup_challenge(d.url, tmp_path / "files", data_root)
    b = Board(d.url, tmp_path / "files", migrate=False)
    ids = [b.submit(info["dev"], info["team_ids"]["alpha"], f"s{i}.json",
                    yaw_submission(data_root, "val", float(i)), by_host=True) for i in range(3)]
    extra = ["--hold", "0.5"] + (["--max-pending-plots", backlog] if backlog is not None else [])
    worker = start_worker(d.url, tmp_path / "files", "backlog", *extra)
    try:
        _watch_plots(b, ids, ordered(ids))
    finally:
        worker.terminate()
        worker.wait(30)
        b.close()
        d.drop()


@pytest.mark.parametrize("value", ["-1", "many"])
def test_a_wrong_plot_backlog_is_one_line(value, capsys, tmp_path):
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["leaderboard", "worker", "--db", f"sqlite:///{tmp_path / 'x.db'}", "--max-pending-plots", value])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--max-pending-plots" in err and "Traceback" not in err


# ---- the team page in a browser -------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    with launch_chromium() as b:
        yield b


@pytest.mark.browser
def test_an_owner_invites_and_removes_a_member_in_a_browser(browser, site, tmp_path):
    base = site["server"].base
    c = site["client"]
    b = Board(site["url"], site["storage"], migrate=False)
    b.add_team("Sailors", contact="cap@sailors.example", owner="Captain")
    owner_token = b.issue_token("Sailors")
    b.close()
    owner = browser.new_context().new_page()
    owner.goto(f"{base}/login?next=/team")
    owner.fill("input[name=token]", owner_token)
    owner.click("form button[type=submit]")
    owner.wait_for_url(re.compile(r"/team$"))
    assert owner.locator("#me").inner_text() == "Captain"
    owner.fill("form[action='/team/invite'] input[name=name]", "Dana")
    owner.fill("form[action='/team/invite'] input[name=email]", "dana@sailors.example")
    owner.click("form[action='/team/invite'] button[type=submit]")
    link = owner.locator("#invite-link").inner_text().strip()
    assert re.fullmatch(re.escape(base) + r"/invite/[A-Za-z0-9_-]+", link)
    assert "Dana" in owner.locator("#members").inner_text()
    owner.goto(f"{base}/team")                                    # shown once: not on the page again
    assert owner.locator("#invite-link").count() == 0
    # Dana opens the link in her own browser, joins, and uploads through the phase page
    dana = browser.new_context().new_page()
    dana.goto(link)
    dana.click("#accept")
    dana_token = dana.locator("#token").inner_text().strip()
    assert dana_token.startswith("bbt_") and dana_token != owner_token
    sub = tmp_path / "dana.json"
    sub.write_bytes(yaw_submission(site["data_root"], "val", 3.0, "dana-run"))
    dana.goto(f"{base}/phases/{site['dev']}")
    assert "signed in as" in dana.locator("header").inner_text()
    dana.set_input_files("input[name=file]", str(sub))
    dana.click("form.submit button[type=submit]")
    dana.wait_for_url(re.compile(r"/submissions/\d+$"))
    sub_id = int(dana.url.rsplit("/", 1)[1])
    assert dana.locator("#member").inner_text().strip() == "Dana"
    # the owner sees who uploaded it, and removes Dana
    owner.goto(f"{base}/team")
    row = owner.locator("#team-submissions tbody tr", has_text="dana.json").first.inner_text()
    assert "Dana" in row and str(sub_id) in row
    owner.click("text=remove Dana")
    owner.wait_for_url(re.compile(r"/team$"))
    assert "Dana" not in owner.locator("#members").inner_text()
    assert "Dana" in owner.locator("#team-submissions").inner_text()     # her submission stays the team's
    # Dana's token stops at once: her next visit is signed out, the API refuses it
    dana.goto(f"{base}/team")
    assert "sign in with your team" in dana.content() and dana.locator("#me").count() == 0
    assert c.get(f"/api/phases/{site['dev']}/submissions", headers=_auth(dana_token)).status_code == 401
    rc_log = c.get("/admin?audit=teams", headers=_cookie(site["admin"])).text      # a team's own action
    assert "remove-member" in rc_log and "dana@sailors.example" in rc_log


@pytest.mark.browser
def test_a_host_adds_and_removes_a_member_on_the_hosts_page_in_a_browser(browser, site):
    base = site["server"].base
    c = site["client"]
    b = Board(site["url"], site["storage"], migrate=False)
    tid = b.add_team("Cormorants", contact="lead@cormorants.example", owner="Lead")
    b.close()
    host = browser.new_context().new_page()
    host.goto(f"{base}/login?next=/admin")
    host.fill("input[name=token]", site["admin"])
    host.click("form.submit button[type=submit]")
    host.wait_for_url(re.compile(r"/admin$"))
    row = host.locator(f"#admin-teams tr[data-team='{tid}']")
    assert "Lead <lead@cormorants.example> (owner)" in row.inner_text()
    assert row.locator("button:has-text('remove Lead')").count() == 0          # the owner stays
    row.locator("input[name=name]").fill("Kai <i>")
    row.locator("input[name=email]").fill("kai@cormorants.example")
    row.locator("button:has-text('add member to Cormorants')").click()
    host.wait_for_selector("#new-token")
    token = host.locator("#new-token").inner_text().strip()
    assert token.startswith("bbt_") and "Kai <i> is a member of team Cormorants" in host.locator("#new-member").inner_text()
    assert c.get(f"/api/phases/{site['dev']}/submissions", headers=_auth(token)).status_code == 200
    kai = browser.new_context().new_page()                       # Kai signs in with it
    kai.goto(f"{base}/login?next=/team")
    kai.fill("input[name=token]", token)
    kai.click("form.submit button[type=submit]")
    kai.wait_for_url(re.compile(r"/team$"))
    assert kai.locator("#me").inner_text() == "Kai <i>"
    host.goto(f"{base}/admin")                                   # shown once
    assert host.locator("#new-token").count() == 0
    # a bad address: one line, nothing added
    row = host.locator(f"#admin-teams tr[data-team='{tid}']")
    row.locator("input[name=name]").fill("Bad")
    row.evaluate("r => r.querySelector('input[name=email]').type = 'text'")   # past the browser's own check
    row.locator("input[name=email]").fill("no address")
    row.locator("button:has-text('add member to Cormorants')").click()
    assert "expected an e-mail address" in host.locator("#member-error").inner_text()
    host.goto(f"{base}/admin")
    row = host.locator(f"#admin-teams tr[data-team='{tid}']")
    assert "Bad" not in row.inner_text()
    row.locator("button:has-text('remove Kai <i>')").click()
    host.wait_for_url(re.compile(r"/admin$"))
    assert "Kai" not in host.locator(f"#admin-teams tr[data-team='{tid}']").inner_text()
    audit = host.locator("#audit").inner_text()
    assert re.search(r"\(web\)\s+remove-member\s+.*kai@cormorants\.example", audit)
    assert re.search(r"\(web\)\s+add-member\s+.*kai@cormorants\.example", audit)
    kai.goto(f"{base}/team")                                     # Kai's token stopped at once
    assert kai.locator("#me").count() == 0
    assert c.get(f"/api/phases/{site['dev']}/submissions", headers=_auth(token)).status_code == 401
