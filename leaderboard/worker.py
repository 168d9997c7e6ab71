"""Scoring workers: claim a job, score it with :func:`boatbench.scoring.evaluate`, write the result.

A worker is a plain process (``boatbench leaderboard worker``); ``serve`` starts some locally and
more can run on other machines against the same PostgreSQL database and shared file store. A
heartbeat thread extends the lease while the scorer runs. Nothing here trusts the upload: the
file is written under a fixed name in a private temporary folder and handed to the scorer, which
checks it again.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import tempfile
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from boatbench.leaderboard import jobs, ranking
from boatbench.leaderboard.uncertainty import add_intervals
from boatbench.leaderboard.services import Services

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


DEFAULT_JOB_TIMEOUT_S = 600.0
DEFAULT_JOB_MEMORY_MB = 1024
DEFAULT_RETENTION_DAYS = 7.0
PURGE_EVERY_S = 3600.0
DB_RETRY_MAX_S = 30.0         # longest wait between two tries of a result write while the database is away


class TooCostly(Exception):
    """Scoring the upload went over the worker's time or memory limit; ``lines`` say which."""

    def __init__(self, lines: list[str]):
        super().__init__(lines[0])
        self.lines = lines


def load_ground_truth(dataset: str, split: str, data_root: str | None = None, gt_file: str | None = None):
    """The phase's ground truth; raises :class:`HostProblem` when it cannot be loaded."""
    from boatbench.dataset.registry import load_split
    from boatbench.errors import InputError

    try:
        return load_split(dataset, split, data_root=data_root, gt_file=gt_file)
    except InputError as exc:
        raise HostProblem(exc.lines()) from None


def score_file(data: bytes, filename: str, kind: str, *, dataset: str, split: str, task: str,
               data_root: str | None = None, gt_file: str | None = None,
               details: dict | None = None, gt=None) -> dict:
    """Score one upload with the real scorer; raises :class:`Rejected` for the team's mistakes.

    ``details`` receives the scorer's per-box statistics (for the plots); ``gt``: the ground
    truth, when already loaded."""
    from boatbench.errors import InputError
    from boatbench.scoring import evaluate

    if gt is None:
        gt = load_ground_truth(dataset, split, data_root, gt_file)
    suffix = ".zip" if kind == "zip" else ".json"
    name = filename if filename.lower().endswith(suffix) else Path(filename).stem + suffix
    with tempfile.TemporaryDirectory(prefix="bb-score-") as tmp:
        path = Path(tmp) / name
        path.write_bytes(data)
        try:
            results = evaluate(str(path), dataset=dataset, split=split, gt=gt, details=details)
        except InputError as exc:
            raise Rejected([_strip(line, tmp) for line in exc.lines()]) from None
    # the ground truth's own quirk warnings (docs/formats.md) are the hosts' business, not the team's:
    # they describe the hidden files (counts of images, videos, boxes), so results never carry them
    own = set(getattr(gt, "warnings", ()) or ())
    if own:
        results["warnings"] = [w for w in results.get("warnings", []) if w not in own]
    if results.get("task") not in (None, task):
        raise Rejected([f"{name}: /task: this phase takes {task!r} submissions (expected \"{task}\", "
                        f"got \"{results.get('task')}\")"])
    bound_free_form(results, name)
    return results


#: The stored result of a submission is bounded: its free-form part, the ``method`` object the file
#: brings, is refused past this many bytes of JSON; a warning longer than MAX_WARNING_CHARS (one
#: quoting the file's own key names, say) is cut, and at most MAX_WARNINGS are kept.
MAX_METHOD_BYTES = 4096
MAX_WARNING_CHARS = 300
MAX_WARNINGS = 20


