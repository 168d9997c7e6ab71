"""The web application (FastAPI): HTML pages for people, a JSON API for scripts.

Pages render server-side with Jinja2 (no JavaScript needed). Authentication is a team's API
token: ``Authorization: Bearer`` for the API; the upload form takes the token and keeps it in an
HttpOnly, SameSite=Strict cookie so the team can follow its results. Nothing under the data root
or the file store is ever served; the only static files are the stylesheet.

This module assembles the application; the routes live in :mod:`boatbench.leaderboard.routes`,
one router per concern, sharing one :class:`~boatbench.leaderboard.routes.context.Site`, their
guards FastAPI dependencies (:mod:`~boatbench.leaderboard.routes.guards`).
"""

from __future__ import annotations

from pathlib import Path

from fastapi import Depends, FastAPI
from fastapi.staticfiles import StaticFiles

from boatbench import __version__
from boatbench.leaderboard.mail import MailSender
from boatbench.leaderboard.middleware import BodyLimit, SecurityHeaders
from boatbench.leaderboard.routes.admin import admin_router
from boatbench.leaderboard.routes.api import api_router
from boatbench.leaderboard.routes.auth import auth_router
from boatbench.leaderboard.routes.context import Settings, Site
from boatbench.leaderboard.routes.errors import error_handlers
from boatbench.leaderboard.routes.files import files_router
from boatbench.leaderboard.routes.guards import limit_anonymous
from boatbench.leaderboard.routes.pages import pages_router
from boatbench.leaderboard.routes.team import team_router
from boatbench.leaderboard.services import Services

__all__ = ["Settings", "create_app"]

STATIC = Path(__file__).resolve().parent / "static"


def create_app(settings: Settings, services: Services | None = None) -> FastAPI:
    """The application for ``settings`` (``services``: open services, else opened from the settings)."""
    services = services or Services.open(settings.url, settings.storage)
    site = Site(settings, services)
    app = FastAPI(title="boatbench leaderboard", version=__version__, docs_url=None,
                  redoc_url=None, openapi_url="/api/openapi.json",
                  dependencies=[Depends(limit_anonymous)])
    app.state.site = site
    app.mount("/static", StaticFiles(directory=str(STATIC)), name="static")
    app.add_middleware(BodyLimit, limit=settings.max_request_bytes)
    app.add_middleware(SecurityHeaders)
    for exc_class, handler in error_handlers(site).items():
        app.add_exception_handler(exc_class, handler)
    for router in (admin_router, pages_router, files_router, auth_router, team_router, api_router):
        app.include_router(router(site))
    if settings.smtp is not None and settings.public_url:
        sender = MailSender(services, settings.smtp, settings.public_url)
        app.router.add_event_handler("startup", sender.start)
        app.router.add_event_handler("shutdown", sender.close)
    return app
