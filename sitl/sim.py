"""``python -m sitl sim``: the simulator role of PX4's HIL protocol on TCP 4560 (like jMAVSim and Gazebo).

The autopilot (PX4, or tiltlink's bridge in ``motors`` mode) connects as a TCP client. The simulator speaks
first (HIL_SENSOR, HIL_STATE_QUATERNION, HEARTBEAT); each HIL_ACTUATOR_CONTROLS (motors 0..1, mapped to
thrust by the vehicle's thrust curve) then advances the physics by exactly one control period (1/--rate) in
lockstep, and the simulator answers with the next HIL_SENSOR + HIL_STATE_QUATERNION. HEARTBEAT goes out at
1 Hz of simulated time. With ``--realtime`` the physics is paced by the wall clock (x ``--speed``), holding the
last command.

Bad input is never fatal: garbage bytes, corrupt or truncated packets, unknown messages, NaN/inf or out-of-range
motor commands (NaN and values <= 0: rotor stopped; > 1 and +inf: full thrust) and messages from a system id
other than the autopilot's are each reported once on stderr, counted, and summarized at exit.

Exit codes: 0 normal end (client gone, --duration reached, SIGTERM/Ctrl-C, --max-wall), 2 usage or config
error or the port is taken.
"""

from __future__ import annotations

import argparse
import errno
import math
import select
import signal
import socket
import sys
import threading
import time
from collections import Counter
from types import FrameType

from sitl import hil
from sitl.config import VehicleParams, load_vehicle
from sitl.dynamics import Vehicle
from sitl.hil_link import HilLink
from tiltlink.wire.mavlink import Outbox, mavlink
from tiltlink.wire.vehicle_config import ConfigError

__all__ = ["Issues", "SimServer", "main"]

PREFIX = "sitl sim"
LOCKSTEP_SPIN = 0.001
"""[s] lockstep: poll for the autopilot's answer this long before sleeping in select() (see HilLink.receive)."""
REALTIME_SPIN = 0.0005
"""[s] real time: after sending a step, poll this long (at most until the next step) before select()."""
HIL_STATE_ID = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION


def _say(text: str) -> None:
    print(f"{PREFIX}: {text}", file=sys.stderr, flush=True)


class Issues:
    """Counts each kind of bad input; reports the first of each kind on stderr."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def add(self, kind: str, detail: str, n: int = 1) -> None:
        if n <= 0:
            return
        if kind not in self.counts:
            _say(f"{kind}: {detail} (further ones are counted, summary at exit)")
        self.counts[kind] += n

    def summary(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in sorted(self.counts.items()))


class _Stop(Exception):
    """Raised inside the loop by the signal handler's flag check."""


