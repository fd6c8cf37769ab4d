"""The request dependencies: one for the database session, one for the current user."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Callable
from datetime import timedelta
from typing import Annotated, TypeVar

from fastapi import Depends, HTTPException, Request, status
from fastapi.concurrency import run_in_threadpool
from sqlalchemy import select
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session

from api import ratelimit
from api.db import get_sessionmaker
from api.models import ApiToken, User, utcnow
from api.security import hash_token

log = logging.getLogger(__name__)
LAST_USED_RESOLUTION = timedelta(seconds=60)


T = TypeVar("T")


def _close(session: Session) -> None:
    try:
        session.close()
    except DBAPIError as exc:  # the database went away after the response: its error is not the client's
        log.warning("closing a database session failed: %s", type(exc).__name__)


READ_ONLY_METHODS = {"GET", "HEAD", "OPTIONS"}


async def get_db(request: Request) -> AsyncIterator[Session]:
    """The request's session. Async so that FastAPI runs it on the event loop: making a session does
    no I/O, and closing one does only while it holds a connection (a rollback and the return to the
    pool), so only then is the close sent to the threadpool. A sync generator costs a thread hop
    at each end of every request. GET, HEAD and OPTIONS only read (and note a token's last use), so
    their sessions are autocommit ones (api.db.get_sessionmaker)."""
    session = get_sessionmaker(autocommit=request.method in READ_ONLY_METHODS)()
    try:
        yield session
    finally:
        if session.in_transaction():
            await run_in_threadpool(_close, session)
        else:
            _close(session)


SessionDep = Annotated[Session, Depends(get_db)]


async def in_thread(session: Session, work: Callable[..., T], *args) -> T:
    """Run a route's database work in one threadpool call and give the session's connection back in
    the same call. ``work`` returns the response model, made from the ORM objects before they are
    detached; the route is ``async`` and returns it, so FastAPI checks and serialises it on the
    event loop. A sync route costs three thread hops instead (the route, FastAPI's validation of its
    return value, then get_db's close), each a wake-up that waits for a CPU under load."""

    def run() -> T:
        try:
            return work(*args)
        finally:
            _close(session)

    return await run_in_threadpool(run)


def _unauthorised(message: str) -> HTTPException:
    return HTTPException(status.HTTP_401_UNAUTHORIZED, message, headers={"WWW-Authenticate": "Bearer"})


def _user_from_bearer(request: Request, session: Session) -> tuple[User, str] | None:
    header = request.headers.get("authorization")
    if not header:
        return None
    scheme, _, token = header.partition(" ")
    if scheme.lower() != "bearer" or not token.strip():
        raise _unauthorised("the Authorization header must be 'Bearer <token>'")
    row = session.scalars(select(ApiToken).where(ApiToken.token_hash == hash_token(token.strip()))).first()
    if row is None or row.revoked_at is not None or not row.user.is_active:
        raise _unauthorised("invalid or revoked token")
    now = utcnow()
    if row.last_used_at is None or now - row.last_used_at > LAST_USED_RESOLUTION:
        row.last_used_at = now
        session.commit()
    return row.user, f"token:{row.id}"


# Other ways to authenticate a request (the browser session of web/) are added to this list; each
# returns (user, rate-limit key) or None when the request does not carry its credential.
AUTHENTICATORS = [_user_from_bearer]


def get_current_user(request: Request, session: SessionDep) -> User:
    for authenticate in AUTHENTICATORS:
        found = authenticate(request, session)
        if found is not None:
            user, key = found
            break
    else:
        raise _unauthorised("authentication required: send 'Authorization: Bearer <token>'")
    allowed, retry_after = ratelimit.hit(key)
    if not allowed:
        raise HTTPException(
            status.HTTP_429_TOO_MANY_REQUESTS, "rate limit exceeded", headers={"Retry-After": str(retry_after)}
        )
    request.state.user_id = user.id
    return user


CurrentUser = Annotated[User, Depends(get_current_user)]


def get_admin_user(user: CurrentUser) -> User:
    if not user.is_admin:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "admins only")
    return user


AdminUser = Annotated[User, Depends(get_admin_user)]
