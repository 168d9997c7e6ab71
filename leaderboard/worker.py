"""Scoring workers: claim a job, score it with :func:`boatbench.scoring.evaluate`, write the result.

A worker is a plain process (``boatbench leaderboard worker``); ``serve`` starts some locally and
more can run on other machines against the same PostgreSQL database and shared file store. A
heartbeat thread extends the lease while the scorer runs. Nothing here trusts the upload: the
file is written under a fixed name in a private temporary folder and handed to the scorer, which
checks it again.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import tempfile
import threading
import time
import traceback
from collections import deque
from pathlib import Path

from boatbench.leaderboard import jobs, ranking
from boatbench.leaderboard.service import Board

log = logging.getLogger("boatbench.leaderboard.worker")


class Rejected(Exception):
    """The submission is wrong; ``lines`` are what ``boatbench validate`` prints (without ``error:``)."""

    def __init__(self, lines: list[str]):
        super().__init__(lines[0] if lines else "invalid submission")
        self.lines = lines


class HostProblem(Exception):
    """The phase's ground truth cannot be loaded (a hosts' mistake); ``lines`` say why."""

    def __init__(self, lines: list[str]):
        super().__init__(lines[0] if lines else "ground truth unavailable")
        self.lines = lines


def score_file(data: bytes, filename: str, kind: str, *, dataset: str, split: str, task: str,
               data_root: str | None = None, gt_file: str | None = None,
               details: dict | None = None) -> dict:
    """Score one upload with the real scorer; raises :class:`Rejected` for the team's mistakes.

    ``details`` receives the scorer's per-box statistics (for the plots)."""
    from boatbench.errors import InputError
    from boatbench.scoring import evaluate

    from boatbench.dataset.registry import load_split

    try:   # the phase's ground truth: a problem there is the hosts', not the team's
        gt = load_split(dataset, split, data_root=data_root, gt_file=gt_file)
    except InputError as exc:
        raise HostProblem(exc.lines()) from None
    suffix = ".zip" if kind == "zip" else ".json"
    name = filename if filename.lower().endswith(suffix) else Path(filename).stem + suffix
    with tempfile.TemporaryDirectory(prefix="bb-score-") as tmp:
        path = Path(tmp) / name
        path.write_bytes(data)
        try:
            results = evaluate(str(path), dataset=dataset, split=split, gt=gt, details=details)
        except InputError as exc:
            raise Rejected([_strip(line, tmp) for line in exc.lines()]) from None
    if results.get("task") not in (None, task):
        raise Rejected([f"{name}: /task: this phase takes {task!r} submissions (expected \"{task}\", "
                        f"got \"{results.get('task')}\")"])
    return results


def _strip(line: str, folder: str) -> str:
    """Show the file as the team named it, not where the worker put it."""
    return line.replace(folder + os.sep, "").replace(folder, "")


def method_name(results: dict) -> str:
    m = results.get("method")
    name = m.get("name") if isinstance(m, dict) else m
    return str(name)[:200] if isinstance(name, (str, int, float)) and not isinstance(name, bool) else ""


