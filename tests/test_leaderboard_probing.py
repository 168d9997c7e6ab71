"""A hostile team probing hidden ground truth, replayed against the real server (real workers, the
real scorer, SQLite and, with BOATBENCH_TEST_POSTGRES_URL, PostgreSQL). The phase is a split test
set with hidden ground truth and the guard's defaults (docs/leaderboard.md, "Probing hidden ground
truth"); each test performs one attack of the issue and asserts what it learns now."""

from __future__ import annotations

import json
import re
from pathlib import Path

import httpx
import pytest

from boatbench.cli import main
from boatbench.leaderboard.service import Board
from boatbench.scoring import evaluate

from leaderboard_helpers import BACKENDS, Database, Server, make_data_root, wait_status

PRIVATE = "uav-test-001"
PUBLIC = "uav-test-000"
#: What a results object must not hold while guarded: per-box-recoverable aggregates.
RECOVERABLE = ("mean_error", "yaw_aos", "n_missing", "breakdowns", "intervals", "per_video\": {\"uav")


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


@pytest.fixture(scope="module", params=BACKENDS)
def site(request, tmp_path_factory, data_root):
    tmp = tmp_path_factory.mktemp(f"probe-{request.param}")
    d = Database(request.param, tmp)
    b = Board(d.url, tmp / "files")
    b.create_challenge("boats", "Boat yaw", "")
    # every guard setting is the default; only the daily limit is lifted so one test can replay an attack
    pid = b.add_phase("boats", "test", dataset="synth-uav", split="test", task="yaw", data_root=str(data_root),
                      private_videos=[PRIVATE], max_per_day=None)
    tokens = {}
    for name in ("mallory", "trudy", "eve", "honest"):
        b.add_team(name)
        tokens[name] = b.issue_token(name)
    admin = b.issue_token(admin=True)
    b.close()
    server = Server(d.url, tmp / "files", workers=1, extra=["--no-plots", "--upload-rate", "200"])
    client = httpx.Client(base_url=server.base, timeout=60)
    yield {"client": client, "phase": pid, "tokens": tokens, "admin": admin, "data_root": data_root,
           "db": ["--db", d.url, "--storage", str(tmp / "files")], "tmp": tmp}
    client.close()
    server.stop()
    d.drop()


def _auth(tok: str) -> dict:
    return {"Authorization": f"Bearer {tok}"}


def _boxes(data_root: Path) -> list[dict]:
    """The test split's labelled boxes: id, video, true yaw (what the hosts hold)."""
    doc = json.loads((data_root / "synth-uav" / "annotations" / "instances_test.json").read_text())
    video = {v["id"]: v["name"] for v in doc["videos"]}
    video_of_image = {im["id"]: video[im["video_id"]] for im in doc["images"]}
    return [{"id": a["id"], "video": video_of_image[a["image_id"]], "yaw": float(a["yaw"])}
            for a in doc["annotations"] if a.get("yaw") is not None and not a.get("ignore")]


def _file(preds: list[dict], name: str = "probe") -> bytes:
    return json.dumps({"dataset": "synth-uav", "split": "test", "task": "yaw", "method": {"name": name},
                       "predictions": preds}).encode()


def _submit(site, team: str, data: bytes) -> dict:
    r = site["client"].post(f"/api/phases/{site['phase']}/submissions", headers=_auth(site["tokens"][team]),
                            files={"file": ("probe.json", data)})
    assert r.status_code == 201, r.text
    return wait_status(site["client"], r.json()["id"], headers=_auth(site["tokens"][team]))


def _reference(tmp: Path, data_root: Path, data: bytes, videos: list[str] | None = None) -> dict:
    """``boatbench evaluate`` of the file (of its predictions of ``videos`` against those videos only)."""
    from boatbench.dataset.registry import load_split

    gt = load_split("synth-uav", "test", data_root=str(data_root))
    doc = json.loads(data)
    if videos is not None:
        ids = {b["id"] for b in _boxes(data_root) if b["video"] in videos}
        doc["predictions"] = [p for p in doc["predictions"] if int(p["annotation_id"]) in ids]
        gt = gt.subset(videos)
    path = tmp / "reference.json"
    path.write_text(json.dumps(doc))
    return evaluate(str(path), gt=gt)


