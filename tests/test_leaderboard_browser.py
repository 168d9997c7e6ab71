"""The pages in headless Chromium (Debian's /usr/bin/chromium through playwright; no download):
upload through the form, follow the status, read the leaderboard, see a bad file's errors."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from leaderboard_helpers import (BACKENDS, Database, Server, bad_submission, launch_chromium, make_data_root, setup_challenge,
                                 yaw_submission)

pytestmark = pytest.mark.browser
@pytest.fixture(scope="module")
def browser():
    with launch_chromium() as b:
        yield b


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


@pytest.fixture(scope="module", params=BACKENDS)
def site(request, tmp_path_factory, data_root):
    tmp = tmp_path_factory.mktemp(f"web-{request.param}")
    d = Database(request.param, tmp)
    info = setup_challenge(d.url, tmp / "files", data_root)
    server = Server(d.url, tmp / "files", workers=1)
    yield {"server": server, "base": server.base, "url": d.url, "storage": tmp / "files", **info}
    server.stop()
    d.drop()


def _wait_final(page, timeout_s=60):
    """The page refreshes itself while queued/running; wait for the final status."""
    page.wait_for_function("() => ['finished','failed'].includes("
                           "(document.querySelector('#status')||{}).textContent?.trim().toLowerCase())",
                           timeout=timeout_s * 1000, polling=500)
    return page.locator("#status").inner_text().strip().lower()


def test_upload_through_the_form_then_status_and_leaderboard(browser, site, data_root, tmp_path):
    sub = tmp_path / "my_run.json"
    sub.write_bytes(yaw_submission(data_root, "val", 20.0, "form-method"))
    ctx = browser.new_context()
    page = ctx.new_page()
    page.goto(f"{site['base']}/phases/{site['dev']}")
    assert "No scored submissions yet" in page.content() or page.locator("table.board").count() == 1
    page.fill("input[name=token]", site["tokens"]["alpha"])
    page.set_input_files("input[name=file]", str(sub))
    page.click("form.submit button[type=submit]")
    page.wait_for_url(re.compile(r"/submissions/\d+$"))
    assert page.locator("#status").inner_text().strip().lower() in ("queued", "running", "finished")
    assert _wait_final(page) == "finished"
    assert "my_run.json" in page.content()
    metrics = page.locator("#metrics").inner_text()
    assert re.search(r"yaw\.acc30\s+100\.00", metrics) and re.search(r"yaw\.median_error\s+20\.00", metrics)
    # the temporal diagnostics of every yaw result, each with its interval (all boxes right: no wrong pair)
    assert re.search(r"yaw\.consensus_ceiling\s+100\.00\s+\[100\.00, 100\.00\]", metrics)
    assert "yaw.persistence" in metrics and "yaw.mostly_wrong_tracks" in metrics
    assert page.locator("#per-video tbody tr").count() == 2
    # the cookie keeps the team signed in: the phase page lists its submissions and the leaderboard its entry
    page.goto(f"{site['base']}/phases/{site['dev']}")
    assert "signed in as" in page.locator("header").inner_text()
    row = page.locator("table.board tbody tr").first.inner_text()
    assert "alpha" in row and "form-method" in row and "100.00" in row
    # another browser (no cookie) sees the public leaderboard but not the team's submission list
    other = browser.new_context().new_page()
    other.goto(f"{site['base']}/phases/{site['dev']}")
    assert "alpha" in other.locator("table.board").inner_text()
    assert "Your submissions" not in other.content()
    ctx.close()


def test_bad_file_shows_the_validate_errors(browser, site, data_root, tmp_path):
    (tmp_path / "broken.json").write_bytes(bad_submission(data_root))
    page = browser.new_context().new_page()
    page.goto(f"{site['base']}/phases/{site['dev']}")
    page.fill("input[name=token]", site["tokens"]["bravo"])
    page.set_input_files("input[name=file]", str(tmp_path / "broken.json"))
    page.click("form.submit button[type=submit]")
    page.wait_for_url(re.compile(r"/submissions/\d+$"))
    assert _wait_final(page) == "failed"
    shown = page.locator("#errors").inner_text().strip().splitlines()
    cli = subprocess.run([sys.executable, "-m", "boatbench", "validate", "broken.json", "--data-root", str(data_root)],
                         cwd=tmp_path, capture_output=True, text=True)
    assert cli.returncode == 2 and shown == cli.stderr.strip().splitlines()


def test_wrong_token_and_private_phase(browser, site, data_root, tmp_path):
    (tmp_path / "t.json").write_bytes(yaw_submission(data_root, "test", 0.0, "exact"))
    page = browser.new_context().new_page()
    page.goto(f"{site['base']}/phases/{site['test']}")
    assert "private until the hosts reveal" in page.content()
    page.fill("input[name=token]", "bbt_not-a-token")
    page.set_input_files("input[name=file]", str(tmp_path / "t.json"))
    page.click("form.submit button[type=submit]")
    assert "unknown or revoked token" in page.locator(".alert").inner_text()
    # signed in through the sign-in page, the team uploads without retyping the token
    page.goto(f"{site['base']}/login?next=/phases/{site['test']}")
    page.fill("input[name=token]", site["tokens"]["bravo"])
    page.click("form.submit button[type=submit]")
    page.wait_for_url(re.compile(rf"/phases/{site['test']}$"))
    page.set_input_files("input[name=file]", str(tmp_path / "t.json"))
    page.click("form.submit button[type=submit]")
    page.wait_for_url(re.compile(r"/submissions/\d+$"))
    assert _wait_final(page) == "finished"
    assert re.search(r"yaw\.acc30\s+100\.00", page.locator("#metrics").inner_text())
    page.goto(f"{site['base']}/phases/{site['test']}")
    assert page.locator("table.board").count() == 0     # still private for everyone but the hosts


class AttackerSite:
    """Another site (http://localhost:PORT, a different site from 127.0.0.1) serving one page."""

    def __init__(self, html: str):
        import http.server
        import threading

        page = html.encode()

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(page)))
                self.end_headers()
                self.wfile.write(page)

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://localhost:{self.httpd.server_address[1]}/"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()


