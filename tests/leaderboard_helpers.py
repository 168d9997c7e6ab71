"""Shared pieces of the leaderboard tests: data, databases, submissions, a server subprocess.

The database is SQLite (a file) or, when BOATBENCH_TEST_POSTGRES_URL is set, a fresh schema on
that PostgreSQL server (dropped afterwards). The server is the real ``boatbench leaderboard
serve`` on a loopback port; the workers are real processes scoring with the real scorer.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from urllib.parse import quote

import pytest

PG_ENV = "BOATBENCH_TEST_POSTGRES_URL"
BACKENDS = ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]


_DATA_ROOTS: dict[str, Path] = {}


def make_data_root(tmp_path_factory) -> Path:
    """The small synthetic synth-uav benchmark, written once per test process (about 5 s)."""
    from boatbench.synth import write_benchmark

    key = str(tmp_path_factory.getbasetemp())
    if key not in _DATA_ROOTS:
        root = tmp_path_factory.mktemp("lbdata")
        write_benchmark(root, preset="small", seed=0, datasets=("synth-uav",), workers=1)
        _DATA_ROOTS[key] = root
    return _DATA_ROOTS[key]


def labelled_annotations(data_root: Path, split: str) -> list[dict]:
    doc = json.loads((data_root / "synth-uav" / "annotations" / f"instances_{split}.json").read_text())
    return [a for a in doc["annotations"] if a.get("yaw") is not None and not a.get("ignore")]


def yaw_submission(data_root: Path, split: str, offset: float, name: str = "test-method") -> bytes:
    """Every labelled box predicted at truth + ``offset`` degrees, so every error is |offset| (<= 180)."""
    preds = [{"annotation_id": a["id"], "yaw": (a["yaw"] + offset) % 360.0}
             for a in labelled_annotations(data_root, split)]
    return json.dumps({"dataset": "synth-uav", "split": split, "task": "yaw",
                       "method": {"name": name}, "predictions": preds}).encode()


def bad_submission(data_root: Path, split: str = "val") -> bytes:
    a = labelled_annotations(data_root, split)[0]
    return json.dumps({"dataset": "synth-uav", "split": split, "task": "yaw", "method": {"name": "bad"},
                       "predictions": [{"annotation_id": a["id"], "yaw": "abc"}]}).encode()


class Database:
    """A URL to a fresh, empty database of one backend."""

    def __init__(self, backend: str, tmp_path: Path):
        self.backend = backend
        self.schema = None
        if backend == "sqlite":
            self.url = f"sqlite:///{tmp_path / 'lb.db'}"
            return
        base = os.environ.get(PG_ENV)
        if not base:
            pytest.skip(f"PostgreSQL tests need {PG_ENV}=postgresql+psycopg://USER:PW@HOST/DB (unset)")
        from sqlalchemy import create_engine, text

        from boatbench.leaderboard.db import normalize_url

        base = normalize_url(base)
        self.schema = "bbt_" + secrets.token_hex(6)
        self._admin = create_engine(base)
        with self._admin.begin() as c:
            c.execute(text(f'CREATE SCHEMA "{self.schema}"'))
        sep = "&" if "?" in base else "?"
        self.url = f"{base}{sep}options={quote('-csearch_path=' + self.schema)}"

    def drop(self) -> None:
        if self.schema:
            from sqlalchemy import text

            with self._admin.begin() as c:
                c.execute(text(f'DROP SCHEMA "{self.schema}" CASCADE'))
            self._admin.dispose()


class Server:
    """``boatbench leaderboard serve`` in a subprocess on 127.0.0.1, any free port."""

    def __init__(self, url: str, storage: Path, workers: int = 1, extra: list[str] | None = None,
                 env: dict | None = None):
        cmd = [sys.executable, "-m", "boatbench", "leaderboard", "serve", "--db", url, "--storage", str(storage),
               "--port", "0", "--workers", str(workers)] + list(extra or [])
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=dict(os.environ, **(env or {})))
        self.lines: list[str] = []
        self.base = self._wait_for_address(60)
        threading.Thread(target=self._drain, daemon=True).start()

    def _wait_for_address(self, timeout: float) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            line = self.proc.stdout.readline()
            if not line:
                if self.proc.poll() is not None:
                    break
                continue
            self.lines.append(line)
            m = re.search(r"serving at (http://127\.0\.0\.1:\d+)/", line)
            if m:
                return m.group(1)
        self.stop()
        raise RuntimeError("server did not start:\n" + "".join(self.lines))

    def _drain(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def start_worker(url: str, storage: Path, name: str, *extra: str) -> subprocess.Popen:
    """A worker process; its log goes to a file beside the storage (a pipe nobody reads would
    fill up and stall it), readable as ``proc.log_path``."""
    log_path = Path(storage).parent / f"worker-{name}.log"
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "ab") as log:
        proc = subprocess.Popen([sys.executable, "-m", "boatbench", "leaderboard", "worker", "--db", url,
                                 "--storage", str(storage), "--name", name, "--poll", "0.2", *extra],
                                stdout=subprocess.DEVNULL, stderr=log)
    proc.log_path = log_path
    return proc


def wait_status(client, sub_id: int, statuses=("finished", "failed"), timeout: float = 60.0,
                headers: dict | None = None) -> dict:
    end = time.monotonic() + timeout
    while True:
        r = client.get(f"/api/submissions/{sub_id}", headers=headers)
        r.raise_for_status()
        body = r.json()
        if body["status"] in statuses:
            return body
        if time.monotonic() > end:
            raise AssertionError(f"submission {sub_id} still {body['status']} after {timeout} s")
        time.sleep(0.2)


def setup_challenge(url: str, storage: Path, data_root: Path, **phase_kw) -> dict:
    """A challenge with a public dev phase (val) and a private test phase, two teams, a baseline team."""
    from boatbench.leaderboard.service import Board

    b = Board(url, storage)
    b.create_challenge("boats", "Boat yaw test challenge", "for the tests")
    kw = dict(max_per_day=20, max_total=None, max_attempts=None)
    kw.update(phase_kw)
    dev = b.add_phase("boats", "dev", dataset="synth-uav", split="val", task="yaw", public=True,
                      gt_public=True, data_root=str(data_root), **kw)
    test = b.add_phase("boats", "test", dataset="synth-uav", split="test", task="yaw", public=False,
                       data_root=str(data_root), **kw)
    ids = {n: b.add_team(n) for n in ("alpha", "bravo")}
    ids["baselines"] = b.add_team("baselines", baseline=True)
    out = {"dev": dev, "test": test, "team_ids": ids,
           "tokens": {n: b.issue_token(n) for n in ("alpha", "bravo")},
           "admin": b.issue_token(admin=True)}
    b.close()
    return out


def raw_request(base: str, head: bytes, body_chunks=(), timeout: float = 15.0) -> bytes:
    """Send a request head to the server at ``base``, then body chunks from a thread (stopping when
    the server hangs up); the answer's head and body as far as it came."""
    import socket

    host, port = base.split("//")[1].split(":")
    s = socket.create_connection((host, int(port)))
    s.settimeout(timeout)
    s.sendall(head)

    def pump():
        try:
            for chunk in body_chunks:
                s.sendall(chunk)
        except OSError:
            pass

    threading.Thread(target=pump, daemon=True).start()
    got = b""
    try:
        while b"\r\n\r\n" not in got:
            block = s.recv(4096)
            if not block:
                return got
            got += block
        top, _, rest = got.partition(b"\r\n\r\n")
        length = next((int(line.split(b":")[1]) for line in top.split(b"\r\n")
                       if line.lower().startswith(b"content-length:")), 0)
        while len(rest) < length:
            block = s.recv(4096)
            if not block:
                break
            rest += block
        return top + b"\r\n\r\n" + rest
    finally:
        s.close()


