"""A UDP fault proxy for tests and benches: it sits between the bridge and an autopilot (PX4 or
``python -m sitl autopilot``) on loopback and loses, delays, jitters, duplicates, reorders or blacks out datagrams,
each direction on its own, from a seeded random generator (the same seed, the same faults for the same traffic).

Wiring (all on 127.0.0.1): the autopilot sends to ``vehicle_port`` (the proxy's vehicle side, the autopilot's
``--peer``) and the proxy forwards to ``bridge_port`` (where ``tiltlink run --connect udpin:...`` listens) from
its own bridge-side socket; what the bridge sends to that socket goes on to ``autopilot`` (the autopilot's bound
address). "down" is autopilot -> bridge (telemetry), "up" is bridge -> autopilot (set points, commands).

``FaultProxy(...).start()`` runs it on a thread; ``blackout(seconds)`` drops everything both ways from now on for
that long; ``stop()`` ends it. ``python -m tiltlink.experiments.fault_proxy --help`` runs it on its own.
"""

from __future__ import annotations

import argparse
import heapq
import random
import select
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["FaultProxy", "Faults", "main"]


@dataclass(frozen=True)
class Faults:
    """What happens to the datagrams of one direction. Probabilities in [0, 1], times in [s]."""

    loss: float = 0.0  # each datagram dropped with this probability
    delay: float = 0.0  # every datagram held this long
    jitter: float = 0.0  # plus a uniform extra delay in [0, jitter]
    duplicate: float = 0.0  # each datagram sent twice with this probability
    reorder: float = 0.0  # each datagram held back ``reorder_gap`` longer with this probability (later ones pass it)
    reorder_gap: float = 0.005
    drop_first: frozenset[int] = field(default_factory=frozenset)  # MAVLink message ids: drop only the first one


@dataclass
class Counts:
    received: int = 0
    forwarded: int = 0
    lost: int = 0
    blacked_out: int = 0
    duplicated: int = 0
    reordered: int = 0


def _msgid(data: bytes) -> int | None:
    """The MAVLink 2 message id of a datagram's first frame (None for anything else)."""
    if len(data) >= 10 and data[0] == 0xFD:
        return data[7] | data[8] << 8 | data[9] << 16
    return None


