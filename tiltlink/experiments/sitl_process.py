"""A built-in SITL role (``python -m sitl ROLE ...``) as a child process on loopback, always stopped by its PID.

Used by ``tiltlink demo``, the experiments' ``--through`` runs and the end-to-end tests. It lives in the lowest
layer allowed to reach the SITL (``experiments``; ``app`` is above it) and does not import ``sitl``: it starts it.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_PORT_RE = re.compile(r"(?:listening on|bound to|port)[^0-9]*(?:[\d.]+:)?(\d{2,5})")


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class SitlProcess:
    """``python -m sitl ROLE ...`` as a child; ``port`` is read from its first stderr line that names one."""

    def __init__(self, argv: Sequence[str], cwd: Path = ROOT) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(cwd) + os.pathsep + env.get("PYTHONPATH", "")
        self.argv = [sys.executable, "-m", "sitl", *argv]
        self.proc = subprocess.Popen(
            self.argv,
            cwd=str(cwd),
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # Ctrl-C reaches only the bridge, which lands, then stops the SITL by PID
        )
        self.lines: list[str] = []
        self.port: int | None = None
        self._ready = threading.Event()
        self._reader = threading.Thread(target=self._read, name="sitl-stderr", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line.rstrip())
            if self.port is None:
                m = _PORT_RE.search(line)
                if m:
                    self.port = int(m.group(1))
                    self._ready.set()
        self._ready.set()

    def wait_ready(self, timeout: float = 10.0) -> int:
        """The bound port; raises RuntimeError with the child's output if it does not come up."""
        self._ready.wait(timeout)
        if self.port is None:
            self.stop()
            tail = "\n  ".join(self.lines[-5:]) or "(no output)"
            raise RuntimeError(f"the SITL did not report its port within {timeout:g} s:\n  {tail}")
        return self.port

    def stop(self, timeout: float = 3.0) -> int | None:
        """Terminate the child by PID (SIGTERM, then SIGKILL); returns its exit code."""
        p = self.proc
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout)
        self._reader.join(1.0)
        return p.returncode

    def __enter__(self) -> SitlProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
