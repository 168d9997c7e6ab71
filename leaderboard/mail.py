"""E-mail through the hosts' SMTP server (token recovery, invitations), sent out of the request
path from an outbox, under per-team and per-recipient limits. Settings come from ``serve``:
``--smtp-host``, ``--smtp-port``, ``--smtp-from``, ``--smtp-starttls``; the login, if the server
needs one, from ``$BOATBENCH_SMTP_USER`` and ``$BOATBENCH_SMTP_PASSWORD``."""

from __future__ import annotations

import logging
import os
import smtplib
import threading
import time
from dataclasses import dataclass
from email.message import EmailMessage

from sqlalchemy import func, insert, or_, select, update


@dataclass(frozen=True)
class SmtpSettings:
    host: str
    port: int = 25
    sender: str = "boatbench@localhost"
    starttls: bool = False
    timeout_s: float = 20.0


def send_mail(smtp: SmtpSettings, to: str, subject: str, body: str) -> None:
    """Send one plain-text message; raises OSError/smtplib.SMTPException when it cannot."""
    msg = EmailMessage()
    msg["From"], msg["To"], msg["Subject"] = smtp.sender, to, subject
    msg.set_content(body)
    with smtplib.SMTP(smtp.host, smtp.port, timeout=smtp.timeout_s) as s:
        if smtp.starttls:
            s.starttls()
        user = os.environ.get("BOATBENCH_SMTP_USER")
        if user:
            s.login(user, os.environ.get("BOATBENCH_SMTP_PASSWORD", ""))
        s.send_message(msg)


# ---- the outbox: mail out of the request path, with limits ------------------------------------------

#: Per rolling day: invitations one team may mail, mails (of any kind) one address may get, and
#: recovery mails for one team's members.
INVITES_PER_TEAM_DAY = 20
MAILS_PER_RECIPIENT_DAY = 5
RECOVERIES_PER_TEAM_DAY = 10
DAY_S = 86400.0
#: A claimed mail whose sender died is claimed again after this many seconds.
CLAIM_S = 120.0
#: The sender empties the outbox in one burst every this many seconds, not right after each request:
#: its work (a lookup, a mail for a real member) then falls on no request in particular.
SEND_EVERY_S = 2.0
log = logging.getLogger("boatbench.leaderboard.mail")


def queue(engine, kind: str, request: dict, *, team_id: int | None = None, recipient: str | None = None) -> None:
    """Put one mail (or, for a recovery, one request that may become a mail) into the outbox."""
    from boatbench.leaderboard import db
    from boatbench.leaderboard.tables import mail_outbox

    with db.write(engine) as c:
        c.execute(insert(mail_outbox).values(kind=kind, created_at=time.time(), team_id=team_id,
                                             recipient=recipient, request=request))


def _mailed_since(c, since: float, **where) -> int:
    """Mails in the outbox since ``since`` that were or will be sent (not refused, not unknown)."""
    from boatbench.leaderboard.tables import mail_outbox as o

    q = select(func.count()).where(o.c.created_at >= since, or_(o.c.outcome.is_(None), o.c.outcome == "sent"))
    for key, value in where.items():
        q = q.where(o.c[key] == value)
    return c.execute(q).scalar_one()


def invite_refusal(engine, team_id: int, recipient: str) -> str | None:
    """Why an owner's invitation may not be mailed now (the line), or None."""
    from boatbench.leaderboard import db

    since = time.time() - DAY_S
    with db.read(engine) as c:
        if _mailed_since(c, since, kind="invite", team_id=team_id) >= INVITES_PER_TEAM_DAY:
            return (f"limit reached: your team mailed {INVITES_PER_TEAM_DAY} invitations in the last 24 hours; "
                    "try again later")
        if _mailed_since(c, since, recipient=recipient.casefold()) >= MAILS_PER_RECIPIENT_DAY:
            return (f"limit reached: {recipient} got {MAILS_PER_RECIPIENT_DAY} mails from this site in the last "
                    "24 hours; try again later")
    return None


