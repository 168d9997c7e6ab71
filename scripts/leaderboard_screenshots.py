"""Screenshots of every leaderboard page for docs/leaderboard.md (docs/img/leaderboard_*.png).

Usage: ``python scripts/leaderboard_screenshots.py [--prefix P] [--jpeg]``. The script builds a
populated site of its own in a temporary folder (the small synthetic benchmark; a challenge with
a dev phase on val with public ground truth and a split test phase, teams, a registered team
awaiting approval, finished and failed submissions, the final reveal), serves it with
``boatbench leaderboard serve --registration`` and takes one full-page picture of each page at
1280 px in Debian's chromium through the playwright package (no browser download). Pictures are
named ``leaderboard_<P><page>.png`` (``.jpg`` with ``--jpeg``).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from leaderboard_helpers import finish_split_phase, populate_site, unreadable_controls, wait_scored  # noqa: E402

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
OUT = Path(__file__).resolve().parents[1] / "docs" / "img"


def start_server(site: dict) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "boatbench", "leaderboard", "serve", "--db", site["url"],
                             "--storage", str(site["storage"]), "--port", "0", "--workers", "1",
                             "--registration"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:
        m = re.search(r"serving at (http://127\.0\.0\.1:\d+)/", line)
        if m:
            return proc, m.group(1)
    raise SystemExit("the server did not start")


def shoot(page, name: str, prefix: str, ext: str, url: str | None = None) -> None:
    """A full-page picture (of ``url``, else of the page as it is); prints its path and the page's
    unreadable controls (tests/leaderboard_helpers.py)."""
    if url is not None:
        page.goto(url)
    page.wait_for_load_state("networkidle")
    path = OUT / f"leaderboard_{prefix}{name}.{ext}"
    page.screenshot(path=str(path), full_page=True, **({"type": "jpeg", "quality": 70} if ext == "jpg" else {}))
    bad = unreadable_controls(page)
    print(f"{path.name}: {len(bad)} unreadable controls" + "".join(f"\n  {c}" for c in bad))


def sign_in(page, base: str, token: str, to: str) -> None:
    page.goto(f"{base}/login?next={to}")
    page.fill("input[name=token]", token)
    page.click("form.submit button[type=submit]")
    page.wait_for_url(re.compile(re.escape(to) + "$"))


def submission_links(page) -> list[int]:
    """The ids of the submissions a page links to, in order."""
    links = page.locator("a[href^='/submissions/']").evaluate_all("l => l.map(a => a.getAttribute('href'))")
    return sorted({int(h.split("/")[-1]) for h in links if re.fullmatch(r"/submissions/\d+", h)})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prefix", default="", help="prefix of the picture names (for instance before_)")
    ap.add_argument("--jpeg", action="store_true", help="JPEG (quality 70) instead of PNG")
    args = ap.parse_args()
    ext = "jpg" if args.jpeg else "png"
    with tempfile.TemporaryDirectory() as tmp:
        site = populate_site(Path(tmp))
        proc, base = start_server(site)
        try:
            wait_scored(site["url"], site["storage"])
            finish_split_phase(site["url"], site["storage"], site["test"])
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
                anon = browser.new_page(viewport={"width": 1280, "height": 800})
                for name, path in (("index", "/"), ("login", "/login"), ("register", "/register")):
                    shoot(anon, name, args.prefix, ext, base + path)
                anon.fill("input[name=name]", "Sea Gulls")
                anon.fill("input[name=owner]", "Gina Gull")
                anon.fill("input[name=contact]", "gina@gulls.example")
                anon.click("form.submit button[type=submit]")
                shoot(anon, "registered", args.prefix, ext)
                team = browser.new_page(viewport={"width": 1280, "height": 800})
                sign_in(team, base, site["tokens"]["Harbour Lab"], f"/phases/{site['dev']}")
                shoot(team, "phase", args.prefix, ext)
                dev_subs = submission_links(team)
                shoot(team, "phase_final", args.prefix, ext, f"{base}/phases/{site['test']}")
                test_subs = submission_links(team)
                for name, path in (("result", f"/submissions/{dev_subs[0]}"), ("failed", f"/submissions/{max(dev_subs)}"),
                                   ("result_final", f"/submissions/{test_subs[0]}"), ("team", "/team")):
                    shoot(team, name, args.prefix, ext, base + path)
                host = browser.new_page(viewport={"width": 1280, "height": 800})
                sign_in(host, base, site["tokens"]["admin"], "/admin")
                shoot(host, "admin", args.prefix, ext)
                if not args.prefix.startswith("before"):
                    shoot(host, "admin_phase", args.prefix, ext, f"{base}/admin/phases/{site['test']}")
                browser.close()
        finally:
            proc.terminate()
            proc.wait(20)


if __name__ == "__main__":
    main()
