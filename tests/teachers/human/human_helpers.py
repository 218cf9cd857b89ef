"""Helpers for the human teacher's tests (and its screenshot script): small frames, a plain HTTP
client, answering in a thread, and Debian's headless Chromium."""

from __future__ import annotations

import io
import json
import shutil
import tempfile
import threading
import urllib.error
import urllib.request
from typing import Any, Optional
from urllib.parse import urlsplit, parse_qs

import numpy as np
from PIL import Image

from rankrl.teachers import Query, Teacher, TeacherResult

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    # without these Chromium keeps trying to reach Google's servers, which a closed network refuses
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)

COLOURS = [(200, 40, 40), (40, 160, 60), (40, 70, 200), (220, 180, 30), (150, 60, 170), (30, 170, 170)]


def small_jpeg(colour: tuple[int, int, int], size: int = 32) -> bytes:
    """A uniform size x size JPEG of one colour."""
    buf = io.BytesIO()
    Image.fromarray(np.full((size, size, 3), colour, dtype=np.uint8)).save(buf, format="JPEG", quality=90)
    return buf.getvalue()


def frame_query(query_id: str, k: int, kind: str = "rank", task: str = "door-close") -> Query:
    """A query of k distinctly coloured 32x32 frames; frame i has progress i / (k - 1)."""
    return Query(
        query_id=query_id,
        kind=kind,
        jpegs=[small_jpeg(COLOURS[i]) for i in range(k)],
        uids=list(range(10 * k, 11 * k)),
        progress=[i / (k - 1) for i in range(k)],
        task=task,
    )


class Answering:
    """``teacher.answer(queries)`` on a background thread (the way the loop blocks on it)."""

    def __init__(self, teacher: Teacher, queries: list[Query]):
        self.results: Optional[list[TeacherResult]] = None
        self.error: Optional[BaseException] = None
        self._thread = threading.Thread(target=self._run, args=(teacher, queries), daemon=True)
        self._thread.start()

    def _run(self, teacher: Teacher, queries: list[Query]) -> None:
        try:
            self.results = teacher.answer(queries)
        except BaseException as err:  # noqa: BLE001 - re-raised in join()
            self.error = err

    def join(self, timeout: float = 20.0) -> list[TeacherResult]:
        self._thread.join(timeout)
        assert not self._thread.is_alive(), "the teacher is still waiting"
        if self.error is not None:
            raise self.error
        assert self.results is not None
        return self.results


class PageClient:
    """A plain HTTP client for the labelling server (urllib, nothing else)."""

    def __init__(self, url: str, token: Optional[str] = None):
        parts = urlsplit(url)
        self.base = f"{parts.scheme}://{parts.netloc}"
        self.token = parse_qs(parts.query)["token"][0] if token is None else token

    def request(self, method: str, path: str, body: Any = None, raw: Optional[bytes] = None) -> tuple[int, Any]:
        """(status, parsed JSON or bytes) of one request carrying the token header."""
        data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
        headers = {"X-Rankrl-Token": self.token, "Content-Type": "application/json"} if self.token else {}
        req = urllib.request.Request(self.base + path, data=data, headers=headers, method=method)
        try:
            with urllib.request.urlopen(req, timeout=10) as res:
                status, content, ctype = res.status, res.read(), res.headers.get("Content-Type", "")
        except urllib.error.HTTPError as err:
            status, content, ctype = err.code, err.read(), err.headers.get("Content-Type", "")
        return status, json.loads(content) if ctype.startswith("application/json") else content

    def get(self, path: str) -> tuple[int, Any]:
        return self.request("GET", path)

    def post(self, path: str, body: Any = None) -> tuple[int, Any]:
        return self.request("POST", path, {} if body is None else body)

    def wait_open(self, n: int, timeout: float = 10.0) -> dict[str, Any]:
        """The state once a batch of n queries is open."""
        import time

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            status, state = self.get("/api/state")
            if status == 200 and state["state"] == "open" and len(state["queries"]) == n:
                return state
            time.sleep(0.02)
        raise AssertionError(f"no batch of {n} queries was opened")


def start_chromium(window: str = "1280,1000", *flags: str) -> tuple[Any, str]:
    """Debian's headless Chromium driven by Selenium through Debian's chromedriver (no downloads).

    Returns:
        The Selenium driver and its fresh profile directory (remove it after ``driver.quit()``).

    Raises:
        FileNotFoundError: chromium or chromedriver is not installed.
    """
    missing = [path for path in (CHROMIUM, CHROMEDRIVER) if shutil.which(path) is None]
    if missing:
        raise FileNotFoundError(f"{missing} not installed: run `bash scripts/setup.sh --dev` (apt: chromium chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="rankrl-chromium-")
    for flag in (*CHROMIUM_FLAGS, f"--window-size={window}", f"--user-data-dir={profile}", *flags):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options), profile
