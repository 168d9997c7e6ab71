"""Screenshots of the leaderboard pages for docs/leaderboard.md (docs/img/leaderboard_*.png).

Usage: start a demo server (``boatbench leaderboard serve --demo --port 0``), then
``python scripts/leaderboard_screenshots.py URL TEAM_TOKEN GOOD.json BAD.json``. Uses Debian's
chromium through the playwright package (no browser download).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
OUT = Path(__file__).resolve().parents[1] / "docs" / "img"


def wait_done(page, timeout=60):
    end = time.time() + timeout
    while time.time() < end:
        if page.locator("#status").inner_text().strip().lower() in ("finished", "failed"):
            return
        time.sleep(1)
        page.reload()


def main(url: str, token: str, good: str, bad: str, phase: int = 1) -> None:
    url = url.rstrip("/")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(f"{url}/phases/{phase}")
        page.fill("input[name=token]", token)
        page.set_input_files("input[name=file]", good)
        page.click("form.submit button")
        wait_done(page)
        for _ in range(60):                      # the plots follow the result
            if page.locator("img.plot").count():
                break
            time.sleep(1)
            page.reload()
        page.wait_for_load_state("networkidle")
        page.screenshot(path=str(OUT / "leaderboard_result.png"), full_page=True)
        page.goto(f"{url}/phases/{phase}")
        page.set_input_files("input[name=file]", bad)
        page.click("form.submit button")
        wait_done(page)
        page.screenshot(path=str(OUT / "leaderboard_failed.png"), full_page=True)
        page.goto(f"{url}/phases/{phase}")
        page.screenshot(path=str(OUT / "leaderboard_phase.png"), full_page=True)
        page.goto(f"{url}/")
        page.screenshot(path=str(OUT / "leaderboard_index.png"), full_page=True)
        browser.close()


if __name__ == "__main__":
    main(*sys.argv[1:5], *(int(a) for a in sys.argv[5:6]))
