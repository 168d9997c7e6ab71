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
from leaderboard_helpers import unreadable_controls  # noqa: E402

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
OUT = Path(__file__).resolve().parents[1] / "docs" / "img"
DESCRIPTION = ("Estimate the **yaw** of every boat box. Ranked by `acc30`; see "
               "[the metrics](https://example.org/metrics).")


def submission(data_root: Path, split: str, offsets: dict[str, float], name: str) -> bytes:
    """Every labelled box at truth + the video's offset (degrees)."""
    ann = json.loads((data_root / "synth-uav" / "annotations" / f"instances_{split}.json").read_text())
    names = {v["id"]: v["name"] for v in ann["videos"]}
    video = {im["id"]: names[im["video_id"]] for im in ann["images"]}
    preds = [{"annotation_id": a["id"], "yaw": (a["yaw"] + offsets.get(video[a["image_id"]], 0.0)) % 360}
             for a in ann["annotations"] if a.get("yaw") is not None and not a.get("ignore")]
    return json.dumps({"dataset": "synth-uav", "split": split, "task": "yaw", "method": {"name": name},
                       "predictions": preds}).encode()


def populate(root: Path) -> dict:
    """The data, the database and the files of a site in the middle of a challenge."""
    from boatbench.leaderboard.service import Board
    from boatbench.synth import write_benchmark

    data = root / "data"
    write_benchmark(data, preset="small", seed=0, datasets=("synth-uav",), workers=1)
    url, storage = f"sqlite:///{root / 'lb.db'}", root / "files"
    b = Board(url, storage)
    b.create_challenge("boats", "Boat yaw from UAVs", DESCRIPTION)
    dev = b.add_phase("boats", "dev", title="Development", description=DESCRIPTION, dataset="synth-uav",
                      split="val", task="yaw", gt_public=True, data_root=str(data), max_per_day=5,
                      closes_at=time.time() + 3 * 86400 + 4 * 3600)
    test = b.add_phase("boats", "test", title="Final test", dataset="synth-uav", split="test", task="yaw",
                       public=False, data_root=str(data), private_videos=["uav-test-001"], max_per_day=2)
    for name in ("Harbour Lab", "Kiel Vision"):
        b.add_team(name, contact=f"owner@{name.split()[0].lower()}.example", owner=f"{name.split()[0]} Owner")
    b.add_member("Harbour Lab", "Ben Keel", "ben@harbour.example")
    b.add_team("boatbench baselines", baseline=True)
    b.register_team("Night Owls", "owls@night.example", "Olga Owl")
    tokens = {"Harbour Lab": b.issue_token("Harbour Lab"), "admin": b.issue_token(admin=True)}
    runs = [("Harbour Lab", {"uav-val-000": 8.0, "uav-val-001": 20.0}, {"uav-test-000": 5.0, "uav-test-001": 40.0},
             "harbour-net"),
            ("Kiel Vision", {"uav-val-000": 25.0, "uav-val-001": 35.0}, {"uav-test-000": 30.0, "uav-test-001": 3.0},
             "kiel-pdf"),
            ("boatbench baselines", {"uav-val-000": 50.0, "uav-val-001": 70.0},
             {"uav-test-000": 45.0, "uav-test-001": 60.0}, "trajectory")]
    for team, val_off, test_off, method in runs:
        t = b.team(team)
        owner = b.members(t.id)[0].id
        b.submit(dev, t.id, f"{method}-val.json", submission(data, "val", val_off, method), member_id=owner)
        b.submit(test, t.id, f"{method}-test.json", submission(data, "test", test_off, method), member_id=owner)
    bad = json.loads(submission(data, "val", {}, "broken"))
    bad["predictions"][0]["yaw"] = "abc"
    bad["predictions"][1]["annotation_id"] = 10 ** 9
    bad["predictions"][2]["yaw"] = 400.0
    t = b.team("Harbour Lab")
    b.submit(dev, t.id, "broken.json", json.dumps(bad).encode(), member_id=b.members(t.id)[1].id)
    for action in ("create-challenge", "add-phase", "add-team"):
        b.record("cli", action, challenge="boats")
    b.close()
    return {"url": url, "storage": storage, "data": data, "dev": dev, "test": test, "tokens": tokens}


