"""A team's own page (``/team``): its members, its submissions in every phase with who uploaded
each, its stored bytes against the storage quota; the team's owner invites members (a one-time
link, mailed where the site has a mail server) and removes them (their tokens stop at once); a
member may leave.
Every form post must come from the site's own pages; owners' actions go to the audit log. Who may
do what is the guards' (``Member``, ``MemberPost``, ``OwnerPost``)."""

from fastapi import APIRouter, Depends, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse

from boatbench.leaderboard import mail
from boatbench.leaderboard.routes.context import COOKIE, Id, Site
from boatbench.leaderboard.routes.guards import Member, MemberPost, OwnerPost, same_origin
from boatbench.leaderboard.services import Principal, ServiceError


def team_router(site: Site) -> APIRouter:
    router = APIRouter()
    svc, render, settings = site.services, site.render, site.settings

    def team_context(who: Principal) -> dict:
        phases = {ph.id: (ch, ph) for ch in svc.challenges.challenges() for ph in svc.challenges.phases(ch.id)}
        return {"team": svc.teams.team(who.team_id), "members": svc.teams.members(who.team_id),
                "subs": svc.submissions.submissions(team_id=who.team_id, limit=500), "phases": phases,
                "stored": svc.submissions.team_storage(who.team_id), "quota": settings.team_storage_bytes,
                "mail": settings.smtp is not None and bool(settings.public_url)}

    @router.get("/team", response_class=HTMLResponse)
    def team_page(request: Request, who: Member):
        return render(request, "team.html", who=who, **team_context(who))

    @router.post("/team/invite", response_class=HTMLResponse)
    def invite(request: Request, who: OwnerPost, name: str = Form(""), email: str = Form("")):
        """The owner invites a member: a one-time link (valid a week) that gives them their own token."""
        mailing = settings.smtp is not None and bool(settings.public_url)
        try:
            refusal = mailing and mail.invite_refusal(svc.store.engine, who.team_id, email.strip())
            if refusal:
                raise ServiceError(refusal, 429)
            mid, code = svc.teams.invite_member(who.team_id, name, email)
        except ServiceError as exc:
            return render(request, "team.html", status=exc.status, who=who, form_error=str(exc),
                          **team_context(who))
        base = (settings.public_url or str(request.base_url)).rstrip("/")
        link = f"{base}/invite/{code}"
        if mailing:      # queued: the mail sender sends it, out of the request path
            mail.queue(svc.store.engine, "invite", {
                                                    "subject": f"Join team {who.team_name!r}",
                "body": (f"{who.member_name} invites you to team {who.team_name!r}.\n\n"
                         f"To get your own token, open within a week:\n{link}\n\n"
                         "If you did not expect this, ignore this message.\n")},
                team_id=who.team_id, recipient=email.strip().casefold())
        svc.audit.record(f"team {who.team_name} owner {who.member_name}", "invite", team=who.team_name,
                         member=name.strip(), email=email.strip(), member_id=mid, mailed=mailing)
        return render(request, "team.html", who=who, invited=name.strip(), invite_email=email.strip(),
                      invite_link=None if mailing else link, **team_context(who))

    @router.post("/team/members/{member_id}/remove")
    def remove(member_id: Id, who: OwnerPost):
        m = svc.teams.remove_member(who.team_id, member_id)
        svc.audit.record(f"team {who.team_name} owner {who.member_name}", "remove-member", team=who.team_name,
                         member=m.name, email=m.email, member_id=m.id)
        return RedirectResponse("/team", status_code=303)

    @router.post("/team/leave")
    def leave(who: MemberPost):
        """A member (not the owner) leaves the team: their tokens stop, they are signed out."""
        m = svc.teams.remove_member(who.team_id, who.member_id)
        svc.audit.record(f"member {m.name} of {who.team_name}", "leave-team", team=who.team_name, member=m.name,
                         email=m.email, member_id=m.id)
        resp = RedirectResponse("/", status_code=303)
        resp.delete_cookie(COOKIE, path="/")
        return resp

    @router.get("/invite/{code}", response_class=HTMLResponse)
    def invite_page(request: Request, code: str):
        return render(request, "invite.html", code=code)   # a button: link scanners use nothing up

    @router.post("/invite/{code}", response_class=HTMLResponse, dependencies=[Depends(same_origin)])
    def invite_accept(request: Request, code: str):
        team, name, token = svc.tokens.finish_recovery(code)
        svc.audit.record(f"member {name} of {team}", "joined", team=team, member=name)
        resp = render(request, "invite.html", token=token, team_name=team, member_name=name, who=None)
        site.set_token_cookie(resp, token)
        return resp

    return router
