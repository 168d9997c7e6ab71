"""The site as a newcomer meets it, in headless Chromium at 1280 px, on a populated site (a dev phase
with public ground truth, a split test phase after its deadline and final reveal, a tracking phase,
teams, a failed upload, a registration awaiting approval; served with registration and a mail server
on loopback): every link and button is visible and readable (WCAG AA contrast, computed in the page),
the way in (register links, what happens next, the approval mail), the Get-started box and its
sample submission that ``boatbench validate`` accepts, closed phases, split test sets, the hosts'
pages and every validation error of a file."""

from __future__ import annotations

import csv
import io
import json
import re
import socket
import subprocess
import sys
import time

import httpx
import pytest

from leaderboard_helpers import (Server, finish_split_phase, launch_chromium, make_data_root, populate_site,
                                 unreadable_controls, wait_scored)

pytestmark = pytest.mark.browser


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def browser():
    with launch_chromium() as b:
        yield b


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    aiosmtpd = pytest.importorskip("aiosmtpd.controller")
    mails = []

    class Collect:
        async def handle_DATA(self, server, session, envelope):
            mails.append((envelope.rcpt_tos, envelope.content.decode()))
            return "250 OK"

    smtp = aiosmtpd.Controller(Collect(), hostname="127.0.0.1", port=_free_port())
    smtp.start()
    tmp = tmp_path_factory.mktemp("site")
    info = populate_site(tmp, make_data_root(tmp_path_factory))
    server = Server(info["url"], info["storage"], workers=1,
                    extra=["--registration", "--no-plots", "--smtp-host", "127.0.0.1", "--smtp-port", str(smtp.port),
                           "--smtp-from", "hosts@challenge.example", "--public-url", "http://challenge.example/"])
    wait_scored(info["url"], info["storage"], timeout=600, plots=False)
    finish_split_phase(info["url"], info["storage"], info["test"])
    client = httpx.Client(base_url=server.base, timeout=60)
    yield {"base": server.base, "client": client, "mails": mails,
           "db": ["--db", info["url"], "--storage", str(info["storage"])], **info}
    client.close()
    server.stop()
    smtp.stop()


def _page(browser, site, token=None):
    page = browser.new_context(viewport={"width": 1280, "height": 800}).new_page()
    if token:
        page.goto(f"{site['base']}/login")
        page.fill("input[name=token]", token)
        page.click("form.submit button[type=submit]")
        page.wait_for_url(re.compile(re.escape(site["base"]) + "/$"))
    return page


def _ids(page, href_prefix="/submissions/"):
    links = page.locator(f"a[href^='{href_prefix}']").evaluate_all("l => l.map(a => a.getAttribute('href'))")
    return sorted({int(h.rsplit("/", 1)[1]) for h in links if re.fullmatch(r"/submissions/\d+", h)})