def _assert_guarded(body: dict) -> None:
    text = json.dumps(body)
    assert not [k for k in RECOVERABLE if k in text], text[:400]
    assert set(body["metrics"]) == {"yaw.acc30", "yaw.median_error"}
    assert all(round(v, 1) == v for v in body["metrics"].values())
    assert body["plots"] == [] and "private_metrics" not in body


# ---- exact hidden yaw from two uploads -----------------------------------------------------------

def test_one_box_probes_are_refused_and_a_covering_probe_learns_rounded_ranking_metrics(site, data_root):
    boxes = _boxes(data_root)
    target = next(b for b in boxes if b["video"] == PUBLIC)
    # the attack of the issue: one box predicted (yaw 0, then 90), the rest missing
    lines = []
    for yaw in (0.0, 90.0):
        body = _submit(site, "mallory", _file([{"annotation_id": target["id"], "yaw": yaw}]))
        assert body["status"] == "failed" and "results" not in body
        lines.append(body["error"])
    assert lines[0] == lines[1] and "fewer than 90 % of the boxes of synth-uav test are predicted" in lines[0][0]
    assert not re.search(r"\d+ of \d+|\d+\.\d+", lines[0][0].split("predicted")[0])   # no share, no count
    # the same probe within the rule: every other box predicted at yaw 0, the target at 0 then 90
    base = [{"annotation_id": b["id"], "yaw": 0.0} for b in boxes]
    a = _submit(site, "mallory", _file(base))
    b = _submit(site, "mallory", _file([p if p["annotation_id"] != target["id"] else {**p, "yaw": 90.0}
                                        for p in base]))
    for body in (a, b):
        assert body["status"] == "finished"
        _assert_guarded(body)
    # what it learns: the public part's acc30 and median error, rounded to 0.1, exactly those of
    # `boatbench evaluate` on the public part; mean_error (n * mean - 180 * n_missing) is gone
    moved = [p if p["annotation_id"] != target["id"] else {**p, "yaw": 90.0} for p in base]
    for body, data in ((a, _file(base)), (b, _file(moved))):
        ref = _reference(site["tmp"], data_root, data, [PUBLIC])["metrics"]["yaw"]
        assert body["metrics"] == {"yaw.acc30": round(ref["acc30"], 1), "yaw.median_error": round(ref["median_error"], 1)}
    # at most one step of acc30 (one box crossing 30 degrees) separates the two answers
    n_public = sum(1 for x in boxes if x["video"] == PUBLIC)
    assert abs(a["metrics"]["yaw.acc30"] - b["metrics"]["yaw.acc30"]) <= round(100.0 / n_public, 1) + 0.1
    # the page says so and shows no other number of the scores
    page = site["client"].get(f"/submissions/{a['id']}", cookies={"bb_token": site["tokens"]["mallory"]}).text
    assert 'id="scores-guarded"' in page and "mean_error" not in page and "n_missing" not in page


# ---- per-video scores from the totals ------------------------------------------------------------

def test_a_file_of_one_video_is_refused_whichever_video_it_is(site, data_root):
    boxes = _boxes(data_root)
    answers = {}
    for video in (PUBLIC, PRIVATE):
        body = _submit(site, "trudy", _file([{"annotation_id": b["id"], "yaw": 0.0} for b in boxes
                                            if b["video"] == video]))
        answers[video] = (body["status"], body["error"])
    # each video holds fewer than 90 % of the boxes: both refused, with the same line
    assert answers[PUBLIC] == answers[PRIVATE] and answers[PUBLIC][0] == "failed"
    assert "part" not in json.dumps(answers)


# ---- which videos are private ----------------------------------------------------------------------

