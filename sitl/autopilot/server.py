"""``python -m sitl autopilot``: the built-in SITL playing PX4 on the offboard (onboard) UDP link.

The UDP shell around :class:`~sitl.autopilot.core.AutopilotCore`: the socket, the peer it learns, the
lockstep and real-time run loops, and the command line (the behaviour is described in sitl.autopilot).
"""

from __future__ import annotations

import argparse
import math
import select
import signal
import socket
import sys
import time
import tomllib
from dataclasses import dataclass
from types import FrameType
from typing import Any

from sitl.autopilot.common import COMPID, SYSID
from sitl.autopilot.config import PROFILES, load_vehicle_with_autopilot, with_overrides
from sitl.autopilot.core import AutopilotCore
from sitl.autopilot.estimation import add_estimator_arguments, attach_estimator
from sitl.px4 import modes as pm
from sitl.px4.land_detector import LAND_DETECTORS
from sitl.realtime_pacer import RealTimePacer
from sitl.serial_line import SerialLine, parse_serial, parse_unplug
from sitl.xrce.entities import PX4_VERSIONS as XRCE_VERSIONS
from sitl.zenoh.faults import FAULTS as ZENOH_FAULTS
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.signing import Signing, SigningKeyError, key_from_file, unreadable_key_file, wall_timestamp
from tiltlink.wire.vehicle_config import ConfigError

__all__ = ["build_parser", "main"]


class _UdpOut:
    """File-like sink for pymavlink's encoder: each write is one datagram to the current peer."""

    def __init__(self, sock: socket.socket, peer: tuple[str, int], signing: Signing | None = None) -> None:
        self.sock = sock
        self.peer = peer
        self.signing = signing  # --signing-key: every frame is signed here, and only signed frames are heard

    def write(self, buf: bytes) -> None:
        if self.signing is not None:
            buf = self.signing.sign_packed(buf, wall_timestamp(time.time()))
        try:
            self.sock.sendto(buf, self.peer)
        except OSError:
            pass  # nobody listening yet (ICMP port unreachable) or a full buffer


@dataclass
class _LinkState:
    """What the receive side keeps between datagrams."""

    lockstep: bool
    last_tick_wall: float
    """time.monotonic() of the last datagram batch that held a setpoint [s]."""
    peer_learned: bool = False
    """Whether replies go to where the first valid message came from (instead of ``--peer``)."""
    stream: bool = False
    """A serial line: bytes, not datagrams (a frame may span reads)."""


@dataclass
class _StopFlag:
    """Set by SIGTERM/SIGINT; ``deadline`` is ``--max-wall`` as a time.monotonic() value."""

    now: bool = False
    deadline: float | None = None

    def stopping(self) -> bool:
        return self.now or (self.deadline is not None and time.monotonic() >= self.deadline)


