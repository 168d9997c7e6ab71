"""`boatbench leaderboard admin ...`: the hosts' commands on a real SQLite database."""

from __future__ import annotations

import hashlib

import pytest

from sqlalchemy import select

from boatbench.cli import main
from boatbench.leaderboard.service import Board
from boatbench.leaderboard.tables import tokens

from leaderboard_helpers import make_data_root


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    return make_data_root(tmp_path_factory)


def test_admin_commands_build_a_challenge(tmp_path, capsys, data_root):
    db = ["--db", f"sqlite:///{tmp_path / 'lb.db'}", "--storage", str(tmp_path / "files")]
    dr = ["--data-root", str(data_root)]
    assert main(["leaderboard", "admin", "create-challenge", "boats", "--title", "Boats", *db]) == 0
    assert main(["leaderboard", "admin", "add-phase", "boats", "dev", "--dataset", "synth-uav", "--split", "val",
                 "--task", "yaw", "--max-per-day", "3", "--max-attempts", "none", *dr, *db]) == 0
    assert main(["leaderboard", "admin", "add-phase", "boats", "test", "--dataset", "synth-uav", "--split", "test",
                 "--task", "tracking", "--private", "--rule", "latest", *dr, *db]) == 0
    assert main(["leaderboard", "admin", "add-team", "Team A", *db]) == 0
    assert main(["leaderboard", "admin", "add-team", "baselines", "--baseline", *db]) == 0
    capsys.readouterr()
    assert main(["leaderboard", "admin", "token", "--team", "Team A", *db]) == 0
    token = capsys.readouterr().out.strip()
    assert token.startswith("bbt_") and len(token) > 40
    assert main(["leaderboard", "admin", "reveal", "boats/test", *db]) == 0
    assert main(["leaderboard", "admin", "add-phase", "boats", "final", "--dataset", "synth-uav", "--split", "test",
                 "--task", "yaw", "--private-videos", "uav-test-001", "--closes", "2031-05-01T12:00:00Z",
                 *dr, *db]) == 0
    assert main(["leaderboard", "admin", "reveal", "boats/final", "--final", *db]) == 0
    capsys.readouterr()
    assert main(["leaderboard", "admin", "edit-phase", "boats/final", "--closes", "2031-05-02T08:30:00Z", *db]) == 0
    assert capsys.readouterr().out == "phase 3 changed: closes_at 2031-05-02T08:30:00Z\n"   # a time, not an epoch
    assert main(["leaderboard", "admin", "list", *db]) == 0
    listing = capsys.readouterr().out
    assert "boats/dev: synth-uav/val task yaw public rule best, reveal results, ground-truth hidden" in listing
    assert "boats/test: synth-uav/test task tracking public rule latest" in listing
    assert "limits per day 3, total 10, attempts none, failed per day 5, files up to 50 MiB" in listing
    final = next(line for line in listing.splitlines() if "boats/final" in line)
    assert "closes 2031-05-02T08:30:00Z" in final
    assert "split test set, private part uav-test-001, final (ranked on the private part)" in final
    assert "team 2 baselines (baseline), 1 member(s)" in listing
    # every host command is in the audit log, create-challenge too, with readable times
    assert main(["leaderboard", "admin", "audit", *db]) == 0
    audit = capsys.readouterr().out.splitlines()
    assert [line.split()[2].rstrip(":") for line in audit][::-1] == [
        "create-challenge", "add-phase", "add-phase", "add-team", "add-team", "token", "reveal", "add-phase", "reveal",
        "edit-phase"]
    assert audit[0].endswith("cli edit-phase: phase 3, closes_at 2031-05-02T08:30:00Z")
    assert audit[-1].endswith("cli create-challenge: challenge boats, title Boats")
    b = Board(db[1], tmp_path / "files")
    assert b.authenticate(token).team_name == "Team A"
    with b.engine.connect() as c:
        assert c.execute(select(tokens.c.token_hash)).scalar() == hashlib.sha256(token.encode()).hexdigest()
    ph = b.find_phase("boats/dev")
    assert main(["leaderboard", "admin", "revoke", "--team", "Team A", *db]) == 0
    assert b.authenticate(token) is None
    assert (ph.max_per_day, ph.max_attempts, ph.public) == (3, None, True)


def test_admin_mistakes_are_input_errors(tmp_path, capsys):
    db = ["--db", f"sqlite:///{tmp_path / 'lb.db'}", "--storage", str(tmp_path / "files")]
    assert main(["leaderboard", "admin", "add-phase", "nope", "dev", "--dataset", "d", "--split", "s",
                 "--task", "yaw", *db]) == 2
    assert "error: no challenge 'nope'" in capsys.readouterr().err
    assert main(["leaderboard", "admin", "create-challenge", "Bad Slug!", *db]) == 2
    assert "expected lower-case letters" in capsys.readouterr().err
    assert main(["leaderboard", "admin", "token", "--team", "ghost", *db]) == 2
    assert main(["leaderboard", "admin", "list", "--db", "postgresql+psycopg://u:p@127.0.0.1:1/x"]) == 2
    assert "cannot open the database" in capsys.readouterr().err
