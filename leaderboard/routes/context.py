"""What the routers share: the settings, the services, the templates, the rate limiters, and who asks.

One :class:`Site` per application, built by ``create_app`` and handed to each router factory (and
kept on ``app.state.site``, where the guards of :mod:`~boatbench.leaderboard.routes.guards` find
it). Times are Unix seconds, shown as UTC.
"""

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import Path as PathParam, Request
from fastapi.templating import Jinja2Templates
from starlette.concurrency import run_in_threadpool
from sqlalchemy.engine import Row
from starlette.datastructures import FormData, UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException

from boatbench import __version__
from boatbench.leaderboard import markdown, ranking, times
from boatbench.leaderboard.middleware import BodyTooLarge
from boatbench.leaderboard import visibility
from boatbench.leaderboard.phase_files import PhaseFiles
from boatbench.leaderboard.plots import ORDER as PLOT_ORDER
from boatbench.leaderboard.security import DbRateLimiter, RateLimiter
from boatbench.leaderboard.services import Principal, ServiceError, Services
from boatbench.leaderboard.services.challenges import HARD_MAX_BYTES
from boatbench.leaderboard.services.submissions import storage_refusal

# Ids are 32-bit database integers; larger ones name nothing (404, never a database error).
MAX_ID = 2**31 - 1
Id = Annotated[int, PathParam(ge=1, le=MAX_ID)]
# Room for the multipart framing around an upload of the phase's largest size.
MULTIPART_SLACK = 64 << 10

TEMPLATES = Path(__file__).resolve().parent.parent / "templates"
COOKIE = "bb_token"
COOKIE_MAX_AGE = 30 * 86400   # seconds


@dataclass
class Settings:
    url: str
    storage: str
    upload_rate: int = 30          # uploads per token per minute
    request_rate: int = 600        # API requests per token per minute
    bad_token_rate: int = 30       # failed sign-ins per client address per minute
    anonymous_rate: int = 300      # requests without a token per client address per minute
    max_request_bytes: int = HARD_MAX_BYTES + MULTIPART_SLACK
    secure_cookies: bool = False   # set behind HTTPS
    registration: bool = False     # teams may register themselves (the hosts approve them)
    smtp: object = None            # mail.SmtpSettings: token recovery by e-mail (needs public_url)
    public_url: str | None = None  # the site's address as teams reach it (for links in e-mails)
    shared_limits: bool = True     # rate limits in the database (several web processes), else in memory
    team_storage_bytes: int | None = None   # most bytes of files one team may have stored (None: no quota)


def fmt_time(t: float | None) -> str:
    """Unix seconds as ``YYYY-MM-DD HH:MM:SS UTC`` ("" for none)."""
    return "" if t is None else time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(t))


def fmt_value(v, key: str = "") -> str:
    """A metric value for a page: two decimals, whole numbers from 1000 on, "–" for none."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        if v.is_integer() and abs(v) >= 1000:
            return str(int(v))
        return f"{v:.2f}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def make_templates() -> Jinja2Templates:
    """The page templates with the site's filters and globals."""
    templates = Jinja2Templates(directory=str(TEMPLATES))
    templates.env.filters["time"] = fmt_time
    templates.env.filters["value"] = fmt_value
    templates.env.filters["date"] = lambda t: "" if t is None else time.strftime("%Y-%m-%d", time.gmtime(t))
    templates.env.filters["countdown"] = times.countdown
    templates.env.filters["time_iso"] = times.fmt_utc
    templates.env.filters["md"] = markdown.render
    templates.env.filters["md_inline"] = markdown.render_inline
    templates.env.filters["detail"] = times.readable_detail
    templates.env.globals.update(label=ranking.label, describe=ranking.describe, ranking_of=ranking.ranking,
                                 meaning=lambda key: markdown.render_inline(ranking.describe(key)),
                                 version=__version__)
    return templates


def phase_json(ph) -> dict:
    """A phase as the API shows it."""
    return {"id": ph.id, "slug": ph.slug, "title": ph.title, "description": ph.description,
            "dataset": ph.dataset, "split": ph.split, "task": ph.task, "rule": ph.rule,
            "public": bool(ph.public), "max_per_day": ph.max_per_day, "max_total": ph.max_total,
            "max_attempts": ph.max_attempts, "max_bytes": ph.max_bytes,
            "ranking": [{"metric": k, "order": o} for k, o in ranking.ranking(ph.task)],
            "opens_at": fmt_time(ph.opens_at) or None, "closes_at": fmt_time(ph.closes_at) or None,
            "frozen_at": fmt_time(ph.frozen_at) or None, "ground_truth_public": bool(ph.gt_public),
            "max_failed_per_day": ph.max_failed_per_day, "split_test_set": bool(ph.private_videos),
            "final": bool(ph.final), "reveal": ph.reveal, "show_per_video": bool(ph.show_per_video),
            "min_coverage": ph.min_coverage, "shown_decimals": ph.shown_decimals,
            "scores_guarded": visibility.guarded(ph)}


