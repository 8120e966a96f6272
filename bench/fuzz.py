"""``python -m bench.fuzz``: a bounded fuzz run at the bridge's port and the SITL autopilot's port mid-flight.

A real-time hover of ``tiltlink run --output rates`` against ``python -m sitl autopilot`` through the (fault-free)
UDP proxy, which checks every set point the bridge sends (SET_ATTITUDE_TARGET: finite, thrust in [0, 1], body
rates within --max-rate). Once it flies, a fuzzer sends ``--frames`` frames (several per datagram) from its own
address to each of the two ports, paced over ``--seconds``: random bytes, truncated and oversized frames, bad CRCs,
unknown message ids, MAVLink 1, foreign system ids, and frames claiming the vehicle's system id (spoofed source)
with NaN and 1e30 fields. To the SITL, frames addressed to system 1 carry only NaN (it obeys any sender, as PX4
v1.14 does; with ``--signing`` both sides have a key and system 1 gets real commands, unsigned, forged and replayed).
``--sitl-alone`` (with ``--signing``) floods the keyed SITL without a flight, so that every frame meets a live
process however loaded the machine (a flood there ends the flight early: exit 6, see docs/reliability.md#floods).
Prints one JSON object: frames sent, both processes' exits (a crash is a non-zero exit or a traceback),
set points checked and bad, the bridge's final error and ignored-message count, the SITL's own counters.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import random
import secrets
import socket
import struct
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from pymavlink.generator.mavcrc import x25crc

from tiltlink.experiments.faulty_flight import faulty_flight
from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.signing import Signing, wall_timestamp

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "hummingbird.toml"
MAX_RATE = 30.0  # [rad/s] tiltlink run's default --max-rate
SAT_ID = mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET


def _v2(mav: Any, msg: Any) -> bytes:
    buf = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) & 0xFF
    return buf


def _v1(sysid: int, msg_id: int, payload: bytes, extra: int) -> bytes:
    hdr = bytes((0xFE, len(payload), 0, sysid, 1, msg_id))
    crc = x25crc(hdr[1:] + payload)
    crc.accumulate(bytes((extra,)))
    return hdr + payload + struct.pack("<H", crc.crc)


def _weird(rng: random.Random) -> float:
    return rng.choice((math.nan, 1e30, -1e30, math.inf, 0.0, 1.0))


def _commands_to_sitl(rng: random.Random) -> list[Any]:
    """What a signing key must keep out: finite, obeyable commands and set points for system 1."""
    return [
        mavlink.MAVLink_command_long_message(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0),  # force disarm
        mavlink.MAVLink_command_long_message(1, 1, 185, 0, 1, 0, 0, 0, 0, 0, 0),  # flight termination
        mavlink.MAVLink_command_long_message(1, 1, 21, 0, 0, 0, 0, 0, 0, 0, 0),  # land
        mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 4, 0, 0, 0, 0, 0),  # DO_SET_MODE (PX4 HOLD)
        mavlink.MAVLink_set_attitude_target_message(rng.getrandbits(32), 1, 1, 0x80, [1.0, 0, 0, 0],
                                                    rng.uniform(-30, 30), rng.uniform(-30, 30), 0.0, 0.0),
    ]  # fmt: skip


def make_pool(rng: random.Random, to_sitl: bool, n: int = 4000, signing: bool = False) -> list[list[bytes]]:
    """``n`` datagrams' worth of fuzzed frames (lists of frames), for the bridge's port or the SITL's.

    ``signing`` (both sides have a key, the fuzzer not): frames for system 1 are real commands (force disarm,
    flight termination, land, a mode change, finite set points with 0 thrust), unsigned or ``forged`` (signed with
    a key of its own)."""
    foreign = [new_parser(s, 1) for s in (2, 42, 200, 255)]
    vehicle = new_parser(1, 1)  # claims the vehicle's system id (the bridge's lock must keep it out)
    forger = Signing(rng.randbytes(32), wall_timestamp(time.time()))
    pool: list[list[bytes]] = []
    kinds = ("random", "truncated", "oversized", "bad_crc", "unknown_id", "mavlink1", "foreign", "spoofed")
    if signing:
        kinds = (*kinds, "forged", "forged")
    for _ in range(n):
        frames = []
        for _ in range(rng.randint(1, 10)):
            kind = rng.choice(kinds)
            w = lambda: _weird(rng)  # noqa: E731
            tgt = rng.randint(2, 255) if to_sitl else 1
            if kind == "random":
                frames.append(rng.randbytes(rng.randint(1, 300)))
                continue
            src = vehicle if kind in ("spoofed", "forged") else rng.choice(foreign)
            msgs = [
                mavlink.MAVLink_attitude_quaternion_message(rng.getrandbits(32), w(), w(), w(), w(), w(), w(), w()),
                mavlink.MAVLink_local_position_ned_message(rng.getrandbits(32), w(), w(), w(), w(), w(), w()),
                mavlink.MAVLink_heartbeat_message(2, 12, rng.choice((1, 129)), rng.getrandbits(32), 3, 3),
                mavlink.MAVLink_command_long_message(
                    tgt, 1, rng.choice((400, 176, 511, 21, 20)), 0, w(), w(), w(), w(), w(), w(), w()
                ),
                mavlink.MAVLink_set_attitude_target_message(
                    rng.getrandbits(32), tgt, 1, 0, [w()] * 4, w(), w(), w(), w()
                ),
                mavlink.MAVLink_timesync_message(rng.getrandbits(63), rng.getrandbits(63)),
            ]
            if to_sitl and kind in ("spoofed", "forged") and signing:
                msgs = _commands_to_sitl(rng)
            elif to_sitl and kind == "spoofed":  # system 1 addressed: NaN only (the SITL obeys any sender)
                msgs = [mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, [math.nan] * 4, math.nan, math.nan,
                                                                    math.nan, math.nan)]  # fmt: skip
            frame = _v2(src, rng.choice(msgs))
            if kind == "forged":
                frame = forger.sign_packed(frame, wall_timestamp(time.time()))
            if kind == "truncated":
                frame = frame[: rng.randint(1, len(frame) - 1)]
            elif kind == "oversized":
                frame = bytes((0xFD, 255)) + frame[2:] + rng.randbytes(rng.randint(50, 400))
            elif kind == "bad_crc":
                frame = frame[:-2] + bytes((frame[-2] ^ 0x5A, frame[-1]))
            elif kind == "unknown_id":
                frame = frame[:7] + struct.pack("<I", rng.randint(20000, 0xFFFFFF))[:3] + frame[10:]
            elif kind == "mavlink1":
                payload = struct.pack("<IBBBBB", rng.getrandbits(32), 2, 12, rng.choice((1, 129)), 3, 3)
                frame = _v1(rng.choice((1, 42)), 0, payload, 50)  # a HEARTBEAT, v1
            frames.append(frame)
        pool.append(frames)
    return pool


class Fuzzer:
    """Sends ``frames`` fuzzed frames to each port over ``seconds`` from a child process of its own (so that it
    does not take the proxy's time in this one), started by ``__call__``; ``stop()`` ends it by its PID."""

    def __init__(
        self,
        frames: int,
        seconds: float,
        seed: int,
        signing: bool = False,
        targets: tuple[str, ...] = ("bridge", "sitl"),
    ) -> None:
        self.frames, self.seconds, self.seed = frames, seconds, seed
        self.targets = targets
        rng = random.Random(seed)
        self.pools = {  # made before the flight
            "bridge": make_pool(rng, False, signing=signing),
            "sitl": make_pool(rng, True, signing=signing),
        }
        #: correctly signed frames seen on the wire before the fuzzing starts, replayed from the fuzzer's address
        #: (to the bridge what the SITL sent, to the SITL what the bridge sent): filled by ``SetpointCheck``
        self.captured: dict[str, list[bytes]] = {"bridge": [], "sitl": []}
        self.result: Any = multiprocessing.get_context("fork").Queue()
        self.proc: multiprocessing.process.BaseProcess | None = None
        self.sent = {"bridge": 0, "sitl": 0}
        self.datagrams = 0

    def __call__(self, bridge_port: int, sitl_port: int) -> None:
        rng = random.Random(self.seed + 2)
        for name, frames in self.captured.items():  # replays mixed into one datagram in ten
            if frames:
                pool = self.pools[name]
                for i in range(0, len(pool), 10):
                    pool[i] = [*pool[i], rng.choice(frames)]
        self.proc = multiprocessing.get_context("fork").Process(target=self._send, args=(bridge_port, sitl_port))
        self.proc.start()

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.join(self.seconds + 30.0)
            if self.proc.is_alive():
                self.proc.kill()
                self.proc.join(3.0)
            elif not self.result.empty():
                self.sent, self.datagrams = self.result.get()

    def _send(self, bridge_port: int, sitl_port: int) -> None:
        rng = random.Random(self.seed + 1)
        pools = self.pools
        ports = {"bridge": bridge_port, "sitl": sitl_port}
        per = sum(len(d) for d in pools["bridge"]) / len(pools["bridge"])
        batches = int(self.frames / per / 100) + 1  # 100 datagrams per port per batch (paced by these)
        period = self.seconds / batches
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            t0 = time.monotonic()
            b = 0
            while True:
                for name in ("bridge", "sitl"):
                    if name not in self.targets:
                        self.sent[name] = self.frames  # not fuzzed: counts as done, reported as 0 below
                        continue
                    if self.sent[name] >= self.frames:
                        continue
                    for _ in range(100):
                        frames = rng.choice(pools[name])
                        try:
                            s.sendto(b"".join(frames), ("127.0.0.1", ports[name]))
                        except OSError:
                            pass
                        self.sent[name] += len(frames)
                        self.datagrams += 1
                if all(v >= self.frames for v in self.sent.values()):
                    break
                b += 1
                delay = t0 + min(b, batches) * period - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
        self.result.put(({k: (v if k in self.targets else 0) for k, v in self.sent.items()}, self.datagrams))


class SetpointCheck:
    """Checks every SET_ATTITUDE_TARGET the bridge sends (the proxy's "up" datagrams)."""

    def __init__(self, capture: dict[str, list[bytes]] | None = None) -> None:
        self.parser = new_parser(0, 0)
        self.checked = 0
        self.bad = 0
        self.first_bad: str | None = None
        self.frames = {"up": 0, "down": 0}  # valid frames the bridge sent ("up") and the SITL sent ("down")
        self.capture = capture  # Fuzzer.captured: keep up to 200 signed frames each way for replays

    def __call__(self, direction: str, data: bytes) -> None:
        if direction != "up" and self.capture is None:
            return  # without signing only the set points are looked at (keeps the proxy's thread light)
        try:
            msgs = [m for m in self.parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
        except Exception:
            msgs = []
        self.frames[direction] = self.frames.get(direction, 0) + len(msgs)
        if self.capture is not None:
            dest = self.capture["sitl" if direction == "up" else "bridge"]
            if len(dest) < 200:
                dest.extend(b for b in (bytes(m.get_msgbuf()) for m in msgs) if b[0] == 0xFD and b[2] & 1)
        if direction != "up":
            return
        for m in msgs:
            if m.get_msgId() != SAT_ID:
                continue
            self.checked += 1
            nums = [*m.q, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust]
            rates = (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate)
            ok = all(math.isfinite(x) for x in nums) and 0.0 <= m.thrust <= 1.0
            ok = ok and all(abs(r) <= MAX_RATE + 1e-3 for r in rates)
            if not ok:
                self.bad += 1
                self.first_bad = self.first_bad or str(m)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.fuzz", description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=1_000_000, help="frames to each port")
    ap.add_argument("--seconds", type=float, default=90.0, help="spread over this long (paced)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--signing",
        action="store_true",
        help="both sides with --signing-key (a fresh key); the fuzzer adds forged and replayed frames and real "
        "commands to system 1, and counts the foreign frames either side accepted",
    )
    ap.add_argument("--only", choices=("bridge", "sitl"), help="fuzz one port only (which side a flood hurts)")
    ap.add_argument(
        "--max-age",
        type=float,
        default=None,
        metavar="S",
        help="the bridge's --max-age (default its own, 0.05 s): on a loaded machine a flood delays telemetry past it "
        "and the flight ends with exit 6 long before the frames are all sent",
    )
    ap.add_argument(
        "--sitl-alone",
        action="store_true",
        help="with --signing: flood the SITL autopilot alone (no flight), so that every frame meets a live process",
    )
    args = ap.parse_args(argv)
    if args.sitl_alone:
        if not args.signing:
            ap.error("--sitl-alone tests signing: add --signing")
        res = sitl_alone(args.frames, args.seconds, args.seed)
        print(json.dumps(res))
        ok = res["crashes"] == 0 and res["foreign_commands_obeyed"] == 0 and res["genuine_command_answered"] == 1
        return 0 if ok and res["armed_heartbeats"] == 0 and res["sitl_frames_badly_signed"] == 0 else 1
    targets = (args.only,) if args.only else ("bridge", "sitl")
    fuzz = Fuzzer(args.frames, args.seconds, args.seed, signing=args.signing, targets=targets)
    check = SetpointCheck(fuzz.captured if args.signing else None)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        extra: list[str] = []
        bridge_extra = [] if args.max_age is None else ["--max-age", f"{args.max_age:g}"]
        if args.signing:
            key = Path(tmp) / "key.txt"
            key.write_text(secrets.token_hex(32) + "\n")  # not from the seed: the fuzzer's forger draws from that
            extra = ["--signing-key", str(key)]
        r = faulty_flight(hover=args.seconds + 5.0, tap=check, during=fuzz, timeout=args.seconds + 90.0,
                          bridge_args=[*extra, *bridge_extra], sitl_args=extra)  # fmt: skip
    fuzz.stop()
    crashed = [name for name, lines in (("bridge", r.stderr), ("sitl", r.sitl)) if any("Traceback" in x for x in lines)]
    counted = next((x for x in reversed(r.sitl) if x.startswith("sitl autopilot: counted")), "")
    out = {
        "frames_sent": fuzz.sent,
        "datagrams_sent": fuzz.datagrams,
        "bridge_exit": r.code,
        "crashes": len(crashed) + (r.code not in (0, 4, 5, 6)),
        "setpoints_checked": check.checked,
        "setpoints_bad": check.bad,
        "first_bad_setpoint": check.first_bad,
        "bridge_error": next((x for x in reversed(r.stderr) if "error:" in x), None),
        "bridge_final_err_m": r.summary.get("final_pos_err_m"),
        "bridge_ignored_messages": r.summary.get("ignored_messages"),
        "bridge_late_fraction": r.summary.get("late_fraction"),
        "bridge_held_cycles": r.summary.get("held_cycles"),
        "sitl_counted": counted.removeprefix("sitl autopilot: counted "),
        "wall_s": round(time.monotonic() - t0, 1),
    }
    if args.signing:
        out["signing"] = signing_report(r.summary, r.sitl, check.frames, fuzz.captured)
    print(json.dumps(out))
    obeyed = out.get("signing", {}).get("foreign_commands_obeyed", 0)
    return 0 if out["crashes"] == 0 and check.bad == 0 and obeyed == 0 else 1


def sitl_alone(frames: int, seconds: float, seed: int) -> dict[str, Any]:
    """``--sitl-alone``: ``frames`` fuzzed frames (with real commands to system 1, unsigned, forged and replays)
    at ``python -m sitl autopilot --signing-key`` alone, no bridge, so that every frame meets a live SITL however
    loaded the machine. One correctly signed REQUEST_MESSAGE is sent first (it must be answered) and then replayed
    in the flood; the ground station's socket counts every COMMAND_ACK and armed HEARTBEAT the SITL sends."""
    from tiltlink.experiments.sitl_process import SitlProcess

    key = secrets.token_bytes(32)
    fuzz = Fuzzer(frames, seconds, seed, signing=True, targets=("sitl",))
    gcs = Signing(key, wall_timestamp(time.time()))
    request = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    genuine = gcs.sign_packed(request.pack(new_parser(255, 190)), wall_timestamp(time.time()))
    fuzz.captured["sitl"].append(genuine)
    seen = {"acks": 0, "armed_heartbeats": 0, "frames": 0, "bad_signature": 0}
    with tempfile.TemporaryDirectory() as tmp, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.2)
        path = Path(tmp) / "key.txt"
        path.write_text(key.hex() + "\n")
        sitl = SitlProcess(["autopilot", "--config", str(CONFIG), "--port", "0", "--peer",
                            f"127.0.0.1:{sock.getsockname()[1]}", "--signing-key", str(path)])  # fmt: skip
        check, parser = Signing(key, wall_timestamp(time.time())), new_parser(0, 0)

        def listen(until: float) -> None:
            while time.monotonic() < until:
                try:
                    data = sock.recv(65535)
                except TimeoutError:
                    continue
                for m in parser.parse_buffer(data) or []:
                    if m.get_type() == "BAD_DATA":
                        continue
                    seen["frames"] += 1
                    if check.check(bytes(m.get_msgbuf()), m.get_srcSystem(), m.get_srcComponent()) is not None:
                        seen["bad_signature"] += 1
                    if m.get_type() == "COMMAND_ACK":
                        seen["acks"] += 1
                    elif m.get_type() == "HEARTBEAT" and m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                        seen["armed_heartbeats"] += 1

        t0 = time.monotonic()
        try:
            port = sitl.wait_ready()
            sock.sendto(genuine, ("127.0.0.1", port))
            listen(time.monotonic() + 1.0)
            genuine_answered = seen["acks"]
            fuzz(0, port)
            listen(time.monotonic() + seconds + 2.0)
            fuzz.stop()
            listen(time.monotonic() + 1.0)
        finally:
            code = sitl.stop()
    counted = next((x for x in reversed(sitl.lines) if x.startswith("sitl autopilot: counted")), "")
    accepted = next((x for x in reversed(sitl.lines) if x.startswith("sitl autopilot: signing accepted")), "")
    crashed = any("Traceback" in x for x in sitl.lines) or code != 0
    return {
        "mode": "sitl-alone",
        "frames_sent": fuzz.sent["sitl"],
        "datagrams_sent": fuzz.datagrams,
        "crashes": int(crashed),
        "genuine_command_answered": genuine_answered,
        "foreign_commands_obeyed": seen["acks"] - genuine_answered,
        "armed_heartbeats": seen["armed_heartbeats"],
        "sitl_frames_received": seen["frames"],
        "sitl_frames_badly_signed": seen["bad_signature"],
        "sitl_accepted": int(accepted.split()[4]) if accepted else None,
        "sitl_counted": counted.removeprefix("sitl autopilot: counted "),
        "wall_s": round(time.monotonic() - t0, 1),
    }


def signing_report(
    summary: dict[str, Any], sitl: list[str], frames: dict[str, int], captured: dict[str, list[bytes]]
) -> dict[str, Any]:
    """What each side accepted beyond what its peer sent: a foreign frame obeyed shows as a surplus.

    The SITL's ``signing accepted N frames`` against the bridge's frames the proxy forwarded ("up"), and the
    bridge's accepted count against the SITL's ("down"); the drop counts of both by reason."""
    line = next((x for x in reversed(sitl) if x.startswith("sitl autopilot: signing accepted")), "")
    sitl_accepted = int(line.split()[4]) if line else None
    bridge = summary.get("signing") or {}
    counted = next((x for x in reversed(sitl) if x.startswith("sitl autopilot: counted")), "")
    dropped = {k.removeprefix("dropped by signing: "): int(v) for k, _, v in
               (i.rpartition(": ") for i in counted.removeprefix("sitl autopilot: counted ").split(", "))
               if k.startswith("dropped by signing")}  # fmt: skip
    return {
        "foreign_commands_obeyed": None if sitl_accepted is None else max(0, sitl_accepted - frames["up"]),
        "sitl_accepted": sitl_accepted,
        "bridge_frames_sent": frames["up"],
        "sitl_dropped": dropped,
        "foreign_frames_accepted_by_bridge": max(0, bridge.get("accepted", 0) - frames["down"]),
        "bridge_accepted": bridge.get("accepted"),
        "sitl_frames_sent": frames["down"],
        "bridge_dropped": {k: v for k, v in bridge.items() if k != "accepted"},
        "replayed_frames_in_pool": {k: len(v) for k, v in captured.items()},
    }


if __name__ == "__main__":
    sys.exit(main())