def test_warnings_and_errors_never_name_the_private_part(site, data_root):
    boxes = _boxes(data_root)
    exact = [{"annotation_id": b["id"], "yaw": b["yaw"]} for b in boxes]
    body = _submit(site, "eve", _file(exact))
    assert body["status"] == "finished"
    # the warnings are the whole file's, as `boatbench evaluate` prints them for the whole split
    assert body["results"]["warnings"] == _reference(site["tmp"], data_root, _file(exact))["warnings"]
    assert "of 1 videos" not in json.dumps(body)
    # a prediction labelled with the other video: the same answer whether its box is public or private
    answers = []
    for video in (PUBLIC, PRIVATE):
        other = PRIVATE if video == PUBLIC else PUBLIC
        first = next(i for i, b in enumerate(boxes) if b["video"] == video)
        odd = [dict(p) for p in exact]
        odd[first]["video"] = other
        got = _submit(site, "eve", _file(odd))
        answers.append(got)
        assert "part of the test set" not in json.dumps(got) and "private" not in json.dumps(got.get("error"))
    # both finished or both failed, with lines that differ only by the video and id named
    assert answers[0]["status"] == answers[1]["status"]
    strip = re.compile(r"uav-test-00\d|\d+")
    assert [strip.sub("#", x) for x in answers[0]["error"] or []] == [strip.sub("#", x) for x in answers[1]["error"] or []]


# ---- a valid file scored as empty ------------------------------------------------------------------

def test_float_ids_are_scored_on_both_parts_as_boatbench_evaluate_does(site, data_root):
    boxes = _boxes(data_root)
    data = _file([{"annotation_id": float(b["id"]), "yaw": b["yaw"]} for b in boxes], "float-ids")
    body = _submit(site, "honest", data)
    assert body["status"] == "finished" and body["metrics"]["yaw.acc30"] == 100.0
    host = site["client"].get(f"/api/submissions/{body['id']}", headers=_auth(site["admin"])).json()
    for part, videos in (("results", [PUBLIC]), ("private_results", [PRIVATE])):
        ref = _reference(site["tmp"], data_root, data, videos)
        assert host[part]["metrics"] == ref["metrics"] and host[part]["per_video"] == ref["per_video"]
        assert host[part]["breakdowns"] == ref["breakdowns"]
    assert host["private_metrics"]["yaw.acc30"] == 100.0


# ---- the private part's size ---------------------------------------------------------------------

def test_pages_tell_teams_nothing_of_the_private_parts_size_before_the_final_reveal(site, data_root):
    """The pages once said "public part: 1 of 2 videos": with the split's videos known to every
    team (they predict on them), that is the private part's size. Before the final reveal a team,
    signed in or not, sees no count of either part; the hosts see both."""
    c = site["client"]
    mine = [r for r in c.get(f"/api/phases/{site['phase']}/submissions", headers=_auth(site["tokens"]["honest"])).json()
            if r["status"] == "finished"]
    sid = mine[0]["id"] if mine else _submit(site, "honest", _file(
        [{"annotation_id": b["id"], "yaw": b["yaw"]} for b in _boxes(data_root)], "exact"))["id"]
    counts = re.compile(r"\d+\s+of\s+\d+\s+videos?|\(\d+\s+videos?\)|\d+\s+videos?\b")
    for cookies in ({"bb_token": site["tokens"]["honest"]}, {"bb_token": site["tokens"]["mallory"]}, {}):
        pages = [c.get(f"/phases/{site['phase']}", cookies=cookies).text]
        if cookies.get("bb_token") == site["tokens"]["honest"]:
            pages.append(c.get(f"/submissions/{sid}", cookies=cookies).text)
        for page in pages:
            assert "ranked on the public part of the test set" in page or 'id="metrics-part"' in page
            assert not counts.search(page), counts.search(page).group(0)
            assert PRIVATE not in page
    host = {"bb_token": site["admin"]}
    assert "(1 of 2 videos)" in c.get(f"/phases/{site['phase']}", cookies=host).text
    assert "public part of the test set: 1 of 2 videos" in c.get(f"/submissions/{sid}", cookies=host).text
    # the JSON answers carry no count either
    for body in (c.get(f"/api/phases/{site['phase']}").json(), c.get(f"/api/phases/{site['phase']}/leaderboard").json(),
                 c.get(f"/api/submissions/{sid}", headers=_auth(site["tokens"]["honest"])).json()):
        assert PRIVATE not in json.dumps(body) and "videos" not in json.dumps(body).replace("split_test_set", "")