def _parse_peer(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m sitl autopilot", description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="configs/sih_quadx.toml", help="vehicle file (TOML)")
    ap.add_argument("--profile", choices=PROFILES, default="px4-1.14", help="PX4 version to imitate")
    ap.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    ap.add_argument("--port", type=int, default=14580, help="UDP port to bind (0: a free one; default 14580)")
    ap.add_argument("--peer", type=_parse_peer, default=("127.0.0.1", 14540), help="HOST:PORT to send to")
    ap.add_argument("--lockstep", action="store_true", help="advance one control period per setpoint")
    ap.add_argument("--rate", type=float, default=250.0, help="control rate [Hz] (lockstep period 1/rate)")
    ap.add_argument("--failsafe", choices=[a.value for a in pm.FailsafeAction], help="offboard-loss action")
    ap.add_argument("--of-loss-t", type=float, help="COM_OF_LOSS_T [s] (default 1.0 or [sim.autopilot])")
    ap.add_argument("--airmode", type=int, choices=(0, 1, 2), help="MC_AIRMODE (default 0 or [sim.autopilot])")
    ap.add_argument(
        "--lockstep-idle",
        type=float,
        default=0.0,
        metavar="S",
        help="lockstep: after S wall seconds without a setpoint let the clock run in real time "
        "until the next one, so a client that stops sending meets the offboard-loss failsafe (0: off)",
    )
    ap.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing (as ArduPilot; PX4 v1.14 has none): sign every frame, drop unsigned, MAVLink 1, "
        "forged and replayed ones (FILE: 64 hex digits or a passphrase, SHA-256 as MAVProxy)",
    )
    ap.add_argument(
        "--serial",
        metavar="PATH[:BAUD]",
        help="the link on a serial line instead of UDP (MAVLink, or --link xrce): a device, or pty:LINK (a "
        "pseudo-terminal whose other end is the symlink LINK); output paced at BAUD (default 921600)",
    )
    ap.add_argument("--serial-unplug", metavar="AT:FOR", help="fault, pty only: the line goes away AT s after the "
                    "start and comes back (same LINK) FOR s later")  # fmt: skip
    ap.add_argument("--max-sim-time", type=float, default=0.0, help="exit after this much simulated time [s]")
    ap.add_argument("--max-wall", type=float, default=0.0, help="exit after this many wall seconds (0: never)")
    add_estimator_arguments(ap)
    z = ap.add_argument_group("Zenoh (--link zenoh: PX4's zenoh module, a client of a Zenoh router)")
    z.add_argument(
        "--link", choices=("mavlink", "zenoh", "xrce"), default="mavlink", help="offboard link (default mavlink)"
    )
    z.add_argument("--connect", default="tcp/127.0.0.1:7447", metavar="LOCATOR", help="the router (PX4's default)")
    z.add_argument("--domain", type=int, default=0, help="ZENOH_DOMAIN_ID: the first key segment (default 0)")
    z.add_argument("--sysid", type=int, default=1, help="MAV_SYS_ID for vehicle_command / vehicle_status (1..255)")
    z.add_argument("--retry", type=float, default=5.0, metavar="S", help="seconds between router attempts (PX4: 5)")
    z.add_argument(
        "--fault", action="append", choices=sorted(ZENOH_FAULTS), default=[],
        help="silent-odometry: vehicle_odometry's token declared, no sample (PX4 main's startup race)",
    )  # fmt: skip
    z.add_argument(
        "--angular-velocity", action="store_true", help="also publish vehicle_angular_velocity (not in PX4's list)"
    )
    z.add_argument(
        "--land-detector", choices=LAND_DETECTORS,
        help="landed for the commander: PX4's land detector (default with xrce) or ground contact (zenoh)",
    )  # fmt: skip
    z.add_argument("--distance-sensor", action="store_true", help="a valid distance to the ground (EKF2_RNG_CTRL on)")
    z.add_argument(
        "--batch-size", type=int, metavar="BYTES",
        help="the session's largest batch (transport/link/tx/batch_size; PX4's zenoh-pico: 256; Zenoh's: 65535)",
    )  # fmt: skip
    z.add_argument(
        "--stall-after", type=float, default=0.0, metavar="S",
        help="fault: S wall seconds after arming nothing more reaches the autopilot on /fmu/in (a stalled router)",
    )  # fmt: skip
    x = ap.add_argument_group("XRCE (--link xrce: PX4's uXRCE-DDS client of an agent)")
    x.add_argument("--agent", type=_parse_peer, default=("127.0.0.1", 8888), help="HOST:PORT (default 127.0.0.1:8888)")
    x.add_argument("--px4-version", choices=XRCE_VERSIONS, default="main", help="the PX4 client to play")
    x.add_argument("--instance", type=int, default=0, help="SITL instance: key instance+1, namespace px4_N (N>0)")
    x.add_argument("--namespace", help="PX4_UXRCE_DDS_NS (default px4_<instance>, none for instance 0)")
    x.add_argument(
        "--xrce-seq-start", type=int, default=0, metavar="N",
        help="fault: the best-effort output stream starts at N (e.g. 65530, to wrap at once)",
    )  # fmt: skip
    x.add_argument(
        "--xrce-sync-samples", type=int, default=500, metavar="N",
        help="time sync: good samples before the topics are created (default 500, PX4's: about 6 s at 83 Hz)",
    )  # fmt: skip
    return ap


def _zenoh_args_error(args: argparse.Namespace) -> str | None:
    """Why the Zenoh options do not fit together (None if they do)."""
    if args.fault and args.link != "zenoh":
        return "--fault needs --link zenoh"
    if args.link == "mavlink":
        return "--sysid other than 1 needs --link zenoh or xrce" if args.sysid != 1 else None
    if args.profile != "px4-1.14":
        return f"--link {args.link} imitates PX4 v1.14 and later (no --profile px4-1.13)"
    if args.link == "xrce" and not (0 <= args.instance <= 254 and 0 <= args.xrce_seq_start <= 0xFFFF):
        return "--instance must be 0..254 and --xrce-seq-start 0..65535"
    if args.link == "xrce" and args.xrce_sync_samples < 1:
        return "--xrce-sync-samples must be >= 1"
    if not 1 <= args.sysid <= 255:
        return "--sysid must be 1..255"
    if args.domain < 0:
        return "--domain must be >= 0"
    if not (args.retry > 0 and math.isfinite(args.retry)):
        return "--retry must be > 0"
    if args.batch_size is not None and not 64 <= args.batch_size <= 65535:
        return "--batch-size must be 64..65535"
    return None


