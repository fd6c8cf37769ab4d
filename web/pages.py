"""The browser pages: server-rendered (Jinja2) from the organisation's own records; their scripts
send every change (upload, solve, cancel, retry) to the /api/v1 routes with the session's CSRF token."""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Annotated
from urllib.parse import quote

from fastapi import APIRouter, Depends, FastAPI, Query, Request
from fastapi.responses import RedirectResponse, Response
from fastapi.templating import Jinja2Templates
from limits import parse as parse_limit
from limits.storage import MemoryStorage
from limits.strategies import MovingWindowRateLimiter
from sqlalchemy import func, or_, select
from sqlalchemy.orm import Session, undefer

from api.deps import SessionDep
from api.models import TERMINAL, Result, SolveJob, Subject, Trial, User
from api.routes import admin as admin_routes
from api.security import verify_password
from api.settings import get_settings
from web import charts, views
from web import session as web_session

router = APIRouter(include_in_schema=False)
templates = Jinja2Templates(directory=Path(__file__).parent / "templates")
templates.env.globals["num"] = views.num

# Scripts and styles only from this origin; figures are same-origin images.
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'; "
    "connect-src 'self'; frame-ancestors 'none'; base-uri 'self'; form-action 'self'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
    "Cache-Control": "no-store",
}


class LoginRequired(Exception):
    def __init__(self, next_url: str):
        self.next_url = next_url


def page_user(request: Request, session: SessionDep) -> User:
    found = web_session.user_of(request, session)
    if found is None:  # back to the page after logging in; a form's target is no page to go back to
        here = request.url.path + (f"?{request.url.query}" if request.url.query else "")
        raise LoginRequired(here if request.method == "GET" else "/trials")
    user, data = found
    request.state.csrf = data["csrf"]
    return user


PageUser = Annotated[User, Depends(page_user)]


def render(request: Request, name: str, user: User | None, status_code: int = 200, **context) -> Response:
    context.update(user=user, csrf=getattr(request.state, "csrf", None), settings=get_settings())
    response = templates.TemplateResponse(request, name, context, status_code=status_code)
    response.headers.update(SECURITY_HEADERS)
    return response


def not_found(request: Request, user: User, what: str) -> Response:
    return render(request, "error.html", user, 404, title="Not found",
                  message=f"There is no such {what} in your organisation.")


def install(app: FastAPI) -> None:
    @app.exception_handler(LoginRequired)
    async def _to_login(_request: Request, exc: LoginRequired):
        return RedirectResponse(f"/login?next={quote(exc.next_url, safe='/')}", status_code=303)


def _safe_next(url: str | None) -> str:
    """Only a path of this site: browsers read "//host" and "/\\host" as another site."""
    if not url or not url.startswith("/") or url.startswith("//") or "\\" in url or any(ord(c) < 32 for c in url):
        return "/trials"
    return url


# --- login and logout -------------------------------------------------------------------------

@router.get("/login")
def login_form(request: Request, session: SessionDep, next: str | None = None) -> Response:
    if web_session.user_of(request, session) is not None:
        return RedirectResponse(_safe_next(next), status_code=303)
    return _login_page(request, next, None, 200)


def _login_page(request: Request, next_url: str | None, error: str | None, status_code: int,
                email: str = "") -> Response:
    token = web_session.login_csrf(request)
    response = render(request, "login.html", None, status_code, login_csrf=token, next=_safe_next(next_url),
                      error=error, email=email)
    response.set_cookie(web_session.LOGIN_CSRF_COOKIE, token, max_age=3600, httponly=True, samesite="strict",
                        secure=request.url.scheme == "https", path="/")
    return response


# Guessing passwords: a few refused tries a minute per client address and account, in each API
# process. Only refusals count, so a user who logs in and out often is never locked out.
_LOGIN_LIMIT = parse_limit("10/minute")
_login_limiter = MovingWindowRateLimiter(MemoryStorage())


def _login_key(request: Request, email: str) -> tuple[str, str, str]:
    return "web-login", request.client.host if request.client else "unknown", email


