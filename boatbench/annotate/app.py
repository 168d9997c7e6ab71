"""The annotation tool's web application (FastAPI, a Jinja page, its script and stylesheet; no CDN).

One user on one machine: it listens on 127.0.0.1 only. The page gets a random session key in an
HttpOnly, SameSite=Strict cookie; every other route requires it and a ``Host`` of the address it
serves (so another web site open in the same browser can neither read the frames nor change the
labels, DNS rebinding included). Routes:

* ``GET /``: the page; ``GET /frame/{row}``: the image of frame row ``row`` (0-based);
* ``GET /api/state``: frames, progress, tracks; ``GET /api/frame/{row}?carry=1``: the boxes shown
  there (keyframes, interpolated boxes, tracker proposals; ``carry=1`` runs the tracker first),
  each with its yaw arrow, and the frame's camera;
* ``POST /api/action``: ``{"op": ..., ...}`` (see :data:`ACTIONS`); a bad action answers 400 with
  ``{"error": "<where>: <what>"}``.
"""

import secrets
import threading
from collections import OrderedDict
from pathlib import Path

from boatbench.errors import InputError

HERE = Path(__file__).resolve().parent
COOKIE = "bb_annotate"
IMAGE_CACHE = 48
MAX_BODY_BYTES = 64 * 1024
CONTENT_SECURITY_POLICY = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; "
                           "connect-src 'self'; form-action 'none'; frame-ancestors 'none'; base-uri 'none'")
MEDIA_TYPES = {".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".png": "image/png", ".bmp": "image/bmp",
               ".tif": "image/tiff", ".tiff": "image/tiff", ".webp": "image/webp"}
#: Actions of ``POST /api/action`` and the keys each needs.
ACTIONS = {
    "click": ("frame", "x", "y"), "set_box": ("frame", "bbox"), "delete_box": ("frame", "track"),
    "delete_track": ("track",), "yaw": ("frame", "track", "stern", "bow"), "clear_yaw": ("frame", "track"),
    "ignore": ("frame", "track"), "accept": ("frame",), "merge": ("into", "other"), "split": ("track", "frame"),
    "pitch": ("pitch",), "undo": (), "redo": (), "save": (),
}


class Images:
    """Decoded frames (RGB arrays) of a session, the last ``IMAGE_CACHE`` kept."""

    def __init__(self, paths):
        self.paths = list(paths)
        self._cache: OrderedDict[int, object] = OrderedDict()

    def __call__(self, row: int):
        from boatbench.annotate.images import read_rgb

        img = self._cache.get(row)
        if img is None:
            img = read_rgb(self.paths[row])
            self._cache[row] = img
            while len(self._cache) > IMAGE_CACHE:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(row)
        return img


