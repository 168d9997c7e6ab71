"""The hosts' web page (``/admin``): challenges' phases, teams, the queue, failed jobs with their
internal errors, and the audit log; buttons for what ``boatbench leaderboard admin`` does most
(reveal, hide, final reveal, re-score, approve a team, add and remove a team's members), and a page
per phase (``/admin/phases/ID``) to edit it and list its submissions. The final reveal and a re-score
ask for a confirmation first. Only an admin token sees these pages, signed in or sent as
``Authorization: Bearer`` (others get 404: the ``Host`` and ``HostPost`` guards); form posts must
come from the site's own pages, and each action is written to the audit log.
"""

import datetime as dt
import logging

from fastapi import APIRouter, Depends, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse

from boatbench.leaderboard.routes.context import Id, Site
from boatbench.leaderboard.routes.guards import HostPost, host
from boatbench.leaderboard.services import NotFound, ServiceError
from boatbench.leaderboard.services.audit import AUDIT_WHO
from boatbench.leaderboard.services.challenges import HARD_MAX_BYTES, RULES
from boatbench.leaderboard.times import readable

ACTIONS = ("reveal", "hide", "final", "rescore")
# Actions that cannot be taken back with one click: the page asks first.
CONFIRM = {
    "final": "Rank the phase on the private part of its test set and show both parts to everyone. Teams then see "
             "which videos decided; hiding the leaderboard again does not undo what they saw.",
    "rescore": "Queue every submission of the phase again (after a ground-truth fix). Its leaderboard is empty "
               "until the workers have scored them all again.",
}
log = logging.getLogger("boatbench.leaderboard.app")


def parse_time(text: str, what: str) -> float | None:
    """A form's ISO 8601 time (UTC unless it has an offset) as Unix seconds; empty: none."""
    text = (text or "").strip()
    if not text:
        return None
    try:
        t = dt.datetime.fromisoformat(text)
    except ValueError:
        raise ServiceError(f"{what}: expected an ISO 8601 time like 2025-03-01T12:00:00Z, got {text[:40]!r}") from None
    return (t if t.tzinfo else t.replace(tzinfo=dt.timezone.utc)).timestamp()


def parse_limit(text: str, what: str) -> int | None:
    """A form's limit: a whole number >= 0, or empty for none."""
    text = (text or "").strip()
    if not text or text.lower() == "none":
        return None
    if not text.isdigit():
        raise ServiceError(f"{what}: expected a whole number or nothing (no limit), got {text[:20]!r}")
    return int(text)


def phase_changes(ph, form) -> dict:
    """The changes the hosts' edit form asks for (only fields that differ from the phase)."""
    new = {"title": (form.get("title") or "").strip(),
           "description": (form.get("description") or "").replace("\r\n", "\n"),   # browsers send CRLF
           "rule": form.get("rule") or ph.rule, "reveal": form.get("reveal") or ph.reveal,
           "opens_at": parse_time(form.get("opens_at"), "opens"),
           "closes_at": parse_time(form.get("closes_at"), "closes"),
           "frozen_at": parse_time(form.get("frozen_at"), "frozen"),
           "gt_public": form.get("gt_public") == "on", "show_per_video": form.get("show_per_video") == "on"}
    for k in ("max_per_day", "max_total", "max_attempts", "max_failed_per_day"):
        new[k] = parse_limit(form.get(k), k.replace("_", " "))
    mb = (form.get("max_mb") or "").strip()
    try:
        new["max_bytes"] = int(float(mb) * (1 << 20))
    except ValueError:
        raise ServiceError(f"largest upload: expected a size in MiB (at most {HARD_MAX_BYTES >> 20}), got {mb[:20]!r}") from None
    if new["rule"] not in RULES:
        raise ServiceError(f"rule {new['rule']!r}: expected one of {', '.join(RULES)}")
    return {k: v for k, v in new.items() if getattr(ph, k) != v}


AUDIT_PAGE = 50       # audit lines per page of /admin