def _login_allowed(request: Request, email: str) -> bool:
    return _login_limiter.test(_LOGIN_LIMIT, *_login_key(request, email))


def _login_refused(request: Request, email: str) -> None:
    _login_limiter.hit(_LOGIN_LIMIT, *_login_key(request, email))


@router.post("/login")
async def login(request: Request, session: SessionDep) -> Response:
    form = await request.form(max_files=0, max_fields=5)
    email, password = str(form.get("email", "")).strip().lower(), str(form.get("password", ""))
    next_url = str(form.get("next", "")) or None
    if not web_session.tokens_match(request.cookies.get(web_session.LOGIN_CSRF_COOKIE), form.get("csrf_token")):
        return _login_page(request, next_url, "The login form had expired. Please log in again.", 403, email)
    if not _login_allowed(request, email):
        return _login_page(request, next_url, "Too many attempts. Wait a minute and try again.", 429, email)
    user = session.scalars(select(User).where(User.email == email)).first()
    ok = verify_password(user.password_hash if user else None, password)
    if user is None or not ok or not user.is_active:
        _login_refused(request, email)
        return _login_page(request, next_url, "Wrong e-mail or password.", 401, email)
    response = RedirectResponse(_safe_next(next_url), status_code=303)
    web_session.start(response, request, user)
    return response


@router.post("/logout")
async def logout(request: Request, user: PageUser) -> Response:
    form = await request.form(max_files=0, max_fields=2)
    if not web_session.tokens_match(request.state.csrf, form.get("csrf_token")):
        return render(request, "error.html", user, 403, title="Not logged out",
                      message="The form had expired; reload the page and log out again.")
    response = RedirectResponse("/login", status_code=303)
    web_session.end(response)
    return response


# --- trials -----------------------------------------------------------------------------------

@router.get("/")
def home(_user: PageUser) -> Response:
    return RedirectResponse("/trials", status_code=303)


def _like(text: str) -> str:
    return "%" + text.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_") + "%"


@router.get("/trials")
def trials_page(
    request: Request, user: PageUser, session: SessionDep,
    q: Annotated[str, Query(max_length=64)] = "",
    movement: Annotated[str, Query(pattern="^(|walking|running)$")] = "",
) -> Response:
    query = select(Trial).join(Subject).where(Trial.org_id == user.org_id)
    if q.strip():
        pattern = _like(q.strip())
        query = query.where(or_(Subject.code.ilike(pattern, escape="\\"), Trial.filename.ilike(pattern, escape="\\")))
    if movement:
        query = query.where(Trial.movement == movement)
    total = session.scalar(select(func.count()).select_from(query.subquery())) or 0
    trials = session.scalars(query.order_by(Trial.created_at.desc()).limit(100)).all()
    latest = _latest_jobs(session, user, [t.id for t in trials])
    return render(request, "trials.html", user, trials=trials, total=total, q=q, movement=movement, latest=latest)


def _latest_jobs(session: Session, user: User, trial_ids: list[uuid.UUID]) -> dict[uuid.UUID, SolveJob]:
    if not trial_ids:
        return {}
    jobs = session.scalars(select(SolveJob).where(SolveJob.org_id == user.org_id, SolveJob.trial_id.in_(trial_ids))
                           .order_by(SolveJob.created_at)).all()
    return {j.trial_id: j for j in jobs}  # the newest wins


@router.get("/trials/new")
def upload_page(request: Request, user: PageUser) -> Response:
    return upload_response(request, user)


def upload_response(request: Request, user: User, status_code: int = 200, **errors) -> Response:
    return render(request, "upload.html", user, status_code, max_mb=get_settings().max_upload_bytes / 2**20,
                  field_errors=errors.get("field_errors") or {}, problems=errors.get("problems") or [],
                  detail=errors.get("detail"))


@router.get("/trials/{trial_id}")
def trial_page(trial_id: uuid.UUID, request: Request, user: PageUser, session: SessionDep) -> Response:
    return trial_response(request, user, session, trial_id)


