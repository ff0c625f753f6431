"""Access control: the shared token, the login cookie, Origin checks, security headers.

With HELITUNE_TOKEN set, every request that starts, cancels or changes work, reads jobs, or
opens a websocket must present it: an `Authorization: Bearer <token>` header (scripts) or the
HttpOnly session cookie POST /api/auth/login sets (the dashboard): a random session id signed
with a secret drawn at each start (HMAC-SHA256), never the token itself, so a restart (or a
rotated token, which needs one) revokes every session. Without a token (loopback only,
see Settings.check_exposure) everything is open, as on any local tool. Websockets also check
`Origin` (a browser always sends it) against the service's own origin and
HELITUNE_ALLOWED_ORIGINS, so no other web page can read the streams. The token is compared in
constant time and never logged (it travels in headers, never in a URL).

Ownership (docs/RELIABILITY.md, "Who may do what"): a job or campaign records who submitted it
(`caller_of`), and only that caller, or the holder of HELITUNE_ADMIN_TOKEN, may cancel it. A
browser is its `helitune_client` cookie (a random id the dashboard page hands out, kept across
restarts and logins, stored only as a hash); without one, a login session is itself; a script
with the shared token is "the token"; on a service without a token, a script is "local".
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
from dataclasses import dataclass
from http.cookies import SimpleCookie
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import APIRouter, Body, Depends, HTTPException, Response
from fastapi.security import APIKeyCookie, HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, Field
from starlette.requests import HTTPConnection
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from starlette.websockets import WebSocket

from ..core.config import Settings
from .denial import deny
from .errors import MALFORMED

TOKEN_COOKIE = "helitune_token"
CLIENT_COOKIE = "helitune_client"  # who a browser is (ownership), not a credential
CLIENT_COOKIE_MAX_AGE = 400 * 86400  # the longest a browser keeps a cookie (RFC 6265bis)
_CLIENT_ID = re.compile(r"[A-Za-z0-9_-]{32,128}")
_HOST_CHARS = re.compile(r"[A-Za-z0-9.\-:\[\]]{1,255}")  # a Host header fit to quote in the CSP
_bearer = HTTPBearer(auto_error=False, description="HELITUNE_TOKEN, when the service has one")
_cookie = APIKeyCookie(name=TOKEN_COOKIE, auto_error=False, description="set by POST /api/auth/login")
UNAUTHORIZED = {401: {"description": "HELITUNE_TOKEN is set and the request does not carry it",
                      "content": {"application/json": {"example": {"detail": "a valid token is required"}}}}}


def _settings(connection: HTTPConnection) -> Settings:
    return connection.app.state.settings


def token_matches(settings: Settings, presented: str | None) -> bool:
    """True if the service needs no token, or `presented` is it (constant-time)."""
    if settings.token is None:
        return True
    return presented is not None and secrets.compare_digest(
        presented.encode(), settings.token.get_secret_value().encode())


def _session_secret(connection: HTTPConnection) -> bytes:
    """The secret this start of the service signs sessions with (drawn once, kept in memory)."""
    state = connection.app.state
    if getattr(state, "session_secret", None) is None:
        state.session_secret = secrets.token_bytes(32)
    return state.session_secret


def new_session(connection: HTTPConnection) -> str:
    """A login session's cookie value: a random id and its signature."""
    sid = secrets.token_urlsafe(24)
    return f"{sid}.{hmac.new(_session_secret(connection), sid.encode(), hashlib.sha256).hexdigest()}"


def session_valid(connection: HTTPConnection, value: str) -> bool:
    """Whether ``value`` is a session this start of the service signed (constant-time)."""
    sid, _, signature = value.partition(".")
    if not sid or not signature:
        return False
    expected = hmac.new(_session_secret(connection), sid.encode(), hashlib.sha256).hexdigest()
    return secrets.compare_digest(signature.encode(), expected.encode()) and \
        sid not in getattr(connection.app.state, "revoked_sessions", ())


def _bearer_value(connection: HTTPConnection) -> str | None:
    scheme, _, value = connection.headers.get("authorization", "").partition(" ")
    return value.strip() if scheme.lower() == "bearer" and value.strip() else None


def is_admin(connection: HTTPConnection) -> bool:
    """Whether the request carries HELITUNE_ADMIN_TOKEN as its bearer (constant-time)."""
    admin = _settings(connection).admin_token
    presented = _bearer_value(connection)
    return admin is not None and presented is not None and secrets.compare_digest(
        presented.encode(), admin.get_secret_value().encode())