def _without(body, names: tuple) -> list[str]:
    """The keys in ``names`` found at any depth of ``body``'s dicts."""
    if isinstance(body, dict):
        return [k for k in body if k in names] + [x for v in body.values() for x in _without(v, names)]
    if isinstance(body, list):
        return [x for v in body for x in _without(v, names)]
    return []


def test_public_ground_truth_tells_teams_no_counts_of_a_part_before_the_final_reveal(site, data_root, capsys):
    """With public ground truth a team knows every video's boxes, so the public part's ``n`` (or
    ``n_missing``, the breakdowns' counts, its per-video rows, intervals, plots) would name the videos
    of each part. Before the final reveal a team sees none of them in the API, the pages or the board's
    CSV; the hosts see them, and everyone once final."""
    c, db = site["client"], site["db"]
    hosts = Board(db[1], Path(db[3]))
    try:
        pid = hosts.add_phase("boats", "open-test", dataset="synth-uav", split="test", task="yaw",
                              data_root=str(data_root), gt_public=True, private_videos=[PRIVATE], max_per_day=None)
    finally:
        hosts.close()
    team = _auth(site["tokens"]["honest"])
    r = c.post(f"/api/phases/{pid}/submissions", headers=team,
               files={"file": ("probe.json", _file([{"annotation_id": b["id"], "yaw": 0.0} for b in _boxes(data_root)]))})
    assert r.status_code == 201, r.text
    sid = wait_status(c, r.json()["id"], headers=team)["id"]
    counts = ("n", "n_missing", "n_pairs", "n_labelled")

    def views(who: dict, cookies: dict) -> dict:
        return {"sub": c.get(f"/api/submissions/{sid}", headers=who).json(),
                "list": c.get(f"/api/phases/{pid}/submissions", headers=who).json(),
                "board": c.get(f"/api/phases/{pid}/leaderboard", headers=who).json(),
                "csv": c.get(f"/phases/{pid}/leaderboard.csv", headers=who).text.splitlines()[0].split(","),
                "page": c.get(f"/submissions/{sid}", cookies=cookies).text,
                "phase_page": c.get(f"/phases/{pid}", cookies=cookies).text}

    before = views(team, {"bb_token": site["tokens"]["honest"]})
    sub = before["sub"]
    assert sub["status"] == "finished" and "yaw.mean_error" in sub["metrics"]     # full scores: public ground truth
    assert not _without(sub, counts), _without(sub, counts)
    assert sub["results"]["per_video"] == {} and "intervals" not in sub["results"] and sub["plots"] == []
    assert "private_results" not in sub and PUBLIC not in json.dumps(sub) and PRIVATE not in json.dumps(sub)
    assert not _without(before["list"], ("yaw.n", "yaw.n_missing", "yaw.n_pairs"))
    board = before["board"]
    assert board["rows"] and not {"yaw.n", "yaw.n_missing", "yaw.n_pairs"} & set(board["columns"])
    assert all(row["interval"] is None and not _without(row, ("yaw.n", "yaw.n_missing")) for row in board["rows"])
    assert not {"yaw.n", "yaw.n_missing", "yaw.n_pairs"} & set(before["csv"])
    for page in (before["page"], before["phase_page"]):
        assert "yaw.n<" not in page and "n_missing" not in page and 'id="per-video"' not in page
        assert PUBLIC not in page and PRIVATE not in page
    assert 'id="per-video-withheld"' in before["page"]
    # the hosts see every count and the public part's videos
    host = views(_auth(site["admin"]), {"bb_token": site["admin"]})
    assert host["sub"]["results"]["metrics"]["yaw"]["n"] > 0 and PUBLIC in host["sub"]["results"]["per_video"]
    assert "yaw.n" in host["board"]["columns"] and "yaw.n" in host["csv"] and "yaw.n<" in host["page"]
    # after the final reveal, the team sees them too, of both parts
    assert main(["leaderboard", "admin", "reveal", str(pid), "--final", *db]) == 0
    capsys.readouterr()
    after = views(team, {"bb_token": site["tokens"]["honest"]})
    for part, video in (("results", PUBLIC), ("private_results", PRIVATE)):
        assert after["sub"][part]["metrics"]["yaw"]["n"] > 0 and video in after["sub"][part]["per_video"]
    assert "yaw.n" in after["sub"]["metrics"] and "yaw.n" in after["board"]["columns"] and "yaw.n" in after["csv"]
    assert "yaw.n<" in after["page"] and 'id="per-video"' in after["page"]


