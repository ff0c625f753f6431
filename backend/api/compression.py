"""gzip for the dashboard's static files (plotly.min.js: 4.8 MB, about 1.4 MB gzipped); the API,
the websockets and the viewer proxy pass untouched (their bodies are small or already streamed)."""

from __future__ import annotations

from starlette.middleware.gzip import GZipMiddleware
from starlette.types import ASGIApp, Receive, Scope, Send

# Cache-Control of the vendored Plotly bundle: a week, then revalidated by ETag/Last-Modified
# (the URL carries no version, so an upgrade must reach browsers within days, not a year).
PLOTLY_CACHE_CONTROL = "public, max-age=604800"
STATIC_MIN_BYTES = 1024  # smaller files are sent as they are
GZIP_LEVEL = 6  # zlib's default: most of level 9's ratio for a fraction of its time


class StaticCompression:
    """Starlette's GZipMiddleware for every HTTP path but `skip` (when the client accepts gzip)."""

    def __init__(self, app: ASGIApp, skip: tuple[str, ...] = ("/api/", "/ws", "/viewer", "/openapi.json")) -> None:
        self.app = app
        self.gzip = GZipMiddleware(app, minimum_size=STATIC_MIN_BYTES, compresslevel=GZIP_LEVEL)
        self.skip = skip

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and not scope["path"].startswith(self.skip):
            await self.gzip(scope, receive, send)
        else:
            await self.app(scope, receive, send)
