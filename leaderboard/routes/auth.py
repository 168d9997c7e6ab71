"""Sign-in and team accounts: sign in and out (the token in a cookie), self-registration, and
token recovery by e-mail. Every form post must come from the site's own pages (the forms that
show a refusal beside what was typed check it themselves; the others by the ``same_origin``
guard)."""

from fastapi import APIRouter, Depends, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse

from boatbench.leaderboard.routes.context import COOKIE, Site, client, require_same_origin
from boatbench.leaderboard.routes.guards import recovery_on, registration_on, same_origin
from boatbench.leaderboard.services import ServiceError


def safe_next(target: str) -> str:
    """Only local paths after sign-in (no open redirect)."""
    if not target.startswith("/") or target.startswith("//") or "\\" in target:
        return "/"
    return target


def auth_router(site: Site) -> APIRouter:
    router = APIRouter()
    svc, render, settings = site.services, site.render, site.settings

    @router.get("/register", response_class=HTMLResponse, dependencies=[Depends(registration_on)])
    def register_page(request: Request):
        return render(request, "register.html")

    @router.post("/register", response_class=HTMLResponse, dependencies=[Depends(registration_on)])
    def register(request: Request, name: str = Form(...), contact: str = Form(...), owner: str = Form("")):
        """A team registers itself: its name, its owner's name and e-mail (the contact)."""
        try:
            require_same_origin(request)
            if site.uploads.hit(f"register:{client(request)}"):
                raise ServiceError("too many registrations from your address; try again later", 429)
            tid, token = svc.teams.register_team(name, contact, owner)
        except ServiceError as exc:
            return render(request, "register.html", status=exc.status, form_error=str(exc), team_name=name,
                          contact=contact, owner=owner)
        svc.audit.record(f"registration from {client(request)}", "register", team=name, contact=contact,
                         owner=owner.strip())
        return render(request, "register.html", token=token, team_name=name.strip(), owner=owner.strip(),
                      contact=contact.strip(), mail=settings.smtp is not None)

    @router.get("/recover", response_class=HTMLResponse, dependencies=[Depends(recovery_on)])
    def recover_page(request: Request):
        return render(request, "recover.html")

    @router.post("/recover", response_class=HTMLResponse, dependencies=[Depends(recovery_on)])
    def recover(request: Request, name: str = Form(...), email: str = Form("")):
        """Mail a one-time link to the member's address (``email``: a member's; none: the team's
        owner). The request only queues it (the mail sender looks the member up, applies the
        limits and sends), so the answer is the same, in the same time, whether the team or member
        exists or not (no probing)."""
        from boatbench.leaderboard import mail

        try:
            require_same_origin(request)
            if site.uploads.hit(f"recover:{client(request)}"):
                raise ServiceError("too many recovery requests from your address; try again later", 429)
        except ServiceError as exc:
            return render(request, "recover.html", status=exc.status, form_error=str(exc))
        mail.queue(svc.store.engine, "recovery", {"team": name.strip()[:200], "email": email.strip()[:200],
                                                  "client": client(request)})
        return render(request, "recover.html", sent=True)

    @router.get("/recover/{code}", response_class=HTMLResponse, dependencies=[Depends(recovery_on)])
    def recover_confirm(request: Request, code: str):
        # a page with a button: mail scanners that open links use nothing up
        return render(request, "recover.html", code=code)

    @router.post("/recover/{code}", response_class=HTMLResponse,
                 dependencies=[Depends(recovery_on), Depends(same_origin)])
    def recover_finish(request: Request, code: str):
        team, member, token = svc.tokens.finish_recovery(code)
        svc.audit.record(f"recovery from {client(request)}", "recovered", team=team, member=member)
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

    @router.post("/logout", dependencies=[Depends(same_origin)])
    def logout():
        resp = RedirectResponse("/", status_code=303)
        resp.delete_cookie(COOKIE, path="/")
        return resp

    return router