def _recv_all(
    sock: socket.socket, parser: mavlink.MAVLink, core: AutopilotCore, out: _UdpOut, state: _LinkState
) -> int:
    """Drain the socket; returns the number of lockstep ticks (setpoints) handled (each already applied)."""
    ticks = 0
    for _ in range(512):
        try:
            data, addr = sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            break
        except OSError:
            break  # e.g. ECONNREFUSED reported for an earlier send
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception as exc:
            core.count("bad data (garbage, truncated or bad CRC)", repr(exc)[:60])
            msgs = []
        if not state.stream:
            if parser.buf_len() > 0:  # a datagram carries whole packets: leftover bytes are a truncated one
                core.count("bad data (garbage, truncated or bad CRC)", f"{parser.buf_len()} trailing bytes")
            _reset_parser(parser)
        signing = out.signing
        for msg in msgs:
            if signing is not None and msg.get_type() != "BAD_DATA":
                why = signing.check(bytes(msg.get_msgbuf()), msg.get_srcSystem(), msg.get_srcComponent())
                if why is not None:
                    core.count(f"dropped by signing: {why}", msg.get_type())
                    continue
            if msg.get_type() not in ("BAD_DATA",) and not state.peer_learned:
                out.peer = addr
                state.peer_learned = True
            if core.handle(msg):
                ticks += 1
                if state.lockstep:
                    core.tick()
    return ticks


def _reset_parser(parser: mavlink.MAVLink) -> None:
    """Forget any partial packet (each UDP datagram is parsed on its own)."""
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = mavlink.HEADER_LEN_V1 + 2
    parser.have_prefix_error = False


