"""The labelling page's local web server: Python's ``http.server``, no framework, no dependency.

Routes (every request must carry the session's token, as ``?token=`` or the
``X-Rankrl-Token`` header; without it the answer is 403):

==================================  =============================================================
``GET /``                           the page (``index.html``)
``GET /page/<asset>``               its ``app.js``, ``style.css`` and ``icon.svg``, from memory
``GET /api/state``                  :meth:`LabelSession.snapshot` as JSON
``GET /api/image?query=ID&frame=N`` frame N (1..K, page numbering) of an open query: JPEG from memory
``POST /api/answer``                one answer (JSON, see :mod:`rankrl.teachers.human.answers`)
``POST /api/undo``                  withdraw the last pending answer
``POST /api/send``                  hand the batch's answers to the waiting teacher
==================================  =============================================================

Refusals are JSON ``{"error": "..."}`` with 400 (malformed), 403 (token), 404
(unknown path, query or frame), 409 (already answered, closed, nothing to send),
411/413 (body length).  The page's assets are read from the installed package
once, at start; nothing on disk is served by path.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import logging
import secrets
import socket
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any, Callable, Optional
from urllib.parse import parse_qs, urlsplit

from rankrl.teachers.human.answers import SubmissionError
from rankrl.teachers.human.session import LabelSession

log = logging.getLogger(__name__)

MAX_BODY_BYTES = 64 * 1024
SHUTDOWN_POLL_S = 0.1
"""How often the serving thread checks for shutdown (``close()`` waits up to this long)."""
TOKEN_HEADER = "X-Rankrl-Token"
ASSETS = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/page/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/page/style.css": ("style.css", "text/css; charset=utf-8"),
    "/page/icon.svg": ("icon.svg", "image/svg+xml"),
}
SECURITY_HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": "default-src 'self'; img-src 'self'; frame-ancestors 'none'; form-action 'none'",
}


def load_assets() -> dict[str, tuple[bytes, str]]:
    """The page's files from the installed package, by route: (bytes, content type)."""
    folder = resources.files("rankrl.teachers.human") / "page"
    return {route: ((folder / name).read_bytes(), ctype) for route, (name, ctype) in ASSETS.items()}


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    session: LabelSession
    token: str
    assets: dict[str, tuple[bytes, str]]


class _IPv6Server(_Server):
    address_family = socket.AF_INET6


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    server_version = "rankrl-label"
    sys_version = ""

    # ------------------------------------------------------------------ plumbing

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base class's name
        # The default writes every request line, token included, to stderr.
        log.debug("%s %s", self.command, urlsplit(self.path).path)

    def _send(self, status: int, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        for name, value in SECURITY_HEADERS.items():
            self.send_header(name, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, value: Any) -> None:
        self._send(status, json.dumps(value).encode(), "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json(status, {"error": message})

    def _authorized(self, query: dict[str, list[str]]) -> bool:
        given = self.headers.get(TOKEN_HEADER) or (query.get("token") or [""])[0]
        return hmac.compare_digest(given.encode(), self.server.token.encode())

    def _read_json(self) -> Any:
        length_text = self.headers.get("Content-Length")
        if length_text is None:
            raise SubmissionError(411, "the request needs a Content-Length header")
        try:
            length = int(length_text)
        except ValueError:
            raise SubmissionError(400, f"bad Content-Length {length_text!r}") from None
        if length > MAX_BODY_BYTES:
            raise SubmissionError(413, f"the body has {length} bytes; at most {MAX_BODY_BYTES} are accepted")
        raw = self.rfile.read(length)
        if not raw:
            return {}
        try:
            return json.loads(raw)
        except ValueError:
            raise SubmissionError(400, "the body is not valid JSON") from None

    def _route(self) -> tuple[str, dict[str, list[str]]] | None:
        parts = urlsplit(self.path)
        query = parse_qs(parts.query)
        if not self._authorized(query):
            self._error(HTTPStatus.FORBIDDEN, "missing or wrong token: open the URL rankrl printed when it started")
            return None
        return parts.path, query

    # ------------------------------------------------------------------ methods

    def do_GET(self) -> None:  # noqa: N802 - http.server's naming
        self._handle(self._get)

    do_HEAD = do_GET

    def do_POST(self) -> None:  # noqa: N802 - http.server's naming
        self._handle(self._post)

    def _handle(self, action: Callable[[str, dict[str, list[str]]], None]) -> None:
        routed = self._route()
        if routed is None:
            return
        try:
            action(*routed)
        except SubmissionError as err:
            self._error(err.status, err.message)

    def _get(self, path: str, query: dict[str, list[str]]) -> None:
        session = self.server.session
        if path in self.server.assets:
            body, content_type = self.server.assets[path]
            self._send(HTTPStatus.OK, body, content_type)
        elif path == "/api/state":
            self._json(HTTPStatus.OK, session.snapshot())
        elif path == "/api/image":
            frame_text = (query.get("frame") or [""])[0]
            if not frame_text.isdigit():
                raise SubmissionError(400, f"frame must be a frame number, got {frame_text!r}")
            jpeg = session.image((query.get("query") or [""])[0], int(frame_text))
            self._send(HTTPStatus.OK, jpeg, "image/jpeg")
        else:
            self._error(HTTPStatus.NOT_FOUND, f"no such page: {path}")

    def _post(self, path: str, query: dict[str, list[str]]) -> None:
        session = self.server.session
        payload = self._read_json()
        if path == "/api/answer":
            answer = session.submit(payload)
            self._json(HTTPStatus.OK, {"query_id": answer.query_id, "entered": answer.entered})
        elif path == "/api/undo":
            self._json(HTTPStatus.OK, {"undone": session.undo()})
        elif path == "/api/send":
            self._json(HTTPStatus.OK, {"sent": session.send()})
        else:
            self._error(HTTPStatus.NOT_FOUND, f"no such action: {path}")


class LabelServer:
    """Serves the labelling page of one :class:`LabelSession` on a background thread.

    Args:
        session: the session the page talks to.
        host: the address to bind (loopback by default; anything else is reachable by others,
            who still need the token).
        port: the port; 0 picks a free one.

    Raises:
        OSError: the address cannot be bound (in use, or not an address of this machine).
    """

    def __init__(self, session: LabelSession, host: str = "127.0.0.1", port: int = 0):
        self.token = secrets.token_urlsafe(24)
        server_class = _IPv6Server if ":" in host else _Server
        self._httpd = server_class((host, port), _Handler)
        self._httpd.session = session
        self._httpd.token = self.token
        assets = load_assets()
        page, content_type = assets["/"]  # its script and style sheet need the token too
        assets["/"] = (page.replace(b"{{token}}", self.token.encode("ascii")), content_type)
        self._httpd.assets = assets
        self.host = host
        self.port = int(self._httpd.server_address[1])
        self._thread: Optional[threading.Thread] = None
        if not is_loopback(host):
            log.warning("the labelling page listens on %s: other machines can reach it (the token still guards it)", host)

    @property
    def url(self) -> str:
        """The page's address, token included: the one secret to give the person, and nobody else."""
        host = self.host
        if host in ("0.0.0.0", "::"):
            host = socket.gethostname()
        elif ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/?token={self.token}"

    def start(self) -> "LabelServer":
        """Serve on a daemon thread; returns self."""
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._httpd.serve_forever,
                kwargs={"poll_interval": SHUTDOWN_POLL_S},
                name="rankrl-label-page",
                daemon=True,
            )
            self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving and release the port."""
        if self._thread is not None:
            self._httpd.shutdown()
            self._thread.join()
            self._thread = None
        self._httpd.server_close()