class FaultProxy:
    """The proxy; ``vehicle_port`` and ``bridge_side_port`` are bound at construction (0: a free port).
    ``autopilot`` None: the address the first datagram to ``vehicle_port`` came from (a client on an ephemeral
    port, as PX4's uXRCE-DDS client)."""

    def __init__(
        self,
        autopilot: tuple[str, int] | None,
        bridge_port: int,
        vehicle_port: int = 0,
        down: Faults | None = None,
        up: Faults | None = None,
        seed: int = 0,
    ) -> None:
        self.autopilot = autopilot
        self.bridge = ("127.0.0.1", int(bridge_port))
        self.faults = {"down": down or Faults(), "up": up or Faults()}
        self.rng = random.Random(seed)
        self.vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_side.bind(("127.0.0.1", vehicle_port))
        self.bridge_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.bridge_side.bind(("127.0.0.1", 0))
        for s in (self.vehicle_side, self.bridge_side):
            s.setblocking(False)
        self.vehicle_port = int(self.vehicle_side.getsockname()[1])
        self.bridge_side_port = int(self.bridge_side.getsockname()[1])
        self.counts = {"down": Counts(), "up": Counts()}
        self._queue: list[tuple[float, int, str, bytes]] = []  # (release time, order, direction, datagram)
        self._order = 0
        self._dark_until = 0.0
        self._dropped_first: dict[str, set[int]] = {"down": set(), "up": set()}
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        #: called with (direction, datagram) for every datagram received (on the proxy's thread), e.g. to check
        #: what the bridge sends
        self.tap: Callable[[str, bytes], None] | None = None

    # -- control -----------------------------------------------------------------------------------------
    def start(self) -> FaultProxy:
        self._thread = threading.Thread(target=self.run, name="fault-proxy", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        for s in (self.vehicle_side, self.bridge_side):
            s.close()

    def blackout(self, seconds: float) -> None:
        """Drop everything, both ways, for ``seconds`` from now (also what is queued for later)."""
        with self._lock:
            self._dark_until = time.monotonic() + float(seconds)

    def set_faults(self, direction: str, faults: Faults) -> None:
        with self._lock:
            self.faults[direction] = faults

    def report(self) -> dict[str, dict[str, int]]:
        return {d: dict(vars(c)) for d, c in self.counts.items()}

    # -- the loop ----------------------------------------------------------------------------------------
    def _take(self, direction: str, data: bytes, now: float) -> None:
        c = self.counts[direction]
        c.received += 1
        if self.tap is not None:
            self.tap(direction, data)
        with self._lock:
            f = self.faults[direction]
            dark = now < self._dark_until
        if dark:
            c.blacked_out += 1
            return
        if f.drop_first:
            mid = _msgid(data)
            seen = self._dropped_first[direction]
            if mid in f.drop_first and mid not in seen:
                seen.add(mid)
                c.lost += 1
                return
        rng = self.rng
        if f.loss and rng.random() < f.loss:
            c.lost += 1
            return
        copies = 2 if f.duplicate and rng.random() < f.duplicate else 1
        c.duplicated += copies - 1
        for _ in range(copies):
            t = now + f.delay + (rng.uniform(0.0, f.jitter) if f.jitter else 0.0)
            if f.reorder and rng.random() < f.reorder:
                t += f.reorder_gap
                c.reordered += 1
            self._order += 1
            heapq.heappush(self._queue, (t, self._order, direction, data))

    def _release(self, now: float) -> None:
        q = self._queue
        with self._lock:
            dark = now < self._dark_until
        while q and q[0][0] <= now:
            _, _, direction, data = heapq.heappop(q)
            c = self.counts[direction]
            if dark:
                c.blacked_out += 1
                continue
            try:
                if direction == "down":
                    self.bridge_side.sendto(data, self.bridge)
                elif self.autopilot is not None:
                    self.vehicle_side.sendto(data, self.autopilot)
                c.forwarded += 1
            except OSError:
                pass  # nobody listening there (yet)

    def run(self) -> None:
        socks = [self.vehicle_side, self.bridge_side]
        while not self._stop.is_set():
            now = time.monotonic()
            wait = 0.05 if not self._queue else max(0.0, min(0.05, self._queue[0][0] - now))
            try:
                ready, _, _ = select.select(socks, [], [], wait)
            except (OSError, ValueError):
                return  # closed under us by stop()
            now = time.monotonic()
            for s in ready:
                direction = "down" if s is self.vehicle_side else "up"
                for _ in range(256):
                    try:
                        data, addr = s.recvfrom(65535)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        break  # ICMP port unreachable for an earlier send
                    if self.autopilot is None and direction == "down":
                        self.autopilot = addr
                    self._take(direction, data, now)
            self._release(time.monotonic())


def _faults(args: argparse.Namespace, prefix: str) -> Faults:
    g = vars(args)
    return Faults(
        loss=g[f"{prefix}_loss"], delay=g[f"{prefix}_delay"], jitter=g[f"{prefix}_jitter"],
        duplicate=g[f"{prefix}_duplicate"], reorder=g[f"{prefix}_reorder"],
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tiltlink.experiments.fault_proxy", description=__doc__.split("\n")[0])
    ap.add_argument("--autopilot", default="127.0.0.1:14580", help="HOST:PORT the autopilot is bound to")
    ap.add_argument("--bridge-port", type=int, default=14540, help="UDP port the bridge listens on")
    ap.add_argument("--vehicle-port", type=int, default=14541, help="UDP port to bind for the autopilot's --peer")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--blackout-at", type=float, default=0.0, help="black out this many s after the start (0: no)")
    ap.add_argument("--blackout", type=float, default=0.0, help="blackout duration [s]")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after this many s (0: on SIGINT/SIGTERM)")
    for d in ("down", "up"):
        for name in ("loss", "delay", "jitter", "duplicate", "reorder"):
            ap.add_argument(f"--{d}-{name}", type=float, default=0.0)
    args = ap.parse_args(argv)
    host, _, port = args.autopilot.rpartition(":")
    proxy = FaultProxy((host, int(port)), args.bridge_port, args.vehicle_port, _faults(args, "down"),
                       _faults(args, "up"), args.seed).start()  # fmt: skip
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    print(f"fault proxy: vehicle side port={proxy.vehicle_port}, bridge side port={proxy.bridge_side_port}",
          file=sys.stderr, flush=True)  # fmt: skip
    t0 = time.monotonic()
    blacked = False
    while not stop.wait(0.01):
        t = time.monotonic() - t0
        if args.blackout_at and not blacked and t >= args.blackout_at:
            proxy.blackout(args.blackout)
            blacked = True
        if args.duration and t >= args.duration:
            break
    proxy.stop()
    print(f"fault proxy: {proxy.report()}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