def main(argv: list[str]) -> int:
    """CLI entry; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        params, config = load_vehicle_with_autopilot(args.config)
    except (ConfigError, OSError, tomllib.TOMLDecodeError) as exc:
        print(f"sitl autopilot: {exc}", file=sys.stderr)
        return 2
    if args.failsafe or args.of_loss_t is not None or args.airmode is not None:
        config = with_overrides(
            config, failsafe=args.failsafe, offboard_loss_timeout=args.of_loss_t, airmode=args.airmode
        )
    if not (args.rate > 0 and math.isfinite(args.rate)):
        print("sitl autopilot: --rate must be > 0", file=sys.stderr)
        return 2
    if not (args.truth_rate > 0 and math.isfinite(args.truth_rate)):
        print("sitl autopilot: --truth-rate must be > 0", file=sys.stderr)
        return 2
    if args.truth_log is not None:
        try:
            open(args.truth_log, "w").close()  # fail here, before any link, if it cannot be written
        except OSError as exc:
            print(f"sitl autopilot: cannot write --truth-log {args.truth_log}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    problem = _zenoh_args_error(args)
    if problem:
        print(f"sitl autopilot: {problem}", file=sys.stderr)
        return 2
    signing = None
    if args.signing_key is not None:
        if args.link != "mavlink":
            print(f"sitl autopilot: --signing-key signs MAVLink (not --link {args.link})", file=sys.stderr)
            return 2
        try:
            with open(args.signing_key, "rb") as f:
                key = key_from_file(f.read(), args.signing_key)
        except OSError as exc:
            print(f"sitl autopilot: {unreadable_key_file(args.signing_key, exc)}", file=sys.stderr)
            return 2
        except SigningKeyError as exc:
            print(f"sitl autopilot: {exc}", file=sys.stderr)
            return 2
        signing = Signing(key, wall_timestamp(time.time()))
    if args.link == "zenoh":
        from sitl.zenoh.bridge import run as run_zenoh  # only this link needs the zenoh package

        return run_zenoh(args, params, config)
    line = None
    if args.serial and args.link == "zenoh":
        print("sitl autopilot: --serial carries MAVLink or --link xrce, not zenoh", file=sys.stderr)
        return 2
    if args.serial:
        try:
            path, baud = parse_serial(args.serial)
            line = SerialLine(path, baud, parse_unplug(args.serial_unplug) if args.serial_unplug else None)
        except (ValueError, OSError) as exc:
            print(f"sitl autopilot: --serial {args.serial}: {exc}", file=sys.stderr)
            return 2
    elif args.serial_unplug:
        print("sitl autopilot: --serial-unplug needs --serial pty:LINK", file=sys.stderr)
        return 2
    if args.link == "xrce":
        from sitl.xrce.role import run as run_xrce

        return run_xrce(args, params, config, line)
    sock: Any
    if line is not None:
        sock = line
    else:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((args.host, args.port))
        except OSError as exc:
            print(f"sitl autopilot: cannot bind {args.host}:{args.port}: {exc}", file=sys.stderr)
            return 2
        sock.setblocking(False)
    out = _UdpOut(sock, args.peer, signing)
    mav = mavlink.MAVLink(out, srcSystem=SYSID, srcComponent=COMPID)
    parser = mavlink.MAVLink(None, srcSystem=0, srcComponent=0)
    parser.robust_parsing = True
    core = AutopilotCore(params, mav, args.profile, config, args.rate)
    truth_log = attach_estimator(core, args)
    stop = _StopFlag()

    def _stop(_signum: int, _frame: FrameType | None) -> None:
        stop.now = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    where = f"serial={line.name}:{line.baud}" if line is not None else f"port={sock.getsockname()[1]}"
    print(
        f"sitl autopilot ready {where} peer={args.peer[0]}:{args.peer[1]} profile={args.profile} "
        f"vehicle={params.name} {'lockstep' if args.lockstep else 'realtime'}{' signed' if signing else ''}",
        file=sys.stderr,
        flush=True,
    )
    state = _LinkState(lockstep=args.lockstep, last_tick_wall=time.monotonic(), stream=line is not None)
    if args.max_wall > 0:
        stop.deadline = time.monotonic() + args.max_wall
    core.telemetry.step_period = core.control_period if args.lockstep else 0.0
    core.telemetry.start()
    try:
        if args.lockstep:
            _run_lockstep(sock, parser, core, out, state, stop, args.max_sim_time, args.lockstep_idle)
        else:
            _run_realtime(sock, parser, core, out, state, stop, args.max_sim_time)
    finally:
        sock.close()
        if truth_log is not None:
            truth_log.close()
        if core.counters:
            summary = ", ".join(f"{k}: {v}" for k, v in sorted(core.counters.items()))
            print(f"sitl autopilot: counted {summary}", file=sys.stderr, flush=True)
        if line is not None and line.dropped_frames:
            print(f"sitl autopilot: serial: {line.dropped_frames} frames dropped (the line at {line.baud} baud was "
                  "full)", file=sys.stderr, flush=True)  # fmt: skip
        if signing is not None:
            print(f"sitl autopilot: signing accepted {signing.accepted} frames", file=sys.stderr, flush=True)
    return 0


def _run_lockstep(
    sock: socket.socket,
    parser: mavlink.MAVLink,
    core: AutopilotCore,
    out: _UdpOut,
    state: _LinkState,
    stop: _StopFlag,
    max_sim_time: float,
    idle: float,
) -> None:
    dt = core.dt
    telemetry = core.telemetry
    free_since: tuple[float, float] | None = None  # (wall, sim) when the clock started running on its own
    while not stop.stopping():
        if max_sim_time > 0 and core.t >= max_sim_time:
            return
        now = time.monotonic()
        wait = max(0.0, 1.0 - (now - telemetry.last_heartbeat_wall))
        if free_since is not None:
            wait = min(wait, dt)
        elif idle > 0:
            wait = min(wait, max(0.0, state.last_tick_wall + idle - now))
        try:
            ready, _, _ = select.select([sock], [], [], min(wait, 0.2))
        except InterruptedError:
            continue
        if ready and _recv_all(sock, parser, core, out, state) > 0:
            state.last_tick_wall = time.monotonic()
            free_since = None
        now = time.monotonic()
        if idle > 0 and now - state.last_tick_wall >= idle:
            if free_since is None:
                free_since = (now, core.t)
            due = free_since[1] + (now - free_since[0])
            budget = 0
            while core.t + 0.5 * dt <= due and budget < 50:
                core.step()
                budget += 1
        if time.monotonic() - telemetry.last_heartbeat_wall >= 1.0:
            telemetry.send_heartbeat()  # the clock may stand still: keep the link visibly alive


def _run_realtime(
    sock: socket.socket,
    parser: mavlink.MAVLink,
    core: AutopilotCore,
    out: _UdpOut,
    state: _LinkState,
    stop: _StopFlag,
    max_sim_time: float,
) -> None:
    dt = core.dt
    pacer = RealTimePacer(core)
    while not stop.stopping():
        if max_sim_time > 0 and core.t >= max_sim_time:
            return
        pacer.catch_up()
        timeout = pacer.wait()
        try:
            ready, _, _ = select.select([sock], [], [], min(timeout, dt))
        except InterruptedError:
            continue
        if ready:
            _recv_all(sock, parser, core, out, state)