@dataclass(frozen=True)
class Caller:
    """Who a request is, for ownership: `owner` is what a job it submits records."""
    owner: str
    admin: bool = False

    def may_change(self, owner: str | None) -> bool:
        """The submitter, the admin, or anyone for a row stored before ownership (owner NULL)."""
        return self.admin or owner is None or owner == self.owner


def _digest(kind: str, value: str) -> str:
    return f"{kind}:{hashlib.sha256(value.encode()).hexdigest()[:32]}"


def caller_of(connection: HTTPConnection) -> Caller:
    """The admin token; else a browser's client cookie; else its login session; else the shared
    token; else (a service without a token) "local"."""
    if is_admin(connection):
        return Caller("admin", admin=True)
    client = connection.cookies.get(CLIENT_COOKIE)
    if client and _CLIENT_ID.fullmatch(client):
        return Caller(_digest("client", client))
    session = connection.cookies.get(TOKEN_COOKIE)
    if session and session_valid(connection, session):
        return Caller(_digest("session", session.partition(".")[0]))
    return Caller("token" if _settings(connection).token is not None else "local")


def presented_token(connection: HTTPConnection) -> tuple[str | None, bool]:
    """The bearer token a request carries, or (with from_cookie True) its session cookie."""
    bearer = _bearer_value(connection)
    if bearer is not None:
        return bearer, False
    cookie = connection.cookies.get(TOKEN_COOKIE)
    return (cookie, True) if cookie else (None, False)


def authenticated(connection: HTTPConnection) -> tuple[bool, bool]:
    """(whether the request may go, whether it rides on the session cookie): the bearer token, a
    session this start signed, or anything when the service has no token."""
    settings = _settings(connection)
    if settings.token is None:
        return True, False
    presented, from_cookie = presented_token(connection)
    if presented is None:
        return False, False
    if not from_cookie and is_admin(connection):
        return True, False
    return (session_valid(connection, presented) if from_cookie else token_matches(settings, presented)), from_cookie


def origin_allowed(connection: HTTPConnection, settings: Settings) -> bool:
    """No Origin (not a browser), the service's own origin, or one of HELITUNE_ALLOWED_ORIGINS."""
    origin = connection.headers.get("origin")
    if origin is None:
        return True
    if origin.rstrip("/") in {o.rstrip("/") for o in settings.allowed_origins}:
        return True
    host = connection.headers.get("host", "")
    return bool(host) and urlsplit(origin).netloc.lower() == host.lower()


async def require_token(connection: HTTPConnection,
                        _b: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None,
                        _c: Annotated[str | None, Depends(_cookie)] = None) -> None:
    """Route dependency: 401 without the token. A cookie-authenticated unsafe request must also
    come from an allowed Origin (cross-site request forgery; SameSite=Strict already stops most)."""
    settings = _settings(connection)
    ok, from_cookie = authenticated(connection)
    if not ok:
        raise HTTPException(401, "a valid token is required (Authorization: Bearer <HELITUNE_TOKEN>, "
                                 "or log in: POST /api/auth/login)", headers={"WWW-Authenticate": "Bearer"})
    if from_cookie and connection.scope.get("method") not in ("GET", "HEAD") \
            and not origin_allowed(connection, settings):
        raise HTTPException(403, f"origin {connection.headers.get('origin')} is not allowed")


Authorized = Depends(require_token)


async def admit_websocket(websocket: WebSocket) -> bool:
    """Check Origin and token before accepting; refuse the handshake (403/401) otherwise."""
    settings = _settings(websocket)
    if not origin_allowed(websocket, settings):
        await deny(websocket, 403, f"origin {websocket.headers.get('origin')} is not allowed "
                                    f"(HELITUNE_ALLOWED_ORIGINS)")
        return False
    if not authenticated(websocket)[0]:
        await deny(websocket, 401, "a valid token is required")
        return False
    return True


# ------------------------------------------------------------------------ login routes

router = APIRouter(prefix="/api/auth", tags=["access"])


class AuthStatus(BaseModel):
    token_required: bool = Field(description="the service has HELITUNE_TOKEN (the dashboard shows a login)")
    authenticated: bool = Field(description="this request carries the token (or none is required)")


class Login(BaseModel):
    model_config = {"extra": "forbid"}
    token: str = Field(min_length=1, max_length=4096, description="HELITUNE_TOKEN")