# ---- a real browser -------------------------------------------------------------------------------

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def launch_chromium():
    """A context manager yielding Debian's chromium driven by playwright (skips the test without them)."""
    import contextlib

    if not os.path.exists(CHROMIUM):
        pytest.skip(f"needs Debian's chromium at {CHROMIUM}")
    sync_api = pytest.importorskip("playwright.sync_api")

    @contextlib.contextmanager
    def running():
        with sync_api.sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                yield b
            finally:
                b.close()

    return running()


# ---- what a person sees ----------------------------------------------------------------------------

#: JavaScript for ``page.evaluate``: every link and button of the page with its text, whether it is
#: visible (a box, not hidden, fully opaque) and its WCAG 2.1 contrast ratio: the computed text colour
#: composited over the computed background, found by walking up to the first opaque background
#: (the white canvas below all).
CONTROLS_JS = r"""
() => {
  // WCAG 2.1 contrast of every link and button against the first opaque background below it.
  const parse = (c) => {
    const m = c.match(/rgba?\(([^)]+)\)/);
    if (!m) return null;
    const p = m[1].split(/[ ,\/]+/).filter(Boolean).map(Number);
    return {r: p[0], g: p[1], b: p[2], a: p.length > 3 ? p[3] : 1};
  };
  const over = (top, bottom) => {            // top composited over an opaque bottom
    const a = top.a;
    return {r: top.r * a + bottom.r * (1 - a), g: top.g * a + bottom.g * (1 - a),
            b: top.b * a + bottom.b * (1 - a), a: 1};
  };
  const background = (el) => {
    const layers = [];
    for (let e = el; e; e = e.parentElement) {
      const c = parse(getComputedStyle(e).backgroundColor);
      if (c && c.a > 0) { layers.push(c); if (c.a >= 1) break; }
    }
    let bg = {r: 255, g: 255, b: 255, a: 1};   // the canvas
    for (let i = layers.length - 1; i >= 0; i--) bg = over(layers[i], bg);
    return bg;
  };
  const lum = (c) => {
    const f = (v) => { v /= 255; return v <= 0.03928 ? v / 12.92 : Math.pow((v + 0.055) / 1.055, 2.4); };
    return 0.2126 * f(c.r) + 0.7152 * f(c.g) + 0.0722 * f(c.b);
  };
  const opacity = (el) => { let o = 1; for (let e = el; e; e = e.parentElement) o *= Number(getComputedStyle(e).opacity); return o; };
  const out = [];
  for (const el of document.querySelectorAll("a[href], button, input[type=submit], input[type=button]")) {
    const s = getComputedStyle(el);
    const r = el.getBoundingClientRect();
    const bg = background(el);
    const fg = over(parse(s.color), bg);
    const l1 = lum(fg), l2 = lum(bg);
    const ratio = (Math.max(l1, l2) + 0.05) / (Math.min(l1, l2) + 0.05);
    out.push({text: (el.innerText || el.value || el.getAttribute("aria-label") || "").trim().slice(0, 60),
              tag: el.tagName.toLowerCase(), visible: r.width > 0 && r.height > 0 && s.visibility === "visible"
              && s.display !== "none" && opacity(el) > 0.99, ratio: Math.round(ratio * 100) / 100,
              color: s.color, background: `rgb(${Math.round(bg.r)}, ${Math.round(bg.g)}, ${Math.round(bg.b)})`});
  }
  return out;
}
"""


