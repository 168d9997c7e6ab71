"""Load test of the leaderboard service: concurrent uploads, several web processes and workers.

Sets up a challenge in a fresh database of its own (a new PostgreSQL database on the server of
``--db``, dropped afterwards; or a temporary SQLite file with ``--db sqlite``), with ``--teams``
teams and one public yaw phase on the small synthetic benchmark whose limits admit the load.
Starts ``--web`` web processes (``boatbench leaderboard serve --workers 0``, each on its own
loopback port) and ``--workers`` standalone workers (``boatbench leaderboard worker``) as real
subprocesses, fires ``--uploads`` concurrent uploads (valid yaw submissions of three sizes:
plain yaw, with 36-bin and with 72-bin distributions; round-robin over the web processes) while
a second client loads pages (home, phase page, board JSON, submission pages), waits until the
queue is empty, and checks in the database that every submission was scored exactly once (one
finished result each, one result write, one attempt, and the metrics the upload implies).

Reports upload latency p50/p95 (ms), time from the first upload to an empty queue (s), page
latency p95 under load (ms), peak resident memory (MiB) of the web and worker processes (a
worker's scoring child included: the peak of the sampled process tree), as a Markdown table or
JSON (``--json``). Loopback only; ``--timeout`` bounds the whole run (subprocesses are killed);
exit 0 when every submission was scored exactly once, 1 when not (or on a fault), 2 on a wrong
flag.

    python benchmarks/load_leaderboard.py --db postgresql+psycopg://USER:PW@127.0.0.1:5432/DB
    python benchmarks/load_leaderboard.py --db sqlite --uploads 10 --teams 2 --web 1 --workers 1 --json
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import math
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

PG_ENV = "BOATBENCH_TEST_POSTGRES_URL"
PG_FORM = "postgresql+psycopg://USER:PW@HOST/DB"
SIZES = (0, 36, 72)          # distribution bins of a submission: 0 = yaw only
ROLES = ("web", "worker")


class UsageError(Exception):
    """A wrong flag or value (exit 2)."""


# ---------------------------------------------------------------- database


class LoadDatabase:
    """A fresh database for the run: a new PostgreSQL database (or schema, when the role may not
    create databases) on the server of ``base``, or a SQLite file in ``tmp``."""

    def __init__(self, base: str, tmp: Path):
        from sqlalchemy import create_engine, text
        from sqlalchemy.engine import make_url

        self.backend, self._drop = "sqlite", None
        if base == "sqlite":
            self.url = f"sqlite:///{tmp / 'load.db'}"
            return
        base = check_db_url(base)
        parsed = make_url(base)
        self.backend = "postgresql"
        name = "boatbench_load_" + secrets.token_hex(4)
        admin = create_engine(base, isolation_level="AUTOCOMMIT")
        try:
            with admin.connect():
                pass
        except Exception as exc:
            admin.dispose()
            first = str(getattr(exc, "orig", exc)).strip().splitlines()[0]
            raise UsageError(f"--db: cannot connect to the PostgreSQL server: {first}") from None
        try:
            with admin.connect() as c:
                c.execute(text(f'CREATE DATABASE "{name}"'))
            self.url = parsed.set(database=name).render_as_string(hide_password=False)
            self._drop = f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'
        except Exception as exc:
            if "permission denied" not in str(exc).lower():
                admin.dispose()
                raise
            from urllib.parse import quote

            with admin.connect() as c:
                c.execute(text(f'CREATE SCHEMA "{name}"'))
            sep = "&" if "?" in base else "?"
            self.url = f"{base}{sep}options={quote('-csearch_path=' + name)}"
            self._drop = f'DROP SCHEMA IF EXISTS "{name}" CASCADE'
        self._admin = admin

    def drop(self) -> None:
        if self._drop:
            from sqlalchemy import text

            with self._admin.connect() as c:
                c.execute(text(self._drop))
            self._admin.dispose()
            self._drop = None


def check_db_url(url: str) -> str:
    """The PostgreSQL URL, normalised; raises :class:`UsageError` for anything else or a host
    that is not loopback."""
    from sqlalchemy.engine import make_url

    from boatbench.leaderboard.db import normalize_url

    url = normalize_url(url)
    try:
        parsed = make_url(url)
    except Exception:
        raise UsageError(f"--db: not a database URL (expected {PG_FORM} or 'sqlite')") from None
    if not parsed.drivername.startswith("postgresql"):
        raise UsageError(f"--db: expected {PG_FORM} or 'sqlite', got {parsed.drivername!r}")
    if parsed.host not in (None, "127.0.0.1", "localhost", "::1"):
        raise UsageError(f"--db: the load test runs on loopback only, not on host {parsed.host!r}")
    return url


def setup_challenge(url: str, storage: Path, data_root: Path, n_teams: int) -> dict:
    """One challenge with one public yaw phase on synth-uav val (no per-day or total limits),
    ``n_teams`` teams with a token each."""
    from boatbench.leaderboard.service import Board

    b = Board(url, storage)
    try:
        b.create_challenge("load", "Load test", "concurrent uploads")
        phase = b.add_phase("load", "dev", dataset="synth-uav", split="val", task="yaw", public=True,
                            gt_public=True, data_root=str(data_root), max_per_day=None, max_total=None,
                            max_attempts=None)
        tokens = {}
        for i in range(n_teams):
            name = f"team{i:02d}"
            b.add_team(name)
            tokens[name] = b.issue_token(name)
    finally:
        b.close()
    return {"phase": phase, "tokens": tokens}


# ---------------------------------------------------------------- uploads


def submission(annotations: list[dict], offset: float, bins: int, name: str) -> bytes:
    """Every labelled box at truth + ``offset`` degrees (so its median error is ``offset``),
    with a ``bins``-bin distribution peaked there when ``bins`` > 0."""
    preds = []
    for a in annotations:
        yaw = (a["yaw"] + offset) % 360.0
        p = {"annotation_id": a["id"], "yaw": yaw}
        if bins:
            k = int(yaw // (360.0 / bins)) % bins
            probs = [0.5 / (bins - 1)] * bins
            probs[k] = 0.5
            p["yaw_probs"] = probs
        preds.append(p)
    doc = {"dataset": "synth-uav", "split": "val", "task": "yaw", "method": {"name": name},
           "predictions": preds}
    if bins:
        doc["yaw_bins"] = bins
    return json.dumps(doc).encode()


def labelled(data_root: Path) -> list[dict]:
    doc = json.loads((data_root / "synth-uav" / "annotations" / "instances_val.json").read_text())
    return [a for a in doc["annotations"] if a.get("yaw") is not None and not a.get("ignore")]


def percentile(values: list[float], q: float) -> float | None:
    """Nearest-rank percentile (``q`` in 0..100); None for no values."""
    if not values:
        return None
    v = sorted(values)
    return v[max(0, math.ceil(q / 100.0 * len(v)) - 1)]


# ---------------------------------------------------------------- processes and memory


class Procs:
    """The subprocesses of the run, by role; all killed on :meth:`stop`."""

    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.by_role: dict[str, list[subprocess.Popen]] = {r: [] for r in ROLES}

    def start_worker(self, url: str, storage: Path, i: int, plots: bool, max_pending_plots: int = 8) -> None:
        log = open(self.tmp / f"worker{i}.log", "wb")
        cmd = [sys.executable, "-m", "boatbench", "leaderboard", "worker", "--db", url, "--storage", str(storage),
               "--name", f"load-worker{i}", "--poll", "0.2", "--max-pending-plots", str(max_pending_plots)] \
            + ([] if plots else ["--no-plots"])
        self.by_role["worker"].append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log,
                                                       stderr=subprocess.STDOUT))
        log.close()

    def start_web(self, url: str, storage: Path, i: int, upload_rate: int, deadline: float) -> str:
        """A web process on a free loopback port; returns its base address."""
        log_path = self.tmp / f"web{i}.log"
        log = open(log_path, "wb")
        cmd = [sys.executable, "-m", "boatbench", "leaderboard", "serve", "--db", url, "--storage", str(storage),
               "--host", "127.0.0.1", "--port", "0", "--workers", "0", "--upload-rate", str(upload_rate),
               "--anonymous-rate", "0"]     # every simulated reader has this one address
        p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        log.close()
        self.by_role["web"].append(p)
        while time.monotonic() < deadline:
            m = re.search(r"serving at (http://127\.0\.0\.1:\d+)/", log_path.read_text(errors="replace"))
            if m:
                return m.group(1)
            if p.poll() is not None:
                break
            time.sleep(0.1)
        if p.poll() is None:
            raise TimeoutError(f"web process {i} did not start within the time left")
        raise RuntimeError(f"web process {i} did not start: " + log_path.read_text(errors="replace")[-2000:])

    def all(self) -> list[subprocess.Popen]:
        return [p for r in ROLES for p in self.by_role[r]]

    def stop(self, grace: float = 10.0) -> None:
        for p in self.all():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        end = time.monotonic() + grace
        for p in self.all():
            try:
                p.wait(timeout=max(end - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _children(pid: int) -> list[int]:
    out = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                out += [int(x) for x in f.read().split()]
    except OSError:
        pass
    return out


def _rss_kib(pid: int, field: str = "VmRSS") -> int:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


class MemorySampler:
    """Peak resident memory per role, in MiB: of one process (its tree: a worker's scoring child
    included) sampled every ``every_s``, and the kernel's high-water mark (``VmHWM``) of the
    processes themselves. psutil when installed, else /proc (Linux)."""

    def __init__(self, procs: Procs, every_s: float = 0.2):
        self.procs, self.every_s = procs, every_s
        self.tree_peak = {r: 0.0 for r in ROLES}
        self.hwm = {r: 0.0 for r in ROLES}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        try:
            import psutil
        except ImportError:
            psutil = None
        self._psutil = psutil
        self.source = "psutil" if psutil else "/proc"

    def _tree_mib(self, pid: int) -> float:
        if self._psutil:
            try:
                p = self._psutil.Process(pid)
                return sum(q.memory_info().rss for q in [p] + p.children(recursive=True)) / 2**20
            except self._psutil.Error:
                return 0.0
        total, todo = 0, [pid]
        while todo:
            q = todo.pop()
            total += _rss_kib(q)
            todo += _children(q)
        return total / 1024

    def sample(self) -> None:
        for role in ROLES:
            for p in self.procs.by_role[role]:
                if p.poll() is None:
                    self.tree_peak[role] = max(self.tree_peak[role], self._tree_mib(p.pid))
                    self.hwm[role] = max(self.hwm[role], _rss_kib(p.pid, "VmHWM") / 1024)

    def _run(self) -> None:
        while not self._stop.wait(self.every_s):
            self.sample()

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self.sample()
        self._stop.set()
        self._thread.join(5)


# ---------------------------------------------------------------- the run


def newly_plotted(engine, seen: dict[int, float]) -> None:
    """Note the time (Unix seconds) at which each finished submission is first seen with its plots."""
    from sqlalchemy import select

    from boatbench.leaderboard.tables import submissions as s

    now = time.time()
    with engine.connect() as c:
        rows = c.execute(select(s.c.id, s.c.finished_at, s.c.plots).where(
            s.c.status == "finished", s.c.plots.is_not(None))).all()
    for sid, finished_at, plots in rows:
        if plots and sid not in seen:
            seen[sid] = now - finished_at


def queue_left(engine) -> int:
    from sqlalchemy import func, select

    from boatbench.leaderboard.tables import submissions

    with engine.connect() as c:
        return c.execute(select(func.count()).where(submissions.c.status.in_(("queued", "running")))).scalar()


def exactly_once(engine, phase: int, sent: dict[int, float]) -> dict:
    """Each uploaded submission, from the database: finished, one result write, one attempt,
    median error equal to its offset; and no submission that was not uploaded."""
    from sqlalchemy import select

    from boatbench.leaderboard.tables import submissions as s

    with engine.connect() as c:
        rows = c.execute(select(s.c.id, s.c.status, s.c.scored_count, s.c.attempts, s.c.metrics, s.c.results,
                                s.c.worker).where(s.c.phase_id == phase)).all()
    problems = []
    by_id = {r.id: r for r in rows}
    for sid, offset in sorted(sent.items()):
        r = by_id.get(sid)
        if r is None:
            problems.append(f"submission {sid}: not in the database")
            continue
        if (r.status, r.scored_count, r.attempts) != ("finished", 1, 1):
            problems.append(f"submission {sid}: status {r.status}, {r.scored_count} result writes, "
                            f"{r.attempts} attempts (expected finished, 1, 1)")
            continue
        med = (r.metrics or {}).get("yaw.median_error")
        if r.results is None or med is None or abs(med - offset) > 1e-6:
            problems.append(f"submission {sid}: median error {med}, expected {offset}")
    extra = sorted(set(by_id) - set(sent))
    if extra:
        problems.append(f"{len(extra)} submissions in the database that were not uploaded: {extra[:5]}")
    return {"ok": not problems and len(sent) > 0, "submissions": len(sent),
            "finished_once": sum(1 for r in rows if (r.status, r.scored_count, r.attempts) == ("finished", 1, 1)),
            "workers_used": len({r.worker for r in rows if r.worker}), "problems": problems[:20]}


def run(args, tmp: Path, procs: Procs, deadline: float, notice) -> dict:
    import httpx
    from tqdm import tqdm

    from boatbench.leaderboard.db import make_engine

    database = LoadDatabase(args.db, tmp)
    try:
        data_root = Path(args.data_root) if args.data_root else None
        if data_root is None:
            from boatbench.synth import write_benchmark

            notice("writing the small synthetic benchmark ...")
            data_root = tmp / "data"
            write_benchmark(data_root, preset="small", seed=0, datasets=("synth-uav",), workers=1)
        anns = labelled(data_root)
        storage = tmp / "files"
        info = setup_challenge(database.url, storage, data_root, args.teams)
        phase, tokens = info["phase"], info["tokens"]
        teams = sorted(tokens)
        notice(f"starting {args.workers} workers and {args.web} web processes ({database.backend}) ...")
        for i in range(args.workers):
            procs.start_worker(database.url, storage, i, args.plots, args.max_pending_plots)
        bases = [procs.start_web(database.url, storage, i, max(30, args.uploads), deadline) for i in range(args.web)]
        memory = MemorySampler(procs)
        memory.start()
        engine = make_engine(database.url)

        # a mix of sizes; offset i % 9 * 5 degrees, so every submission's median error is known
        plan = [(teams[i % len(teams)], float(i % 9) * 5.0, SIZES[i % len(SIZES)]) for i in range(args.uploads)]
        bodies = {(o, b): submission(anns, o, b, f"load-{b}bins") for _, o, b in plan}
        sizes_kib = sorted({round(len(v) / 1024, 1) for v in bodies.values()})
        sent: dict[int, float] = {}
        owner: dict[int, str] = {}
        upload_ms: list[float] = []
        refused: list[str] = []
        page_ms: list[float] = []
        page_ms_uploading: list[float] = []
        uploading = threading.Event()
        page_errors: list[str] = []
        plot_wait: dict[int, float] = {}     # submission id -> seconds from its result to its plots
        plots_done_after = None
        stop_pages = threading.Event()
        lock = threading.Lock()

        def left_s() -> float:
            return max(deadline - time.monotonic(), 0.1)

        with httpx.Client(timeout=httpx.Timeout(min(120.0, left_s())), trust_env=False,
                          limits=httpx.Limits(max_connections=args.uploads + 8,
                                              max_keepalive_connections=args.uploads + 8)) as client:
            def upload(i: int) -> None:
                team, offset, bins = plan[i]
                t0 = time.perf_counter()
                try:
                    r = client.post(f"{bases[i % len(bases)]}/api/phases/{phase}/submissions",
                                    headers={"Authorization": f"Bearer {tokens[team]}"},
                                    files={"file": (f"{team}-{i}.json", bodies[(offset, bins)], "application/json")})
                except httpx.HTTPError as exc:
                    with lock:
                        refused.append(f"upload {i}: {type(exc).__name__}: {exc}")
                    return
                ms = (time.perf_counter() - t0) * 1000
                with lock:
                    if r.status_code == 201:
                        upload_ms.append(ms)
                        sent[r.json()["id"]] = offset
                        owner[r.json()["id"]] = team
                    else:
                        refused.append(f"upload {i}: HTTP {r.status_code} {r.text[:200]}")

            def pages() -> None:
                k = 0
                while not stop_pages.is_set() and time.monotonic() < deadline:
                    with lock:
                        ids = sorted(sent)
                    paths = [("/", None), (f"/phases/{phase}", None), (f"/phases/{phase}/leaderboard.json", None)]
                    if ids:   # a submission page as its signed-in team sees it
                        sid = ids[(k // 4) % len(ids)]
                        paths.append((f"/submissions/{sid}", {"Cookie": f"bb_token={tokens[owner[sid]]}"}))
                    path, headers = paths[k % len(paths)]
                    base = bases[k % len(bases)]
                    k += 1
                    during_uploads = uploading.is_set()
                    t0 = time.perf_counter()
                    try:
                        r = client.get(base + path, headers=headers)
                        ok = r.status_code == 200
                        why = f"HTTP {r.status_code}"
                    except httpx.HTTPError as exc:
                        ok, why = False, type(exc).__name__
                    ms = (time.perf_counter() - t0) * 1000
                    with lock:
                        page_ms.append(ms)
                        if during_uploads:
                            page_ms_uploading.append(ms)
                        if not ok:
                            page_errors.append(f"{path}: {why}")

            page_thread = threading.Thread(target=pages, daemon=True)
            page_thread.start()
            notice(f"{args.uploads} concurrent uploads from {len(teams)} teams over {len(bases)} web processes ...")
            t_start = time.monotonic()
            uploading.set()
            with concurrent.futures.ThreadPoolExecutor(args.uploads) as pool:
                list(pool.map(upload, range(args.uploads)))
            upload_wall = time.monotonic() - t_start
            uploading.clear()
            if time.monotonic() > deadline:     # uploads cut off by the client's deadline timeout
                raise TimeoutError(f"the uploads were not all answered within --timeout {args.timeout:g} s")
            with tqdm(total=len(sent), desc="scored", unit="sub", file=sys.stderr, leave=False) as bar:
                while (left := queue_left(engine)) > 0:
                    bar.update(len(sent) - left - bar.n)
                    if args.plots:
                        newly_plotted(engine, plot_wait)
                    if time.monotonic() > deadline:
                        raise TimeoutError(f"the queue was not empty within --timeout {args.timeout:g} s "
                                           f"({left} left)")
                    time.sleep(0.2)
            empty_after = time.monotonic() - t_start
            stop_pages.set()
            if args.plots:      # the result pages wait for their plots after the queue is empty, too
                while True:
                    newly_plotted(engine, plot_wait)
                    if len(plot_wait) >= len(sent):
                        plots_done_after = time.monotonic() - t_start
                        break
                    if time.monotonic() > deadline:
                        raise TimeoutError(f"not every result had its plots within --timeout {args.timeout:g} s "
                                           f"({len(sent) - len(plot_wait)} left)")
                    time.sleep(0.2)
            page_thread.join(30)
        memory.stop()
        check = exactly_once(engine, phase, sent)
        if refused:
            check["ok"] = False
            check["problems"] = (refused[:10] + check["problems"])[:20]
        engine.dispose()
    finally:
        procs.stop()
        database.drop()

    def r1(x):
        return None if x is None else round(x, 1)

    return {
        "config": {"uploads": args.uploads, "teams": args.teams, "web_processes": args.web,
                   "workers": args.workers, "database": database.backend, "plots": args.plots,
                   "max_pending_plots": args.max_pending_plots,
                   "upload_sizes_kib": sizes_kib, "labelled_boxes": len(anns)},
        "machine": {"cpus": os.cpu_count(), "load_average_1min": r1(os.getloadavg()[0])},
        "uploads": {"accepted": len(upload_ms), "refused": len(refused), "p50_ms": r1(percentile(upload_ms, 50)),
                    "p95_ms": r1(percentile(upload_ms, 95)), "max_ms": r1(max(upload_ms, default=None)),
                    "all_sent_s": r1(upload_wall)},
        "queue": {"empty_after_s": r1(empty_after),
                  "submissions_per_s": r1(len(sent) / empty_after if empty_after > 0 else None),
                  "all_plots_after_s": r1(plots_done_after),
                  "plots_after_result_p50_s": r1(percentile(list(plot_wait.values()), 50)),
                  "plots_after_result_p95_s": r1(percentile(list(plot_wait.values()), 95))},
        "pages": {"requests": len(page_ms), "errors": len(page_errors), "p50_ms": r1(percentile(page_ms, 50)),
                  "p95_ms": r1(percentile(page_ms, 95)), "during_uploads_requests": len(page_ms_uploading),
                  "during_uploads_p95_ms": r1(percentile(page_ms_uploading, 95)),
                  "error_examples": page_errors[:5]},
        "memory_mib": {"source": memory.source,
                       "web_peak_rss": r1(memory.hwm["web"]), "worker_peak_rss": r1(memory.hwm["worker"]),
                       "worker_peak_rss_with_scoring_child": r1(memory.tree_peak["worker"])},
        "exactly_once": check,
    }


def markdown(rep: dict) -> str:
    c, u, q, p, m, e = (rep[k] for k in ("config", "uploads", "queue", "pages", "memory_mib", "exactly_once"))
    rows = [
        ("setup", f"{c['uploads']} uploads, {c['teams']} teams, {c['web_processes']} web, {c['workers']} workers, "
                  f"{c['database']}, {rep['machine']['cpus']} CPUs"),
        ("upload p50 / p95", f"{u['p50_ms']} ms / {u['p95_ms']} ms ({u['accepted']} accepted, {u['refused']} refused)"),
        ("all uploads answered after", f"{u['all_sent_s']} s"),
        ("time to empty queue", f"{q['empty_after_s']} s ({q['submissions_per_s']} submissions/s)"),
        ("every result with its plots after", f"{q['all_plots_after_s']} s (a result's plots came "
                                              f"{q['plots_after_result_p50_s']} s / {q['plots_after_result_p95_s']} s "
                                              f"after it, p50 / p95; --max-pending-plots {c['max_pending_plots']})"),
        ("page p50 / p95 under load", f"{p['p50_ms']} ms / {p['p95_ms']} ms ({p['requests']} requests, "
                                      f"{p['errors']} errors)"),
        ("page p95 while the uploads arrive", f"{p['during_uploads_p95_ms']} ms "
                                              f"({p['during_uploads_requests']} requests)"),
        ("peak RSS, web process", f"{m['web_peak_rss']} MiB"),
        ("peak RSS, worker process", f"{m['worker_peak_rss']} MiB ({m['worker_peak_rss_with_scoring_child']} MiB "
                                     "with its scoring child)"),
        ("each scored exactly once", ("yes" if e["ok"] else "NO") + f" ({e['finished_once']}/{e['submissions']}, "
                                     f"{e['workers_used']} workers used)"),
    ]
    out = ["| measure | value |", "|---|---|"] + [f"| {a} | {b} |" for a, b in rows]
    out += [f"- {x}" for x in e["problems"]]
    return "\n".join(out)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", default=os.environ.get(PG_ENV),
                    help=f"PostgreSQL server URL (a fresh database is created there and dropped), or 'sqlite' "
                         f"(default ${PG_ENV})")
    ap.add_argument("--uploads", type=int, default=200, help="concurrent uploads (default 200)")
    ap.add_argument("--teams", type=int, default=10, help="teams, uploads are spread round-robin (default 10)")
    ap.add_argument("--web", type=int, default=2, help="web processes (default 2)")
    ap.add_argument("--workers", type=int, default=3, help="standalone worker processes (default 3)")
    ap.add_argument("--data-root", default=None, help="a data root holding synth-uav (default: write the small preset)")
    ap.add_argument("--plots", action=argparse.BooleanOptionalAction, default=True,
                    help="workers draw result plots (after the queue is empty; default on)")
    ap.add_argument("--max-pending-plots", type=int, default=8, metavar="N",
                    help="the workers' plot backlog: they draw plots once more than N results wait (default 8)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds for the whole run (default 900)")
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    args = ap.parse_args(argv)
    if not args.db:
        raise UsageError(f"--db: no database given (pass --db URL or 'sqlite', or set {PG_ENV})")
    if args.db != "sqlite":
        check_db_url(args.db)
    for name, lo, hi in (("uploads", 1, 1000), ("teams", 1, 100), ("web", 1, 8), ("workers", 1, 16),
                         ("max_pending_plots", 0, 10000)):
        v = getattr(args, name)
        if not lo <= v <= hi:
            raise UsageError(f"--{name.replace('_', '-')}: {v} is out of range {lo}..{hi}")
    if not 1 <= args.timeout <= 7200:
        raise UsageError(f"--timeout: {args.timeout:g} s is out of range 1..7200")
    if args.data_root and not (Path(args.data_root) / "synth-uav" / "annotations" / "instances_val.json").is_file():
        raise UsageError(f"--data-root: {args.data_root}: no synth-uav/annotations/instances_val.json")
    return args


def main(argv=None) -> int:
    try:
        args = parse_args(argv)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    deadline = time.monotonic() + args.timeout
    tmp = Path(tempfile.mkdtemp(prefix="bb-load-"))
    procs = Procs(tmp)

    def watchdog():   # the last resort: kill everything a little after the deadline
        if not done.wait(args.timeout + 30):
            for p in procs.all():
                if p.poll() is None:
                    p.kill()
            print(f"error: --timeout: the run did not stop within {args.timeout:g} s", file=sys.stderr)
            os._exit(1)

    done = threading.Event()
    threading.Thread(target=watchdog, daemon=True).start()
    try:
        rep = run(args, tmp, procs, deadline, lambda m: print(m, file=sys.stderr, flush=True))
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except TimeoutError as exc:
        print(f"error: --timeout: {exc}", file=sys.stderr)
        return 1
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        done.set()
        procs.stop()
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(rep, indent=2) if args.json else markdown(rep))
    return 0 if rep["exactly_once"]["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
