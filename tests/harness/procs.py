"""Child processes for end-to-end tests, and free ports.

`Proc` starts a process (cwd = repository root, PYTHONPATH set so ``python -m sitl``/``tiltlink`` work), collects
its stdout and stderr lines in the background, and is stopped by its PID (SIGTERM, then SIGKILL after a grace
period). The ``spawn`` fixture (tests/conftest.py) stops every `Proc` it started at teardown, even when the test
fails.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import pytest

from tests.harness.paths import ROOT

PYTHON = sys.executable
"""The interpreter running the tests, for ``Proc([PYTHON, "-m", ...])``."""


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port the OS just handed out for ``kind`` (SOCK_STREAM or SOCK_DGRAM) on 127.0.0.1."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Proc:
    """A child process whose output lines are collected by reader threads."""

    def __init__(self, args: Sequence[str], env: dict[str, str] | None = None, cwd: Path = ROOT) -> None:
        full_env = dict(os.environ)
        full_env["PYTHONPATH"] = os.pathsep.join([str(ROOT), full_env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        full_env["PYTHONUNBUFFERED"] = "1"
        full_env.update(env or {})
        self.args = list(args)
        self.popen = subprocess.Popen(
            self.args,
            cwd=cwd,
            env=full_env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.pid = self.popen.pid
        self.stdout_lines: list[str] = []
        self.stderr_lines: list[str] = []
        self._cond = threading.Condition()
        self._readers = [
            threading.Thread(target=self._read, args=(self.popen.stdout, self.stdout_lines), daemon=True),
            threading.Thread(target=self._read, args=(self.popen.stderr, self.stderr_lines), daemon=True),
        ]
        for t in self._readers:
            t.start()

    def _read(self, stream: object, sink: list[str]) -> None:
        for line in stream:  # type: ignore[attr-defined]
            with self._cond:
                sink.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    @property
    def stdout(self) -> str:
        return "\n".join(self.stdout_lines)

    @property
    def stderr(self) -> str:
        return "\n".join(self.stderr_lines)

    def wait_for(self, pattern: str, timeout: float = 10.0, stream: str = "stderr") -> re.Match[str]:
        """The first line of ``stream`` matching regex ``pattern``; fails the test after ``timeout`` [s]."""
        sink = self.stderr_lines if stream == "stderr" else self.stdout_lines
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        seen = 0
        with self._cond:
            while True:
                for line in sink[seen:]:
                    m = rx.search(line)
                    if m:
                        return m
                seen = len(sink)
                left = deadline - time.monotonic()
                if left <= 0 or (self.popen.poll() is not None and not any(t.is_alive() for t in self._readers)):
                    pytest.fail(f"no line matching {pattern!r} on {stream} of {self.args}:\n{self.stderr}")
                self._cond.wait(min(left, 0.1))

    def wait(self, timeout: float = 10.0) -> int:
        """Exit code; fails the test if the process is still running after ``timeout`` [s]."""
        try:
            rc = self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{self.args} still running after {timeout} s:\n{self.stderr}")
        for t in self._readers:
            t.join(2.0)
        return rc

    def signal(self, signum: int) -> None:
        """Send ``signum`` to this process (by its PID) if it is still running."""
        if self.popen.poll() is None:
            os.kill(self.pid, signum)

    def stop(self, grace: float = 3.0) -> None:
        """SIGTERM by PID, then SIGKILL by PID after ``grace`` [s]; reaps the child."""
        if self.popen.poll() is None:
            try:
                os.kill(self.pid, signal.SIGTERM)
                self.popen.wait(grace)
            except subprocess.TimeoutExpired:
                os.kill(self.pid, signal.SIGKILL)
                self.popen.wait(grace)
            except ProcessLookupError:
                pass
        for stream in (self.popen.stdout, self.popen.stderr):
            if stream is not None:
                stream.close()
