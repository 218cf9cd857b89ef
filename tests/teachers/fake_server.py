"""A real OpenAI-compatible HTTP server on 127.0.0.1 for tests and the teacher benchmark.

It answers ``POST /v1/chat/completions`` like a VLM that ranks uniform grey
images by brightness (brighter = more progress, best first), in the numbering
of the images as shown.  RL-VLM-F's analysis call gets a description naming
the brighter image, and its label call gets ``0``, ``1`` or ``-1``.

Faults are injected per query (keyed by the set of its images, so the shown
order does not matter) or for every request, one per attempt:

``401`` (whose error message quotes the key it was sent, as some servers do),
``429`` (with Retry-After), ``500``, ``slow`` (answers after ``slow_s``),
``drop`` (closes the connection without answering), ``malformed_json`` (a
200 whose body is broken JSON), ``invalid_perm`` (repeats an image number),
``refusal`` (``message.refusal`` set, no content), ``text_refusal``
(an apology as content), ``reject_schema`` (400 when ``response_format`` is
sent, a normal answer otherwise), ``equal`` (RL-VLM-F: no difference),
``ok`` (a normal answer, e.g. to exempt one query from ``default_fault``).
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import re
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Optional

import numpy as np
from PIL import Image

FAULTS = (
    "ok",
    "401",
    "429",
    "500",
    "slow",
    "drop",
    "malformed_json",
    "invalid_perm",
    "refusal",
    "text_refusal",
    "reject_schema",
    "equal",
)


def make_jpeg(progress: float, size: int = 24) -> bytes:
    """A uniform grey JPEG (quality 95) whose brightness encodes ``progress`` in [0, 1]."""
    value = int(round(30 + 200 * float(progress)))
    img = Image.fromarray(np.full((size, size, 3), value, dtype=np.uint8))
    buf = io.BytesIO()
    img.save(buf, format="JPEG", quality=95)
    return buf.getvalue()


def grey_query(query_id: str, progress: list[float], kind: str = "rank", task: str = "drawer-open") -> "Any":
    """A :class:`rankrl.teachers.Query` of grey frames whose brightness is their progress."""
    from rankrl.teachers import Query

    return Query(
        query_id=query_id,
        kind=kind,
        jpegs=[make_jpeg(p) for p in progress],
        uids=list(range(100, 100 + len(progress))),
        progress=list(progress),
        task=task,
    )


def fault_key(jpegs: list[bytes]) -> str:
    """The key the server uses to find a query's faults: its set of images."""
    return hashlib.sha256(b"".join(sorted(hashlib.sha256(j).digest() for j in jpegs))).hexdigest()


def _brightness(jpeg: bytes) -> float:
    return float(np.asarray(Image.open(io.BytesIO(jpeg)).convert("L"), dtype=np.float64).mean())