def wait_scored(url: str, storage: Path, timeout: float = 900) -> None:
    """Until every submission is finished or failed and every finished one has its plots."""
    from boatbench.leaderboard.service import Board

    b = Board(url, storage, migrate=False)
    end = time.time() + timeout
    try:
        while time.time() < end:
            subs = [b.submission(s.id) for s in b.submissions()]
            if all(s.status == "failed" or (s.status == "finished" and s.plots) for s in subs):
                return
            time.sleep(2)
        raise SystemExit("the submissions were not scored in time")
    finally:
        b.close()


def finish_test_phase(url: str, storage: Path, phase: int) -> None:
    """The deadline passes and the hosts reveal the final ranking (the private part)."""
    from boatbench.leaderboard.service import Board

    b = Board(url, storage, migrate=False)
    b.edit_phase(phase, closes_at=time.time() - 3600)
    b.set_public(phase, True)
    b.edit_phase(phase, final=True)
    b.record("cli", "reveal", phase=phase, final=True)
    b.close()


def start_server(site: dict) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "boatbench", "leaderboard", "serve", "--db", site["url"],
                             "--storage", str(site["storage"]), "--port", "0", "--workers", "1",
                             "--registration"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:
        m = re.search(r"serving at (http://127\.0\.0\.1:\d+)/", line)
        if m:
            return proc, m.group(1)
    raise SystemExit("the server did not start")


def shoot(page, name: str, prefix: str, ext: str) -> None:
    """A full-page picture; prints its path and the page's unreadable controls (tests/leaderboard_helpers.py)."""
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
        site = populate(Path(tmp))
        proc, base = start_server(site)
        try:
            wait_scored(site["url"], site["storage"])
            finish_test_phase(site["url"], site["storage"], site["test"])
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
                anon = browser.new_page(viewport={"width": 1280, "height": 800})
                anon.goto(f"{base}/")
                shoot(anon, "index", args.prefix, ext)
                anon.goto(f"{base}/login")
                shoot(anon, "login", args.prefix, ext)
                anon.goto(f"{base}/register")
                shoot(anon, "register", args.prefix, ext)
                anon.fill("input[name=name]", "Sea Gulls")
                anon.fill("input[name=owner]", "Gina Gull")
                anon.fill("input[name=contact]", "gina@gulls.example")
                anon.click("form.submit button[type=submit]")
                shoot(anon, "registered", args.prefix, ext)
                team = browser.new_page(viewport={"width": 1280, "height": 800})
                sign_in(team, base, site["tokens"]["Harbour Lab"], f"/phases/{site['dev']}")
                shoot(team, "phase", args.prefix, ext)
                team.goto(f"{base}/phases/{site['test']}")
                shoot(team, "phase_final", args.prefix, ext)
                test_subs = submission_links(team)
                team.goto(f"{base}/phases/{site['dev']}")
                dev_subs = submission_links(team)
                team.goto(f"{base}/submissions/{dev_subs[0]}")
                shoot(team, "result", args.prefix, ext)
                team.goto(f"{base}/submissions/{max(dev_subs)}")
                shoot(team, "failed", args.prefix, ext)
                team.goto(f"{base}/submissions/{test_subs[0]}")
                shoot(team, "result_final", args.prefix, ext)
                team.goto(f"{base}/team")
                shoot(team, "team", args.prefix, ext)
                host = browser.new_page(viewport={"width": 1280, "height": 800})
                sign_in(host, base, site["tokens"]["admin"], "/admin")
                shoot(host, "admin", args.prefix, ext)
                browser.close()
        finally:
            proc.terminate()
            proc.wait(20)


if __name__ == "__main__":
    main()