class Worker:
    """Claims and scores jobs. Plots are drawn after the result is written, while the queue is
    empty (or when more than ``MAX_PENDING_PLOTS`` wait), so they never hold up scoring."""

    MAX_PENDING_PLOTS = 8

    def __init__(self, board: Board, *, name: str | None = None, lease_s: float = jobs.DEFAULT_LEASE_S,
                 poll_s: float = 0.5, hold_s: float = 0.0, make_plots: bool = True):
        self.board = board
        self.name = name or f"{socket.gethostname()}:{os.getpid()}"
        self.lease_s = lease_s
        self.poll_s = poll_s
        self.hold_s = hold_s        # test hook: wait this long after claiming, as a slow scorer would
        self.make_plots = make_plots
        self.stop = threading.Event()
        self.pending: deque = deque()

    def run(self, max_jobs: int | None = None, exit_when_idle: bool = False) -> int:
        """Score jobs until stopped (or ``max_jobs`` done, or idle with ``exit_when_idle``)."""
        done = 0
        idle = self.poll_s
        while not self.stop.is_set():
            try:
                job = jobs.claim(self.board.engine, self.name, self.lease_s)
            except Exception:   # database away for a moment: retry, never die
                log.exception("claim failed")
                job = None
            if job is None:
                if self.pending:
                    self.draw_one()
                    continue
                if exit_when_idle:
                    break
                self.stop.wait(idle)
                idle = min(idle * 1.5, max(self.poll_s, 2.0))
                continue
            idle = self.poll_s
            self.process(job)
            done += 1
            while len(self.pending) > self.MAX_PENDING_PLOTS:
                self.draw_one()
            if max_jobs is not None and done >= max_jobs:
                break
        while self.pending and not self.stop.is_set():
            self.draw_one()
        return done

    def draw_one(self) -> None:
        job, results, details = self.pending.popleft()
        try:
            from boatbench.leaderboard.plots import result_plots

            pngs = result_plots(results, details.get("yaw_stats"), details.get("count_missing"))
            jobs.attach_plots(self.board.engine, job, {k: self.board.files.put(v) for k, v in pngs.items()})
        except Exception:
            log.exception("plots for submission %s failed", job.submission_id)

    def process(self, job: jobs.Job) -> None:
        lost = threading.Event()
        finished = threading.Event()

        def beat():
            while not finished.wait(max(self.lease_s / 3, 0.05)):
                try:
                    if not jobs.heartbeat(self.board.engine, job, self.lease_s):
                        lost.set()
                        return
                except Exception:
                    log.exception("heartbeat failed")

        t = threading.Thread(target=beat, name="heartbeat", daemon=True)
        t.start()
        try:
            if self.hold_s:
                self.stop.wait(self.hold_s)
            data = self.board.files.get(job.sha256)
            details: dict = {}
            try:
                results = score_file(data, job.filename, job.kind, dataset=job.dataset, split=job.split,
                                     task=job.task, data_root=job.data_root, gt_file=job.gt_file,
                                     details=details)
            except Rejected as exc:
                jobs.fail(self.board.engine, job, exc.lines)
                return
            except HostProblem as exc:
                log.error("phase ground truth for submission %s: %s", job.submission_id, "; ".join(exc.lines))
                jobs.fail(self.board.engine, job, ["the ground truth of this phase could not be loaded; "
                                                   "the hosts can see why and re-score it"],
                          internal="\n".join(exc.lines))
                return
            except Exception:
                log.exception("scoring submission %s failed", job.submission_id)
                jobs.fail(self.board.engine, job, ["internal error while scoring this submission; "
                                                   "the hosts can see the details and re-score it"],
                          internal=traceback.format_exc()[-20000:])
                return
            if lost.is_set():
                return
            written = jobs.finish(self.board.engine, job, results, ranking.flatten_metrics(results), {},
                                  method_name(results))
            if written and self.make_plots:
                self.pending.append((job, results, details))
        finally:
            finished.set()
            t.join()


def run_worker(url: str, storage: str, *, name: str | None = None, lease_s: float = jobs.DEFAULT_LEASE_S,
               poll_s: float = 0.5, hold_s: float = 0.0, max_jobs: int | None = None,
               exit_when_idle: bool = False, make_plots: bool = True) -> int:
    """The ``worker`` command: runs until SIGTERM/SIGINT (the current job is finished first)."""
    board = Board(url, storage)
    w = Worker(board, name=name, lease_s=lease_s, poll_s=poll_s, hold_s=hold_s, make_plots=make_plots)

    def _stop(*_):
        w.stop.set()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)
    try:
        return w.run(max_jobs=max_jobs, exit_when_idle=exit_when_idle)
    finally:
        board.close()