# ---- failed uploads, totals, the board ---------------------------------------------------------------

def test_failed_uploads_count_and_the_hidden_phase_has_finite_limits(site, data_root, capsys):
    c = site["client"]
    phase = c.get(f"/api/phases/{site['phase']}").json()
    assert (phase["max_total"], phase["max_attempts"], phase["min_coverage"], phase["shown_decimals"]) == (10, 20, 0.9, 1)
    assert phase["scores_guarded"] is True
    used = len(c.get(f"/api/phases/{site['phase']}/submissions", headers=_auth(site["tokens"]["trudy"])).json())
    assert main(["leaderboard", "admin", "edit-phase", str(site["phase"]), "--max-attempts", str(used + 1),
                 *site["db"]]) == 0
    capsys.readouterr()
    one = _boxes(data_root)[:1]
    assert _submit(site, "trudy", _file([{"annotation_id": one[0]["id"], "yaw": 0.0}]))["status"] == "failed"
    r = c.post(f"/api/phases/{site['phase']}/submissions", headers=_auth(site["tokens"]["trudy"]),
               files={"file": ("probe.json", _file([{"annotation_id": one[0]["id"], "yaw": 1.0}]))})
    assert r.status_code == 429 and "failed ones included" in r.json()["error"]
    assert main(["leaderboard", "admin", "edit-phase", str(site["phase"]), "--max-attempts", "20", *site["db"]]) == 0
    with pytest.raises(SystemExit) as exc:
        main(["leaderboard", "admin", "edit-phase", str(site["phase"]), "--min-coverage", "101", *site["db"]])
    assert exc.value.code == 2
    assert "--min-coverage" in capsys.readouterr().err


def test_the_board_ranks_rounded_values_until_the_final_reveal(site, data_root, capsys):
    c, db = site["client"], site["db"]
    lb = c.get(f"/api/phases/{site['phase']}/leaderboard").json()      # the phase's board is public
    assert lb["rows"] and lb["columns"] == ["yaw.acc30", "yaw.median_error"]
    for row in lb["rows"]:
        assert set(row["metrics"]) == {"yaw.acc30", "yaw.median_error"} and row["interval"] is None
        assert all(round(v, 1) == v for v in row["metrics"].values())
    csv_text = c.get(f"/phases/{site['phase']}/leaderboard.csv").text
    assert "mean_error" not in csv_text.splitlines()[0]
    assert main(["leaderboard", "admin", "reveal", str(site["phase"]), "--final", *db]) == 0
    try:
        lb = c.get(f"/api/phases/{site['phase']}/leaderboard").json()
        assert lb["part"] == "private" and "yaw.mean_error" in lb["columns"]
        assert any(r["interval"] for r in lb["rows"])
        sid = lb["rows"][0]["submission_id"]
        body = c.get(f"/api/submissions/{sid}").json()
        assert "mean_error" in body["results"]["metrics"]["yaw"] and body["private_metrics"]
    finally:
        assert main(["leaderboard", "admin", "reveal", str(site["phase"]), "--hide", *db]) == 0
        assert main(["leaderboard", "admin", "reveal", str(site["phase"]), *db]) == 0
    capsys.readouterr()