class FakeVLMServer:
    """Start with :meth:`start` (or as a context manager); ``base_url`` is the ``/v1`` root."""

    def __init__(self, latency_s: float = 0.0, gate: Optional[int] = None, gate_timeout_s: float = 2.0):
        self.latency_s = latency_s
        self.gate = gate
        self.gate_timeout_s = gate_timeout_s
        self.slow_s = 1.0
        self.retry_after: Optional[str] = None
        self.faults: dict[str, list[str]] = {}
        self.default_fault: Optional[str] = None
        self.lock = threading.Lock()
        self.cond = threading.Condition(self.lock)
        self.records: list[dict[str, Any]] = []
        self.in_flight = 0
        self.max_in_flight = 0
        self.arrivals = 0
        self.prompt_tokens = 0
        self.completion_tokens = 0
        self.completions = 0
        self._httpd: Optional[ThreadingHTTPServer] = None

    # -------------------------------------------------------------- control

    def start(self) -> "FakeVLMServer":
        server = self

        class Handler(_Handler):
            fake = server

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self._httpd.block_on_close = False
        threading.Thread(target=self._httpd.serve_forever, daemon=True, name="fake-vlm").start()
        return self

    def stop(self) -> None:
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None

    def __enter__(self) -> "FakeVLMServer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def base_url(self) -> str:
        assert self._httpd is not None
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/v1"

    def inject(self, jpegs: list[bytes], *faults: str) -> None:
        """Faults for the next attempts at the query with these images, in order."""
        for f in faults:
            if f not in FAULTS:
                raise ValueError(f"unknown fault {f!r}, expected one of {FAULTS}")
        with self.lock:
            self.faults.setdefault(fault_key(jpegs), []).extend(faults)

    def reset(self) -> None:
        with self.lock:
            self.faults.clear()
            self.default_fault = None
            self.records.clear()
            self.max_in_flight = 0
            self.arrivals = 0
            self.prompt_tokens = self.completion_tokens = self.completions = 0

    @property
    def request_count(self) -> int:
        with self.lock:
            return len(self.records)

    # -------------------------------------------------------------- behaviour

    def _next_fault(self, key: Optional[str]) -> Optional[str]:
        with self.lock:
            queue = self.faults.get(key) if key else None
            if queue:
                return queue.pop(0)
            return self.default_fault

    def _enter(self) -> None:
        """Count a request in; with a gate, hold it until its batch of ``gate`` arrivals is complete."""
        with self.cond:
            self.in_flight += 1
            self.max_in_flight = max(self.max_in_flight, self.in_flight)
            self.arrivals += 1
            self.cond.notify_all()
            if self.gate is not None:
                batch_end = ((self.arrivals - 1) // self.gate + 1) * self.gate
                self.cond.wait_for(lambda: self.arrivals >= batch_end, timeout=self.gate_timeout_s)

    def _leave(self) -> None:
        with self.cond:
            self.in_flight -= 1
            self.cond.notify_all()

    def answer(self, body: dict[str, Any], images: list[bytes], fault: Optional[str]) -> str:
        """The assistant's text for a request (no fault of the transport kind)."""
        text = " ".join(
            part.get("text", "") if isinstance(part, dict) else str(part)
            for m in body.get("messages", [])
            for part in (m["content"] if isinstance(m["content"], list) else [m["content"]])
        )
        if not images:  # RL-VLM-F label call
            m = re.search(r"Verdict: Image (\d) is better", text)
            return "-1" if m is None else str(int(m.group(1)) - 1)
        levels = [_brightness(j) for j in images]
        if "Describe what is happening" in text:  # RL-VLM-F analysis call
            desc = " ".join(f"Image {i + 1} has brightness {v:.0f}." for i, v in enumerate(levels))
            if fault == "equal" or abs(levels[0] - levels[1]) < 1.0:
                return desc + " There is no meaningful difference."
            return desc + f" Verdict: Image {int(np.argmax(levels)) + 1} is better."
        order = (np.argsort(-np.asarray(levels), kind="stable") + 1).tolist()
        if fault == "invalid_perm":
            order = [order[0]] + order[:-1]
        if body.get("response_format") is not None:
            return json.dumps({"ranking": order})
        return "I compared the images by how far the task has progressed.\nRanking: " + " > ".join(map(str, order))


def _images_of(body: dict[str, Any]) -> list[bytes]:
    out = []
    for m in body.get("messages", []):
        content = m.get("content")
        if not isinstance(content, list):
            continue
        for part in content:
            if isinstance(part, dict) and part.get("type") == "image_url":
                url = part["image_url"]["url"]
                assert url.startswith("data:image/jpeg;base64,"), url[:40]
                jpeg = base64.b64decode(url.split(",", 1)[1])
                assert jpeg[:2] == b"\xff\xd8", "not a JPEG"
                out.append(jpeg)
    return out


class _Handler(BaseHTTPRequestHandler):
    fake: FakeVLMServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - quiet
        pass

    def _done(self) -> None:
        """The request stops counting as in flight once its answer starts (or the connection drops)."""
        if not getattr(self, "_left", False):
            self._left = True
            self.fake._leave()

    def _send_json(self, status: int, payload: Any, headers: Optional[dict[str, str]] = None) -> None:
        self._done()
        data = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        self.wfile.write(data)
        self.wfile.flush()

    def do_POST(self) -> None:  # noqa: N802 - http.server API
        fake = self.fake
        length = int(self.headers.get("Content-Length", "0"))
        body = json.loads(self.rfile.read(length) or b"{}")
        images = _images_of(body)
        key = fault_key(images) if images else None
        fault = fake._next_fault(key)
        record = {
            "path": self.path,
            "model": body.get("model"),
            "n_images": len(images),
            "response_format": body.get("response_format") is not None,
            "fault": fault,
            "authorization": self.headers.get("Authorization"),
            "params": sorted(k for k in body if k != "messages"),
            "body": {k: v for k, v in body.items() if k != "messages"},
            "key": key,
        }
        with fake.lock:
            fake.records.append(record)
        self._left = False
        fake._enter()
        try:
            self._respond(body, images, fault)
        except (BrokenPipeError, ConnectionResetError):
            pass
        finally:
            self._done()

    def _respond(self, body: dict[str, Any], images: list[bytes], fault: Optional[str]) -> None:
        fake = self.fake
        if fault == "401":
            sent = (self.headers.get("Authorization") or "").removeprefix("Bearer ")
            self._send_json(401, {"error": {"message": f"Incorrect API key provided: {sent}", "type": "auth"}})
            return
        if fault == "429":
            headers = {"Retry-After": fake.retry_after} if fake.retry_after is not None else None
            self._send_json(429, {"error": {"message": "rate limited", "type": "rate_limit"}}, headers)
            return
        if fault == "500":
            self._send_json(500, {"error": {"message": "internal error", "type": "server_error"}})
            return
        if fault == "drop":
            self._done()
            self.close_connection = True
            self.connection.shutdown(socket.SHUT_RDWR)
            return
        if fault == "reject_schema" and body.get("response_format") is not None:
            self._send_json(
                400,
                {"error": {"message": "response_format json_schema is not supported", "type": "invalid_request_error"}},
            )
            return
        if fault == "slow":
            time.sleep(fake.slow_s)
        elif fake.latency_s:
            time.sleep(fake.latency_s)
        if fault == "malformed_json":
            self._send_json(200, b'{"id": "chatcmpl-broken", "choices": [{"message": ')
            return
        if fault == "refusal":
            content, refusal = None, "I can't help with that."
        elif fault == "text_refusal":
            content, refusal = "I'm sorry, but I can't assist with ranking these images.", None
        else:
            content, refusal = fake.answer(body, images, fault), None
        prompt_tokens = 50 + 100 * len(images)
        completion_tokens = max(1, len(content or refusal or "") // 4)
        with fake.lock:  # a slow answer arrives after the client's timeout: nobody receives it
            if fault == "slow":
                prompt_tokens = completion_tokens = 0
            fake.prompt_tokens += prompt_tokens
            fake.completion_tokens += completion_tokens
            fake.completions += int(fault != "slow")
        self._send_json(
            200,
            {
                "id": "chatcmpl-fake",
                "object": "chat.completion",
                "created": int(time.time()),
                "model": body.get("model", "fake"),
                "choices": [
                    {
                        "index": 0,
                        "message": {"role": "assistant", "content": content, "refusal": refusal},
                        "finish_reason": "stop",
                    }
                ],
                "usage": {
                    "prompt_tokens": prompt_tokens,
                    "completion_tokens": completion_tokens,
                    "total_tokens": prompt_tokens + completion_tokens,
                },
            },
        )
