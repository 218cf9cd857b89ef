"""Persistent response cache: a resumed or repeated run never pays twice for the same request.

One JSON file per request under ``<dir>/<key[:2]>/<key>.json``.  The key is the
SHA-256 of the request body as sent (model, every prompt text, the order of
the images, temperature, reasoning effort, image detail, output limit,
response format), with each base64 image replaced by the SHA-256 of its
data URL, which identifies the image bytes.  Because the images appear in the
order they were shown, the shown order is part of the key.  The base URL and
the API key are not.  Files are written atomically, so concurrent workers and
interrupted runs never leave a half-written entry.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import threading
from pathlib import Path
from typing import Any, Optional


def _strip_images(value: Any) -> Any:
    if isinstance(value, str) and value.startswith("data:"):
        return "sha256:" + hashlib.sha256(value.encode("ascii", "replace")).hexdigest()
    if isinstance(value, dict):
        return {k: _strip_images(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strip_images(v) for v in value]
    return value


def request_key(body: dict[str, Any]) -> str:
    """The cache key of a Chat Completions request body."""
    canonical = json.dumps(_strip_images(body), sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(canonical.encode()).hexdigest()


class ResponseCache:
    """Directory-backed cache of replies; ``ResponseCache(None)`` is a disabled cache."""

    def __init__(self, directory: Optional[str | Path]):
        self.directory = Path(directory) if directory is not None else None
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)

    @property
    def enabled(self) -> bool:
        return self.directory is not None

    def _path(self, key: str) -> Path:
        assert self.directory is not None
        return self.directory / key[:2] / f"{key}.json"

    def get(self, key: str) -> Optional[dict[str, Any]]:
        """The stored reply for ``key``, or None (a corrupt entry counts as a miss)."""
        if self.directory is None:
            return None
        try:
            value = json.loads(self._path(key).read_text())
        except (OSError, ValueError):
            value = None
        with self._lock:
            if value is None:
                self.misses += 1
            else:
                self.hits += 1
        return value

    def put(self, key: str, value: dict[str, Any]) -> None:
        if self.directory is None:
            return
        path = self._path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump(value, f)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def delete(self, key: str) -> None:
        """Forget ``key``'s reply (nothing happens when there is none)."""
        if self.directory is not None:
            self._path(key).unlink(missing_ok=True)

    def __len__(self) -> int:
        if self.directory is None:
            return 0
        return sum(1 for _ in self.directory.glob("*/*.json"))
