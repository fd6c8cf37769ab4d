"""Real Celery worker processes: they report in, claim each job once however often it is
delivered, skip cancelled jobs, and pick up jobs whose message never reached the broker."""

from __future__ import annotations

import uuid

import pytest
from sqlalchemy import text

from conftest import QUICK, celery_for, upload_p01, wait_for, wait_job

pytestmark = pytest.mark.timeout(300)


def _job_row(stack, job_id):
    with stack.session() as s:
        jid = uuid.UUID(job_id) if stack.name == "production" else uuid.UUID(job_id).hex
        return s.execute(text("SELECT status, attempts, worker, enqueued_at FROM solve_jobs WHERE id = :i"),
                         {"i": jid}).one()


def test_worker_reports_in_and_leaves(stack):
    _, admin = stack.account("ops" + uuid.uuid4().hex[:4], admin=True)
    name = stack.start_worker()
    with stack.client(admin) as a:
        workers = a.get("/api/v1/admin/overview").json()["workers"]
        assert name in [w["hostname"] for w in workers]
        stack.stop_worker(name)
        workers = a.get("/api/v1/admin/overview").json()["workers"]
        assert name not in [w["hostname"] for w in workers]


def test_jobs_run_and_finish_with_a_reason(stack, clinician, p01_bytes, worker):
    trial = upload_p01(clinician, p01_bytes)
    job = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json=QUICK).json()
    done = wait_job(clinician, job["id"])
    assert done["attempts"] == 1 and done["worker"] == worker
    assert done["started_at"] and done["finished_at"] and done["duration_s"] >= 0
    # max_iter 0 does not converge: the job fails with the solver's status as its reason, and its
    # result (the evaluation at the initial guess) is kept
    assert done["status"] == "failed" and "did not converge" in done["error"] and "Not_Solved" in done["error"]
    assert done["result_id"]


def test_duplicate_deliveries_solve_once(stack, clinician, p01_bytes):
    trial = upload_p01(clinician, p01_bytes)
    job = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json=QUICK).json()
    app = celery_for(stack)
    for _ in range(3):  # as a redelivery or a re-send by the reconciler would
        app.send_task("imugait.solve_job", args=[job["id"]])
    name = stack.start_worker()
    try:
        done = wait_job(clinician, job["id"])
        wait_for(lambda: _job_row(stack, job["id"]).status == done["status"], 10)
        # let the worker consume the duplicates, then check nothing ran again
        later = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json=QUICK).json()
        wait_job(clinician, later["id"])
        assert clinician.get(f"/api/v1/jobs/{job['id']}").json()["attempts"] == 1
        with stack.session() as s:
            jid = uuid.UUID(job["id"]) if stack.name == "production" else uuid.UUID(job["id"]).hex
            assert s.execute(text("SELECT count(*) FROM results WHERE job_id = :i"), {"i": jid}).scalar() <= 1
    finally:
        stack.stop_worker(name)


def test_cancelled_job_is_never_started(stack, clinician, p01_bytes):
    trial = upload_p01(clinician, p01_bytes)
    first = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json=QUICK).json()
    clinician.post(f"/api/v1/jobs/{first['id']}/cancel")
    second = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json=QUICK).json()
    name = stack.start_worker()
    try:
        wait_job(clinician, second["id"])  # consumed after the first (one queue, one at a time)
        j = clinician.get(f"/api/v1/jobs/{first['id']}").json()
        assert j["status"] == "cancelled" and j["attempts"] == 0 and j["worker"] is None
    finally:
        stack.stop_worker(name)


def test_job_whose_message_was_lost_is_sent_again(stack, clinician, p01_bytes):
    """The API could not reach the broker (or the broker lost the message): the reconciler re-sends."""
    from api.models import SolveJob

    trial = upload_p01(clinician, p01_bytes)
    with stack.session() as s:
        org_id = s.execute(text("SELECT org_id FROM trials WHERE id = :i"),
                           {"i": uuid.UUID(trial["id"]) if stack.name == "production" else uuid.UUID(trial["id"]).hex}
                           ).scalar()
        job = SolveJob(org_id=org_id, trial_id=uuid.UUID(trial["id"]), options={**QUICK, "starts": 1})
        s.add(job)
        s.commit()
        job_id = str(job.id)
    assert _job_row(stack, job_id).enqueued_at is None
    name = stack.start_worker()
    try:
        done = wait_job(clinician, job_id, timeout=120)
        assert done["attempts"] == 1 and _job_row(stack, job_id).enqueued_at is not None
    finally:
        stack.stop_worker(name)