def client(request: Request) -> str:
    """The client's address ("?" when unknown)."""
    return request.client.host if request.client else "?"


def bearer(request: Request) -> str | None:
    """The token of an ``Authorization: Bearer`` header."""
    h = request.headers.get("authorization", "")
    return h[7:].strip() if h[:7].lower() == "bearer " else None


def same_origin(request: Request) -> bool:
    """A form post from this site's own pages (or from a non-browser client). Browsers send
    ``Origin`` (and ``Sec-Fetch-Site``) with every POST; anything cross-site is refused, so a
    foreign page can neither sign a visitor in as another team (login CSRF) nor out."""
    site = request.headers.get("sec-fetch-site")
    if site is not None and site not in ("same-origin", "none"):
        return False
    origin = request.headers.get("origin")
    if origin is None:
        return True
    return origin != "null" and urlsplit(origin).netloc == request.headers.get("host")


def require_same_origin(request: Request) -> None:
    if not same_origin(request):
        raise ServiceError("cross-site form posts are refused (post from this site's own pages)", 403)


class Site:
    """The application's shared parts and the checks the guards and routers make (who asks,
    limits, views); ``services``: the challenge service (:class:`~boatbench.leaderboard.services.Services`).

    Rate limiters (events a minute): ``uploads`` (uploads per token; registrations and recovery
    requests per client address), ``api_requests`` (API calls per token), ``bad_tokens`` (failed
    sign-ins per client address), ``anonymous`` (requests without a token per client address)."""

    def __init__(self, settings: Settings, services: Services):
        self.settings = settings
        self.services = services
        self.templates = make_templates()
        self.phase_files = PhaseFiles()
        if settings.shared_limits:      # kept in the database: one count for all web processes
            engine = services.store.engine
            self.uploads = DbRateLimiter(engine, "upload", settings.upload_rate)
            self.api_requests = DbRateLimiter(engine, "api", settings.request_rate)
            self.bad_tokens = DbRateLimiter(engine, "bad-token", settings.bad_token_rate)
            self.anonymous = DbRateLimiter(engine, "anon", settings.anonymous_rate)
        else:
            self.uploads = RateLimiter(settings.upload_rate)
            self.api_requests = RateLimiter(settings.request_rate)
            self.bad_tokens = RateLimiter(settings.bad_token_rate)
            self.anonymous = RateLimiter(settings.anonymous_rate)

    def limit_anonymous(self, request: Request) -> None:
        """Every route's guard: a request with neither a bearer token nor a sign-in cookie
        counts against its client address (``anonymous_rate`` a minute, then 429); requests with a
        token are limited per token instead."""
        if bearer(request) or request.cookies.get(COOKIE):
            return
        wait = self.anonymous.hit(client(request))
        if wait:
            raise ServiceError(f"rate limit: too many requests without a token from your address; try again "
                               f"in {wait:.0f} s", 429)

    # ---- who asks ------------------------------------------------------------------------------
    def principal_from(self, request: Request, token: str | None, *, api: bool) -> Principal | None:
        """The token's owner. A wrong token counts against the client address's failed sign-ins
        (past the limit wrong tokens get 429); a valid token is never refused by that count, so a
        client behind the same proxy or NAT cannot lock the others out."""
        if not token:
            return None
        who = self.services.tokens.authenticate(token)
        if who is None:
            if self.bad_tokens.hit(client(request)):
                raise ServiceError("too many failed sign-ins; try again later", 429)
            raise ServiceError("unknown or revoked token", 401)
        if who.pending:
            raise ServiceError(f"team {who.team_name!r} awaits the hosts' approval; the token works once "
                               "they have approved it", 403)
        if api:
            wait = self.api_requests.hit(f"t{who.token_id}")
            if wait:
                raise ServiceError(f"rate limit: try again in {wait:.0f} s", 429)
        return who

    def api_principal(self, request: Request, required: bool = True) -> Principal | None:
        who = self.principal_from(request, bearer(request), api=True)
        if who is None and required:
            raise ServiceError("missing token (send 'Authorization: Bearer TOKEN')", 401)
        return who

    def page_principal(self, request: Request) -> Principal | None:
        """Who the sign-in cookie names (None: signed out); a wrong cookie counts as a failed sign-in."""
        if "who" in request.scope.get("bb", {}):
            return request.scope["bb"]["who"]
        token = request.cookies.get(COOKIE)
        who = None
        if token:
            who = self.services.tokens.authenticate(token)
            if who is None and self.bad_tokens.hit(client(request)):
                raise ServiceError("too many failed sign-ins; try again later", 429)
            if who is not None and who.pending:
                who = None
        request.scope.setdefault("bb", {})["who"] = who
        return who

    def viewer(self, request: Request) -> Principal | None:
        """Who asks, by cookie or bearer token (a wrong bearer token is refused, 401/429)."""
        tok = bearer(request)
        return self.principal_from(request, tok, api=True) if tok else self.page_principal(request)

    def require_admin(self, request: Request) -> Principal:
        who = self.api_principal(request)
        if not visibility.is_host(who):
            raise ServiceError("this needs an admin token", 403)
        return who

    def set_token_cookie(self, resp, token: str) -> None:
        """Keep the team's token in the sign-in cookie (HttpOnly, SameSite=Strict, 30 days)."""
        resp.set_cookie(COOKIE, token, httponly=True, samesite="strict", secure=self.settings.secure_cookies,
                        max_age=COOKIE_MAX_AGE, path="/")

    def tell_approved(self, team) -> str | None:
        """Mail an approved team's contact that its token works now (where the site has a mail
        server); what to tell the hosts (None: nothing was sent)."""
        from boatbench.leaderboard.mail import send_mail

        if self.settings.smtp is None or not team.contact:
            return None
        where = (self.settings.public_url or "").rstrip("/")
        try:
            send_mail(self.settings.smtp, team.contact, "Your team is approved",
                      f"The hosts approved team {team.name!r}. The token shown when you registered works now:\n"
                      f"sign in at {where or 'the challenge site'}/login and open a phase to get started.\n")
        except Exception:   # noqa: BLE001 - the hosts' mail server; logged, the hosts are told
            logging.getLogger("boatbench.leaderboard.app").exception("approval mail to team %r failed", team.name)
            return f"the mail to {team.contact} could not be sent (see the server's log); tell the team yourself"
        return f"a mail told {team.contact}"

    # ---- pages ---------------------------------------------------------------------------------
    def render(self, request: Request, name: str, status: int = 200, **ctx):
        ctx.setdefault("registration", self.settings.registration)
        ctx.setdefault("now", time.time())
        if "who" not in ctx:
            try:
                ctx["who"] = self.page_principal(request)
            except ServiceError:          # the error page of a refused sign-in: signed out
                ctx["who"] = None
        return self.templates.TemplateResponse(request, name, ctx, status_code=status)

    def sub_view(self, sub, ph, who) -> dict:
        """A submission as the viewer may see it (the API's answer and the page's data), by
        :mod:`~boatbench.leaderboard.visibility`."""
        decimals = visibility.shown_decimals(who, ph)
        out = {"id": sub.id, "phase_id": sub.phase_id, "team": sub.team_name, "baseline": bool(sub.baseline),
               "status": sub.status, "filename": sub.filename, "size": sub.size, "kind": sub.kind,
               "method": sub.method, "submitted_at": sub.created_at, "selected": bool(sub.selected), "started_at": sub.started_at,
               "finished_at": sub.finished_at, "attempts": sub.attempts,
               "error": sub.error,
               "metrics": visibility.shown_metrics(sub.metrics, ph, decimals, counts=not visibility.hides_parts(who, ph))}
        if sub.status == "finished" and sub.results:
            out["results"] = visibility.shown_results(sub.results, ph, who)
        have = visibility.visible_plots(sub, ph, who)
        out["plots"] = [k for k in PLOT_ORDER if k in have] + sorted(k for k in have if k not in PLOT_ORDER)
        out["file_kept"] = sub.file_deleted_at is None
        if ph.private_videos and visibility.shows_private_part(who, ph) and sub.private_metrics:
            out["private_metrics"] = visibility.shown_metrics(sub.private_metrics, ph, decimals)
            out["private_results"] = visibility.shown_results(sub.private_results, ph, who)
        out["per_video_withheld"] = not visibility.shows_per_video(who, ph)
        out["scores_rounded"] = decimals
        if visibility.shows_uploader(who, sub):
            out["member"] = sub.member_name
        if visibility.shows_internals(who):
            out["internal_error"] = sub.internal_error
            out["worker"] = sub.worker
            out["scored_count"] = sub.scored_count
        return out

    def leaderboard_of(self, ph, who) -> dict:
        """The phase's leaderboard as ``who`` may see it (403 while it is private to them)."""
        if not visibility.visible_board(ph, who):
            raise ServiceError("this leaderboard is private until the hosts reveal it", 403)
        return self.services.rankings.leaderboard(ph.id, decimals=visibility.shown_decimals(who, ph),
                                                  hide_parts=visibility.hides_parts(who, ph))

    def leaderboard_payload(self, phase_id: int, who) -> dict:
        """A phase's leaderboard as JSON (403 while it is private to the viewer)."""
        ph = self.services.challenges.phase(phase_id)
        lb = self.leaderboard_of(ph, who)
        return {"phase": phase_json(ph), "part": lb["part"],
                "ranking": [{"metric": k, "order": o} for k, o in lb["ranking"]],
                "columns": lb["all_columns"],
                "rows": [{k: v for k, v in r.items() if k != "team_id"} | {"submitted_at": fmt_time(r["submitted_at"])}
                         for r in lb["rows"]]}

    # ---- uploads -------------------------------------------------------------------------------
    def may_upload(self, phase_id: int, who: Principal, request: Request | None = None) -> Row:
        """Everything about an upload that is checked before its body is read; the phase. The
        team's storage quota is checked here too: full, or less room left than the request's
        ``Content-Length`` surely needs, is refused now; the room bounds the body as it is read
        (``request.scope["bb_quota_left"]``): the quota's free bytes (the rule of
        :meth:`~boatbench.leaderboard.services.submissions.Submissions.submit`)."""
        if who.admin and who.team_id is None:
            raise ServiceError("admin tokens cannot submit; use a team token "
                               "(or 'boatbench leaderboard admin submit')", 403)
        wait = self.uploads.hit(f"t{who.token_id}")
        if wait:
            raise ServiceError(f"upload rate limit: try again in {wait:.0f} s", 429)
        ph = self.services.challenges.phase(phase_id)
        quota = self.settings.team_storage_bytes
        room = self.services.submissions.check_can_submit(ph, who.team_id, quota)
        if room is not None and request is not None:
            used, left = room
            length = request.headers.get("content-length", "")
            if length.isdigit() and int(length) - MULTIPART_SLACK > left:
                raise ServiceError(storage_refusal(used, quota, int(length)), 413)
            request.scope["bb_quota_left"] = (left, quota, used)
        return ph

    async def read_upload(self, request: Request, ph: Row) -> tuple[UploadFile, FormData]:
        """Parse the multipart body (spooled to disk past 1 MiB) under the phase's size limit and
        the room left in the team's storage quota."""
        left, quota, used = request.scope.get("bb_quota_left") or (None, None, None)
        by_quota = left is not None and left < ph.max_bytes
        request.scope["bb_body_limit"] = (left if by_quota else ph.max_bytes) + MULTIPART_SLACK
        too_large = (storage_refusal(used, quota) if by_quota
                     else f"file is larger than this phase's limit of {ph.max_bytes} bytes")
        try:
            form = await request.form(max_files=1, max_fields=10)
        except BodyTooLarge:
            raise ServiceError(too_large, 413) from None
        except StarletteHTTPException as exc:
            if request.scope.get("bb_too_large"):
                raise ServiceError(too_large, 413) from None
            raise ServiceError(f"cannot read the upload: {exc.detail}", exc.status_code) from None
        upload = form.get("file")
        if not isinstance(upload, UploadFile):
            await form.close()
            raise ServiceError("expected the file in a multipart field named 'file'", 400)
        return upload, form

    def submit(self, phase_id: int, who: Principal, upload: UploadFile) -> int:
        """Store a read upload as ``who``'s (their team's, under the storage quota)."""
        return self.services.submissions.submit(phase_id, who.team_id, upload.filename, upload.file,
                                                member_id=who.member_id,
                                                storage_quota=self.settings.team_storage_bytes)

    async def store_upload(self, request: Request, ph: Row, who: Principal) -> int:
        """Read and store an upload that :meth:`may_upload` has let through."""
        upload, form = await self.read_upload(request, ph)
        try:
            return await run_in_threadpool(self.submit, ph.id, who, upload)
        finally:
            await form.close()
