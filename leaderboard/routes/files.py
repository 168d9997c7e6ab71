"""Downloads: a submission's plots and file, a phase's leaderboard as CSV or JSON. Nothing under
the data root is served by path; each answer comes from the board after its visibility check."""

import csv
import io
import math

from fastapi import APIRouter, Request
from fastapi.responses import Response

from boatbench.leaderboard.routes.context import Id, Site, fmt_time, visible_board, visible_plots
from boatbench.leaderboard.security import neutralise_cell
from boatbench.leaderboard.service import NotFound, ServiceError


def csv_value(v) -> str:
    """A number for a CSV cell: ``repr`` of floats (no rounding), "" for none or NaN."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return repr(v) if isinstance(v, float) else str(v)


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
        buf = io.StringIO()
        w = csv.writer(buf)
        key = lb["ranking"][0][0]
        w.writerow(["rank", "team", "baseline", "method", "submission_id", "submitted_at"] + lb["all_columns"]
                   + [f"{key} interval low", f"{key} interval high", "separated from above",
                      f"{key} difference to above", "difference interval low", "difference interval high"])
        for r in lb["rows"]:
            interval = r["interval"] or [None, None]
            vs = r["vs_above"] or {}
            vs_interval = vs.get("interval") or [None, None]
            separated = vs.get("separated")
            w.writerow([r["rank"], neutralise_cell(r["team"]), int(r["baseline"]), neutralise_cell(r["method"]),
                        r["submission_id"], fmt_time(r["submitted_at"])]
                       + [csv_value(r["metrics"].get(k)) for k in lb["all_columns"]]
                       + [csv_value(interval[0]), csv_value(interval[1]),
                          "" if separated is None else int(separated), csv_value(vs.get("difference")),
                          csv_value(vs_interval[0]), csv_value(vs_interval[1])])
        return Response(buf.getvalue(), media_type="text/csv; charset=utf-8",
                        headers={"Content-Disposition": f'attachment; filename="leaderboard-{phase_id}.csv"'})

    @router.get("/phases/{phase_id}/leaderboard.json")
    def leaderboard_json(request: Request, phase_id: Id):
        return site.leaderboard_payload(phase_id, site.viewer(request))

    return router
