"""The solver's iteration callback and cancellation flag for one job: progress is written to the
database at most once per interval (with the job's heartbeat) and published live; a cancel request
set by the API is read back at the same pace."""

from __future__ import annotations

import math
import time
import uuid

from sqlalchemy import select, update

from api.db import session_scope
from api.models import SolveJob, utcnow
from worker import live

FIELDS = ("iteration", "objective", "constraint_violation", "dual_infeasibility", "elapsed_s", "start")


def _number(v):
    if v is None:
        return None
    v = float(v) if not isinstance(v, int) else v
    return v if not isinstance(v, float) or math.isfinite(v) else None


class JobReporter:
    def __init__(self, job_id: uuid.UUID, interval_s: float, start: int | None = None):
        self.job_id = job_id
        self.interval_s = interval_s
        self.start = start
        self._last_write = 0.0
        self._last_check = 0.0
        self._cancel = False
        self.latest: dict | None = None
        self._pending = None

    def progress(self, p) -> None:
        # keep the solver's object and read it only when writing: some fields are computed on reading
        self._pending = p
        now = time.monotonic()
        if now - self._last_write >= self.interval_s:
            self.flush()

    @property
    def has_progress(self) -> bool:
        return self._pending is not None or self.latest is not None

    def _take_pending(self) -> None:
        p, self._pending = self._pending, None
        if p is not None:
            data = {k: _number(getattr(p, k, None)) for k in FIELDS}
            if data["start"] is None:
                data["start"] = self.start
            self.latest = data

    def flush(self) -> None:
        self._take_pending()
        self._last_write = self._last_check = time.monotonic()
        with session_scope() as s:
            values = {"heartbeat_at": utcnow()}
            if self.latest is not None:
                values["progress"] = self.latest
            s.execute(update(SolveJob).where(SolveJob.id == self.job_id).values(**values))
            self._cancel = bool(s.scalar(select(SolveJob.cancel_requested).where(SolveJob.id == self.job_id)))
        if self.latest is not None:
            live.publish(self.job_id, "progress", self.latest)

    def should_stop(self) -> bool:
        if self._cancel:
            return True
        now = time.monotonic()
        if now - self._last_check >= self.interval_s:
            self._last_check = now
            with session_scope() as s:
                flag = s.scalar(select(SolveJob.cancel_requested).where(SolveJob.id == self.job_id))
            self._cancel = flag is None or bool(flag)  # a deleted job stops too
        return self._cancel