def bound_free_form(results: dict, name: str) -> None:
    """Refuse a ``method`` over :data:`MAX_METHOD_BYTES` (:class:`Rejected`), a method name with an
    invisible or bidirectional control character, and cut the warnings to their bounds."""
    from boatbench.leaderboard.names import NameRefused, check_display_name

    size = len(json.dumps(results.get("method") or {}, ensure_ascii=False).encode())
    if size > MAX_METHOD_BYTES:
        raise Rejected([f"{name}: /method: {size} bytes of JSON (expected at most {MAX_METHOD_BYTES}: a name, "
                        "a short description and a few settings)"])
    try:
        check_display_name(method_name(results), "/method/name")
    except NameRefused as exc:
        raise Rejected([f"{name}: {exc}"]) from None
    warnings = [w if len(w) <= MAX_WARNING_CHARS else w[:MAX_WARNING_CHARS - 3] + "..."
                for w in results.get("warnings") or []]
    if len(warnings) > MAX_WARNINGS:
        warnings = warnings[:MAX_WARNINGS - 1] + [f"... and {len(warnings) - MAX_WARNINGS + 1} more warnings"]
    results["warnings"] = warnings


@dataclass
class Scored:
    """A scored job: what the worker stores. ``results`` (with ``"intervals"``) and ``details`` (the
    scorer's per-box statistics, for the plots) are the shown part's, the whole file's or, for a
    split test set, the public part's; ``scores``: their per-video scores for the file store
    (:func:`~boatbench.leaderboard.uncertainty.add_intervals`); ``private``: ``(results, scores)``
    of the private part of a split test set, else None."""

    results: dict
    details: dict
    scores: bytes
    private: tuple[dict, bytes] | None = None


def check_coverage(results: dict, details: dict, min_coverage: float) -> None:
    """The phase's coverage rule: a yaw file that predicts fewer than ``min_coverage`` of the split's
    labelled boxes is refused (:class:`Rejected`). The line says the rule, not the file's share: the
    share would count the hidden labels."""
    if results.get("task") != "yaw" or min_coverage <= 0:
        return
    stats = details["yaw_stats"]
    covered = int(np.count_nonzero(~np.isnan(stats.pred)))
    if covered < min_coverage * len(stats):
        pct = f"{100.0 * min_coverage:g}"
        raise Rejected([f"/predictions: fewer than {pct} % of the boxes of {results.get('dataset')} "
                        f"{results.get('split')} are predicted; this phase scores a file only when it predicts at "
                        f"least {pct} % of them (a box without a prediction counts as 180 degrees off)"])


def part_results(results: dict, details: dict, names: list[str]) -> tuple[dict, dict]:
    """The results and statistics of the videos ``names`` of a scored file (a part of a split test
    set), derived from its per-video statistics: the metrics by
    :func:`boatbench.scoring.intervals.part_metrics` (the metrics declare their statistics, so any
    set of videos combines), the breakdowns from those videos' pooled per-box statistics; equal to
    scoring the file's predictions of those videos alone. The file is read and resolved once, and
    its warnings are the whole file's, so a part never fails and never tells which videos it holds."""
    from boatbench.scoring import intervals as iv
    from boatbench.scoring import yaw_metrics as ym
    from boatbench.scoring.scorer import _plain

    count_missing = bool(details["count_missing"])
    pooled = ym.combine([details["video_yaw_stats"][n] for n in names])
    part = {"yaw_stats": pooled, "count_missing": count_missing,
            "video_yaw_stats": {n: details["video_yaw_stats"][n] for n in names}}
    if "video_tracking_stats" in details:
        part["video_tracking_stats"] = {n: details["video_tracking_stats"][n] for n in names}
    out = dict(results, per_video={n: results["per_video"][n] for n in names},
               metrics=_plain(iv.part_metrics(iv.video_scores(results, details), names)))
    if "breakdowns" in results:
        out["breakdowns"] = _plain(ym.breakdowns(pooled, count_missing=count_missing))
    return out, part


def score_job(data: bytes, filename: str, kind: str, *, gt, private_videos=None, min_coverage: float = 0.0,
              **kw) -> Scored:
    """Everything a job computes: the file scored once (its check, the phase's coverage rule), for a
    split test set each part derived from that scoring by masks, and the intervals and per-video
    scores of what is stored. Raises :class:`Rejected`."""
    details: dict = {}
    results = score_file(data, filename, kind, details=details, gt=gt, **kw)
    check_coverage(results, details, min_coverage)
    if not private_videos:
        return Scored(results, details, add_intervals(results, details))
    hidden = set(private_videos)
    public = part_results(results, details, [v for v in gt.videos if v not in hidden])
    private = part_results(results, details, [v for v in gt.videos if v in hidden])
    return Scored(public[0], public[1], add_intervals(*public), (private[0], add_intervals(*private)))


