"""`boatbench leaderboard serve --demo`: a demo challenge at a printed loopback address."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import httpx

from leaderboard_helpers import make_data_root, wait_status, yaw_submission


def test_serve_demo_prints_a_loopback_address_and_serves_the_demo(tmp_path, tmp_path_factory):
    data_root = make_data_root(tmp_path_factory)          # synth-uav present: the demo uses it as is
    env = dict(os.environ, BOATBENCH_LEADERBOARD_HOME=str(tmp_path / "home"), BOATBENCH_DATA=str(data_root))
    env.pop("BOATBENCH_LEADERBOARD_DB", None)
    proc = subprocess.Popen([sys.executable, "-m", "boatbench", "leaderboard", "serve", "--demo", "--port", "0",
                             "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    lines = []
    try:
        end = time.monotonic() + 90
        base = None
        while time.monotonic() < end and base is None:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"serving at (http://127\.0\.0\.1:\d+)/", line)
            base = m.group(1) if m else None
        assert base, "".join(lines)
        text = "".join(lines)
        token = re.search(r"team 'demo-team' token: (bbt_\S+)", text).group(1)
        assert re.search(r"admin token: bbt_\S+", text)
        assert (tmp_path / "home" / "demo" / "leaderboard.db").exists()   # the demo's own database
        with httpx.Client(base_url=base, timeout=30) as c:
            assert "boatbench demo challenge" in c.get("/").text
            phases = c.get("/api/challenges").json()[0]["phases"]
            assert [(p["slug"], p["task"], p["public"]) for p in phases] == [
                ("dev", "yaw", True), ("test", "yaw", False), ("tracking-dev", "tracking", True)]
            r = c.post(f"/api/phases/{phases[0]['id']}/submissions", headers={"Authorization": f"Bearer {token}"},
                       files={"file": ("s.json", yaw_submission(data_root, "val", 0.0))})
            assert r.status_code == 201
            body = wait_status(c, r.json()["id"], headers={"Authorization": f"Bearer {token}"})
            assert body["status"] == "finished" and body["metrics"]["yaw.acc30"] == 100.0
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