class Tool:
    """A session, its frames, its click-to-box method and a lock (requests run in threads)."""

    def __init__(self, session, boxer=None, origin: str = "", step: int = 10):
        self.session = session
        self.images = Images(session.frames.paths)
        self.boxer = boxer
        self.origin = origin
        self.step = int(step)
        self.lock = threading.Lock()
        self.key = secrets.token_urlsafe(24)

    def click_box(self, row: int, x: float, y: float) -> list[float]:
        from boatbench.annotate.images import check_click

        fs = self.session.frames
        x, y = check_click(float(x), float(y), fs.width, fs.height, where="click")
        img = self.images(row)
        if self.boxer is not None:
            return self.boxer.box(img, x, y, key=row)
        from boatbench.annotate.clickbox import click_to_box

        return click_to_box(img, x, y)

    def state(self) -> dict:
        s = self.session
        lab, keys = s.labelled_rows(), s.keyframe_rows()
        return {"name": s.frames.name, "width": s.frames.width, "height": s.frames.height,
                "frames": s.frames.frame_index.tolist(), "labelled": lab.astype(int).tolist(),
                "keyframes": keys.astype(int).tolist(), "done": int(lab.sum()), "total": int(len(lab)),
                "tracks": {str(t): list(e) for t, e in s.track_ends().items()}, "version": s.version,
                "step": self.step, "max_gap": s.max_gap, "out": str(s.out), "origin": self.origin,
                "method": "SAM " + self.boxer.variant if self.boxer is not None else "GrabCut (CPU)",
                "default_pitch": s.cameras.default_pitch, "pitch_given": s.cameras.pitch_given}

    def frame(self, row: int, carry: bool) -> dict:
        from boatbench.annotate.carry import carry_tracks
        from boatbench.annotate.stern_bow import yaw_arrow

        s = self.session
        f = int(s.frames.frame_index[row])
        if carry:
            carry_tracks(s, f, self.images)
        cam = s.cameras.at(row)
        boxes = s.boxes_at(f)
        for b in boxes:
            b["arrow"] = [round(v, 2) for v in yaw_arrow(b["bbox"], b["yaw"], cam)] if b["yaw"] is not None else None
        return {"row": row, "frame": f, "boxes": boxes, "version": s.version,
                "camera": {"pitch": cam.pitch, "roll": cam.roll, "source": s.cameras.pitch_source(row)}}

    def act(self, body: dict) -> dict:
        s = self.session
        op = body.get("op")
        if op not in ACTIONS:
            raise InputError(f"unknown action {str(op)[:40]!r} (expected one of {', '.join(ACTIONS)})", pointer="op")
        for k in ACTIONS[op]:
            if k not in body:
                raise InputError(f'missing key "{k}"', pointer=k)
        num = _number
        result: object = None
        if op == "click":
            frame = num(body, "frame", int)
            row = s.row_of(frame)
            bbox = self.click_box(row, num(body, "x"), num(body, "y"))
            track = body.get("track")
            result = {"track": s.set_box(frame, bbox, None if track is None else num(body, "track", int)),
                      "bbox": bbox}
        elif op == "set_box":
            track = body.get("track")
            result = {"track": s.set_box(num(body, "frame", int), body["bbox"],
                                         None if track is None else num(body, "track", int))}
        elif op == "delete_box":
            result = s.delete_box(num(body, "frame", int), num(body, "track", int))
        elif op == "delete_track":
            s.delete_track(num(body, "track", int))
        elif op == "yaw":
            result = {"yaw": s.set_yaw(num(body, "frame", int), num(body, "track", int), body["stern"], body["bow"])}
        elif op == "clear_yaw":
            s.clear_yaw(num(body, "frame", int), num(body, "track", int))
        elif op == "ignore":
            result = {"ignore": s.toggle_ignore(num(body, "frame", int), num(body, "track", int))}
        elif op == "accept":
            result = {"accepted": s.accept(num(body, "frame", int))}
        elif op == "merge":
            result = {"track": s.merge_tracks(num(body, "into", int), num(body, "other", int))}
        elif op == "split":
            result = {"track": s.split_track(num(body, "track", int), num(body, "frame", int))}
        elif op == "pitch":
            s.set_default_pitch(num(body, "pitch"))
        elif op == "undo":
            result = {"undone": s.undo()}
        elif op == "redo":
            result = {"redone": s.redo()}
        elif op == "save":
            result = {"saved": str(s.save())}
        return {"ok": True, "version": s.version, "result": result}


def _number(body: dict, key: str, kind=float):
    v = body.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (kind is int and float(v) != int(v)):
        raise InputError(f"expected {'an integer' if kind is int else 'a number'}, got {str(v)[:40]}", pointer=key)
    return kind(v)


