"""The routes' guards as FastAPI dependencies: who asks (a team or admin token by ``Authorization:
Bearer``, the sign-in cookie), what they must be (a team member, the team's owner, a host), the
same-origin rule of form posts, the features the site has switched on, and the upload checks.

Each guard reads the application's :class:`~boatbench.leaderboard.routes.context.Site` from
``request.app.state.site`` and raises :class:`~boatbench.leaderboard.services.errors.ServiceError`
(the error handlers answer it); a route names what it needs as a parameter
(``who: ApiCaller``) or in its decorator's ``dependencies`` (``[Depends(same_origin)]``).
Dependencies run in the order they are declared, before the route's own body is read.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.engine import Row

from boatbench.leaderboard import visibility
from boatbench.leaderboard.routes.context import Id, Site, require_same_origin
from boatbench.leaderboard.services.errors import NotFound, ServiceError
from boatbench.leaderboard.services.tokens import Principal


def site_of(request: Request) -> Site:
    return request.app.state.site


def limit_anonymous(request: Request) -> None:
    """Every route's: requests with neither token nor cookie are limited per client address."""
    site_of(request).limit_anonymous(request)


def same_origin(request: Request) -> None:
    """A form post must come from this site's own pages (403 otherwise)."""
    require_same_origin(request)


def api_caller(request: Request) -> Principal:
    """The bearer token's owner (401 without one, 401/429 for a wrong one, 429 past its rate)."""
    return site_of(request).api_principal(request)


def api_caller_or_none(request: Request) -> Principal | None:
    """The bearer token's owner, or None without a token (a wrong one is still refused)."""
    return site_of(request).api_principal(request, required=False)


def api_team(who: Annotated[Principal, Depends(api_caller)]) -> Principal:
    """A team's token (403 for an admin token)."""
    if who.team_id is None:
        raise ServiceError("this needs a team token", 403)
    return who


def api_admin(request: Request) -> Principal:
    """An admin token (403 for a team's)."""
    return site_of(request).require_admin(request)


def page_viewer(request: Request) -> Principal | None:
    """Who the sign-in cookie names (None: signed out)."""
    return site_of(request).page_principal(request)


def viewer(request: Request) -> Principal | None:
    """Who asks, by bearer token or cookie (a wrong bearer token is refused)."""
    return site_of(request).viewer(request)


def member(who: Annotated[Principal | None, Depends(page_viewer)]) -> Principal:
    """A signed-in team member (401 otherwise)."""
    if who is None or who.team_id is None:
        raise ServiceError("sign in with your team's token first", 401)
    return who


def member_post(request: Request) -> Principal:
    """A team member's form post: same origin first, then signed in."""
    require_same_origin(request)
    return member(page_viewer(request))


def owner_post(request: Request) -> Principal:
    """The team owner's form post (invite, remove): same origin, signed in, the owner (403)."""
    who = member_post(request)
    if not who.owner:
        raise ServiceError("only the team's owner invites and removes members", 403)
    return who


def host(who: Annotated[Principal | None, Depends(viewer)]) -> Principal:
    """A host (an admin token, by cookie or bearer); everyone else finds no such page (404)."""
    if not visibility.is_host(who):
        raise NotFound("no such page")
    return who


def host_post(request: Request) -> Principal:
    """A host's form post: same origin first, then a host."""
    require_same_origin(request)
    return host(viewer(request))


def registration_on(request: Request) -> None:
    """Self-registration is switched on (404 otherwise)."""
    if not site_of(request).settings.registration:
        raise NotFound("teams are registered by the hosts here")


def recovery_on(request: Request) -> None:
    """Token recovery by e-mail is set up: a mail server and the site's public address (404)."""
    settings = site_of(request).settings
    if settings.smtp is None or not settings.public_url:
        raise NotFound("token recovery by e-mail is not set up here; ask the hosts for a new token")


def api_uploader(request: Request, phase_id: Id,
                 who: Annotated[Principal, Depends(api_caller)]) -> tuple[Principal, Row]:
    """Everything about an API upload checked before its body is read (the token, admin tokens
    refused, the upload rate, the phase's window and the team's limits and storage quota):
    ``(who, phase)``."""
    return who, site_of(request).may_upload(phase_id, who, request)


ApiCaller = Annotated[Principal, Depends(api_caller)]
ApiCallerOrNone = Annotated[Principal | None, Depends(api_caller_or_none)]
ApiTeam = Annotated[Principal, Depends(api_team)]
ApiAdmin = Annotated[Principal, Depends(api_admin)]
ApiUploader = Annotated[tuple, Depends(api_uploader)]
PageViewer = Annotated[Principal | None, Depends(page_viewer)]
Viewer = Annotated[Principal | None, Depends(viewer)]
Member = Annotated[Principal, Depends(member)]
MemberPost = Annotated[Principal, Depends(member_post)]
OwnerPost = Annotated[Principal, Depends(owner_post)]
Host = Annotated[Principal, Depends(host)]
HostPost = Annotated[Principal, Depends(host_post)]
