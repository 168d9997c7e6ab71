"""The public pages: the challenges, a phase with its leaderboard and upload form, a submission."""

import time

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, RedirectResponse
from starlette.concurrency import run_in_threadpool

from boatbench.leaderboard import ranking
from boatbench.leaderboard.routes.context import Id, Site, require_same_origin, visible_board
from boatbench.leaderboard.service import NotFound, Principal, ServiceError


def pages_router(site: Site) -> APIRouter:
    router = APIRouter()
    board, render = site.board, site.render

    @router.get("/", response_class=HTMLResponse)
    def index(request: Request):
        items = [(ch, board.phases(ch.id)) for ch in board.challenges()]
        return render(request, "index.html", items=items)

    @router.get("/challenges/{slug}", response_class=HTMLResponse)
    def challenge_page(request: Request, slug: str):
        ch = board.challenge(slug)
        return render(request, "challenge.html", ch=ch, phases=board.phases(ch.id))

    def phase_context(request: Request, phase_id: int, who: Principal | None) -> dict:
        ph = board.phase(phase_id)
        ch = board.challenge(ph.challenge_id)
        ctx = {"ph": ph, "ch": ch, "who": who, "ranking": ranking.ranking(ph.task), "now": time.time(),
               "board": board.leaderboard(phase_id) if visible_board(ph, who) else None}
        if who is not None and who.team_id is not None:
            ctx["mine"] = board.submissions(phase_id, who.team_id, limit=50)
            ctx["usage"] = board.usage(phase_id, who.team_id)
        return ctx

    @router.get("/phases/{phase_id}", response_class=HTMLResponse)
    def phase_page(request: Request, phase_id: Id):
        who = site.page_principal(request)
        return render(request, "phase.html", **phase_context(request, phase_id, who))

    @router.post("/phases/{phase_id}/submit")
    async def phase_submit(request: Request, phase_id: Id):
        """The upload form: the token comes from the form's field or from the sign-in cookie."""
        token, cookie_who, who = "", None, None
        try:
            require_same_origin(request)
            cookie_who = await run_in_threadpool(site.page_principal, request)
            if cookie_who is not None:       # signed in: checked before the body is read
                ph = await run_in_threadpool(site.may_upload, phase_id, cookie_who, request)
            else:
                ph = await run_in_threadpool(board.phase, phase_id)
            upload, form = await site.read_upload(request, ph)
            try:
                token = str(form.get("token") or "").strip()
                who = cookie_who
                if token:
                    who = await run_in_threadpool(site.principal_from, request, token, api=False)
                    if cookie_who is None or who.token_id != cookie_who.token_id:
                        await run_in_threadpool(site.may_upload, phase_id, who, request)
                if who is None:
                    raise ServiceError("enter your team's token", 401)
                sub_id = await run_in_threadpool(site.submit, phase_id, who, upload)
            finally:
                await form.close()
        except ServiceError as exc:
            if isinstance(exc, NotFound):
                raise
            ctx = await run_in_threadpool(phase_context, request, phase_id, cookie_who)
            return render(request, "phase.html", status=exc.status, form_error=str(exc), **ctx)
        resp = RedirectResponse(f"/submissions/{sub_id}", status_code=303)
        if token and (cookie_who is None or who.token_id != cookie_who.token_id):
            site.set_token_cookie(resp, token)
        return resp

    @router.get("/submissions/{sub_id}", response_class=HTMLResponse)
    def submission_page(request: Request, sub_id: Id):
        who = site.page_principal(request)
        sub = board.submission(sub_id)
        ph = board.phase(sub.phase_id)
        if not board.can_view(who, sub, ph):
            raise NotFound(f"no submission {sub_id} visible to you (sign in with your team's token)")
        view = site.sub_view(sub, ph, who)
        plots_pending = (sub.status == "finished" and not sub.plots
                         and time.time() - (sub.finished_at or 0) < 120)
        return render(request, "submission.html", s=view, ph=ph, ch=board.challenge(ph.challenge_id),
                      plots_pending=plots_pending,
                      keys=[k for k, _ in ranking.ranking(ph.task)],
                      can_download=board.can_download(who, sub))

    @router.post("/submissions/{sub_id}/select")
    def page_select(request: Request, sub_id: Id):
        require_same_origin(request)
        who = site.page_principal(request)
        if who is None or who.team_id is None:
            raise ServiceError("sign in with your team's token first", 401)
        board.select(sub_id, who.team_id)
        return RedirectResponse(f"/submissions/{sub_id}", status_code=303)

    return router
