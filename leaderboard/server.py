"""``serve``: migrate the database, start local scoring workers, run uvicorn on one socket.

Workers are child processes (``python -m boatbench leaderboard worker``) restarted when they
die; they stop with the server. The socket is bound before uvicorn starts, so ``--port 0``
gets a free port and the address printed is the real one.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time

from boatbench.leaderboard.app import Settings, create_app
from boatbench.leaderboard.service import Board


class WorkerPool:
    """N local worker processes, restarted (at most once per second each) when they exit."""

    def __init__(self, n: int, url: str, storage: str, extra: list[str] | None = None):
        self.n = n
        self.cmd = [sys.executable, "-m", "boatbench", "leaderboard", "worker", "--db", url,
                    "--storage", storage] + list(extra or [])
        self.procs: list[subprocess.Popen | None] = [None] * n
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="worker-pool", daemon=True)

    def start(self) -> None:
        for i in range(self.n):
            self.procs[i] = self._spawn(i)
        self._thread.start()

    def _spawn(self, i: int) -> subprocess.Popen:
        env = dict(os.environ, BOATBENCH_WORKER_NAME=f"{socket.gethostname()}:local{i}")
        return subprocess.Popen(self.cmd, env=env, stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent)

    def _watch(self) -> None:
        while not self._stop.wait(1.0):
            for i, p in enumerate(self.procs):
                if p is not None and p.poll() is not None and not self._stop.is_set():
                    self.procs[i] = self._spawn(i)

    def pids(self) -> list[int]:
        return [p.pid for p in self.procs if p is not None]

    def stop(self, grace: float = 10.0) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        for p in self.procs:
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace
        for p in self.procs:
            if p is None:
                continue
            try:
                p.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                p.kill()   # its job's lease expires and another worker takes it
                p.wait()


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the server process dies, however it dies (Linux)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def bind(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def serve(settings: Settings, *, host: str = "127.0.0.1", port: int = 8000, workers: int = 1,
          worker_args: list[str] | None = None, announce=print, board: Board | None = None) -> None:
    import uvicorn

    board = board or Board(settings.url, settings.storage)   # migrates before the workers start
    app = create_app(settings, board.services)
    sock = bind(host, port)
    h, p = sock.getsockname()[:2]
    shown = f"[{h}]" if ":" in h else h
    pool = WorkerPool(workers, settings.url, settings.storage, worker_args) if workers > 0 else None
    if pool:
        pool.start()
        # uvicorn re-raises SIGTERM/SIGINT after its shutdown, so stop the workers inside it.
        app.router.add_event_handler("shutdown", pool.stop)
    announce(f"boatbench leaderboard: serving at http://{shown}:{p}/ "
             f"({workers} scoring worker{'s' if workers != 1 else ''}; Ctrl-C stops)")
    config = uvicorn.Config(app, log_level="warning", access_log=False, proxy_headers=False,
                            server_header=False, timeout_graceful_shutdown=5)
    try:
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        if pool:
            pool.stop()
        sock.close()
        board.close()
