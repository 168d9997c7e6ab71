"""The JSON API for scripts (``/api/...``): challenges, phases, uploads, submissions, leaderboards,
and the hosts' reveal / hide / re-score. Authentication: ``Authorization: Bearer TOKEN``; each
route names the caller it needs (:mod:`~boatbench.leaderboard.routes.guards`)."""

from fastapi import APIRouter, Request

from boatbench import __version__
from boatbench.leaderboard import visibility
from boatbench.leaderboard.routes.context import Id, Site, fmt_time, phase_json
from boatbench.leaderboard.routes.guards import ApiAdmin, ApiCaller, ApiCallerOrNone, ApiTeam, ApiUploader
from boatbench.leaderboard.services.errors import NotFound


def api_router(site: Site) -> APIRouter:
    router = APIRouter()
    svc = site.services

    @router.get("/api/health")
    def health():
        return {"ok": True, "version": __version__, "queue": svc.submissions.counts()}

    @router.get("/api/challenges")
    def api_challenges():
        return [{"slug": ch.slug, "title": ch.title, "description": ch.description,
                 "phases": [phase_json(p) for p in svc.challenges.phases(ch.id)]} for ch in svc.challenges.challenges()]

    @router.get("/api/phases/{phase_id}")
    def api_phase(phase_id: Id):
        return phase_json(svc.challenges.phase(phase_id))

    @router.post("/api/phases/{phase_id}/submissions", status_code=201)
    async def api_submit(request: Request, phase_id: Id, upload: ApiUploader):
        """Upload (multipart field ``file``); the token, the phase's window and the team's limits are
        checked before the body is read."""
        who, ph = upload
        sub_id = await site.store_upload(request, ph, who)
        return {"id": sub_id, "status": "queued", "url": f"/submissions/{sub_id}",
                "api": f"/api/submissions/{sub_id}"}

    @router.get("/api/phases/{phase_id}/submissions")
    def api_list(phase_id: Id, who: ApiCaller):
        ph = svc.challenges.phase(phase_id)
        decimals = visibility.shown_decimals(who, ph)
        rows = svc.submissions.submissions(phase_id, visibility.listed_team(who), limit=1000)
        return [{"id": r.id, "team": r.team_name, "status": r.status, "method": r.method,
                 "filename": r.filename, "submitted_at": fmt_time(r.created_at),
                 "metrics": visibility.shown_metrics(r.metrics, ph, decimals, counts=not visibility.hides_parts(who, ph)),
                 "error": r.error} for r in rows]

    @router.get("/api/submissions/{sub_id}")
    def api_submission(sub_id: Id, who: ApiCallerOrNone):
        sub = svc.submissions.submission(sub_id)
        ph = svc.challenges.phase(sub.phase_id)
        if not visibility.can_view(who, sub, ph):
            raise NotFound(f"no submission {sub_id} visible to you")
        return site.sub_view(sub, ph, who)

    @router.post("/api/submissions/{sub_id}/select")
    def api_select(sub_id: Id, who: ApiTeam):
        """The team chooses which of its submissions is ranked."""
        svc.submissions.select(sub_id, who.team_id)
        return {"id": sub_id, "selected": True}

    @router.get("/api/phases/{phase_id}/leaderboard")
    def api_leaderboard(phase_id: Id, who: ApiCallerOrNone):
        return site.leaderboard_payload(phase_id, who)

    def set_public(who, phase_id: int, public: bool) -> dict:
        svc.challenges.set_public(phase_id, public)
        svc.audit.record(f"admin token {who.token_id}", "reveal" if public else "hide", phase=phase_id)
        return {"phase": phase_id, "public": public}

    @router.post("/api/admin/phases/{phase_id}/reveal")
    def api_reveal(phase_id: Id, who: ApiAdmin):
        return set_public(who, phase_id, True)

    @router.post("/api/admin/phases/{phase_id}/hide")
    def api_hide(phase_id: Id, who: ApiAdmin):
        return set_public(who, phase_id, False)

    @router.post("/api/admin/phases/{phase_id}/rescore")
    def api_rescore(phase_id: Id, who: ApiAdmin):
        n = svc.submissions.rescore(phase_id)
        svc.audit.record(f"admin token {who.token_id}", "rescore", phase=phase_id, queued=n)
        return {"phase": phase_id, "queued": n}

    return router
