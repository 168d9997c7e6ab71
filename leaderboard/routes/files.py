"""Downloads: a submission's plots and file, a phase's leaderboard as CSV or JSON. Nothing under
the data root is served by path; each answer comes from the board after its visibility check."""

from fastapi import APIRouter, Request
from fastapi.responses import Response

from boatbench import tables
from boatbench.leaderboard.routes.context import Id, Site, fmt_time, visible_board, visible_plots
from boatbench.leaderboard.service import NotFound, ServiceError


def files_router(site: Site) -> APIRouter:
    router = APIRouter()
    board = site.board

    @router.get("/submissions/{sub_id}/plots/{name}.png")
    def submission_plot(request: Request, sub_id: Id, name: str):
        who = site.viewer(request)
        sub = board.submission(sub_id)
        ph = board.phase(sub.phase_id)
        plots = visible_plots(sub, ph, who)
        if not board.can_view(who, sub, ph) or name not in plots:
            raise NotFound("no such plot")
        return Response(board.files.get(plots[name]), media_type="image/png")

    @router.get("/submissions/{sub_id}/file")
    def submission_file(request: Request, sub_id: Id):
        who = site.viewer(request)
        sub = board.submission(sub_id)
        if not board.can_download(who, sub):
            if sub.file_deleted_at is not None and board.can_view(who, sub, board.phase(sub.phase_id)):
                raise NotFound(f"the file of submission {sub_id} was deleted (failed submissions' files are "
                               "kept for a limited time)")
            raise NotFound(f"no submission {sub_id} visible to you")
        ext = "zip" if sub.kind == "zip" else "json"
        return Response(board.files.get(sub.sha256), media_type="application/octet-stream",
                        headers={"Content-Disposition": f'attachment; filename="submission-{sub.id}.{ext}"'})

    @router.get("/phases/{phase_id}/leaderboard.csv")
    def leaderboard_csv(request: Request, phase_id: Id):
        who = site.viewer(request)
        ph = board.phase(phase_id)
        if not visible_board(ph, who):
            raise ServiceError("this leaderboard is private until the hosts reveal it", 403)
        lb = board.leaderboard(phase_id)
        key = lb["ranking"][0][0]
        head = (["rank", "team", "baseline", "method", "submission_id", "submitted_at"] + lb["all_columns"]
                + [f"{key} interval low", f"{key} interval high", "separated from above",
                   f"{key} difference to above", "difference interval low", "difference interval high"])
        body = []
        for r in lb["rows"]:
            interval = r["interval"] or [None, None]
            vs = r["vs_above"] or {}
            vs_interval = vs.get("interval") or [None, None]
            separated = vs.get("separated")
            body.append([r["rank"], r["team"], int(r["baseline"]), r["method"], r["submission_id"],
                         fmt_time(r["submitted_at"])]
                        + [r["metrics"].get(k) for k in lb["all_columns"]]
                        + [interval[0], interval[1], None if separated is None else int(separated),
                           vs.get("difference"), vs_interval[0], vs_interval[1]])
        text = tables.csv_text(head, body, line_end="\r\n")    # every text cell formula-safe
        return Response(text, media_type="text/csv; charset=utf-8",
                        headers={"Content-Disposition": f'attachment; filename="leaderboard-{phase_id}.csv"'})

    @router.get("/phases/{phase_id}/leaderboard.json")
    def leaderboard_json(request: Request, phase_id: Id):
        return site.leaderboard_payload(phase_id, site.viewer(request))

    return router
