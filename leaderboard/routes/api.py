"""The JSON API for scripts (``/api/...``): challenges, phases, uploads, submissions, leaderboards,
and the hosts' reveal / hide / re-score. Authentication: ``Authorization: Bearer TOKEN``."""

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from boatbench import __version__
from boatbench.leaderboard import visibility
from boatbench.leaderboard.routes.context import Id, Site, fmt_time, phase_json
from boatbench.leaderboard.service import NotFound, ServiceError


def api_router(site: Site) -> APIRouter:
    router = APIRouter()
    board = site.board

    @router.get("/api/health")
    def health():
        return {"ok": True, "version": __version__, "queue": board.counts()}

    @router.get("/api/challenges")
    def api_challenges():
        return [{"slug": ch.slug, "title": ch.title, "description": ch.description,
                 "phases": [phase_json(p) for p in board.phases(ch.id)]} for ch in board.challenges()]

    @router.get("/api/phases/{phase_id}")
    def api_phase(phase_id: Id):
        return phase_json(board.phase(phase_id))

    @router.post("/api/phases/{phase_id}/submissions", status_code=201)
    async def api_submit(request: Request, phase_id: Id):
        """Upload (multipart field ``file``); the token, the phase's window and the team's limits are
        checked before the body is read."""
        who = await run_in_threadpool(site.api_principal, request)
        sub_id = await site.store_upload(request, phase_id, who)
        return {"id": sub_id, "status": "queued", "url": f"/submissions/{sub_id}",
                "api": f"/api/submissions/{sub_id}"}

    @router.get("/api/phases/{phase_id}/submissions")
    def api_list(request: Request, phase_id: Id):
        who = site.api_principal(request)
        ph = board.phase(phase_id)
        decimals = visibility.shown_decimals(who, ph)
        rows = board.submissions(phase_id, None if who.admin else who.team_id, limit=1000)
        return [{"id": r.id, "team": r.team_name, "status": r.status, "method": r.method,
                 "filename": r.filename, "submitted_at": fmt_time(r.created_at),
                 "metrics": visibility.shown_metrics(r.metrics, ph, decimals),
                 "error": r.error} for r in rows]

    @router.get("/api/submissions/{sub_id}")
    def api_submission(request: Request, sub_id: Id):
        who = site.api_principal(request, required=False)
        sub = board.submission(sub_id)
        ph = board.phase(sub.phase_id)
        if not visibility.can_view(who, sub, ph):
            raise NotFound(f"no submission {sub_id} visible to you")
        return site.sub_view(sub, ph, who)

    @router.post("/api/submissions/{sub_id}/select")
    def api_select(request: Request, sub_id: Id):
        """The team chooses which of its submissions is ranked."""
        who = site.api_principal(request)
        if who.team_id is None:
            raise ServiceError("this needs a team token", 403)
        board.select(sub_id, who.team_id)
        return {"id": sub_id, "selected": True}

    @router.get("/api/phases/{phase_id}/leaderboard")
    def api_leaderboard(request: Request, phase_id: Id):
        return site.leaderboard_payload(phase_id, site.api_principal(request, required=False))

    def set_public(request: Request, phase_id: int, public: bool) -> dict:
        who = site.require_admin(request)
        board.set_public(phase_id, public)
        board.record(f"admin token {who.token_id}", "reveal" if public else "hide", phase=phase_id)
        return {"phase": phase_id, "public": public}

    @router.post("/api/admin/phases/{phase_id}/reveal")
    def api_reveal(request: Request, phase_id: Id):
        return set_public(request, phase_id, True)

    @router.post("/api/admin/phases/{phase_id}/hide")
    def api_hide(request: Request, phase_id: Id):
        return set_public(request, phase_id, False)

    @router.post("/api/admin/phases/{phase_id}/rescore")
    def api_rescore(request: Request, phase_id: Id):
        who = site.require_admin(request)
        n = board.rescore(phase_id)
        board.record(f"admin token {who.token_id}", "rescore", phase=phase_id, queued=n)
        return {"phase": phase_id, "queued": n}

    return router