def create_app(tool: Tool):
    from fastapi import FastAPI, Request
    from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
    from fastapi.staticfiles import StaticFiles
    from fastapi.templating import Jinja2Templates

    from boatbench import __version__

    app = FastAPI(title="boatbench annotate", version=__version__, docs_url=None, redoc_url=None, openapi_url=None)
    templates = Jinja2Templates(directory=str(HERE / "templates"))
    app.mount("/static", StaticFiles(directory=str(HERE / "static")), name="static")
    allowed_hosts: set[str] = set()
    app.state.allowed_hosts = allowed_hosts

    @app.middleware("http")
    async def guard(request: Request, call_next):
        host = request.headers.get("host", "")
        if allowed_hosts and host not in allowed_hosts:
            return JSONResponse({"error": f"host {host[:60]!r} is not this tool's address"}, status_code=421)
        path = request.url.path
        if path.startswith(("/api/", "/frame/")) and not secrets.compare_digest(
                request.cookies.get(COOKIE, ""), tool.key):
            return JSONResponse({"error": "open the tool's page first (no session key)"}, status_code=403)
        if request.method == "POST":
            origin = request.headers.get("origin")
            if origin is not None and origin.split("://", 1)[-1] not in allowed_hosts | {host}:
                return JSONResponse({"error": "cross-origin request refused"}, status_code=403)
            size = request.headers.get("content-length", "")
            if not size.isdigit() or int(size) > MAX_BODY_BYTES:
                return JSONResponse({"error": "request body missing or too large"}, status_code=413)
        response = await call_next(request)
        response.headers["Content-Security-Policy"] = CONTENT_SECURITY_POLICY
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["Referrer-Policy"] = "same-origin"
        response.headers["Cross-Origin-Resource-Policy"] = "same-origin"
        response.headers["Cache-Control"] = "no-store"
        return response

    @app.get("/", response_class=HTMLResponse)
    def page(request: Request):
        s = tool.session
        resp = templates.TemplateResponse(request, "annotate.html", {
            "name": s.frames.name, "out": str(s.out), "method": tool.state()["method"], "version": __version__})
        resp.set_cookie(COOKIE, tool.key, httponly=True, samesite="strict")
        return resp

    @app.get("/favicon.ico")
    def favicon():
        from fastapi import Response

        return Response(status_code=204)

    def _row(row: int) -> int:
        if not 0 <= row < len(tool.session.frames.frame_index):
            raise InputError(f"no frame row {row}", pointer="row")
        return row

    @app.get("/frame/{row}")
    def frame_image(row: int):
        path = tool.session.frames.paths[_row(row)]
        return FileResponse(path, media_type=MEDIA_TYPES.get(path.suffix.lower(), "application/octet-stream"))

    @app.get("/api/state")
    def state():
        with tool.lock:
            return tool.state()

    @app.get("/api/frame/{row}")
    def frame(row: int, carry: int = 0):
        with tool.lock:
            return tool.frame(_row(row), bool(carry))

    @app.post("/api/action")
    async def action(request: Request):
        import orjson
        from starlette.concurrency import run_in_threadpool

        try:
            body = orjson.loads(await request.body())
        except orjson.JSONDecodeError:
            raise InputError("expected a JSON object", pointer="body") from None
        if not isinstance(body, dict):
            raise InputError("expected a JSON object", pointer="body")

        def run():
            with tool.lock:
                return tool.act(body)

        return await run_in_threadpool(run)

    @app.exception_handler(InputError)
    async def input_error(_request, exc: InputError):
        return JSONResponse({"error": exc.lines()[0]}, status_code=400)

    return app


def serve(tool: Tool, host: str = "127.0.0.1", port: int = 8765, announce=print) -> None:
    """Run the tool until Ctrl-C (``port`` 0: any free port; the address is announced)."""
    import socket

    import uvicorn

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise InputError(f"cannot listen on {host}:{port}: {exc.strerror}", pointer="--port") from None
    sock.listen(64)
    h, p = sock.getsockname()[:2]
    app = create_app(tool)
    app.state.allowed_hosts.update({f"{h}:{p}", f"localhost:{p}"})
    announce(f"boatbench annotate: serving at http://{h}:{p}/ ({tool.origin}; writing {tool.session.out}; "
             "Ctrl-C stops)")
    config = uvicorn.Config(app, log_level="warning", access_log=False, server_header=False,
                            timeout_graceful_shutdown=2)
    try:
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        sock.close()