def unreadable_controls(page) -> list[dict]:
    """The page's links and buttons that are invisible or below WCAG AA's 4.5:1 text contrast."""
    return [c for c in page.evaluate(CONTROLS_JS) if not c["visible"] or c["ratio"] < 4.5]


# ---- a populated site ---------------------------------------------------------------------------------

SITE_DESCRIPTION = ("Estimate the **yaw** of every boat box. Ranked by `acc30`; see "
                    "[the metrics](https://example.org/metrics).")


def offset_submission(data_root: Path, split: str, offsets: dict[str, float], name: str) -> bytes:
    """Every labelled box at truth + the video's offset (degrees)."""
    ann = json.loads((data_root / "synth-uav" / "annotations" / f"instances_{split}.json").read_text())
    names = {v["id"]: v["name"] for v in ann["videos"]}
    video = {im["id"]: names[im["video_id"]] for im in ann["images"]}
    preds = [{"annotation_id": a["id"], "yaw": (a["yaw"] + offsets.get(video[a["image_id"]], 0.0)) % 360}
             for a in ann["annotations"] if a.get("yaw") is not None and not a.get("ignore")]
    return json.dumps({"dataset": "synth-uav", "split": split, "task": "yaw", "method": {"name": name},
                       "predictions": preds}).encode()