class SimServer:
    """One simulated vehicle served over TCP to one autopilot client at a time."""

    def __init__(self, params: VehicleParams, args: argparse.Namespace) -> None:
        self.params = params
        self.args = args
        self.period_us = round(1e6 / args.rate)
        self.period = self.period_us * 1e-6
        self.stop_reason: str | None = None
        self.wall0 = time.monotonic()
        self.issues = Issues()

    # -- lifecycle -----------------------------------------------------------------------------------------
    def request_stop(self, reason: str) -> None:
        self.stop_reason = reason

    def _check_stop(self) -> None:
        if self.stop_reason is None and self.args.max_wall and time.monotonic() - self.wall0 > self.args.max_wall:
            self.stop_reason = f"--max-wall {self.args.max_wall:g} s reached"
        if self.stop_reason is not None:
            raise _Stop

    def serve(self, listener: socket.socket) -> int:
        self.listener = listener
        try:
            while True:
                conn = self._accept(listener)
                try:
                    self._session(conn)
                finally:
                    conn.close()
                if not self.args.keep_listening or self.stop_reason is not None:
                    break
                _say("waiting for the next client")
        except _Stop:
            pass
        finally:
            listener.close()
            if self.stop_reason:
                _say(f"stopping: {self.stop_reason}")
            if self.issues.counts:
                _say(f"bad input summary: {self.issues.summary()}")
        return 0

    def _accept(self, listener: socket.socket) -> socket.socket:
        while True:
            self._check_stop()
            ready, _, _ = select.select([listener], [], [], 0.1)
            if ready:
                conn, addr = listener.accept()
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                conn.setblocking(False)  # reads wait in select(); writes: HilLink.send (timeout SEND_TIMEOUT)
                _say(f"client connected from {addr[0]}:{addr[1]}")
                return conn

    # -- one client ----------------------------------------------------------------------------------------
    def _session(self, conn: socket.socket) -> None:
        self.link = HilLink(conn, self.listener, self.issues, _say)
        self.vehicle = Vehicle(self.params)
        self.step_count = 0
        self.thrusts: tuple[float, ...] = (0.0,) * self.params.n_rotors
        self.autopilot_sysid: int | None = self.args.autopilot_sysid
        self.state_interval_us = 0  # 0: every step; -1: off
        self.next_state_us = 0
        self.next_heartbeat_us = 0
        self.warned_disarmed = False
        self.out = Outbox()
        self.enc = mavlink.MAVLink(self.out, srcSystem=hil.SIM_SYSTEM_ID, srcComponent=hil.SIM_COMPONENT_ID)
        self.actuator_msgs = 0
        try:
            self._emit()
            if self.args.realtime:
                self._run_realtime()
            else:
                self._run_lockstep()
        except ConnectionResetError:
            _say("client disconnected (connection reset)")
        except OSError as exc:  # includes ConnectionError and TimeoutError
            _say(f"client link lost: {exc}")
        finally:
            pending = self.link.pending()
            if pending:
                self.issues.add("truncated", f"{pending} bytes of an unfinished packet when the link closed")
            t = self.step_count * self.period
            _say(f"session end: t = {t:.3f} s simulated, {self.actuator_msgs} actuator messages")

    def _now_us(self) -> int:
        return self.step_count * self.period_us

    def _emit(self) -> None:
        """Send HIL_SENSOR (+ HIL_STATE_QUATERNION, + HEARTBEAT when due) for the current state.

        The two per-step messages are framed by ``tiltlink.wire.mavlink_framing.FramePacker`` (struct + CRC, the
        bytes pymavlink's ``send`` would write, continuing its sequence numbers) instead of pymavlink message
        objects; all in one send.
        """
        t_us = self._now_us()
        v = self.vehicle
        enc = self.enc
        seq = enc.seq
        buf = hil.SENSOR_FRAME.pack(hil.hil_sensor_values(v, t_us), seq, hil.SIM_SYSTEM_ID, hil.SIM_COMPONENT_ID)
        seq = (seq + 1) & 0xFF
        if self.state_interval_us >= 0 and t_us >= self.next_state_us:
            buf += hil.STATE_FRAME.pack(hil.hil_state_values(v, t_us), seq, hil.SIM_SYSTEM_ID, hil.SIM_COMPONENT_ID)
            seq = (seq + 1) & 0xFF
            self.next_state_us = t_us + self.state_interval_us
        enc.seq = seq
        if t_us >= self.next_heartbeat_us:
            enc.send(hil.heartbeat_msg())
            self.next_heartbeat_us = t_us + 1_000_000
            buf += self.out.buf
            self.out.buf.clear()
        self.link.send(buf)

    def _advance(self) -> None:
        self.vehicle.advance(self.thrusts, self.period)
        self.step_count += 1
        self._emit()
        if self.args.duration is not None and self._now_us() >= round(self.args.duration * 1e6):
            self.request_stop(f"--duration {self.args.duration:g} s simulated")

    def _run_lockstep(self) -> None:
        while True:
            self._check_stop()
            msgs = self.link.receive(0.1, LOCKSTEP_SPIN)
            if msgs is None:
                return
            for m in msgs:
                if self._handle(m):
                    self._advance()
                    self._check_stop()

    def _run_realtime(self) -> None:
        speed = self.args.speed
        wall_start = time.monotonic()
        while True:
            self._check_stop()
            due = (time.monotonic() - wall_start) * speed
            # catch up at most 0.2 s of wall time per loop so input keeps flowing under load
            caught = 0
            while (self.step_count + 1) * self.period <= due and caught < max(1, int(0.2 * speed / self.period)):
                self._advance()
                caught += 1
                self._check_stop()
            next_due = wall_start + (self.step_count + 1) * self.period / speed
            wait = max(0.0, min(0.05, next_due - time.monotonic()))
            # just sent a step: the answer usually comes within ~100 us; poll for it rather than sleep, so the
            # autopilot's send does not have to wake this process (the largest part of its send() time)
            msgs = self.link.receive(wait, min(REALTIME_SPIN, wait) if caught else 0.0)
            if msgs is None:
                return
            for m in msgs:
                self._handle(m)

    # -- input -----------------------------------------------------------------------------------------
    def _handle(self, m: object) -> bool:
        """Apply one parsed message; True for a valid HIL_ACTUATOR_CONTROLS (a lockstep tick)."""
        mtype = m.get_type()  # type: ignore[attr-defined]
        if mtype == "BAD_DATA":
            reason = str(getattr(m, "reason", ""))
            if "CRC" in reason.upper():
                self.issues.add("corrupt", f"packet dropped ({reason})")
            else:
                self.issues.add("garbage", f"{len(m.data)} bytes that are not MAVLink")  # type: ignore[attr-defined]
            return False
        if mtype.startswith("UNKNOWN"):
            msg_id = mtype.removeprefix("UNKNOWN_")
            self.issues.add("unknown_message", f"message id {msg_id} is not in the common dialect")
            return False
        sysid = m.get_srcSystem()  # type: ignore[attr-defined]
        if self.autopilot_sysid is None:
            self.autopilot_sysid = sysid
            _say(f"autopilot is system {sysid}")
        elif sysid != self.autopilot_sysid:
            self.issues.add(
                "wrong_system_id", f"{mtype} from system {sysid} ignored (autopilot is {self.autopilot_sysid})"
            )
            return False
        if mtype == "HIL_ACTUATOR_CONTROLS":
            return self._actuators(m)
        if mtype == "COMMAND_LONG":
            self._command(m)
        elif mtype != "HEARTBEAT":
            self.issues.add("ignored_message", f"{mtype} is not used by the simulator")
        return False

    def _actuators(self, m: object) -> bool:
        c = hil.decode_controls(m.controls, int(m.mode), self.params)  # type: ignore[attr-defined]
        self.issues.add("non_finite_command", "NaN/inf motor command (NaN, -inf: stopped; +inf: full)", c.non_finite)
        self.issues.add("out_of_range_command", "motor command outside 0..1 (clamped)", c.out_of_range)
        if not c.armed and not self.warned_disarmed:
            self.warned_disarmed = True
            _say("HIL_ACTUATOR_CONTROLS without the armed flag (mode bit 128): rotors stopped")
        self.thrusts = c.thrusts
        self.actuator_msgs += 1
        return True

    def _command(self, m: object) -> None:
        cmd = int(m.command)  # type: ignore[attr-defined]
        if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval = m.param1, m.param2  # type: ignore[attr-defined]
            if msg_id == HIL_STATE_ID and math.isfinite(interval):
                if interval < 0:
                    self.state_interval_us = -1
                elif interval == 0:
                    self.state_interval_us = 0
                else:
                    self.state_interval_us = int(min(interval, 3.6e9))
                self.next_state_us = self._now_us()
                result = mavlink.MAV_RESULT_ACCEPTED
            else:
                result = mavlink.MAV_RESULT_FAILED
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self.enc.send(mavlink.MAVLink_command_ack_message(cmd, result))
        self.link.send(self.out.buf)
        self.out.buf.clear()


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m sitl sim", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", required=True, help="vehicle file, e.g. configs/hummingbird.toml")
    ap.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    ap.add_argument("--port", type=int, default=4560, help="TCP port (default 4560; 0 = any free port)")
    ap.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]: one step per actuator message")
    ap.add_argument("--realtime", action="store_true", help="pace physics by the wall clock, hold the last command")
    ap.add_argument("--speed", type=float, default=1.0, help="real-time factor with --realtime (default 1)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many simulated seconds")
    ap.add_argument("--max-wall", type=float, default=None, help="stop after this many wall-clock seconds")
    ap.add_argument("--keep-listening", action="store_true", help="serve the next client after a disconnect")
    ap.add_argument("--autopilot-sysid", type=int, default=None,
                    help="accept only this system id (default: the first one heard)")  # fmt: skip
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the simulator role; returns the exit code."""
    ap = _parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    if not (args.rate > 0 and math.isfinite(args.rate)) or not (args.speed > 0 and math.isfinite(args.speed)):
        _say("error: --rate and --speed must be positive numbers")
        return 2
    if args.speed != 1.0 and not args.realtime:
        _say("error: --speed only applies with --realtime (lockstep runs as fast as the autopilot answers)")
        return 2
    if not 0 <= args.port <= 65535:
        _say(f"error: --port {args.port} is not a TCP port")
        return 2
    try:
        params = load_vehicle(args.config)
    except ConfigError as exc:
        _say(f"error: {exc}")
        return 2
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        listener.bind((args.host, args.port))
        listener.listen(1)
    except OSError as exc:
        listener.close()
        if exc.errno == errno.EADDRINUSE:
            _say(f"error: port {args.port} on {args.host} is already in use (another simulator running?)")
        else:
            _say(f"error: cannot listen on {args.host}:{args.port}: {exc.strerror or exc}")
        return 2
    host, port = listener.getsockname()[:2]
    server = SimServer(params, args)

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        server.request_stop(signal.Signals(signum).name)

    in_main_thread = threading.current_thread() is threading.main_thread()
    if in_main_thread:  # signal handlers can only be installed there (in-process tests use threads)
        old_term = signal.signal(signal.SIGTERM, on_signal)
        old_int = signal.signal(signal.SIGINT, on_signal)
    mode = f"real time x{args.speed:g}" if args.realtime else "lockstep"
    _say(f"listening on {host}:{port} (tcp), vehicle {params.name}, {mode}, control rate {args.rate:g} Hz")
    try:
        return server.serve(listener)
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, old_term)
            signal.signal(signal.SIGINT, old_int)