def _auto_post(action: str, fields: dict, file_field: bool = False) -> str:
    inputs = "".join(f'<input type="hidden" name="{k}" value="{v}">' for k, v in fields.items())
    attach = ""
    if file_field:       # a file put into the form by script, as a hostile page can
        inputs += '<input type="file" name="file" id="f">'
        attach = ("const dt = new DataTransfer(); dt.items.add(new File(['{\"x\": 1}'], 'planted.json', "
                  "{type: 'application/json'})); document.getElementById('f').files = dt.files;")
    enctype = ' enctype="multipart/form-data"' if file_field else ""
    return (f'<!doctype html><html><body><form id="x" method="post" action="{action}"{enctype}>{inputs}</form>'
            f"<script>{attach} document.getElementById('x').submit();</script></body></html>")


def test_a_cross_site_page_cannot_sign_the_visitor_in_or_out(browser, site, data_root):
    base = site["base"]
    ctx = browser.new_context()
    page = ctx.new_page()
    page.goto(f"{base}/login?next=/phases/{site['dev']}")
    page.fill("input[name=token]", site["tokens"]["alpha"])
    page.click("form.submit button[type=submit]")
    page.wait_for_url(re.compile(rf"/phases/{site['dev']}$"))

    def signed_in_token():
        return {c["name"]: c["value"] for c in ctx.cookies(base)}.get("bb_token")

    assert signed_in_token() == site["tokens"]["alpha"]
    attacks = [
        _auto_post(f"{base}/login", {"token": site["tokens"]["bravo"], "next": "/"}),               # login CSRF
        _auto_post(f"{base}/phases/{site['dev']}/submit", {"token": site["tokens"]["bravo"]}, True),  # via upload
        _auto_post(f"{base}/logout", {}),                                                             # logout CSRF
    ]
    for html in attacks:
        evil = AttackerSite(html)
        try:
            with page.expect_navigation(url=re.compile(re.escape(base))):
                page.goto(evil.url)
            assert "cross-site form posts are refused" in page.content()
            assert signed_in_token() == site["tokens"]["alpha"]      # still alpha, never bravo
        finally:
            evil.close()
    page.goto(f"{base}/phases/{site['dev']}")
    assert "signed in as alpha" in page.locator("header").inner_text()
    from boatbench.leaderboard.service import Board

    b = Board(site["url"], site["storage"], migrate=False)
    assert "planted.json" not in {s.filename for s in b.submissions()}   # no upload was made
    b.close()
    ctx.close()


@pytest.fixture(scope="module")
def open_site(tmp_path_factory, data_root):
    """A site where teams register themselves (SQLite; the hosts' CLI on the same database)."""
    tmp = tmp_path_factory.mktemp("challenge")
    d = Database("sqlite", tmp)
    info = setup_challenge(d.url, tmp / "files", data_root)
    server = Server(d.url, tmp / "files", workers=1, extra=["--registration", "--no-plots"])
    yield {"base": server.base, "db": ["--db", d.url, "--storage", str(tmp / "files")], **info}
    server.stop()
    d.drop()