class MailSender:
    """Empties the outbox in a thread of the web process (each process runs one; a mail is claimed
    by one sender only). A recovery request becomes a mail only for a real member and within the
    limits; what happened is written to the outbox row and, for sent mail, the audit log."""

    def __init__(self, services, smtp: SmtpSettings, public_url: str, poll_s: float = SEND_EVERY_S):
        self.services, self.smtp, self.public_url, self.poll_s = services, smtp, public_url.rstrip("/"), poll_s
        self.stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mail-sender", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self.stop.set()
        self._thread.join(10)

    def _run(self) -> None:
        while not self.stop.wait(self.poll_s):
            try:
                self.send_pending()
            except Exception:   # noqa: BLE001 - the database away: try again later
                log.exception("mail sender")

    def _claim(self):
        from boatbench.leaderboard.tables import mail_outbox as o

        now = time.time()
        with self.services.store.write() as c:
            row = c.execute(select(o).where(o.c.done_at.is_(None),
                                            or_(o.c.claimed_at.is_(None), o.c.claimed_at < now - CLAIM_S))
                            .order_by(o.c.id).limit(1).with_for_update(skip_locked=True)).first()
            if row is None:
                return None
            c.execute(update(o).where(o.c.id == row.id).values(claimed_at=now))
            return row

    def _done(self, row_id: int, outcome: str, recipient: str | None = None) -> None:
        from boatbench.leaderboard.tables import mail_outbox as o

        values = {"done_at": time.time(), "outcome": outcome}
        if recipient is not None:
            values["recipient"] = recipient.casefold()
        with self.services.store.write() as c:
            c.execute(update(o).where(o.c.id == row_id).values(**values))

    def send_pending(self) -> int:
        """Handle every mail waiting now; returns how many."""
        n = 0
        while (row := self._claim()) is not None:
            n += 1
            request = row.request or {}
            try:
                if row.kind == "recovery":
                    self._recovery(row, request)
                else:
                    send_mail(self.smtp, row.recipient, request["subject"], request["body"])
                    self._done(row.id, "sent")
            except Exception:   # noqa: BLE001 - the hosts' mail server; logged, the row says failed
                log.exception("mail %s (%s) failed", row.id, row.kind)
                self._done(row.id, "failed")
        return n

    def _recovery(self, row, request: dict) -> None:
        found = self.services.tokens.recovery_member(request.get("team", ""), request.get("email", ""))
        if found is None:
            self._done(row.id, "unknown")
            return
        team, m = found
        since = time.time() - DAY_S
        with self.services.store.read() as c:
            over = (_mailed_since(c, since, recipient=m.email.casefold()) >= MAILS_PER_RECIPIENT_DAY
                    or _mailed_since(c, since, kind="recovery", team_id=team.id) >= RECOVERIES_PER_TEAM_DAY)
        if over:
            self._done(row.id, "limited", m.email)
            return
        with self.services.store.write() as c:    # the row counts for its team from now on
            from boatbench.leaderboard.tables import mail_outbox as o

            c.execute(update(o).where(o.c.id == row.id).values(team_id=team.id, recipient=m.email.casefold()))
        code = self.services.tokens.recovery_code(team.id, m.id)
        link = f"{self.public_url}/recover/{code}"
        send_mail(self.smtp, m.email, "Your boatbench challenge token",
                  f"Someone asked for a new token for {m.email} in team {team.name!r}.\n\n"
                  f"To get it (your old token then stops working; your team's other members'\n"
                  f"tokens keep working), open within one hour:\n{link}\n\n"
                  "If it was not you, ignore this message.\n")
        self._done(row.id, "sent", m.email)
        self.services.audit.record(f"recovery from {request.get('client', '?')}", "recover", team=team.name,
                                   member=m.name)
