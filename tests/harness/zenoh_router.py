"""A bare Zenoh router in a child process (eclipse-zenoh), for tests where tiltlink and the SITL are both its
clients: ``ZenohRouter(locator)`` starts it and waits for it; ``restart_after(s)`` kills it by PID (as a crashed
router) and starts it again ``s`` later; ``kill()`` ends it for good; ``stop()`` ends every one it started."""

from __future__ import annotations

import sys
import time

from tests.harness.procs import Proc

ROUTER_SCRIPT = """
import json, sys, time, zenoh
c = zenoh.Config()
c.insert_json5("mode", '"router"')
c.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
c.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(c)
print("router up", flush=True)
while True:
    time.sleep(1)
"""


class ZenohRouter:
    """The router process at ``locator`` (e.g. ``tcp/127.0.0.1:PORT``)."""

    def __init__(self, locator: str) -> None:
        self.locator = locator
        self.made: list[Proc] = []
        self.start()

    def start(self) -> None:
        p = Proc([sys.executable, "-c", ROUTER_SCRIPT, self.locator])
        self.made.append(p)
        p.wait_for("router up", stream="stdout")

    def kill(self) -> None:
        """SIGKILL the running router (gone at once, as a crashed one) and reap it."""
        self.made[-1].signal(9)
        self.made[-1].wait(5.0)

    def restart_after(self, seconds: float) -> None:
        self.kill()
        time.sleep(seconds)
        self.start()

    def stop(self) -> None:
        for p in self.made:
            p.stop()
