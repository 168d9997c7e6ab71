"""The demo challenge of ``serve --demo``: the synthetic benchmark, a team, the bundled baselines.

Data: the synthetic benchmark already in the data root (``$BOATBENCH_DATA``, or the per-user
cache once generated) is used; otherwise the *small* preset is written beside the demo database
(about ten seconds), so the demo starts quickly on a fresh install. Baseline entries are computed
in the background with :func:`boatbench.baselines.run.run_methods` when torch is importable;
without torch they are skipped with a notice. Setting up twice changes nothing but the printed
tokens (each start issues fresh ones).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

from boatbench.leaderboard.service import Board

CHALLENGE = "demo"
DATASET = "synth-uav"
BASELINE_TEAM = "boatbench baselines"
DEMO_TEAM = "demo-team"
BASELINE_METHODS = ("trajectory", "hyperposepdf", "distribution-running-mean", "hmm-smoother-trajectory")
# (phase slug, title, split, task, public)
PHASES = (
    ("dev", "Development: yaw on val", "val", "yaw", True),
    ("test", "Test: yaw on test (hidden)", "test", "yaw", False),
    ("tracking-dev", "Development: tracking + yaw on val", "val", "tracking", True),
)


def demo_data_root(home: Path, notice=lambda m: None) -> tuple[Path, bool]:
    """A data root holding synth-uav: an existing one, else the small preset under ``home``;
    and whether it was (re)written just now."""
    from boatbench.dataset.root import default_cache_root, synthetic_is_current

    env = os.environ.get("BOATBENCH_DATA")
    if env and (Path(env) / DATASET).is_dir():
        return Path(env), False
    if synthetic_is_current(default_cache_root()):
        return default_cache_root(), False
    from boatbench.dataset.root import MARKER, generator_version

    root = home / "data"
    marker = root / MARKER
    if not (root / DATASET / "annotations").is_dir() or not marker.is_file() \
            or marker.read_text().strip() != generator_version():
        import shutil

        from boatbench.synth import write_benchmark

        notice(f"demo: writing the small synthetic benchmark to {root} (once per generator version)")
        shutil.rmtree(root / DATASET, ignore_errors=True)
        write_benchmark(root, preset="small", seed=0, datasets=(DATASET,))
        marker.write_text(generator_version() + "\n")
        return root, True
    return root, False


def setup_demo(board: Board, home: Path, notice=lambda m: None, baselines: bool = True) -> dict:
    """Create the demo challenge if needed; return tokens and ``lines`` to print."""
    from boatbench.leaderboard.service import NotFound

    home = Path(home)
    data_root, fresh = demo_data_root(home, notice)
    try:
        ch = board.challenge(CHALLENGE)
        if fresh:   # new ground truth under existing entries: score them again
            for p in board.phases(ch.id):
                board.rescore(p.id)
    except NotFound:
        board.create_challenge(CHALLENGE, "boatbench demo challenge",
                               "Estimate the yaw of boats seen from a drone (synthetic UAV data). "
                               "Dev phases rank on val with public ground truth; the test phase is "
                               "private until the hosts reveal it.")
        ch = board.challenge(CHALLENGE)
    have = {p.slug for p in board.phases(ch.id)}
    for slug, title, split, task, public in PHASES:
        if slug not in have:
            board.add_phase(CHALLENGE, slug, title=title, dataset=DATASET, split=split, task=task,
                            public=public, max_per_day=20, max_total=200, max_attempts=400,
                            data_root=str(data_root), gt_public=split == "val")
    teams = {t.name for t in board.teams()}
    for name, is_base in ((DEMO_TEAM, False), (BASELINE_TEAM, True)):
        if name not in teams:
            board.add_team(name, baseline=is_base)
    team_token = board.issue_token(DEMO_TEAM, label="demo")
    admin_token = board.issue_token(admin=True, label="demo")
    lines = [f"demo: challenge '{CHALLENGE}' with phases "
             + ", ".join(f"{p.id} ({p.slug})" for p in board.phases(ch.id)),
             f"demo: team '{DEMO_TEAM}' token: {team_token}",
             f"demo: admin token: {admin_token}"]
    if baselines:
        base_id = board.team(BASELINE_TEAM).id
        if not any(board.submissions(p.id, base_id, limit=1) for p in board.phases(ch.id)):
            try:
                import torch  # noqa: F401
            except ImportError:
                notice("demo: torch is not importable, so the baseline entries are skipped "
                       "(pip install 'boatbench[baselines]')")
            else:
                t = threading.Thread(target=_baselines, args=(board, ch.id, home, data_root, notice),
                                     name="demo-baselines", daemon=True)
                t.start()
                lines.append("demo: computing the baseline entries in the background")
    return {"team_token": team_token, "admin_token": admin_token, "data_root": str(data_root), "lines": lines}


def _baselines(board: Board, challenge_id: int, home: Path, data_root: Path, notice) -> None:
    """Run the baselines per phase and queue their files as the baseline team's entries.

    A method that cannot run (say, a model without a shipped checkpoint) is left out with a notice."""
    from boatbench.baselines.run import run_methods

    base_id = board.team(BASELINE_TEAM).id
    done = 0
    for ph in board.phases(challenge_id):
        out = home / "baselines" / ph.slug
        paths = []
        for method in BASELINE_METHODS:
            try:
                paths += run_methods([method], ph.dataset, ph.split, ph.task, out, data_root=str(data_root))
            except Exception as exc:  # noqa: BLE001 - the demo goes on without that entry
                first = str(exc).splitlines()[0] if str(exc) else repr(exc)
                notice(f"demo: baseline {method} for phase {ph.slug} skipped: {first}")
        for p in paths:
            board.submit(ph.id, base_id, Path(p).name, Path(p).read_bytes(), by_host=True)
            done += 1
    notice(f"demo: {done} baseline entries queued for scoring")