def trial_response(request: Request, user: User, session: Session, trial_id: uuid.UUID, status_code: int = 200,
                   field_errors: dict | None = None, detail: str | None = None, form: dict | None = None) -> Response:
    trial = session.scalars(select(Trial).where(Trial.id == trial_id, Trial.org_id == user.org_id)
                            .options(undefer(Trial.target_json))).first()
    if trial is None:
        return not_found(request, user, "trial")
    target = json.loads(trial.target_json)
    panels = [p for p in (charts.signal_panel(s) for s in target.get("signals") or []) if p]
    jobs = session.scalars(select(SolveJob).where(SolveJob.trial_id == trial.id, SolveJob.org_id == user.org_id)
                           .order_by(SolveJob.created_at.desc())).all()
    return render(request, "trial.html", user, status_code, trial=trial, s=trial.summary,
                  groups=charts.by_segment(panels), jobs=jobs, idempotency_key=uuid.uuid4().hex,
                  field_errors=field_errors or {}, detail=detail, form=form or {})


# --- jobs -------------------------------------------------------------------------------------

@router.get("/jobs")
def jobs_page(request: Request, user: PageUser, session: SessionDep) -> Response:
    rows = session.execute(
        select(SolveJob, Subject.code).join(Trial, Trial.id == SolveJob.trial_id).join(Subject)
        .where(SolveJob.org_id == user.org_id).order_by(SolveJob.created_at.desc()).limit(100)
    ).all()
    return render(request, "jobs.html", user, rows=rows)


@router.get("/jobs/{job_id}")
def job_page(job_id: uuid.UUID, request: Request, user: PageUser, session: SessionDep) -> Response:
    job = session.scalars(select(SolveJob).where(SolveJob.id == job_id, SolveJob.org_id == user.org_id)).first()
    if job is None:
        return not_found(request, user, "job")
    trial = session.get(Trial, job.trial_id)
    return render(request, "job.html", user, job=job, trial=trial, terminal=job.status in TERMINAL,
                  plain_error=views.explain_error(job.error), progress=job.progress or {})


# --- results ----------------------------------------------------------------------------------

@router.get("/results/{result_id}")
def result_page(result_id: uuid.UUID, request: Request, user: PageUser, session: SessionDep) -> Response:
    result = session.scalars(select(Result).where(Result.id == result_id, Result.org_id == user.org_id)
                             .options(undefer(Result.data))).first()
    if result is None:
        return not_found(request, user, "result")
    doc = result.data
    trial = session.get(Trial, result.trial_id)
    return render(request, "result.html", user, result=result, doc=doc, trial=trial,
                  summary=views.summary_rows(doc), validation=views.validation_rows(doc),
                  muscles=views.muscle_rows(doc), figures=views.figures([a.name for a in result.artifacts]),
                  caveats=views.caveat_items(doc),
                  api=f"/api/v1/results/{result.id}")


# --- admin ------------------------------------------------------------------------------------

@router.get("/admin")
def admin_page(request: Request, user: PageUser, session: SessionDep) -> Response:
    if not user.is_admin:
        return render(request, "error.html", user, 403, title="Admins only",
                      message="The admin dashboard is for administrators of your organisation.")
    overview = admin_routes.overview(user, session)
    active = session.scalars(select(SolveJob).where(SolveJob.org_id == user.org_id,
                                                    SolveJob.status.in_(("queued", "running")))
                             .order_by(SolveJob.created_at)).all()
    failed = session.scalars(select(SolveJob).where(SolveJob.org_id == user.org_id,
                                                    SolveJob.status.in_(("failed", "cancelled")))
                             .order_by(SolveJob.finished_at.desc()).limit(20)).all()
    done = session.execute(select(SolveJob.started_at, SolveJob.finished_at).where(
        SolveJob.org_id == user.org_id, SolveJob.status == "succeeded", SolveJob.started_at.is_not(None),
        SolveJob.finished_at.is_not(None)).order_by(SolveJob.finished_at.desc()).limit(1000)).all()
    durations = [(f - s).total_seconds() for s, f in done]
    return render(request, "admin.html", user, o=overview, active=active, failed=failed,
                  durations=len(durations), hist=charts.histogram_bars(views.histogram(durations)),
                  explain=views.explain_error)
