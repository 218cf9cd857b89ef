"""Faults in the middle of a checkpoint's write: a disk that fills up, a Ctrl-C.

:func:`fault_state_writes` makes ``rankrl.checkpoint`` open ``state.pt`` through a
:class:`FaultyFile`, so the fault reaches torch's writer the way a real one does
(torch then reports it as a RuntimeError of its own, the fault as its context).
"""

from __future__ import annotations

import builtins
import errno
import io
import os
import signal
from pathlib import Path
from typing import Any

import pytest

import rankrl.checkpoint as checkpoint


class FaultyFile(io.RawIOBase):
    """A binary file whose writes past ``after`` bytes fail with ENOSPC (``full``) or raise SIGINT
    in this process (``interrupt``, ``times`` writes in a row)."""

    def __init__(self, real: Any, fault: str, after: int, times: int = 1):
        super().__init__()
        self.real, self.fault, self.after, self.left = real, fault, after, times
        self.written = 0

    def writable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        if self.written + len(data) > self.after and self.left > 0:
            self.left -= 1
            if self.fault == "full":
                self.left += 1  # a full disk stays full
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            os.kill(os.getpid(), signal.SIGINT)
        n = self.real.write(data)
        self.written += n
        return n

    def fileno(self) -> int:
        return self.real.fileno()

    def flush(self) -> None:
        self.real.flush()

    def close(self) -> None:
        super().close()  # flushes first
        self.real.close()


def fault_state_writes(monkeypatch: pytest.MonkeyPatch, fault: str, *, from_checkpoint: int = 1, times: int = 1,
                       after: int = 4096) -> None:
    """The ``from_checkpoint``-th ``state.pt`` written from now on (counting from 1), and each later one, meets ``fault``."""
    seen = [0]

    def opener(path: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        real = builtins.open(path, mode, *args, **kwargs)
        if Path(path).name != checkpoint.STATE_FILE or "w" not in mode:
            return real
        seen[0] += 1
        return FaultyFile(real, fault, after, times) if seen[0] >= from_checkpoint else real

    monkeypatch.setattr(checkpoint, "open", opener, raising=False)
