"""Who may talk to the dashboard: the operator's own browser on this host, nobody else's page.

The dashboard starts and aborts runs on a table, so a page from anywhere else that the
operator happens to open must not be able to drive it. Every request and websocket passes
through :class:`Guard` (an ASGI middleware) first:

- ``Host`` must name this host by a loopback name (or the address the server was told to
  listen on) and the server's port: a DNS-rebinding page reaches us under its own name and
  is refused, so it can read neither the runs nor the live stream.
- ``Origin``, when a browser sends one (it always does for websockets and POSTs), must be
  that same host and port: a foreign page's websocket or request is refused.
- A state-changing request (POST) must say ``Content-Type: application/json``. A foreign page
  can send a form or ``text/plain`` without asking; for JSON its browser must ask first (a
  CORS preflight), which gets no CORS headers here, so the request is never sent.
- A body is read up to ``MAX_BODY_BYTES`` and no further (413).

Refusals are JSON ``{"error": ...}`` with 403, 413 or 415; a refused websocket is closed
before it is accepted (code 1008, policy violation).
"""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable, Iterable
from typing import Any
from urllib.parse import urlsplit

MAX_BODY_BYTES = 64 * 1024
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
WILDCARDS = ("", "0.0.0.0", "::")

Scope = dict[str, Any]
Receive = Callable[[], Awaitable[dict[str, Any]]]
Send = Callable[[dict[str, Any]], Awaitable[None]]


def _split_host(value: str, default_port: int | None) -> tuple[str, int | None]:
    """('host', port) of a Host header value or an origin's netloc (IPv6 in brackets)."""
    try:
        u = urlsplit(f"//{value}")
        return (u.hostname or "").lower(), u.port if u.port is not None else default_port
    except ValueError:
        return "", None


class Guard:
    """Wraps the app: checks Host, Origin, the content type of POSTs and the body size."""

    def __init__(self, app: Callable, port: int | None,
                 hosts: Iterable[str] = LOOPBACK_NAMES) -> None:
        self.app = app
        self.port = port  # None: any port (an app not bound to one, e.g. under a test client)
        self.hosts = {h.lower() for h in hosts if h not in WILDCARDS}

    def _allowed(self, host: str, port: int | None) -> bool:
        return host in self.hosts and (self.port is None or port == self.port)

    def _refusal(self, scope: Scope) -> tuple[int, str] | None:
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope.get("headers", [])}
        ws = scope["type"] == "websocket"
        host, port = _split_host(headers.get("host", ""), 80)
        if not self._allowed(host, port):
            return 403, (f"Host {headers.get('host', '')!r} refused: this dashboard answers "
                         f"only to {', '.join(sorted(self.hosts))} on its own port")
        origin = headers.get("origin")
        if origin is not None:
            o = urlsplit(origin)
            o_host, o_port = _split_host(o.netloc, 443 if o.scheme in ("https", "wss") else 80)
            if o.scheme not in ("http", "https") or not self._allowed(o_host, o_port):
                return 403, (f"Origin {origin!r} refused: only the dashboard's own page may "
                             "use it")
        if not ws and scope.get("method") == "POST":
            ctype = headers.get("content-type", "").split(";")[0].strip().lower()
            if ctype != "application/json":
                return 415, (f"Content-Type {ctype or 'none'!r} refused: send the request "
                             "body as application/json")
            try:
                length = int(headers.get("content-length", "0"))
            except ValueError:
                return 413, "Content-Length is not a number"
            if length > MAX_BODY_BYTES:
                return 413, f"body of {length} bytes: at most {MAX_BODY_BYTES} are read"
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refusal = self._refusal(scope)
        if refusal is not None:
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008})
                return
            await _json(send, *refusal)
            return
        if scope["type"] == "http":
            receive = _limited(receive)
        await self.app(scope, receive, send)


def _limited(receive: Receive) -> Receive:
    """``receive`` that stops a body (a chunked one too) at MAX_BODY_BYTES."""
    seen = [0]

    async def wrapped() -> dict[str, Any]:
        msg = await receive()
        if msg["type"] == "http.request":
            seen[0] += len(msg.get("body", b""))
            if seen[0] > MAX_BODY_BYTES:
                raise BodyTooLargeError()
        return msg

    return wrapped


class BodyTooLargeError(Exception):
    """A request body beyond MAX_BODY_BYTES (the app answers 413)."""


async def _json(send: Send, status: int, message: str) -> None:
    body = json.dumps({"error": message}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})