def admin_router(site: Site) -> APIRouter:
    """The hosts' routes; an approved team is told by :meth:`Site.tell_approved` (a mail)."""
    router = APIRouter()
    svc, render = site.services, site.render

    def audit_view(request: Request) -> dict:
        """The audit log's page: ``?audit=hosts|teams|all`` (default hosts: no flood of team
        actions pushes the hosts' own off the view), ``&action=NAME``, ``&page=N`` (1-based)."""
        q = request.query_params
        who = q.get("audit") if q.get("audit") in AUDIT_WHO else "hosts"
        action = (q.get("action") or "").strip()[:64] or None
        page_no = int(q["page"]) if q.get("page", "").isdigit() and 0 < int(q["page"]) < 100_000 else 1
        rows = svc.audit.audit_log(AUDIT_PAGE + 1, (page_no - 1) * AUDIT_PAGE, who=who, action=action)
        return {"audit": rows[:AUDIT_PAGE], "audit_who": who, "audit_action": action or "", "audit_page": page_no,
                "audit_more": len(rows) > AUDIT_PAGE}

    def page(request: Request, status: int = 200, **extra):
        phases = [(ch, ph) for ch in svc.challenges.challenges() for ph in svc.challenges.phases(ch.id)]
        failed = [s for s in svc.submissions.submissions(limit=500) if s.status == "failed"][:20]
        teams = svc.teams.teams()
        return render(request, "admin.html", phases=phases, teams=teams, counts=svc.submissions.counts(),
                      **audit_view(request), failed=failed, actions=ACTIONS,
                      members={t.id: svc.teams.members(t.id) for t in teams},
                      storage={t.id: svc.submissions.team_storage(t.id) for t in teams}, status=status, **extra)

    @router.get("/admin", response_class=HTMLResponse, dependencies=[Depends(host)])
    def admin_page(request: Request):
        return page(request)

    @router.post("/admin/teams/{team_id}/approve")
    def approve(request: Request, team_id: Id, who: HostPost):
        team = svc.teams.team(team_id)
        svc.teams.approve_team(team_id)
        svc.audit.record(f"admin token {who.token_id} (web)", "approve", team=team.name)
        told = site.tell_approved(team)
        if told:
            return page(request, approved={"team": team.name, "told": told})
        return RedirectResponse("/admin", status_code=303)

    @router.post("/admin/teams/{team_id}/members", response_class=HTMLResponse)
    def add_member(request: Request, team_id: Id, who: HostPost, name: str = Form(""), email: str = Form("")):
        """A new member of the team with their own token, shown on the answer only (as
        ``admin add-member`` prints it once)."""
        team = svc.teams.team(team_id)
        try:
            mid, token = svc.teams.add_member(team_id, name, email)
        except ServiceError as exc:
            return page(request, status=exc.status, form_error=f"team {team.name}: {exc}", form_team=team_id,
                        form_name=name, form_email=email)
        svc.audit.record(f"admin token {who.token_id} (web)", "add-member", team=team.name, member=name.strip(),
                         email=email.strip(), member_id=mid)
        return page(request, new_member={"team": team.name, "name": name.strip(), "token": token})

    @router.post("/admin/teams/{team_id}/members/{member_id}/remove")
    def remove_member(team_id: Id, member_id: Id, who: HostPost):
        """Remove a member (never the owner): their tokens and pending links stop at once."""
        team = svc.teams.team(team_id)
        m = svc.teams.remove_member(team_id, member_id)
        svc.audit.record(f"admin token {who.token_id} (web)", "remove-member", team=team.name, member=m.name,
                         email=m.email, member_id=m.id)
        return RedirectResponse("/admin", status_code=303)

    def phase_page(request: Request, phase_id: int, status: int = 200, **extra):
        ph = svc.challenges.phase(phase_id)
        return render(request, "admin_phase.html", status=status, ph=ph, ch=svc.challenges.challenge(ph.challenge_id),
                      subs=svc.submissions.submissions(phase_id, limit=1000), actions=ACTIONS,
                      rules=RULES, **extra)

    @router.get("/admin/phases/{phase_id}", response_class=HTMLResponse, dependencies=[Depends(host)])
    def admin_phase(request: Request, phase_id: Id):
        return phase_page(request, phase_id)

    @router.post("/admin/phases/{phase_id}/edit", response_class=HTMLResponse)
    async def edit_phase(request: Request, phase_id: Id, who: HostPost):
        """The edit form: the phase's texts, limits, window, freeze and visibility of its ground truth."""
        form = await request.form(max_files=0, max_fields=40)
        ph = svc.challenges.phase(phase_id)
        try:
            changes = phase_changes(ph, form)
            if changes:
                svc.challenges.edit_phase(phase_id, **changes)
        except ServiceError as exc:
            return phase_page(request, phase_id, status=exc.status, form_error=str(exc))
        if changes:
            svc.audit.record(f"admin token {who.token_id} (web)", "edit-phase", phase=phase_id, **changes)
        return phase_page(request, phase_id, edited=readable(changes) if changes else {})

    @router.post("/admin/phases/{phase_id}/{action}", response_class=HTMLResponse)
    def admin_action(request: Request, phase_id: Id, action: str, who: HostPost, confirm: str = Form("")):
        if action not in ACTIONS:
            raise NotFound("no such action")
        ph = svc.challenges.phase(phase_id)
        if action in CONFIRM and confirm != "yes":
            return render(request, "admin_confirm.html", ph=ph, ch=svc.challenges.challenge(ph.challenge_id),
                          action=action, explanation=CONFIRM[action],
                          queued=len(svc.submissions.submissions(phase_id, limit=100000)))
        detail: dict = {"phase": phase_id}
        if action == "rescore":
            detail["queued"] = svc.submissions.rescore(phase_id)
        else:
            svc.challenges.set_public(phase_id, action != "hide")
            svc.challenges.edit_phase(phase_id, final=action == "final")
        svc.audit.record(f"admin token {who.token_id} (web)", action, **detail)
        return RedirectResponse("/admin", status_code=303)

    return router
