"""Sign-in and team accounts: sign in and out (the token in a cookie), self-registration, and
token recovery by e-mail. Every form post must come from the site's own pages."""

from fastapi import APIRouter, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse

from boatbench.leaderboard.routes.context import COOKIE, Site, client, require_same_origin
from boatbench.leaderboard.service import NotFound, ServiceError


def safe_next(target: str) -> str:
    """Only local paths after sign-in (no open redirect)."""
    if not target.startswith("/") or target.startswith("//") or "\\" in target:
        return "/"
    return target


def auth_router(site: Site) -> APIRouter:
    router = APIRouter()
    board, render, settings = site.board, site.render, site.settings

    @router.get("/register", response_class=HTMLResponse)
    def register_page(request: Request):
        if not settings.registration:
            raise NotFound("teams are registered by the hosts here")
        return render(request, "register.html")

    @router.post("/register", response_class=HTMLResponse)
    def register(request: Request, name: str = Form(...), contact: str = Form(...), owner: str = Form("")):
        """A team registers itself: its name, its owner's name and e-mail (the contact)."""
        if not settings.registration:
            raise NotFound("teams are registered by the hosts here")
        try:
            require_same_origin(request)
            if site.uploads.hit(f"register:{client(request)}"):
                raise ServiceError("too many registrations from your address; try again later", 429)
            tid, token = board.register_team(name, contact, owner)
        except ServiceError as exc:
            return render(request, "register.html", status=exc.status, form_error=str(exc), team_name=name,
                          contact=contact, owner=owner)
        board.record(f"registration from {client(request)}", "register", team=name, contact=contact,
                     owner=owner.strip())
        return render(request, "register.html", token=token, team_name=name.strip(), owner=owner.strip(),
                      contact=contact.strip(), mail=settings.smtp is not None)

    def recovery_on() -> None:
        if settings.smtp is None or not settings.public_url:
            raise NotFound("token recovery by e-mail is not set up here; ask the hosts for a new token")

    @router.get("/recover", response_class=HTMLResponse)
    def recover_page(request: Request):
        recovery_on()
        return render(request, "recover.html")

    @router.post("/recover", response_class=HTMLResponse)
    def recover(request: Request, name: str = Form(...), email: str = Form("")):
        """Mail a one-time link to the member's address (``email``: a member's; none: the team's
        owner). The request only queues it (the mail sender looks the member up, applies the
        limits and sends), so the answer is the same, in the same time, whether the team or member
        exists or not (no probing)."""
        from boatbench.leaderboard import mail

        recovery_on()
        try:
            require_same_origin(request)
            if site.uploads.hit(f"recover:{client(request)}"):
                raise ServiceError("too many recovery requests from your address; try again later", 429)
        except ServiceError as exc:
            return render(request, "recover.html", status=exc.status, form_error=str(exc))
        mail.queue(board.engine, "recovery", {"team": name.strip()[:200], "email": email.strip()[:200],
                                              "client": client(request)})
        return render(request, "recover.html", sent=True)

    @router.get("/recover/{code}", response_class=HTMLResponse)
    def recover_confirm(request: Request, code: str):
        recovery_on()      # a page with a button: mail scanners that open links use nothing up
        return render(request, "recover.html", code=code)

    @router.post("/recover/{code}", response_class=HTMLResponse)
    def recover_finish(request: Request, code: str):
        recovery_on()
        require_same_origin(request)
        team, member, token = board.finish_recovery(code)
        board.record(f"recovery from {client(request)}", "recovered", team=team, member=member)
        return render(request, "recover.html", token=token, team_name=team, member_name=member)

    @router.get("/login", response_class=HTMLResponse)
    def login_page(request: Request, next: str = "/"):
        return render(request, "login.html", next=safe_next(next))

    @router.post("/login")
    def login(request: Request, token: str = Form(...), next: str = Form("/")):
        try:
            require_same_origin(request)
            who = site.principal_from(request, token.strip(), api=False)
        except ServiceError as exc:
            return render(request, "login.html", status=exc.status, form_error=str(exc), next=safe_next(next))
        if who is None:
            return render(request, "login.html", status=401, form_error="enter a token", next=safe_next(next))
        resp = RedirectResponse(safe_next(next), status_code=303)
        site.set_token_cookie(resp, token.strip())
        return resp

    @router.post("/logout")
    def logout(request: Request):
        require_same_origin(request)
        resp = RedirectResponse("/", status_code=303)
        resp.delete_cookie(COOKIE, path="/")
        return resp

    return router