def test_every_link_and_button_is_visible_and_readable(browser, site):
    """On every page of the populated site, each link and button has a box, is not hidden, and its
    text has a contrast of at least 4.5:1 against the background it is drawn on (WCAG AA)."""
    base = site["base"]
    anon, team, host = (_page(browser, site), _page(browser, site, site["tokens"]["Harbour Lab"]),
                        _page(browser, site, site["tokens"]["admin"]))
    team.goto(f"{base}/phases/{site['dev']}")
    dev_subs = _ids(team)
    team.goto(f"{base}/phases/{site['test']}")
    test_subs = _ids(team)
    pages = [(anon, "/"), (anon, "/challenges/boats"), (anon, f"/phases/{site['dev']}"), (anon, "/login"),
             (anon, "/register"), (anon, f"/phases/{site['test']}"), (anon, f"/phases/{site['tracking']}"),
             (team, f"/phases/{site['dev']}"), (team, f"/phases/{site['test']}"), (team, "/team"),
             (team, f"/submissions/{dev_subs[0]}"), (team, f"/submissions/{max(dev_subs)}"),
             (team, f"/submissions/{test_subs[0]}"), (host, "/admin"), (host, f"/admin/phases/{site['test']}")]
    seen = 0
    for page, path in pages:
        page.goto(base + path)
        assert page.locator("a[href], button").count() > 3, path
        seen += page.locator("a[href], button").count()
        assert unreadable_controls(page) == [], path
    host.goto(f"{base}/admin")
    host.click(f"form[action='/admin/phases/{site['dev']}/rescore'] button")      # the confirmation page
    assert host.locator("#confirm-yes").is_visible() and unreadable_controls(host) == []
    anon.goto(f"{base}/register")
    anon.fill("input[name=name]", "Contrast Crew")
    anon.fill("input[name=owner]", "Cora")
    anon.fill("input[name=contact]", "cora@crew.example")
    anon.click("form.submit button[type=submit]")
    assert anon.locator("#next").is_visible() and unreadable_controls(anon) == []
    assert seen > 150
    # the defect this guards against, shown to the check itself: white text on a white card fails it
    anon.goto(f"{base}/login")
    anon.evaluate("() => document.querySelectorAll('a').forEach(a => a.style.setProperty('color', '#fff', 'important'))")
    assert any(c["ratio"] < 1.1 for c in unreadable_controls(anon))


def test_a_way_in_register_next_steps_and_the_approval_mail(browser, site):
    base = site["base"]
    page = _page(browser, site)
    page.goto(f"{base}/")
    page.click("#register-link")                            # in the navigation
    page.wait_for_url(re.compile(r"/register$"))
    page.goto(f"{base}/login")
    assert page.locator("#login-register").get_attribute("href") == "/register"
    page.goto(f"{base}/register")
    page.fill("input[name=name]", "Tide Team")
    page.fill("input[name=owner]", "Tess")
    page.fill("input[name=contact]", "tess@tide.example")
    page.click("form.submit button[type=submit]")
    steps = page.locator("ol.steps").inner_text()
    assert "approve the team; a mail to tess@tide.example says when" in steps and "Get started" in steps
    host = _page(browser, site, site["tokens"]["admin"])
    host.goto(f"{base}/admin")
    host.click("#pending button:has-text('approve Tide Team')")
    assert "a mail told tess@tide.example" in host.locator("#approved").inner_text()
    end = time.monotonic() + 10
    while not any("tess@tide.example" in to for to, _ in site["mails"]) and time.monotonic() < end:
        time.sleep(0.1)
    to, body = next(m for m in site["mails"] if "tess@tide.example" in m[0])
    assert "The hosts approved team 'Tide Team'" in body and "http://challenge.example/login" in body


