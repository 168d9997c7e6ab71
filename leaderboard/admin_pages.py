"""The hosts' web page (``/admin``): challenges' phases, teams, the queue, failed jobs with their
internal errors, and the audit log; buttons for what ``boatbench leaderboard admin`` does most
(reveal, hide, final reveal, re-score, approve a team, add and remove a team's members). Only a signed-in admin token sees it (others get 404);
its form posts must come from the site's own pages, and each action is written to the audit log.
"""

from typing import Callable

from fastapi import APIRouter, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse

from boatbench.leaderboard.service import Board, NotFound, Principal, ServiceError

ACTIONS = ("reveal", "hide", "final", "rescore")


def admin_router(board: Board, *, render: Callable, page_principal: Callable[[Request], Principal | None],
                 require_same_origin: Callable[[Request], None], id_type) -> APIRouter:
    """The routes; ``id_type``: the app's path-id type (range-checked ints). No postponed
    annotations in this module: FastAPI must see ``id_type`` itself."""
    router = APIRouter()

    def host(request: Request) -> Principal:
        who = page_principal(request)
        if who is None or not who.admin:
            raise NotFound("no such page")
        return who

    def page(request: Request, status: int = 200, **extra):
        phases = [(ch, ph) for ch in board.challenges() for ph in board.phases(ch.id)]
        failed = [s for s in board.submissions(limit=500) if s.status == "failed"][:20]
        teams = board.teams()
        return render(request, "admin.html", phases=phases, teams=teams, counts=board.counts(),
                      audit=board.audit_log(100), failed=failed, actions=ACTIONS,
                      members={t.id: board.members(t.id) for t in teams},
                      storage={t.id: board.team_storage(t.id) for t in teams}, status=status, **extra)

    @router.get("/admin", response_class=HTMLResponse)
    def admin_page(request: Request):
        host(request)
        return page(request)

    @router.post("/admin/teams/{team_id}/approve")
    def approve(request: Request, team_id: id_type):
        require_same_origin(request)
        who = host(request)
        team = board.team(team_id)
        board.approve_team(team_id)
        board.record(f"admin token {who.token_id} (web)", "approve", team=team.name)
        return RedirectResponse("/admin", status_code=303)

    @router.post("/admin/teams/{team_id}/members", response_class=HTMLResponse)
    def add_member(request: Request, team_id: id_type, name: str = Form(""), email: str = Form("")):
        """A new member of the team with their own token, shown on the answer only (as
        ``admin add-member`` prints it once)."""
        require_same_origin(request)
        who = host(request)
        team = board.team(team_id)
        try:
            mid, token = board.add_member(team_id, name, email)
        except ServiceError as exc:
            return page(request, status=exc.status, form_error=f"team {team.name}: {exc}", form_team=team_id,
                        form_name=name, form_email=email)
        board.record(f"admin token {who.token_id} (web)", "add-member", team=team.name, member=name.strip(),
                     email=email.strip(), member_id=mid)
        return page(request, new_member={"team": team.name, "name": name.strip(), "token": token})

    @router.post("/admin/teams/{team_id}/members/{member_id}/remove")
    def remove_member(request: Request, team_id: id_type, member_id: id_type):
        """Remove a member (never the owner): their tokens and pending links stop at once."""
        require_same_origin(request)
        who = host(request)
        team = board.team(team_id)
        m = board.remove_member(team_id, member_id)
        board.record(f"admin token {who.token_id} (web)", "remove-member", team=team.name, member=m.name,
                     email=m.email, member_id=m.id)
        return RedirectResponse("/admin", status_code=303)

    @router.post("/admin/phases/{phase_id}/{action}")
    def admin_action(request: Request, phase_id: id_type, action: str):
        require_same_origin(request)
        who = host(request)
        if action not in ACTIONS:
            raise NotFound("no such action")
        board.phase(phase_id)
        detail: dict = {"phase": phase_id}
        if action == "rescore":
            detail["queued"] = board.rescore(phase_id)
        else:
            board.set_public(phase_id, action != "hide")
            board.edit_phase(phase_id, final=action == "final")
        board.record(f"admin token {who.token_id} (web)", action, **detail)
        return RedirectResponse("/admin", status_code=303)

    return router
