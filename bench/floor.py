"""The floor of a control loop on this machine: the CPU per cycle of a loop that does nothing but what every
real-time bridge cycle must, in Python and in C. ``python -m bench.floor`` prints one JSON object.

    python -m bench.floor [--rates 250,1000] [--seconds 3] [--repeat 3]

Per control rate, the CPU time per cycle [us] of the loop's own process (its peer is a child process) for:

- ``python_sleep``: sleep to the next deadline (``time.sleep``, as the links' ``sleep_and_drain``), nothing else;
- ``python_loop``: that, then drain the UDP socket as the links do (``recvmsg`` with the kernel's receive stamp,
  until it would block; one ``struct.unpack`` per datagram) and send one 60-byte datagram back. The peer sends
  one 60-byte datagram per period, as an autopilot's telemetry would;
- ``c_sleep`` / ``c_loop``: the same two loops in C (``bench/floor.c``, built with ``cc -O2`` into a temporary
  directory; left out when there is no C compiler).

``python_loop`` is the least CPU a cycle of any bridge written in CPython can cost here: one wake-up, one read,
one send, no decoding, no control law, no log. ``bench.cpu`` prints it beside the bridge's own figure.
Medians of ``--repeat`` runs, alternated; the load average (``os.getloadavg``) before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from tiltlink.link.arrival import ANC_SPACE, enable_rx_stamps

C_SOURCE = Path(__file__).with_name("floor.c")
DATAGRAM = bytes(60)
_ITEMS = struct.Struct("<15f")  # 60 bytes: a datagram's fields, unpacked as the links unpack a payload


def _peer(address: tuple[str, int], period: float, seconds: float) -> None:
    """The autopilot's side (in a forked child): one datagram per period for ``seconds``, answers drained."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    t = time.monotonic()
    end = t + seconds
    while t < end:
        t += period
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        sock.sendto(DATAGRAM, address)
        try:
            while True:
                sock.recv(2048)
        except BlockingIOError:
            pass


def python_loop(rate: float, seconds: float, sleep_only: bool = False) -> float:
    """CPU time per cycle [us] of the Python floor loop at ``rate`` [Hz] (module doc)."""
    period = 1.0 / rate
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    enable_rx_stamps(sock)
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        try:
            _peer(sock.getsockname(), period, seconds + 0.5)
        finally:
            os._exit(0)
    peer: tuple[str, int] | None = None
    recvmsg, unpack, sleep, clock = sock.recvmsg, _ITEMS.unpack, time.sleep, time.monotonic
    cycles = int(rate * seconds)
    try:
        t = clock()
        cpu0 = time.process_time()
        for _ in range(cycles):
            t += period
            delay = t - clock()
            if delay > 0:
                sleep(delay)
            if sleep_only:
                continue
            try:
                while True:
                    data, _anc, _flags, peer = recvmsg(65535, ANC_SPACE)
                    unpack(data)
            except BlockingIOError:
                pass
            if peer is not None:
                sock.sendto(DATAGRAM, peer)
        return 1e6 * (time.process_time() - cpu0) / cycles
    finally:
        os.waitpid(pid, 0)
        sock.close()


def build_c(directory: Path) -> Path | None:
    """``bench/floor.c`` built with ``cc -O2`` in ``directory``; None without a C compiler (or if it fails)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None
    exe = directory / "floor"
    done = subprocess.run([cc, "-O2", "-o", str(exe), str(C_SOURCE)], capture_output=True, text=True)
    return exe if done.returncode == 0 else None


def c_loop(exe: Path, rate: float, seconds: float, sleep_only: bool = False) -> float:
    """CPU time per cycle [us] of the C floor loop."""
    out = subprocess.run([str(exe), f"{rate:g}", f"{seconds:g}", "1" if sleep_only else "0"],
                         capture_output=True, text=True, check=True)  # fmt: skip
    return float(out.stdout.strip())


def measure(rates: list[float], seconds: float, repeat: int) -> dict[str, Any]:
    """The floor per rate: medians of ``repeat`` alternated runs of each loop (module doc)."""
    load_before = os.getloadavg()[0]
    result: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="tiltlink-floor-") as tmp:
        exe = build_c(Path(tmp))
        for rate in rates:
            runs: dict[str, list[float]] = {}
            for _ in range(repeat):
                runs.setdefault("python_sleep", []).append(python_loop(rate, seconds, sleep_only=True))
                runs.setdefault("python_loop", []).append(python_loop(rate, seconds))
                if exe is not None:
                    runs.setdefault("c_sleep", []).append(c_loop(exe, rate, seconds, sleep_only=True))
                    runs.setdefault("c_loop", []).append(c_loop(exe, rate, seconds))
            result[f"{rate:g}"] = {k: round(statistics.median(v), 1) for k, v in runs.items()}
    result["load_before"] = round(load_before, 2)
    result["load_after"] = round(os.getloadavg()[0], 2)
    result["unit"] = "us CPU per cycle"
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.floor", description=__doc__.split("\n\n")[0])
    ap.add_argument("--rates", default="250,1000", help="control rates [Hz], comma-separated")
    ap.add_argument("--seconds", type=float, default=3.0, help="length of each run [s]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per loop and rate (the median counts)")
    args = ap.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",") if r.strip()]
    if not rates or any(r <= 0 for r in rates) or args.seconds <= 0 or args.repeat < 1:
        ap.error("rates and --seconds must be positive, --repeat at least 1")
    print(json.dumps(measure(rates, args.seconds, args.repeat)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
