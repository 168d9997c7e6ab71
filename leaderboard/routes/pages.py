"""The public pages: the challenges, a phase with its leaderboard and upload form, a submission.

The upload form checks its caller itself (not by a guard): the token may come in the form's body,
and each refusal is shown on the phase page with the form, not on an error page."""

import time

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, RedirectResponse
from starlette.concurrency import run_in_threadpool

from boatbench.leaderboard import ranking, visibility
from boatbench.scoring import sample
from boatbench.leaderboard.routes.context import Id, Site, require_same_origin
from boatbench.leaderboard.routes.guards import MemberPost, PageViewer
from boatbench.leaderboard.services import NotFound, Principal, ServiceError


def shake_up(public: dict, private: dict) -> list[dict]:
    """The final (private part's) leaderboard beside the public part's: per entry of the private
    board, its rank and first ranking metric on both parts and how many places it moved."""
    key = private["ranking"][0][0]
    by_group = {(r["team_id"], r["method"] if r["baseline"] else None): r for r in public["rows"]}
    out = []
    for r in private["rows"]:
        p = by_group.get((r["team_id"], r["method"] if r["baseline"] else None))
        out.append({"team": r["team"], "method": r["method"], "baseline": r["baseline"],
                    "private_rank": r["rank"], "private": r["metrics"].get(key),
                    "public_rank": p["rank"] if p else None, "public": p["metrics"].get(key) if p else None,
                    "moved": (p["rank"] - r["rank"]) if p else None})
    return out


def pages_router(site: Site) -> APIRouter:
    router = APIRouter()
    svc, render = site.services, site.render

    @router.get("/", response_class=HTMLResponse)
    def index(request: Request):
        items = [(ch, svc.challenges.phases(ch.id)) for ch in svc.challenges.challenges()]
        return render(request, "index.html", items=items)

    @router.get("/challenges/{slug}", response_class=HTMLResponse)
    def challenge_page(request: Request, slug: str):
        ch = svc.challenges.challenge(slug)
        return render(request, "challenge.html", ch=ch, phases=svc.challenges.phases(ch.id))

    def phase_context(request: Request, phase_id: int, who: Principal | None) -> dict:
        ph = svc.challenges.phase(phase_id)
        ch = svc.challenges.challenge(ph.challenge_id)
        now = time.time()
        ctx = {"ph": ph, "ch": ch, "who": who, "ranking": ranking.ranking(ph.task), "now": now,
               "board": site.leaderboard_of(ph, who) if visibility.visible_board(ph, who) else None,
               "closed": ph.closes_at is not None and now >= ph.closes_at,
               "not_open": ph.opens_at is not None and now < ph.opens_at,
               "parts": split_parts(ph, who), "example": sample.example(ph.task, ph.dataset, ph.split),
               "sample_name": sample.FILE_NAMES[ph.task],
               "baseline": sample.baseline_command(ph.task, ph.dataset, ph.split)}
        if ctx["board"] is not None and visibility.shows_shake_up(ph):
            ctx["shakeup"] = shake_up(svc.rankings.leaderboard(phase_id, part="public"), ctx["board"])
        if who is not None and who.team_id is not None:
            decimals = visibility.shown_decimals(who, ph)
            counts = not visibility.hides_parts(who, ph)
            ctx["mine"] = [dict(r._mapping, metrics=visibility.shown_metrics(r.metrics, ph, decimals, counts=counts))
                for r in svc.submissions.submissions(phase_id, who.team_id, limit=50)]
            ctx["usage"] = svc.submissions.usage(phase_id, who.team_id)
            ctx["ranked_id"] = ranked_submission(phase_id, who.team_id)
        return ctx

    def split_parts(ph, who) -> dict:
        return visibility.part_sizes(who, ph, site.phase_files.videos(ph))

    def ranked_submission(phase_id: int, team_id: int) -> int | None:
        """The team's submission that the phase ranks (its choice, else the rule's), even while the
        leaderboard is private."""
        ph = svc.challenges.phase(phase_id)       # ranked as the team sees the board (rounded while guarded)
        for row in svc.rankings.leaderboard(phase_id, decimals=visibility.shown_decimals(None, ph))["rows"]:
            if row["team_id"] == team_id and not row["baseline"]:
                return row["submission_id"]
        return None

    @router.get("/phases/{phase_id}", response_class=HTMLResponse)
    def phase_page(request: Request, phase_id: Id, who: PageViewer):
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
                ph = await run_in_threadpool(svc.challenges.phase, phase_id)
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
    def submission_page(request: Request, sub_id: Id, who: PageViewer):
        sub = svc.submissions.submission(sub_id)
        ph = svc.challenges.phase(sub.phase_id)
        if not visibility.can_view(who, sub, ph):
            raise NotFound(f"no submission {sub_id} visible to you (sign in with your team's token)")
        view = site.sub_view(sub, ph, who)
        plots_pending = (sub.status == "finished" and not sub.plots
                         and time.time() - (sub.finished_at or 0) < 120)
        now = time.time()
        ranked = None
        if visibility.is_own(who, sub) and sub.status == "finished":
            rows = svc.rankings.leaderboard(ph.id, decimals=visibility.shown_decimals(who, ph))["rows"]
            ranked = next((r["submission_id"] for r in rows
                           if r["team_id"] == sub.team_id and (not r["baseline"] or r["method"] == sub.method)), None)
        return render(request, "submission.html", s=view, ph=ph, ch=svc.challenges.challenge(ph.challenge_id),
                      plots_pending=plots_pending, now=now, ranked_id=ranked, parts=split_parts(ph, who),
                      closed=ph.closes_at is not None and now >= ph.closes_at,
                      keys=[k for k, _ in ranking.ranking(ph.task)],
                      can_download=visibility.can_download(who, sub))

    @router.post("/submissions/{sub_id}/select")
    def page_select(sub_id: Id, who: MemberPost):
        svc.submissions.select(sub_id, who.team_id)
        return RedirectResponse(f"/submissions/{sub_id}", status_code=303)

    return router
