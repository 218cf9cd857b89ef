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

Refusals are JSON ``{"error": "..."}`` with 400 (malformed: a bad number, a body
that is not JSON or is nested too deeply, a negative length), 403 (token, Host,
Origin), 404 (unknown path, query or frame), 408 (a body that never arrives), 409
(already answered, closed, nothing to send), 411/413 (body length), 415 (a POST
that is not JSON).  No request reaches a traceback: anything unforeseen is a 500
and one log line.  The page's assets are read from the installed package once, at
start; nothing on disk is served by path.

Behind the token, a second layer against DNS rebinding and cross-site requests:
a server bound to loopback answers only requests whose ``Host`` names loopback
(``127.0.0.1``, ``localhost``, ``[::1]``) and its port, and a request that
carries an ``Origin`` (browsers send one with every POST) must come from the
page's own origin.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import logging
import re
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


def _split_host(value: str) -> tuple[str, Optional[int]]:
    """``"127.0.0.1:8123"`` -> ``("127.0.0.1", 8123)``, ``"[::1]"`` -> ``("::1", None)``; a bad port -> -1."""
    match = re.fullmatch(r"\[([^\]]*)\](?::(\d*))?|([^:\[\]]*)(?::(\d*))?", value.strip())
    if match is None:
        return "", -1
    host = match.group(1) if match.group(1) is not None else match.group(3)
    port = match.group(2) if match.group(1) is not None else match.group(4)
    if port is None:
        return host.lower(), None
    return host.lower(), int(port) if port.isdigit() and len(port) <= 5 else -1


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    session: LabelSession
    token: str
    assets: dict[str, tuple[bytes, str]]
    loopback_only: bool  # bound to loopback: a Host that names another machine is refused

    def handle_error(self, request: Any, client_address: Any) -> None:
        # The default prints a traceback to stderr: a dropped connection is not worth one.
        log.debug("labelling page: a request from %s failed", client_address, exc_info=True)


class _IPv6Server(_Server):
    address_family = socket.AF_INET6


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    server_version = "rankrl-label"
    sys_version = ""
    timeout = 10.0
    """Seconds a connection may stay silent (a body shorter than its Content-Length ends in a 408)."""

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
        keep_open, self.close_connection = not self.close_connection, True  # what is left of an unread body is no request
        length_text = self.headers.get("Content-Length")
        if length_text is None:
            raise SubmissionError(411, "the request needs a Content-Length header")
        if not re.fullmatch(r"[0-9]{1,12}", length_text.strip()):
            raise SubmissionError(400, f"bad Content-Length {length_text!r} (expected a number of bytes >= 0)")
        length = int(length_text)
        if length > MAX_BODY_BYTES:
            raise SubmissionError(413, f"the body has {length} bytes; at most {MAX_BODY_BYTES} are accepted")
        content_type = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
        if content_type != "application/json":
            raise SubmissionError(415, f"the body must be application/json, not {content_type or 'untyped'!r}")
        try:
            raw = self.rfile.read(length)
        except OSError:  # the socket timed out: the client sent less than it announced
            raise SubmissionError(408, f"the body did not arrive: {length} bytes were announced") from None
        if len(raw) < length:
            raise SubmissionError(400, f"the body has {len(raw)} of the {length} bytes announced")
        self.close_connection = not keep_open
        if not raw:
            return {}
        try:
            return json.loads(raw)
        except RecursionError:
            raise SubmissionError(400, "the body is nested too deeply to be an answer") from None
        except ValueError:
            raise SubmissionError(400, "the body is not valid JSON") from None

    def _same_site(self) -> Optional[str]:
        """Why the request must be refused as coming from elsewhere (None: it comes from the page's own site)."""
        host_text = self.headers.get("Host") or ""
        host, port = _split_host(host_text)
        if self.server.loopback_only and not (is_loopback(host) and port in (None, self.server.server_address[1])):
            return f"the Host header {host_text!r} does not name this machine: open the URL rankrl printed"
        origin = self.headers.get("Origin")
        if origin is not None and origin.rstrip("/").lower() != f"http://{host_text.strip().lower()}":
            return f"a request from another site ({origin!r}) is refused"
        if (self.headers.get("Sec-Fetch-Site") or "").lower() == "cross-site":
            return "a request from another site is refused"
        return None

    def _route(self) -> tuple[str, dict[str, list[str]]] | None:
        parts = urlsplit(self.path)
        query = parse_qs(parts.query)
        elsewhere = self._same_site()
        if elsewhere is not None:
            self._error(HTTPStatus.FORBIDDEN, elsewhere)
            return None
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
        try:
            routed = self._route()
            if routed is not None:
                action(*routed)
        except SubmissionError as err:
            self._error(err.status, err.message)
        except (ConnectionError, TimeoutError):  # the client went away: nobody to answer
            self.close_connection = True
        except Exception as err:  # noqa: BLE001 - a request must never end in a traceback
            log.warning("labelling page: %s %s failed: %s: %s", self.command, urlsplit(self.path).path,
                        type(err).__name__, err)
            log.debug("the failure's traceback", exc_info=True)
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"the server could not answer ({type(err).__name__})")

    def _get(self, path: str, query: dict[str, list[str]]) -> None:
        session = self.server.session
        if path in self.server.assets:
            body, content_type = self.server.assets[path]
            self._send(HTTPStatus.OK, body, content_type)
        elif path == "/api/state":
            # browsers mark their fetches (Sec-Fetch-Mode); a script's one-off request is no page that polls
            self._json(HTTPStatus.OK, session.snapshot(by_page="Sec-Fetch-Mode" in self.headers))
        elif path == "/api/image":
            frame_text = (query.get("frame") or [""])[0]
            if not re.fullmatch(r"[0-9]{1,4}", frame_text):  # str.isdigit() takes "²", which int() refuses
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
        self._httpd.loopback_only = is_loopback(host)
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
