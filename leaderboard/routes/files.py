"""Downloads: a submission's plots and file, a phase's leaderboard as CSV or JSON, its sample
submission, its ground truth where the hosts made it public, the submission schema. Nothing under
the data root is served by path; each answer comes from the services after its check by
:mod:`~boatbench.leaderboard.visibility`."""

from fastapi import APIRouter
from fastapi.responses import FileResponse, Response
from starlette.concurrency import run_in_threadpool

from boatbench import tables
from boatbench.errors import InputError
from boatbench.leaderboard import visibility
from boatbench.leaderboard.phase_files import folder_labels_zip, ground_truth_path
from boatbench.leaderboard.routes.context import Id, Site, fmt_time
from boatbench.leaderboard.routes.guards import Viewer
from boatbench.leaderboard.services import NotFound
from boatbench.scoring.sample import FILE_NAMES


def files_router(site: Site) -> APIRouter:
    router = APIRouter()
    svc = site.services

    @router.get("/submissions/{sub_id}/plots/{name}.png")
    def submission_plot(sub_id: Id, name: str, who: Viewer):
        sub = svc.submissions.submission(sub_id)
        ph = svc.challenges.phase(sub.phase_id)
        plots = visibility.visible_plots(sub, ph, who)
        if not visibility.can_view(who, sub, ph) or name not in plots:
            raise NotFound("no such plot")
        return Response(svc.store.files.get(plots[name]), media_type="image/png")

    @router.get("/submissions/{sub_id}/file")
    def submission_file(sub_id: Id, who: Viewer):
        sub = svc.submissions.submission(sub_id)
        if not visibility.can_download(who, sub):
            if sub.file_deleted_at is not None and visibility.can_view(who, sub, svc.challenges.phase(sub.phase_id)):
                raise NotFound(f"the file of submission {sub_id} was deleted (failed submissions' files are "
                               "kept for a limited time)")
            raise NotFound(f"no submission {sub_id} visible to you")
        ext = "zip" if sub.kind == "zip" else "json"
        return Response(svc.store.files.get(sub.sha256), media_type="application/octet-stream",
                        headers={"Content-Disposition": f'attachment; filename="submission-{sub.id}.{ext}"'})

    @router.get("/phases/{phase_id}/leaderboard.csv")
    def leaderboard_csv(phase_id: Id, who: Viewer):
        lb = site.leaderboard_of(svc.challenges.phase(phase_id), who)
        key = lb["ranking"][0][0]
        part = lb["part"] or ""
        head = (["rank", "team", "baseline", "method", "submission_id", "submitted_at", "part"] + lb["all_columns"]
                + [f"{key} interval low", f"{key} interval high", "separated from above",
                   f"{key} difference to above", "difference interval low", "difference interval high"])
        body = []
        for r in lb["rows"]:
            interval = r["interval"] or [None, None]
            vs = r["vs_above"] or {}
            vs_interval = vs.get("interval") or [None, None]
            separated = vs.get("separated")
            body.append([r["rank"], r["team"], int(r["baseline"]), r["method"], r["submission_id"],
                         fmt_time(r["submitted_at"]), part]
                        + [r["metrics"].get(k) for k in lb["all_columns"]]
                        + [interval[0], interval[1], None if separated is None else int(separated),
                           vs.get("difference"), vs_interval[0], vs_interval[1]])
        text = tables.csv_text(head, body, line_end="\r\n")    # every text cell formula-safe
        return Response(text, media_type="text/csv; charset=utf-8",
                        headers={"Content-Disposition": f'attachment; filename="leaderboard-{phase_id}.csv"'})

    @router.get("/phases/{phase_id}/sample-submission.{ext}")
    async def sample_submission(phase_id: Id, ext: str):
        """A valid submission for the phase (JSON for yaw, a zip for tracking), made from its ground
        truth's boxes and videos (boatbench.scoring.sample)."""
        ph = await run_in_threadpool(svc.challenges.phase, phase_id)
        name = FILE_NAMES[ph.task]
        if f"sample-submission.{ext}" != name:
            raise NotFound(f"this phase's sample is {name}")
        try:
            data = await run_in_threadpool(site.phase_files.sample, ph)
        except InputError:
            raise NotFound("the sample is made from the phase's ground truth, which this web process cannot read; "
                           "ask the hosts") from None
        media = "application/zip" if ext == "zip" else "application/json"
        return Response(data, media_type=media, headers={"Content-Disposition": f'attachment; filename="{name}"'})

    @router.get("/phases/{phase_id}/ground-truth")
    async def ground_truth(phase_id: Id):
        """The phase's ground truth, only while the hosts publish it (``--public-gt``): the file, or a
        split folder's label files as a zip."""
        ph = await run_in_threadpool(svc.challenges.phase, phase_id)
        if not visibility.serves_ground_truth(ph):
            raise NotFound("this phase's ground truth is hidden")
        try:
            path = ground_truth_path(ph)
        except InputError:
            raise NotFound("the ground truth is not readable by this web process; ask the hosts") from None
        if path.is_file():
            return FileResponse(path, media_type="application/octet-stream", filename=path.name)
        data = await run_in_threadpool(folder_labels_zip, path)
        return Response(data, media_type="application/zip",
                        headers={"Content-Disposition": f'attachment; filename="{path.name}.zip"'})

    @router.get("/schemas/{name}.schema.json")
    def schema(name: str):
        """boatbench's shipped JSON Schemas (submission, results, annotations)."""
        import boatbench.schemas
        from pathlib import Path

        allowed = {"submission", "results", "annotations"}
        if name not in allowed:
            raise NotFound("no such schema")
        path = Path(boatbench.schemas.__file__).resolve().parent / f"{name}.schema.json"
        return Response(path.read_bytes(), media_type="application/schema+json")

    @router.get("/phases/{phase_id}/leaderboard.json")
    def leaderboard_json(phase_id: Id, who: Viewer):
        return site.leaderboard_payload(phase_id, who)

    return router
