"""Intervals on the leaderboard: the real server and workers, checked against an independent bootstrap.

The independent bootstrap draws the documented resampled video lists
(``default_rng(seed).integers(0, V, (R, V))``), builds each as a real sub-dataset (a video drawn
twice appears as two renamed copies, with its predictions) and scores it with the public scorer,
in plain loops; the board's intervals must equal its percentiles to 1e-9.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json

import httpx
import numpy as np
import pytest

from boatbench.dataset.registry import load_split
from boatbench.dataset.model import Dataset
from boatbench.leaderboard import uncertainty
from boatbench.scoring.scorer import evaluate
from leaderboard_helpers import BACKENDS, Database, Server, make_data_root, setup_challenge, wait_status


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


def _auth(tok):
    return {"Authorization": f"Bearer {tok}"}


def _submission(gt, name: str, offset_of) -> bytes:
    """Every labelled box predicted at truth + ``offset_of(video_name, k)`` degrees (k: the box's
    index in its video)."""
    preds = []
    for v in gt:
        labelled = np.flatnonzero(v.boxes.labelled)
        for k, i in enumerate(labelled):
            preds.append({"annotation_id": int(v.boxes.ann_id[i]),
                          "yaw": float((v.boxes.yaw[i] + offset_of(v.info.name, k)) % 360.0)})
    return json.dumps({"dataset": gt.dataset, "split": gt.split, "task": "yaw", "method": {"name": name},
                       "predictions": preds}).encode()


def _copies(gt, draw) -> tuple[Dataset, dict]:
    """The resampled dataset of ``draw`` (indices into the videos) and old -> new annotation ids per copy."""
    names = list(gt.videos)
    videos, remap = {}, []
    for k, i in enumerate(draw):
        v = gt.videos[names[i]]
        shift = 1_000_000 * (k + 1)
        ann = np.where(v.boxes.ann_id >= 0, v.boxes.ann_id + shift, v.boxes.ann_id)
        copy = dataclasses.replace(v, info=dataclasses.replace(v.info, name=f"copy{k:03d}", id=k + 1),
                                   boxes=dataclasses.replace(v.boxes, ann_id=ann))
        videos[copy.info.name] = copy
        remap.append({int(a): int(a) + shift for a in v.boxes.ann_id if a >= 0})
    return dataclasses.replace(gt, videos=videos), remap


class IndependentBootstrap:
    """acc30 of a submission on each resampled video list, by the public scorer (memoised per list)."""

    def __init__(self, gt):
        self.gt = gt
        self.memo: dict = {}

    def acc30(self, data: bytes, draw: tuple) -> float:
        if (data, draw) not in self.memo:
            doc = json.loads(data)
            copies, remap = _copies(self.gt, draw)
            preds = [dict(p, annotation_id=m[p["annotation_id"]]) for m in remap for p in doc["predictions"]
                     if p["annotation_id"] in m]
            r = evaluate(json.dumps(dict(doc, predictions=preds)).encode(), gt=copies, breakdowns=False)
            self.memo[(data, draw)] = r["metrics"]["yaw"]["acc30"]
        return self.memo[(data, draw)]

    def draws(self):
        v = len(self.gt.videos)
        rows = np.random.default_rng(uncertainty.INTERVAL_SEED).integers(0, v, size=(uncertainty.INTERVAL_RESAMPLES, v))
        return [tuple(int(i) for i in row) for row in rows]

    def interval(self, values):
        lo, hi = np.quantile(np.asarray(values, dtype=float), [0.025, 0.975])
        return [float(lo), float(hi)]


@pytest.fixture(scope="module", params=BACKENDS)
def board(request, tmp_path_factory, data_root):
    tmp = tmp_path_factory.mktemp(f"iv-{request.param}")
    d = Database(request.param, tmp)
    info = setup_challenge(d.url, tmp / "files", data_root)
    server = Server(d.url, tmp / "files", workers=2)
    client = httpx.Client(base_url=server.base, timeout=60)
    gt = load_split("synth-uav", "val", data_root=str(data_root))
    first_video = next(iter(gt.videos))
    subs = {
        # every box right: acc30 100 on every video
        "alpha": _submission(gt, "exact", lambda v, k: 0.0),
        # the same but every 4th box of the first video 90 degrees off: hardly different
        "baselines": _submission(gt, "nearly-exact", lambda v, k: 90.0 if v == first_video and k % 4 == 0 else 0.0),
        # every box 90 degrees off: clearly worse than both
        "bravo": _submission(gt, "plus90", lambda v, k: 90.0),
    }
    b_tokens = dict(info["tokens"])
    from boatbench.leaderboard.service import Board

    hosts = Board(d.url, tmp / "files")
    b_tokens["baselines"] = hosts.issue_token("baselines")
    hosts.close()
    for team, data in subs.items():
        r = client.post(f"/api/phases/{info['dev']}/submissions", headers=_auth(b_tokens[team]),
                        files={"file": ("sub.json", data, "application/json")})
        assert r.status_code == 201, r.text
        assert wait_status(client, r.json()["id"], headers=_auth(b_tokens[team]), timeout=120)["status"] == "finished"
    yield {"client": client, "gt": gt, "subs": subs, **info}
    client.close()
    server.stop()
    d.drop()


def test_board_separates_clear_differences_and_marks_near_ties(board):
    lb = board["client"].get(f"/api/phases/{board['dev']}/leaderboard").json()
    rows = lb["rows"]
    assert [r["method"] for r in rows] == ["exact", "nearly-exact", "plus90"]
    assert rows[0]["vs_above"] is None
    near, far = rows[1]["vs_above"], rows[2]["vs_above"]
    assert near["separated"] is False and near["interval"][0] <= 0.0 <= near["interval"][1]
    assert far["separated"] is True and far["interval"][1] < 0.0
    page = board["client"].get(f"/phases/{board['dev']}").text
    assert page.count("≈ not separated") == 1 and "95 % interval" in page
    table = list(csv.DictReader(io.StringIO(board["client"].get(f"/phases/{board['dev']}/leaderboard.csv").text)))
    assert [t["separated from above"] for t in table] == ["", "0", "1"]
    for t, r in zip(table, rows):
        assert [float(t["yaw.acc30 interval low"]), float(t["yaw.acc30 interval high"])] == r["interval"]


def test_board_intervals_equal_an_independent_bootstrap(board):
    rows = board["client"].get(f"/api/phases/{board['dev']}/leaderboard").json()["rows"]
    boot = IndependentBootstrap(board["gt"])
    draws = boot.draws()
    by_method = {"exact": board["subs"]["alpha"], "nearly-exact": board["subs"]["baselines"],
                 "plus90": board["subs"]["bravo"]}
    values = {m: [boot.acc30(data, d) for d in draws] for m, data in by_method.items()}
    assert np.ptp(values["nearly-exact"]) > 0          # a real spread, not a constant
    for i, r in enumerate(rows):
        assert r["interval"] == pytest.approx(boot.interval(values[r["method"]]), abs=1e-9), r["method"]
        if i:
            above = rows[i - 1]["method"]
            diff = np.subtract(values[r["method"]], values[above])
            assert r["vs_above"]["interval"] == pytest.approx(boot.interval(diff), abs=1e-9), r["method"]
            want = boot.acc30(by_method[r["method"]], tuple(range(len(board["gt"].videos)))) \
                - boot.acc30(by_method[above], tuple(range(len(board["gt"].videos))))
            assert r["vs_above"]["difference"] == pytest.approx(want, abs=1e-9)


def test_results_carry_aggregate_intervals_only(board):
    c = board["client"]
    rows = c.get(f"/api/phases/{board['dev']}/leaderboard").json()["rows"]
    body = c.get(f"/api/submissions/{rows[1]['submission_id']}", headers=_auth(board["tokens"]["alpha"]))
    # another team's result on a public phase: intervals are [lo, hi] pairs of aggregate metrics
    res = body.json()["results"]
    assert res["interval_settings"]["resamples"] == uncertainty.INTERVAL_RESAMPLES
    for family, values in res["intervals"].items():
        assert set(values) <= set(res["metrics"][family])
        assert all(v is None or (isinstance(v, list) and len(v) == 2) for v in values.values())
    assert "scores_file" not in json.dumps(body.json())


@pytest.fixture(scope="module", params=BACKENDS)
def split_board(request, tmp_path_factory, data_root):
    """A phase whose val split is split: the first video public, the second private."""
    from boatbench.leaderboard.service import Board

    tmp = tmp_path_factory.mktemp(f"ivsplit-{request.param}")
    d = Database(request.param, tmp)
    gt = load_split("synth-uav", "val", data_root=str(data_root))
    public_video, private_video = list(gt.videos)[:2]
    hosts = Board(d.url, tmp / "files")
    hosts.create_challenge("boats", "Boats")
    pid = hosts.add_phase("boats", "final", dataset="synth-uav", split="val", task="yaw", public=True,
                          data_root=str(data_root), private_videos=[private_video])
    hosts.add_team("alpha")
    hosts.add_team("bravo")
    tokens = {t: hosts.issue_token(t) for t in ("alpha", "bravo")}
    server = Server(d.url, tmp / "files", workers=2)
    client = httpx.Client(base_url=server.base, timeout=60)
    # alpha: right on the public video only; bravo: right on the private video only
    subs = {"alpha": _submission(gt, "public-right", lambda v, k: 0.0 if v == public_video else 90.0),
            "bravo": _submission(gt, "private-right", lambda v, k: 0.0 if v == private_video else 90.0)}
    ids = {}
    for team, data in subs.items():
        r = client.post(f"/api/phases/{pid}/submissions", headers=_auth(tokens[team]),
                        files={"file": ("sub.json", data, "application/json")})
        ids[team] = r.json()["id"]
        assert wait_status(client, ids[team], headers=_auth(tokens[team]), timeout=120)["status"] == "finished"
    yield {"client": client, "hosts": hosts, "phase": pid, "tokens": tokens, "ids": ids}
    client.close()
    server.stop()
    hosts.close()
    d.drop()


def test_private_part_intervals_appear_only_after_the_final_reveal(split_board):
    c, pid = split_board["client"], split_board["phase"]
    alpha = _auth(split_board["tokens"]["alpha"])
    hosts = _auth(split_board["hosts"].issue_token(admin=True))
    rows = c.get(f"/api/phases/{pid}/leaderboard", headers=hosts).json()["rows"]
    assert [r["method"] for r in rows] == ["public-right", "private-right"]
    assert rows[0]["interval"] == [100.0, 100.0] and rows[1]["interval"] == [0.0, 0.0]
    assert rows[1]["vs_above"]["separated"] is True
    host_view = c.get(f"/api/submissions/{split_board['ids']['alpha']}", headers=hosts).json()
    assert host_view["results"]["intervals"]["yaw"]["acc30"] == [100.0, 100.0]
    table = list(csv.DictReader(io.StringIO(c.get(f"/phases/{pid}/leaderboard.csv", headers=hosts).text)))
    assert [(t["method"], t["yaw.acc30 interval low"]) for t in table] == [("public-right", "100.0"),
                                                                          ("private-right", "0.0")]
    # hidden ground truth: until the final reveal teams and the public see no interval (the guard)
    assert [r["interval"] for r in c.get(f"/api/phases/{pid}/leaderboard").json()["rows"]] == [None, None]
    mine = c.get(f"/api/submissions/{split_board['ids']['alpha']}", headers=alpha).json()
    assert "private_results" not in mine and "intervals" not in mine["results"]
    split_board["hosts"].edit_phase(pid, final=True)
    rows = c.get(f"/api/phases/{pid}/leaderboard").json()["rows"]
    assert [r["method"] for r in rows] == ["private-right", "public-right"]
    assert rows[0]["interval"] == [100.0, 100.0] and rows[1]["interval"] == [0.0, 0.0]
    assert rows[1]["vs_above"]["separated"] is True and rows[1]["vs_above"]["difference"] == -100.0
    mine = c.get(f"/api/submissions/{split_board['ids']['alpha']}", headers=alpha).json()
    assert mine["private_results"]["intervals"]["yaw"]["acc30"] == [0.0, 0.0]


@pytest.mark.parametrize("backend", BACKENDS)
def test_results_scored_before_0003_rank_without_intervals_after_the_upgrade(backend, tmp_path):
    """A database at revision 0002 with finished submissions: the upgrade keeps them ranked, with
    no interval and no comparison (until a rescore), and a corrupt stored file is no comparison."""
    import time

    from sqlalchemy import insert

    from boatbench.leaderboard import db, tables
    from boatbench.leaderboard.service import Board

    d = Database(backend, tmp_path)
    try:
        engine = db.make_engine(db.normalize_url(d.url))
        db.upgrade(engine, "0002")
        now = time.time()
        with engine.begin() as c:
            c.execute(insert(tables.challenges).values(id=1, slug="old", title="Old", description="", created_at=now))
            c.execute(insert(tables.phases).values(id=1, challenge_id=1, slug="dev", title="dev", description="",
                                                   dataset="synth-uav", split="val", task="yaw", created_at=now))
            c.execute(insert(tables.teams).values(id=1, name="alpha", created_at=now))
            c.execute(insert(tables.teams).values(id=2, name="bravo", created_at=now))
            for sid, team, acc in ((1, 1, 80.0), (2, 2, 60.0)):
                c.execute(insert(tables.submissions).values(
                    id=sid, phase_id=1, team_id=team, created_at=now, filename="a.json", sha256="0" * 64, size=1,
                    kind="json", status="finished", results={"metrics": {"yaw": {"acc30": acc}}},
                    metrics={"yaw.acc30": acc}))
        engine.dispose()
        board = Board(d.url, tmp_path / "files")
        try:
            assert db.current_revision(board.engine) == db.head_revision()
            rows = board.leaderboard(1)["rows"]
            assert [(r["team"], r["interval"], r["vs_above"]) for r in rows] == [("alpha", None, None),
                                                                                ("bravo", None, None)]
            junk = board.files.put(b"not zlib")
            assert board.separation.compare(junk, junk, "yaw.acc30") is None
        finally:
            board.close()
    finally:
        d.drop()


@pytest.mark.browser
def test_the_page_marks_the_entry_in_a_real_browser(board):
    import os

    if not os.path.exists("/usr/bin/chromium"):
        pytest.skip("needs Debian's chromium at /usr/bin/chromium")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium",
                                    args=["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run"])
        try:
            page = browser.new_page()
            page.goto(f"{board['client'].base_url}/phases/{board['dev']}")
            cells = page.eval_on_selector_all(
                "table.board tbody tr",
                "rows => rows.map(r => [r.cells[2].innerText.trim(), r.querySelector('td.interval').innerText.trim(),"
                " r.querySelector('td.vs').innerText.trim()])")
        finally:
            browser.close()
    rows = board["client"].get(f"/api/phases/{board['dev']}/leaderboard").json()["rows"]
    want = [[r["method"], f"[{r['interval'][0]:.2f}, {r['interval'][1]:.2f}]"] for r in rows]
    assert [c[:2] for c in cells] == want
    assert [c[2] for c in cells] == ["–", "≈ not separated", "separated"]