def test_a_whole_challenge(browser, open_site, data_root, tmp_path, capsys):
    """Host creates a phase with a deadline and a split test set; a team registers, is approved,
    its owner invites a member, who joins by the link and uploads; the team sees its public-part
    score only (rounded ranking metrics: hidden ground truth); the deadline passes; the host
    reveals the final ranking, which shows the private part's scores."""
    import json
    import time

    from boatbench.cli import main

    base, db = open_site["base"], open_site["db"]
    closes = time.time() + 45
    assert main(["leaderboard", "admin", "add-phase", "boats", "final", "--dataset", "synth-uav", "--split", "test",
                 "--task", "yaw", "--private", "--data-root", str(data_root), "--private-videos", "uav-test-001",
                 "--closes", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(closes)), *db]) == 0
    pid = int(re.search(r"\(id (\d+)\)", capsys.readouterr().out).group(1))
    team = browser.new_context().new_page()
    team.goto(f"{base}/register")
    team.fill("input[name=name]", "Harbour Lab")
    team.fill("input[name=owner]", "Mara Quay")
    team.fill("input[name=contact]", "lab@harbour.example")
    team.click("form.submit button[type=submit]")
    assert team.locator("#owner").inner_text() == "Mara Quay"
    token = team.locator("#token").inner_text().strip()
    assert token.startswith("bbt_")
    team.goto(f"{base}/login?next=/phases/{pid}")
    team.fill("input[name=token]", token)
    team.click("form.submit button[type=submit]")
    assert "awaits the hosts' approval" in team.locator(".alert").inner_text()
    host = browser.new_context().new_page()
    host.goto(f"{base}/login?next=/admin")
    host.fill("input[name=token]", open_site["admin"])
    host.click("form.submit button[type=submit]")
    host.wait_for_url(re.compile(r"/admin$"))
    host.click("#pending button:has-text('approve Harbour Lab')")
    host.wait_for_url(re.compile(r"/admin$"))
    assert host.locator("#pending").count() == 0
    assert "Mara Quay <lab@harbour.example> (owner)" in host.locator("#admin-teams").inner_text()
    team.goto(f"{base}/login?next=/phases/{pid}")
    team.fill("input[name=token]", token)
    team.click("form.submit button[type=submit]")
    team.wait_for_url(re.compile(rf"/phases/{pid}$"))
    # the owner invites a member (no mail server here: the link is shown once), who joins by it
    team.goto(f"{base}/team")
    team.fill("form[action='/team/invite'] input[name=name]", "Nils Dock")
    team.fill("form[action='/team/invite'] input[name=email]", "nils@harbour.example")
    team.click("form[action='/team/invite'] button[type=submit]")
    link = team.locator("#invite-link").inner_text().strip()
    member = browser.new_context().new_page()
    member.goto(link)
    member.click("#accept")
    assert member.locator("#token").inner_text().startswith("bbt_")       # and signed in with it
    team = member                                                          # Nils uploads for the team
    team.goto(f"{base}/phases/{pid}")
    assert "closes " in team.locator("#window").inner_text()
    ann = json.loads((data_root / "synth-uav" / "annotations" / "instances_test.json").read_text())
    names = {v["id"]: v["name"] for v in ann["videos"]}
    video = {im["id"]: names[im["video_id"]] for im in ann["images"]}
    offsets = {"uav-test-000": 0.0, "uav-test-001": 40.0}     # exact on the public part, 40 deg off on the private
    preds = [{"annotation_id": a["id"], "yaw": (a["yaw"] + offsets[video[a["image_id"]]]) % 360}
             for a in ann["annotations"] if a.get("yaw") is not None and not a.get("ignore")]
    (tmp_path / "final.json").write_text(json.dumps({"dataset": "synth-uav", "split": "test", "task": "yaw",
                                                     "method": {"name": "harbour"}, "predictions": preds}))
    team.set_input_files("input[name=file]", str(tmp_path / "final.json"))
    team.click("form.submit button[type=submit]")
    team.wait_for_url(re.compile(r"/submissions/\d+$"))
    result_url = team.url
    assert _wait_final(team) == "finished"
    assert re.search(r"yaw\.acc30\s+100\.00", team.locator("#metrics").inner_text())   # the public part
    assert "mean_error" not in team.locator("#metrics").inner_text()                   # the guard
    assert "rounded to 1 decimal," in team.locator("#scores-guarded").inner_text()
    assert team.locator("#private-metrics").count() == 0 and team.locator("#member").inner_text() == "Nils Dock"
    team.goto(f"{base}/phases/{pid}")
    assert team.locator("table.board").count() == 0 and "public part of the test set" in team.content()
    time.sleep(max(closes - time.time() + 0.5, 0))                                      # the deadline passes
    team.goto(f"{base}/phases/{pid}")
    assert "closed on" in team.locator("#closed").inner_text() and team.locator("input[name=file]").count() == 0
    late = team.request.post(f"{base}/phases/{pid}/submit", multipart={"file": {
        "name": "final.json", "mimeType": "application/json", "buffer": (tmp_path / "final.json").read_bytes()}})
    assert late.status == 403 and "this phase closed at" in late.text()
    host.goto(f"{base}/admin")
    host.click(f"form[action='/admin/phases/{pid}/final'] button")
    assert "Rank the phase on the private part" in host.locator("#confirm").inner_text()   # it asks first
    host.click("#confirm-yes")
    host.wait_for_url(re.compile(r"/admin$"))
    assert re.search(r"\(web\)\s+final", host.locator("#audit").inner_text())
    team.goto(f"{base}/phases/{pid}")
    row = team.locator("table.board tbody tr").first.inner_text()
    assert "Harbour Lab" in row and "0.00" in row and "40.00" in row                     # the private part decides
    assert "final: ranked on the private part" in team.content()
    team.goto(result_url)
    assert re.search(r"yaw\.median_error\s+40\.00", team.locator("#private-metrics").inner_text())