def score_limited(data: bytes, filename: str, kind: str, *, timeout_s: float | None, memory_mb: int | None,
                  hold_s: float = 0.0, **kw) -> Scored:
    """:func:`score_job` (scoring, parts, intervals and per-video scores: all of a job's work) in a
    forked child process under one wall-clock and one address-space limit for the whole job.
    Raises :class:`Rejected`, :class:`TooCostly`, or RuntimeError (with the child's traceback)
    for a fault of the scorer."""
    import multiprocessing
    import pickle

    with tempfile.TemporaryDirectory(prefix="bb-job-") as tmp:
        out = Path(tmp) / "outcome.pickle"

        def child():
            _die_with_parent(signal.SIGKILL)
            if memory_mb:
                import resource

                limit = _vm_bytes() + (int(memory_mb) << 20)
                resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            try:
                if hold_s:
                    time.sleep(hold_s)
                outcome = ("ok", score_job(data, filename, kind, **kw))
            except Rejected as exc:
                outcome = ("rejected", exc.lines)
            except MemoryError:
                outcome = ("memory", None)
            except BaseException:   # noqa: BLE001 - reported to the hosts
                outcome = ("error", traceback.format_exc()[-20000:])
            try:
                out.write_bytes(pickle.dumps(outcome, protocol=pickle.HIGHEST_PROTOCOL))
            except MemoryError:
                out.write_bytes(pickle.dumps(("memory", None)))

        proc = multiprocessing.get_context("fork").Process(target=child, name="bb-score", daemon=True)
        proc.start()
        proc.join(timeout_s)
        if proc.is_alive():
            proc.kill()
            proc.join()
            raise TooCostly([f"scoring took longer than {timeout_s:g} s, the workers' time limit per "
                             "submission (the hosts set it with 'worker --job-timeout')"])
        outcome = pickle.loads(out.read_bytes()) if out.exists() else None
    memory_line = [f"scoring needed more than {memory_mb} MiB of memory, the workers' limit per submission "
                   "(the hosts set it with 'worker --job-memory-mb'); submit fewer boxes"]
    if outcome is None:
        if proc.exitcode == -signal.SIGKILL or (memory_mb and proc.exitcode not in (0, None)):
            raise TooCostly(memory_line)
        raise RuntimeError(f"the scoring process ended with exit code {proc.exitcode} and no result")
    if outcome[0] == "ok":
        return outcome[1]
    if outcome[0] == "rejected":
        raise Rejected(outcome[1])
    if outcome[0] == "memory":
        raise TooCostly(memory_line)
    raise RuntimeError(outcome[1])


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0][:300]


def _vm_bytes() -> int:
    """This process's current virtual memory size (Linux ``VmSize``), bytes."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _die_with_parent(sig: int) -> None:
    """In a child: get ``sig`` when the parent dies, however it dies (Linux)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, sig)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _strip(line: str, folder: str) -> str:
    """Show the file as the team named it, not where the worker put it."""
    return line.replace(folder + os.sep, "").replace(folder, "")


def method_name(results: dict) -> str:
    m = results.get("method")
    name = m.get("name") if isinstance(m, dict) else m
    return str(name)[:200] if isinstance(name, (str, int, float)) and not isinstance(name, bool) else ""


DEFAULT_MAX_PENDING_PLOTS = 8