@router.get("", response_model=AuthStatus, summary="Whether a token is required, and whether this client has it")
async def auth_status(connection: HTTPConnection) -> AuthStatus:
    settings = _settings(connection)
    return AuthStatus(token_required=settings.token is not None, authenticated=authenticated(connection)[0])


@router.post("/login", status_code=204, response_class=Response, responses=UNAUTHORIZED | MALFORMED,
             summary="Exchange the token for an HttpOnly, SameSite=Strict cookie (browsers)")
async def login(body: Annotated[Login, Body()], connection: HTTPConnection) -> Response:
    settings = _settings(connection)
    if settings.token is None or not token_matches(settings, body.token):
        raise HTTPException(401, "wrong token" if settings.token is not None
                            else "this service has no token (HELITUNE_TOKEN): no login needed")
    response = Response(status_code=204)
    # Secure when asked (behind a TLS proxy that speaks plain HTTP to us) or when this request came over TLS
    response.set_cookie(TOKEN_COOKIE, new_session(connection), httponly=True, samesite="strict", path="/",
                        secure=settings.cookie_secure or connection.url.scheme in ("https", "wss"))
    return response


@router.post("/logout", status_code=204, response_class=Response, summary="End the login session")
async def logout(connection: HTTPConnection) -> Response:
    presented, from_cookie = presented_token(connection)
    if from_cookie and presented and session_valid(connection, presented):  # the session ends here, not only its cookie
        state = connection.app.state
        state.revoked_sessions = getattr(state, "revoked_sessions", set()) | {presented.partition(".")[0]}
    response = Response(status_code=204)
    response.delete_cookie(TOKEN_COOKIE, path="/", httponly=True, samesite="strict")
    return response


# -------------------------------------------------------------------- response headers

def content_security_policy(host: str) -> str:
    """The dashboard's policy: its own scripts and Plotly (served at /vendor), Plotly's inline
    styles, data:/blob: images (Plotly's PNG export), websockets to this host, the 3D view's
    iframe from this origin, and no framing of the dashboard by anyone."""
    ws = f" ws://{host} wss://{host}" if _HOST_CHARS.fullmatch(host) else ""
    return ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
            "img-src 'self' data: blob:; font-src 'self' data:; connect-src 'self'" + ws + "; "
            "frame-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'self'; "
            "form-action 'self'; frame-ancestors 'none'")


def _new_client_cookie(scope: Scope) -> bytes | None:
    """A page asked without a client id gets one (Set-Cookie), so the browser's jobs are its own."""
    present = HTTPConnection(scope).cookies.get(CLIENT_COOKIE)
    if present and _CLIENT_ID.fullmatch(present):
        return None
    app = scope.get("app")
    settings = getattr(getattr(app, "state", None), "settings", None)
    cookie = SimpleCookie()
    cookie[CLIENT_COOKIE] = secrets.token_urlsafe(32)
    morsel = cookie[CLIENT_COOKIE]
    morsel.update({"path": "/", "max-age": str(CLIENT_COOKIE_MAX_AGE), "httponly": True, "samesite": "Strict"})
    if scope.get("scheme") == "https" or getattr(settings, "cookie_secure", False):
        morsel["secure"] = True
    return morsel.OutputString().encode("latin-1")


class SecurityHeaders:
    """nosniff and a referrer policy on every response; the CSP on pages (not the API, not the
    proxied 3D view, whose page sets its own frame policy, not FastAPI's /docs and /redoc, which
    load Swagger UI and ReDoc from their CDN with inline scripts)."""

    def __init__(self, app: ASGIApp, skip_csp: tuple[str, ...] = ("/api/", "/viewer", "/docs", "/redoc")) -> None:
        self.app = app
        self.skip_csp = skip_csp

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        with_csp = not scope["path"].startswith(self.skip_csp)
        host = next((v.decode("latin-1") for k, v in scope["headers"] if k == b"host"), "")
        client_cookie = _new_client_cookie(scope) if with_csp else None

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                names = {k.lower() for k, _ in headers}
                extra = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer")]
                if with_csp:
                    extra += [(b"content-security-policy", content_security_policy(host).encode("latin-1")),
                              (b"x-frame-options", b"DENY")]
                headers += [(k, v) for k, v in extra if k not in names]
                if client_cookie is not None:
                    headers.append((b"set-cookie", client_cookie))
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, send_with_headers)