@pytest.mark.parametrize("phase", ["dev", "test", "tracking"])
def test_get_started_offers_a_sample_that_validate_accepts(browser, site, phase, tmp_path):
    base, pid = site["base"], site[phase]
    page = _page(browser, site)
    page.goto(f"{base}/phases/{pid}")
    box = page.locator("#get-started").inner_text()
    split = "test" if phase == "test" else "val"
    command = f"boatbench validate --dataset synth-uav --split {split} "
    assert command in page.locator("#validate-command").inner_text()
    task = "tracking" if phase == "tracking" else "yaw"
    assert f"boatbench baseline run --task {task} --method trajectory --dataset synth-uav --split {split}" in box
    assert page.locator("a[href='/schemas/submission.schema.json']").count() == 1
    assert site["client"].get("/schemas/submission.schema.json").json()["$schema"].startswith("https://json-schema")
    href = page.locator("#sample-link").get_attribute("href")
    assert href == f"/phases/{pid}/sample-submission.{'zip' if task == 'tracking' else 'json'}"
    r = site["client"].get(href)
    assert r.status_code == 200
    sample = tmp_path / href.rsplit("/", 1)[1]
    sample.write_bytes(r.content)
    cli = subprocess.run([sys.executable, "-m", "boatbench", "validate", "--dataset", "synth-uav", "--split", split,
                          str(sample), "--data-root", str(site["data"])], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    # the ground truth is offered where it is public, and nowhere else
    if phase == "dev":
        gt = site["client"].get(page.locator("#gt-link").get_attribute("href"))
        assert gt.content == (site["data"] / "synth-uav" / "annotations" / "instances_val.json").read_bytes()
    else:
        assert page.locator("#gt-link").count() == 0
        assert site["client"].get(f"/phases/{pid}/ground-truth").status_code == 404


def test_phases_say_where_they_stand(browser, site):
    base = site["base"]
    team = _page(browser, site, site["tokens"]["Harbour Lab"])
    team.goto(f"{base}/phases/{site['dev']}")
    assert re.search(r"closes \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC \(in 3 d [34] h\)", team.locator("#closes").inner_text())
    assert team.locator("form[action$='/submit']").count() == 1
    team.goto(f"{base}/phases/{site['test']}")                 # closed an hour ago
    assert re.search(r"closed on .* UTC \(1 h( \d+ min)? ago\)", team.locator("#closes").inner_text())
    assert team.locator("form[action$='/submit']").count() == 0
    closed = team.locator("#closed").inner_text()
    assert "takes no more uploads" in closed and "choice of the ranked submission is final" in closed
    ranked = team.locator("#final-choice").get_attribute("href")
    team.goto(base + ranked)
    assert team.locator("#selected").inner_text().startswith("yes, final")
    assert team.locator("#selected button").count() == 0          # no "rank this submission" after the deadline


def test_split_test_sets_read_plainly(browser, site):
    base = site["base"]
    team = _page(browser, site, site["tokens"]["Harbour Lab"])
    team.goto(f"{base}/phases/{site['test']}")
    assert "(1 of 2 videos)" in team.locator("#part").inner_text()
    assert "private part" in team.locator("#board-part").inner_text()
    rows = [r.split("\t") for r in team.locator("#shakeup tbody tr").all_inner_texts()]
    kiel = next(r for r in rows if r[0] == "Kiel Vision")
    assert kiel[2:] == ["2", "0.00", "1", "100.00", "+1"]   # public: 35 deg off; private: 3 deg off
    assert "rest on 1 video (the private part)" in team.locator("#few-videos").inner_text()
    team.goto(base + team.locator("#final-choice").get_attribute("href"))
    assert "public part of the test set: 1 of 2 videos" in team.locator("#metrics-part").inner_text()
    meanings = team.locator("#private-metrics tbody tr td:nth-child(4)").all_inner_texts()
    assert all(m.strip() for m in meanings) and "100 * #(err <= 30) / n" in meanings[0]
    assert [r.split("\t")[:2] for r in team.locator("#per-video tbody tr").all_inner_texts()] == [
        ["uav-test-000", "public"], ["uav-test-001", "private"]]
    table = list(csv.DictReader(io.StringIO(site["client"].get(f"/phases/{site['test']}/leaderboard.csv").text)))
    assert {r["part"] for r in table} == {"private"} and table[0]["team"] == "Kiel Vision"


def test_texts_are_markdown_and_the_board_fits(browser, site):
    base = site["base"]
    page = _page(browser, site)
    page.goto(f"{base}/phases/{site['dev']}")
    assert page.locator("#description strong").inner_text() == "yaw"
    assert page.locator("#description code").inner_text() == "acc30"
    assert page.locator("#description a").get_attribute("rel") == "nofollow noopener"
    width = page.evaluate("() => { const s = document.querySelector('table.board').parentElement;"
                          " return [s.scrollWidth, s.clientWidth, getComputedStyle(s).overflowX]; }")
    assert width[0] <= width[1], f"the board is {width[0]} px wide in {width[1]} px at 1280"
    team = _page(browser, site, site["tokens"]["Harbour Lab"])
    team.goto(f"{base}/submissions/{_ids(page)[0]}")
    assert team.locator("#metrics code").count() >= 2 and "`" not in team.locator("#metrics").inner_text()
    # hostile Markdown: raw HTML is text, javascript: links are not links
    from boatbench.leaderboard.service import Board

    b = Board(site["url"], site["storage"], migrate=False)
    b.create_challenge("hostile", "Hostile", '<img src=x onerror="alert(1)"> [click](javascript:alert(1)) <script>x</script>')
    b.close()
    page.goto(f"{base}/challenges/hostile")
    lead = page.locator(".lead")
    assert lead.locator("img, script, a").count() == 0 and "<img src=x" in lead.inner_text()


def test_every_validation_error_is_listed(browser, site, tmp_path):
    """The failed upload has 25 problems: the page lists what ``boatbench validate`` prints, the
    first 20 and "... and 5 more problems"."""
    team = _page(browser, site, site["tokens"]["Harbour Lab"])
    team.goto(f"{site['base']}/phases/{site['dev']}")
    failed = max(_ids(team))
    team.goto(f"{site['base']}/submissions/{failed}")
    shown = team.locator("#errors").inner_text().strip().splitlines()
    sub = tmp_path / "broken.json"
    sub.write_bytes(team.request.get(f"{site['base']}/submissions/{failed}/file").body())
    cli = subprocess.run([sys.executable, "-m", "boatbench", "validate", sub.name, "--data-root", str(site["data"])],
                         cwd=tmp_path, capture_output=True, text=True)
    assert cli.returncode == 2 and shown == cli.stderr.strip().splitlines()
    assert len(shown) == 21 and shown[-1] == "error: ... and 5 more problems"


def test_the_hosts_pages_and_commands(browser, site, capsys):
    from boatbench.cli import main

    base, c = site["base"], site["client"]
    admin = {"Authorization": f"Bearer {site['tokens']['admin']}"}
    assert c.get("/admin", headers=admin).status_code == 200                     # a Bearer admin token
    assert c.get("/admin", headers={"Authorization": f"Bearer {site['tokens']['Harbour Lab']}"}).status_code == 404
    assert c.get(f"/admin/phases/{site['dev']}", headers=admin).status_code == 200
    host = _page(browser, site, site["tokens"]["admin"])
    host.goto(f"{base}/admin/phases/{site['dev']}")
    assert host.locator("#phase-submissions tbody tr").count() == 4             # its submissions, failed one too
    host.fill("input[name=closes_at]", "2031-01-02T03:04:05Z")
    host.fill("input[name=max_per_day]", "")
    host.click("#edit-phase button[type=submit]")
    assert "closes_at 2031-01-02T03:04:05Z" in host.locator("#edited").inner_text()
    assert "max_per_day none" in host.locator("#edited").inner_text()
    ph = c.get(f"/api/phases/{site['dev']}").json()
    assert ph["closes_at"] == "2031-01-02 03:04:05 UTC" and ph["max_per_day"] is None
    host.fill("input[name=closes_at]", "next tuesday")
    host.click("#edit-phase button[type=submit]")
    assert "expected an ISO 8601 time" in host.locator("#edit-error").inner_text()
    # final and rescore ask first; nothing happens until the hosts confirm
    host.goto(f"{base}/admin")
    host.click(f"form[action='/admin/phases/{site['dev']}/final'] button")
    assert "Rank the phase on the private part" in host.locator("#confirm").inner_text()
    assert c.get(f"/api/phases/{site['dev']}").json()["final"] is False
    host.goto(f"{base}/admin")
    audit = host.locator("#audit").inner_text()
    assert "edit-phase" in audit and "closes_at 2031-01-02T03:04:05Z" in audit
    capsys.readouterr()
    assert main(["leaderboard", "admin", "audit", *site["db"]]) == 0
    assert "edit-phase: phase 1, closes_at 2031-01-02T03:04:05Z, max_per_day none" in capsys.readouterr().out