class Worker:
    """Claims and scores jobs. Plots are drawn after the result is written, while the queue is
    empty, or when more than ``max_pending_plots`` results wait for theirs (0: right after each
    result), so they hold up scoring as little as the hosts choose.

    Database faults never end the worker: claiming and writing results are retried with
    exponential back-off (up to :data:`DB_RETRY_MAX_S` between tries); a job that cannot be
    scored (its stored file gone, the scorer crashing) is marked failed with an internal error
    for the hosts, and the worker goes on with the next one."""

    def __init__(self, services: Services, *, name: str | None = None, lease_s: float = jobs.DEFAULT_LEASE_S,
                 poll_s: float = 0.5, hold_s: float = 0.0, make_plots: bool = True,
                 max_pending_plots: int = DEFAULT_MAX_PENDING_PLOTS,
                 job_timeout_s: float | None = DEFAULT_JOB_TIMEOUT_S,
                 job_memory_mb: int | None = DEFAULT_JOB_MEMORY_MB,
                 retention_days: float | None = DEFAULT_RETENTION_DAYS):
        self.services = services
        self.store = services.store
        self.name = name or f"{socket.gethostname()}:{os.getpid()}"
        self.lease_s = lease_s
        self.poll_s = poll_s
        self.hold_s = hold_s        # test hook: the scorer waits this long first, as a slow one would
        self.make_plots = make_plots
        if max_pending_plots < 0:
            raise ValueError(f"max_pending_plots: expected >= 0, got {max_pending_plots}")
        self.max_pending_plots = max_pending_plots
        self.job_timeout_s = job_timeout_s
        self.job_memory_mb = job_memory_mb
        self.retention_days = retention_days
        self.stop = threading.Event()
        self.pending: deque = deque()
        self._next_purge = 0.0

    def run(self, max_jobs: int | None = None, exit_when_idle: bool = False) -> int:
        """Score jobs until stopped (or ``max_jobs`` done, or idle with ``exit_when_idle``)."""
        done = 0
        idle = self.poll_s
        backoff = self.poll_s
        while not self.stop.is_set():
            try:
                job = jobs.claim(self.store.engine, self.name, self.lease_s)
                backoff = self.poll_s
            except Exception as exc:   # database away: wait longer each time, never die
                log.warning("claim failed (%s); retrying in %.1f s", _first_line(exc), backoff)
                self.stop.wait(backoff)
                backoff = min(backoff * 2, DB_RETRY_MAX_S)
                continue
            if job is None:
                if self.pending:
                    self.draw_one()
                    continue
                self.purge_if_due()
                if exit_when_idle:
                    break
                self.stop.wait(idle)
                idle = min(idle * 1.5, max(self.poll_s, 2.0))
                continue
            idle = self.poll_s
            try:
                self.process(job)
            except Exception:   # noqa: BLE001 - a bad job never ends the worker
                log.exception("submission %s: unexpected fault", job.submission_id)
            done += 1
            while len(self.pending) > self.max_pending_plots:
                self.draw_one()
            if max_jobs is not None and done >= max_jobs:
                break
        while self.pending and not self.stop.is_set():
            self.draw_one()
        return done

    def purge_if_due(self) -> None:
        """Delete stored files of failed submissions past the retention period (hourly)."""
        if self.retention_days is None or time.monotonic() < self._next_purge:
            return
        self._next_purge = time.monotonic() + PURGE_EVERY_S
        try:
            n = self.services.submissions.purge_failed_files(self.retention_days * 86400.0)
            if n:
                log.info("deleted the files of %d failed submissions", n)
        except Exception:
            log.exception("purging failed submissions' files failed")

    def _retry(self, what: str, fn, *args) -> bool:
        """``fn(*args)`` until it runs (database faults retried with back-off); its result, or
        False when the worker is told to stop first."""
        wait = 0.5
        while True:
            try:
                return fn(*args)
            except Exception as exc:
                log.warning("%s failed (%s); retrying in %.1f s", what, _first_line(exc), wait)
            if self.stop.wait(wait):
                return False
            wait = min(wait * 2, DB_RETRY_MAX_S)

    def draw_one(self) -> None:
        job, results, details = self.pending.popleft()
        try:
            from boatbench.leaderboard.plots import result_plots

            from boatbench.leaderboard.plots import GROUND_TRUTH_PLOTS

            pngs = result_plots(results, details.get("yaw_stats"), details.get("count_missing"))
            if not job.gt_public:     # hidden ground truth: nothing that draws it is stored
                pngs = {k: v for k, v in pngs.items() if k not in GROUND_TRUTH_PLOTS}
            jobs.attach_plots(self.store.engine, job, {k: self.store.files.put(v) for k, v in pngs.items()})
        except Exception:
            log.exception("plots for submission %s failed", job.submission_id)

    def _fail(self, job: jobs.Job, lines: list[str], internal: str | None = None) -> None:
        self._retry(f"marking submission {job.submission_id} failed", jobs.fail, self.store.engine, job,
                    lines, internal)

    def process(self, job: jobs.Job) -> None:
        lost = threading.Event()
        finished = threading.Event()

        def beat():
            while not finished.wait(max(self.lease_s / 3, 0.05)):
                try:
                    if not jobs.heartbeat(self.store.engine, job, self.lease_s):
                        lost.set()
                        return
                except Exception as exc:
                    log.warning("heartbeat failed (%s)", _first_line(exc))

        t = threading.Thread(target=beat, name="heartbeat", daemon=True)
        t.start()
        try:
            try:
                data = self.store.files.get(job.sha256)
            except (OSError, ValueError) as exc:
                log.error("submission %s: stored file unreadable: %s", job.submission_id, exc)
                self._fail(job, ["internal error: the stored file of this submission cannot be read; "
                                 "the hosts can see why"],
                           internal=f"stored file {job.sha256} unreadable: {exc!r}")
                return
            try:
                gt = load_ground_truth(job.dataset, job.split, job.data_root, job.gt_file)
                # a split phase: the public part is shown, the private part kept
                done = score_limited(
                    data, job.filename, job.kind, timeout_s=self.job_timeout_s, memory_mb=self.job_memory_mb,
                    hold_s=self.hold_s, dataset=job.dataset, split=job.split, task=job.task, gt=gt,
                    private_videos=job.private_videos, min_coverage=job.min_coverage)
            except (Rejected, TooCostly) as exc:
                self._fail(job, exc.lines)
                return
            except HostProblem as exc:
                log.error("phase ground truth for submission %s: %s", job.submission_id, "; ".join(exc.lines))
                self._fail(job, ["the ground truth of this phase could not be loaded; "
                                 "the hosts can see why and re-score it"], internal="\n".join(exc.lines))
                return
            except Exception as exc:
                log.exception("scoring submission %s failed", job.submission_id)
                self._fail(job, ["internal error while scoring this submission; "
                                 "the hosts can see the details and re-score it"],
                           internal=(str(exc) if isinstance(exc, RuntimeError) else traceback.format_exc())[-20000:])
                return
            if lost.is_set():
                return
            results, details = done.results, done.details
            private = done.private and (done.private[0], ranking.flatten_metrics(done.private[0]))
            stored = (self.store.files.put(done.scores), done.private and self.store.files.put(done.private[1]))
            written = self._retry(f"writing the result of submission {job.submission_id}", jobs.finish,
                                  self.store.engine, job, results, ranking.flatten_metrics(results), {},
                                  method_name(results), private, stored)
            if written and self.make_plots:
                self.pending.append((job, results, details))
        finally:
            finished.set()
            t.join()


def run_worker(url: str, storage: str, *, name: str | None = None, lease_s: float = jobs.DEFAULT_LEASE_S,
               poll_s: float = 0.5, hold_s: float = 0.0, max_jobs: int | None = None,
               exit_when_idle: bool = False, make_plots: bool = True,
               max_pending_plots: int = DEFAULT_MAX_PENDING_PLOTS, **limits) -> int:
    """The ``worker`` command: runs until SIGTERM/SIGINT (the current job is finished first).
    ``limits``: ``job_timeout_s``, ``job_memory_mb``, ``retention_days`` of :class:`Worker`."""
    services = Services.open(url, storage)
    w = Worker(services, name=name, lease_s=lease_s, poll_s=poll_s, hold_s=hold_s, make_plots=make_plots,
               max_pending_plots=max_pending_plots, **limits)

    def _stop(*_):
        w.stop.set()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)
    try:
        return w.run(max_jobs=max_jobs, exit_when_idle=exit_when_idle)
    finally:
        services.close()
