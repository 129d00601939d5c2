"""The browser-facing security headers of every HTTP response (the SPA, the API, static files).

A hospital's security review asks for them; they cost nothing to a page that
needs none of what they forbid.  What the built SPA needs, and so allows:

* scripts and styles from its own origin only (Vite emits one module script and
  one stylesheet, no inline ``<script>`` or ``<style>``).  React's ``style``
  props and uPlot set styles through the CSSOM (``element.style``), which
  ``style-src`` does not govern, so no ``'unsafe-inline'`` is needed, and no ``eval``;
* ``data:`` images: ``index.html``'s empty favicon (``href="data:,"``);
* its session streams and the 3-D view's relay: WebSockets to its own origin.
  ``connect-src 'self'`` covers ``ws:``/``wss:`` of the same host and port
  (CSP level 3: Chromium, Firefox, Safari 15.4 and later);
* one frame: the 3-D view, viser's page on this origin (``frame-src 'self'``).

Two pages keep a policy of their own:

* viser's page (:data:`backend.viewer3d.proxy.PAGE_CSP`): one HTML file whose
  script is inline, framed by the SPA, so ``frame-ancestors 'self'``; its route
  sends that policy itself;
* FastAPI's ``/docs`` and ``/redoc``: Swagger UI and ReDoc from a CDN with an
  inline start-up script; they get only the directives that break nothing.

A route's own header wins: the middleware adds only what a response lacks.

Error responses carry them too.  An unhandled exception's 500 is Starlette's
``ServerErrorMiddleware``'s, which sits outside every middleware of the app, so
:class:`SecurityHeaders` answers that 500 itself (the same plain-text body) and
re-raises for the server's log.  nginx's own error pages (502, 504 when no
backend answers) get them from the proxy (:mod:`backend.deploy.nginx`).

Over HTTPS (the request's scheme, which uvicorn takes from ``X-Forwarded-Proto``
of a trusted proxy: ``FORWARDED_ALLOW_IPS``, loopback by default) the response
also carries ``Strict-Transport-Security``, and the login cookie ``Secure``
(:mod:`backend.auth.views`).  Never over plain HTTP: a browser ignores HSTS
there, and a cookie marked ``Secure`` would not come back.
"""

from __future__ import annotations

from functools import lru_cache

from starlette.responses import PlainTextResponse

from backend.viewer3d.proxy import PAGE_CSP, PAGE_PATH

__all__ = ["APP_CSP", "DOCS_CSP", "HSTS", "security_headers", "SecurityHeaders"]

#: The SPA's and the API's policy (an API answer is no document, but a JSON body
#: opened in a tab is one: the same policy costs nothing there).
APP_CSP = "; ".join(
    (
        "default-src 'self'",
        "script-src 'self'",
        "style-src 'self'",
        "img-src 'self' data:",
        "font-src 'self'",
        "connect-src 'self'",
        "frame-src 'self'",
        "object-src 'none'",
        "base-uri 'none'",
        "form-action 'self'",
        "frame-ancestors 'none'",
    )
)
#: FastAPI's API docs load Swagger UI and ReDoc from cdn.jsdelivr.net and start them
#: with an inline script: no framing, no plugins, no <base>, and nothing else.
DOCS_CSP = "object-src 'none'; base-uri 'none'; frame-ancestors 'none'"
#: A year; no ``includeSubDomains``: the console cannot speak for other hosts.
HSTS = "max-age=31536000"

_DOCS_PATHS = ("/docs", "/redoc")


def security_headers(*, scheme: str, path: str) -> dict[str, str]:
    """The security headers of a response to a request for ``path`` over ``scheme``.

    Parameters
    ----------
    scheme : str
        The request's scheme as the app sees it (``https`` behind a trusted TLS proxy).
    path : str
        The request's path.

    Returns
    -------
    dict[str, str]
        Header names (lower case) and values.

    Examples
    --------
    >>> h = security_headers(scheme="http", path="/")
    >>> h["x-content-type-options"], h["referrer-policy"], "strict-transport-security" in h
    ('nosniff', 'no-referrer', False)
    >>> "frame-ancestors 'none'" in h["content-security-policy"]
    True
    >>> security_headers(scheme="https", path="/api/health")["strict-transport-security"]
    'max-age=31536000'
    >>> security_headers(scheme="https", path="/api/viewer3d/page/")["content-security-policy"]
    "connect-src 'self' blob: data:; frame-ancestors 'self'"
    """
    return _headers(scheme, _csp(path))


def _csp(path: str) -> str:
    if path.startswith(PAGE_PATH):
        return PAGE_CSP
    if any(path == p or path.startswith(p + "/") for p in _DOCS_PATHS):
        return DOCS_CSP
    return APP_CSP


def _headers(scheme: str, csp: str) -> dict[str, str]:
    headers = {
        "content-security-policy": csp,
        "x-content-type-options": "nosniff",
        # Paths name patients' sessions: no other site learns them from a link.
        "referrer-policy": "no-referrer",
    }
    if scheme == "https":
        headers["strict-transport-security"] = HSTS
    return headers


@lru_cache(maxsize=16)
def _encoded(scheme: str, csp: str) -> tuple[tuple[bytes, bytes], ...]:
    # A few (scheme, policy) pairs only: encoded once each.
    return tuple((k.encode("latin-1"), v.encode("latin-1")) for k, v in _headers(scheme, csp).items())


class SecurityHeaders:
    """ASGI middleware: adds :func:`security_headers` to every HTTP response that lacks them.

    (Pure ASGI, as the access log: a BaseHTTPMiddleware would cost a millisecond a request.)
    """

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        extra = _encoded(scope.get("scheme", "http"), _csp(scope.get("path", "")))
        started = False

        async def send_with_headers(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                headers = list(message.get("headers", ()))
                present = {name.lower() for name, _ in headers}
                headers.extend(h for h in extra if h[0] not in present)
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_headers)
        except Exception:
            # Starlette's ServerErrorMiddleware would send this 500 (its body, debug off)
            # from outside this middleware, without the headers: send it from here. It
            # then sees the response started, sends nothing more and re-raises for the log.
            if not started:
                await PlainTextResponse("Internal Server Error", status_code=500)(scope, receive, send_with_headers)
            raise