def populate_site(root: Path, data: Path | None = None) -> dict:
    """The data, the database and the files of a site in the middle of a challenge (for the pages'
    tests and scripts/leaderboard_screenshots.py): the small synth-uav benchmark; challenge ``boats``
    with a dev phase on val (public ground truth, closing in 3 d 4 h), a split test phase (private part
    ``uav-test-001``) and a tracking phase; teams with finished submissions on both, one failed
    upload, a registered team awaiting approval; tokens. Submissions are queued (a server's workers
    score them)."""
    from boatbench.leaderboard.service import Board
    from boatbench.synth import write_benchmark

    if data is None:
        data = root / "data"
        write_benchmark(data, preset="small", seed=0, datasets=("synth-uav",), workers=1)
    url, storage = f"sqlite:///{root / 'lb.db'}", root / "files"
    b = Board(url, storage)
    b.create_challenge("boats", "Boat yaw from UAVs", SITE_DESCRIPTION)
    dev = b.add_phase("boats", "dev", title="Development", description=SITE_DESCRIPTION, dataset="synth-uav",
                      split="val", task="yaw", gt_public=True, data_root=str(data), max_per_day=5,
                      closes_at=time.time() + 3 * 86400 + 4 * 3600)
    test = b.add_phase("boats", "test", title="Final test", dataset="synth-uav", split="test", task="yaw",
                       public=False, data_root=str(data), private_videos=["uav-test-001"], max_per_day=2)
    tracking = b.add_phase("boats", "tracking", title="Tracking", dataset="synth-uav", split="val", task="tracking",
                           data_root=str(data))
    for name in ("Harbour Lab", "Kiel Vision"):
        b.add_team(name, contact=f"owner@{name.split()[0].lower()}.example", owner=f"{name.split()[0]} Owner")
    b.add_member("Harbour Lab", "Ben Keel", "ben@harbour.example")
    b.add_team("boatbench baselines", baseline=True)
    b.register_team("Night Owls", "owls@night.example", "Olga Owl")
    tokens = {"Harbour Lab": b.issue_token("Harbour Lab"), "admin": b.issue_token(admin=True)}
    runs = [("Harbour Lab", {"uav-val-000": 8.0, "uav-val-001": 20.0}, {"uav-test-000": 5.0, "uav-test-001": 40.0},
             "harbour-net"),
            ("Kiel Vision", {"uav-val-000": 25.0, "uav-val-001": 35.0}, {"uav-test-000": 35.0, "uav-test-001": 3.0},
             "kiel-pdf"),
            ("boatbench baselines", {"uav-val-000": 50.0, "uav-val-001": 70.0},
             {"uav-test-000": 45.0, "uav-test-001": 60.0}, "trajectory")]
    for team, val_off, test_off, method in runs:
        t = b.team(team)
        owner = b.members(t.id)[0].id
        b.submit(dev, t.id, f"{method}-val.json", offset_submission(data, "val", val_off, method), member_id=owner)
        b.submit(test, t.id, f"{method}-test.json", offset_submission(data, "test", test_off, method), member_id=owner)
    bad = json.loads(offset_submission(data, "val", {}, "broken"))
    for p in bad["predictions"][:25]:          # 25 problems: the first 20 are listed, then "... and 5 more"
        p["yaw"] = "abc"
    t = b.team("Harbour Lab")
    b.submit(dev, t.id, "broken.json", json.dumps(bad).encode(), member_id=b.members(t.id)[1].id)
    b.close()
    return {"url": url, "storage": storage, "data": data, "dev": dev, "test": test, "tracking": tracking,
            "tokens": tokens}


def wait_scored(url: str, storage: Path, timeout: float = 900, plots: bool = True) -> None:
    """Until every submission is finished or failed (and, with ``plots``, every finished one has its plots)."""
    from boatbench.leaderboard.service import Board

    b = Board(url, storage, migrate=False)
    end = time.time() + timeout
    try:
        while time.time() < end:
            subs = [b.submission(s.id) for s in b.submissions()]
            # a finished result has plots "{}" until the worker has drawn them
            if all(s.status == "failed" or (s.status == "finished" and (s.plots or not plots))
                   for s in subs):
                return
            time.sleep(1)
        raise AssertionError(f"the submissions were not scored in {timeout} s")
    finally:
        b.close()


def finish_split_phase(url: str, storage: Path, phase: int) -> None:
    """The deadline passes and the hosts reveal the final ranking (the private part)."""
    from boatbench.leaderboard.service import Board

    b = Board(url, storage, migrate=False)
    b.edit_phase(phase, closes_at=time.time() - 3600)
    b.set_public(phase, True)
    b.edit_phase(phase, final=True)
    b.record("cli", "reveal", phase=phase, final=True)
    b.close()