def test_running_job_of_a_dead_worker_is_taken_over(stack, clinician, p01_bytes):
    """A job left 'running' by a worker that stopped beating (killed, machine lost) is sent again
    and claimed by a live worker; a job held by a live worker is left alone."""
    from datetime import timedelta

    from sqlalchemy import update

    from api.models import SolveJob, WorkerHeartbeat, utcnow

    trial = upload_p01(clinician, p01_bytes)
    dead = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json=QUICK).json()
    alive = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json=QUICK).json()
    stalled = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json=QUICK).json()
    long_ago = utcnow() - timedelta(minutes=10)
    with stack.session() as s:  # as a worker that died mid-solve, and one that is still at it, leave them
        s.add(WorkerHeartbeat(hostname="ghost@gone", pid=1, concurrency=1, last_seen=long_ago))
        s.add(WorkerHeartbeat(hostname="busy@elsewhere", pid=1, concurrency=1, last_seen=utcnow() + timedelta(hours=1)))
        for job_id, holder in ((dead["id"], "ghost@gone"), (alive["id"], "busy@elsewhere"),
                               (stalled["id"], "busy@elsewhere")):
            s.execute(update(SolveJob).where(SolveJob.id == uuid.UUID(job_id)).values(
                status="running", attempts=1, worker=holder, worker_pid=999999, started_at=long_ago,
                heartbeat_at=long_ago, enqueued_at=long_ago, cancel_requested=job_id == stalled["id"]))
        s.commit()
    name = stack.start_worker()
    try:
        done = wait_job(clinician, dead["id"], timeout=120)
        assert done["attempts"] == 2 and done["worker"] == name
        j = clinician.get(f"/api/v1/jobs/{alive['id']}").json()
        assert j["status"] == "running" and j["attempts"] == 1 and j["worker"] == "busy@elsewhere"
        # a cancel that nobody acts on (no progress within the lease) takes effect all the same
        j = wait_job(clinician, stalled["id"], timeout=30)
        assert j["status"] == "cancelled" and "no longer making progress" in j["error"]
    finally:
        stack.stop_worker(name)
        with stack.session() as s:
            s.execute(update(SolveJob).where(SolveJob.id == uuid.UUID(alive["id"])).values(status="cancelled"))
            s.execute(text("DELETE FROM worker_heartbeats WHERE hostname IN ('ghost@gone', 'busy@elsewhere')"))
            s.commit()


_PRIORITY = """
import os, sys
from worker.lifecycle import lower_priority
def autogroup():
    # Empty for a process in the kernel's root autogroup (a session no setsid() ever made, such as
    # PID 1's in a container): no autogroup of its own, like a kernel without autogroups.
    try:
        text = open("/proc/self/autogroup").read().split()
    except OSError:
        return None
    return int(text[-1]) if text else None
before = autogroup()
lower_priority(int(sys.argv[1]))
print(os.getpriority(os.PRIO_PROCESS, 0), before, autogroup())
"""


@pytest.mark.parametrize("own_session", [True, False])
def test_solve_processes_run_at_low_priority(own_session):
    """A solve process runs at the worker's niceness; on Linux with autogroups the session's autogroup
    is lowered too when the worker leads its session (else its nice would not count against the
    API's session), and never a session it does not lead (the shell's, here pytest's)."""
    import os
    import subprocess
    import sys

    if not own_session and os.getsid(0) == os.getpid():
        pytest.skip("pytest leads its session: its child would count as a worker's solve process")
    run = subprocess.run([sys.executable, "-c", _PRIORITY, "17"], capture_output=True, text=True,
                         start_new_session=own_session)
    assert run.returncode == 0, run.stderr
    out = run.stdout.split()
    nice, before, after = int(out[0]), out[1], out[2]
    assert nice == 17
    if before != "None":  # a kernel with autogroups
        assert int(after) == (17 if own_session else int(before))


def test_a_deadline_passed_while_the_solver_was_stopping_is_a_time_limit():
    """The soft time limit can interrupt the progress callback itself: the solver then stops as if
    asked to, before the reporter has seen its deadline. The job must fail with the time limit as
    its reason, not count as cancelled by the user (CI saw this with a cold compile cache)."""
    import time

    from worker.tasks import _Deadline

    reporter = _Deadline(uuid.uuid4(), interval_s=3600.0)
    reporter._last_check = time.monotonic()   # no database round trip for the cancel flag
    assert reporter.stop_reason() is None
    reporter._cancel = True
    assert reporter.stop_reason() == ("cancelled", "cancelled by user while solving")
    reporter.deadline = time.monotonic() - 1.0   # passed, never seen by should_stop()
    assert not reporter.timed_out
    assert reporter.stop_reason() == ("failed", "time limit exceeded")
