"""``python -m sitl autopilot``: the built-in SITL playing PX4 on the offboard (onboard) UDP link.

Binds UDP 14580 and sends to 127.0.0.1:14540 like PX4 SITL (``--port``, ``--peer``); after the first valid
MAVLink message it answers wherever that came from. Identity sys 1 / comp 1. The vehicle is sitl.dynamics;
wire frames are PX4's (earth NED with the origin at the start point, body FRD).

Setpoints (OFFBOARD): SET_ATTITUDE_TARGET (82) in both branches (profiles px4-1.14 and px4-1.13), and with
``--profile px4-1.13`` also SET_ACTUATOR_CONTROL_TARGET (139) group 0, mixed as sitl.px4.mixer documents.
Each accepted setpoint is proof of life; non-finite ones are rejected (counted, no proof of life).

Time: real time by default (physics at physics_rate_hz paced by the wall clock). With ``--lockstep`` the
simulated clock advances exactly one control period (1/--rate) per received setpoint message addressed to
this vehicle, whether accepted, rejected (NaN) or ignored by the profile (139 under px4-1.14): a client that
stops sending stops the clock, so a client tests setpoint loss by sending setpoints that are not proof of life.
Telemetry follows simulated time; while the clock stands still a HEARTBEAT still goes out every wall second.
``--lockstep-idle S`` lets the clock run in real time after S wall seconds without a setpoint (until the next
one), so a client that simply stops meets the offboard-loss failsafe as it would on PX4.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import signal
import socket
import sys
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sitl.config import ConfigError, VehicleParams, load_vehicle
from sitl.dynamics import Vehicle, thrust_from_command
from sitl.frames import MAG_FIELD_NED_GAUSS, baro_from_altitude, flip, flip_quat, rotate_to_body
from sitl.mav import mavlink
from sitl.px4 import modes as pm
from sitl.px4.control import (
    AttitudeControl,
    AttitudeGains,
    PositionHold,
    RateControl,
    RateGains,
    euler_of,
    scaled_rate_gains,
    yaw_of,
)
from sitl.px4.mixer import Px4Mixer, command_from_relative_thrust

__all__ = ["AutopilotConfig", "AutopilotCore", "load_autopilot_config", "load_vehicle_with_autopilot", "main"]

PROFILES = ("px4-1.14", "px4-1.13")
SYSID, COMPID = 1, 1
FORCE_MAGIC = 21196.0

# message ids
HEARTBEAT, SYS_STATUS, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED = 0, 1, 30, 31, 32
HIGHRES_IMU, EXTENDED_SYS_STATE, ODOMETRY, MESSAGE_INTERVAL, AUTOPILOT_VERSION = 105, 245, 331, 244, 148

DEFAULT_RATES_HZ: dict[int, float] = {
    HEARTBEAT: 1.0,
    SYS_STATUS: 1.0,
    ATTITUDE: 100.0,
    ATTITUDE_QUATERNION: 50.0,
    HIGHRES_IMU: 50.0,
    LOCAL_POSITION_NED: 30.0,
    ODOMETRY: 30.0,
    EXTENDED_SYS_STATE: 5.0,
}
"""PX4's onboard-link defaults [Hz] for the streams this SITL emits."""
STREAM_NAMES = {
    "heartbeat": HEARTBEAT,
    "sys_status": SYS_STATUS,
    "attitude": ATTITUDE,
    "attitude_quaternion": ATTITUDE_QUATERNION,
    "highres_imu": HIGHRES_IMU,
    "local_position_ned": LOCAL_POSITION_NED,
    "odometry": ODOMETRY,
    "extended_sys_state": EXTENDED_SYS_STATE,
}

# MAV_CMD
CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_LAND, CMD_DO_SET_MODE, CMD_ARM_DISARM = 20, 21, 176, 400
CMD_GET_MESSAGE_INTERVAL, CMD_SET_MESSAGE_INTERVAL, CMD_REQUEST_MESSAGE = 510, 511, 512
CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520

LAND_SPEED = 0.7  # MPC_LAND_SPEED [m/s]
BRAKE_ACCEL = 3.0  # MPC_ACC_HOR [m/s^2], used to place the hold point on entering a built-in mode
_OTHER_SETPOINTS = {
    "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ACTUATOR_CONTROL_TARGET_V2",
    "HIL_ACTUATOR_CONTROLS", "ACTUATOR_OUTPUT_STATUS", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE",
}  # fmt: skip
CAP_SET_ACTUATOR_TARGET = 1024  # MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET (now RESERVED3 in common.xml)


# -- configuration ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AutopilotConfig:
    """The autopilot's tunables (optional ``[sim.autopilot]`` table; PX4 parameter names in comments)."""

    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    rate: RateGains = field(default_factory=RateGains)
    """Unscaled PX4 defaults; scaled to the vehicle's inertia unless ``scale_rate_gains`` is False."""
    scale_rate_gains: bool = True
    airmode: int = 0
    """MC_AIRMODE: 0 disabled, 1 roll/pitch, 2 roll/pitch/yaw."""
    commander: pm.CommanderParams = field(default_factory=pm.CommanderParams)
    rates_hz: dict[int, float] = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))


def _triple(d: dict[str, Any], key: str, default: tuple[float, float, float]) -> tuple[float, float, float]:
    v = d.get(key, default)
    if not (isinstance(v, list | tuple) and len(v) == 3 and all(isinstance(x, int | float) for x in v)):
        raise ConfigError(f"[sim.autopilot] {key}: expected [roll, pitch, yaw] numbers, got {v!r}")
    if not all(math.isfinite(float(x)) for x in v):
        raise ConfigError(f"[sim.autopilot] {key}: must be finite")
    return float(v[0]), float(v[1]), float(v[2])


def _num(d: dict[str, Any], key: str, default: float, lo: float = 0.0) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)) or float(v) < lo:
        raise ConfigError(f"[sim.autopilot] {key}: expected a finite number >= {lo}, got {v!r}")
    return float(v)


_AP_KEYS = {
    "att_p", "yaw_weight", "rate_max_deg", "rate_p", "rate_i", "rate_d", "rate_ff", "rate_int_lim",
    "scale_rate_gains", "airmode", "com_of_loss_t", "failsafe", "disarm_preflight", "disarm_land", "rates",
}  # fmt: skip


def parse_autopilot_table(d: dict[str, Any]) -> AutopilotConfig:
    """Build an :class:`AutopilotConfig` from the ``[sim.autopilot]`` table (keys: see the vehicle configs)."""
    for key in d:
        if key not in _AP_KEYS:
            raise ConfigError(f"[sim.autopilot] {key}: unknown key (allowed: {', '.join(sorted(_AP_KEYS))})")
    ag0, rg0, cp0 = AttitudeGains(), RateGains(), pm.CommanderParams()
    rmax = _triple(d, "rate_max_deg", tuple(math.degrees(x) for x in ag0.rate_max))  # type: ignore[arg-type]
    att = AttitudeGains(
        p=_triple(d, "att_p", ag0.p),
        yaw_weight=_num(d, "yaw_weight", ag0.yaw_weight),
        rate_max=(math.radians(rmax[0]), math.radians(rmax[1]), math.radians(rmax[2])),
    )
    rate = RateGains(
        p=_triple(d, "rate_p", rg0.p),
        i=_triple(d, "rate_i", rg0.i),
        d=_triple(d, "rate_d", rg0.d),
        ff=_triple(d, "rate_ff", rg0.ff),
        int_lim=_triple(d, "rate_int_lim", rg0.int_lim),
    )
    airmode = d.get("airmode", 0)
    if airmode not in (0, 1, 2):
        raise ConfigError(f"[sim.autopilot] airmode: expected 0, 1 or 2, got {airmode!r}")
    fs = d.get("failsafe", cp0.failsafe.value)
    try:
        action = pm.FailsafeAction(fs)
    except ValueError:
        raise ConfigError(f"[sim.autopilot] failsafe: expected rtl, hold, land or disarm, got {fs!r}") from None
    commander = pm.CommanderParams(
        offboard_loss_timeout=_num(d, "com_of_loss_t", cp0.offboard_loss_timeout),
        failsafe=action,
        disarm_preflight=_num(d, "disarm_preflight", cp0.disarm_preflight),
        disarm_land=_num(d, "disarm_land", cp0.disarm_land),
    )
    rates = dict(DEFAULT_RATES_HZ)
    raw_rates = d.get("rates", {})
    if not isinstance(raw_rates, dict):
        raise ConfigError("[sim.autopilot] rates: expected a table of message name = Hz")
    for name in raw_rates:
        if name not in STREAM_NAMES:
            raise ConfigError(f"[sim.autopilot.rates] {name}: unknown stream (allowed: {', '.join(STREAM_NAMES)})")
        rates[STREAM_NAMES[name]] = _num(raw_rates, name, 0.0)
    scale = d.get("scale_rate_gains", True)
    if not isinstance(scale, bool):
        raise ConfigError("[sim.autopilot] scale_rate_gains: expected true or false")
    return AutopilotConfig(att, rate, scale, int(airmode), commander, rates)


def load_autopilot_config(path: str | os.PathLike[str]) -> AutopilotConfig:
    """The ``[sim.autopilot]`` table of a vehicle file (defaults when absent)."""
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    table = doc.get("sim", {}).get("autopilot", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [sim] autopilot: expected a table [sim.autopilot]")
    return parse_autopilot_table(table)


def load_vehicle_with_autopilot(path: str | os.PathLike[str]) -> tuple[VehicleParams, AutopilotConfig]:
    """Vehicle params (sitl.config, which ignores ``[sim.autopilot]``) and the autopilot config from one file."""
    return load_vehicle(path), load_autopilot_config(path)


# -- frames (paper/internal: world NWU, body FLU  <->  wire: NED, FRD), via sitl.frames -----------------
def _vec_ned(v: np.ndarray) -> np.ndarray:
    return np.array(flip(v))


def _quat_ned(q: np.ndarray) -> np.ndarray:
    return np.array(flip_quat(q))


def _msg_id(x: float) -> int | None:
    """A MAVLink message id (uint16 on the wire in MESSAGE_INTERVAL) from a command parameter, or None."""
    return int(x) if math.isfinite(x) and 0 <= x <= 0xFFFF else None


def _finite(*xs: float) -> bool:
    return all(math.isfinite(float(x)) for x in xs)


# -- the autopilot itself (no sockets) --------------------------------------------------------------------
@dataclass
class _Stream:
    interval: float  # [s]; <= 0: off
    default: float
    next_t: float = 0.0


class AutopilotCore:
    """Commander + controllers + vehicle + telemetry, driven by decoded MAVLink messages and time steps.

    ``mav`` is a pymavlink ``MAVLink`` encoder (srcSystem 1, srcComponent 1) whose file sends to the peer.
    """

    def __init__(
        self,
        params: VehicleParams,
        mav: Any,
        profile: str = "px4-1.14",
        config: AutopilotConfig | None = None,
        control_rate_hz: float = 250.0,
        report: Callable[[str], None] | None = None,
    ) -> None:
        if profile not in PROFILES:
            raise ValueError(f"unknown profile {profile!r} (expected one of {', '.join(PROFILES)})")
        self.params = params
        self.mav = mav
        self.profile = profile
        self.config = config or AutopilotConfig()
        self.vehicle = Vehicle(params, seed=params.sim.seed)
        self.dt = 1.0 / params.sim.physics_rate_hz
        self.control_period = 1.0 / control_rate_hz
        self.substeps = max(1, round(self.control_period / self.dt))
        self.t = 0.0
        self.commander = pm.Commander(self.config.commander)
        self.mixer = Px4Mixer(params.positions, params.spin, params.kappa, params.u_max)
        self.att = AttitudeControl(self.config.attitude)
        rg = self.config.rate
        if self.config.scale_rate_gains:
            rg = scaled_rate_gains(params.inertia, self.mixer.torque_authority(), rg)
        self.rate_ctrl = RateControl(rg)
        n = params.n_rotors
        self.hover_thrust = params.mass * params.gravity / (n * params.u_max)
        self.pos_ctrl = PositionHold(params.mass, params.gravity, n * params.u_max)
        self.counters: dict[str, int] = {}
        self._reported: set[str] = set()
        self._report = report or (lambda s: print(s, file=sys.stderr, flush=True))
        self.streams = {
            mid: _Stream(self._interval(hz), self._interval(hz)) for mid, hz in self.config.rates_hz.items()
        }
        self.last_heartbeat_wall = -math.inf
        # offboard setpoint: kind in {"rates", "attitude", "actuator"}
        self.sp_kind: str | None = None
        self.sp_rates = np.zeros(3)
        self.sp_q = np.array([1.0, 0.0, 0.0, 0.0])
        self.sp_yaw_ff = 0.0
        self.sp_thrust = 0.0
        self.sp_controls = np.zeros(4)
        # built-in modes
        self._mode_seen: pm.Mode | None = None
        self._hold_p = np.zeros(3)
        self._hold_yaw = 0.0
        self._rtl_landing = False
        self.rotor_thrust = np.zeros(n)
        self.u_rel = np.zeros(n)

    # -- helpers ------------------------------------------------------------------------------------------
    def _interval(self, hz: float) -> float:
        return 0.0 if hz <= 0.0 else max(1.0 / hz, self.dt)

    def count(self, kind: str, detail: str = "") -> None:
        """Count a kind of bad/ignored input; report the first of each kind on stderr."""
        self.counters[kind] = self.counters.get(kind, 0) + 1
        if kind not in self._reported:
            self._reported.add(kind)
            extra = f" ({detail})" if detail else ""
            self._report(f"sitl autopilot: {kind}{extra}; further ones are counted silently")

    def _for_us(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, SYSID) and target_component in (0, COMPID)

    def _ack(self, msg: Any, command: int, result: int) -> None:
        self.mav.command_ack_send(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _flush_texts(self) -> None:
        for severity, text in self.commander.texts:
            self.mav.statustext_send(severity, text.encode()[:50])
        self.commander.texts.clear()

    # -- input ----------------------------------------------------------------------------------------------
    def handle(self, msg: Any) -> bool:
        """Act on one decoded message; returns True if it is a setpoint message for us (a lockstep tick)."""
        try:
            return self._handle(msg)
        except Exception as exc:  # a hostile message must never take the autopilot down
            self.count(f"message that could not be handled ({msg.get_type()})", repr(exc))
            return False
        finally:
            self._flush_texts()

    def _handle(self, msg: Any) -> bool:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            self.count("bad data (garbage, truncated or bad CRC)", str(getattr(msg, "reason", ""))[:60])
            return False
        if mtype.startswith("UNKNOWN"):
            self.count("unknown message id", mtype)
            return False
        # addressed messages: (handler, is a lockstep tick)
        addressed = {
            "SET_ATTITUDE_TARGET": (self._on_attitude_target, True),
            "SET_ACTUATOR_CONTROL_TARGET": (self._on_actuator_target, True),
            "COMMAND_LONG": (self._on_command, False),
            "COMMAND_INT": (self._on_command, False),
        }.get(mtype)
        if addressed is not None:
            if not self._for_us(msg.target_system, msg.target_component):
                what = f"{mtype} {msg.command}" if mtype.startswith("COMMAND") else mtype
                self.count("message for another system or component", what)
                return False
            handler, tick = addressed
            handler(msg)
            return tick
        if mtype == "SET_MODE":
            if msg.target_system not in (0, SYSID):
                self.count("message for another system or component", mtype)
                return False
            if not msg.base_mode & pm.FLAG_CUSTOM_MODE_ENABLED:
                self._ack(msg, CMD_DO_SET_MODE, pm.DENIED)
                return False
            result = self.commander.set_mode(pm.mode_from_custom(int(msg.custom_mode)), self.t)
            self._ack(msg, CMD_DO_SET_MODE, result)
            return False
        if mtype in _OTHER_SETPOINTS:
            self.count("setpoint message not supported by this SITL (ignored, no proof of life)", mtype)
            return False
        if mtype == "TIMESYNC":
            if msg.tc1 == 0:
                self.mav.timesync_send(int(self.t * 1e9), msg.ts1)
            return False
        return False

    def _on_attitude_target(self, msg: Any) -> None:
        mask = int(msg.type_mask)
        use_att = not mask & 128
        use_rates = not (mask & 1 or mask & 2)
        thrust: float | None = None if mask & 64 else float(msg.thrust)
        tb = getattr(msg, "thrust_body", None)
        if mask & 32 and tb is not None:
            thrust = -float(tb[2])
        if not use_att and not use_rates:
            self.count("SET_ATTITUDE_TARGET ignoring both attitude and rates", f"type_mask {mask}")
            return
        if thrust is not None and not math.isfinite(thrust):
            self.count("non-finite setpoint rejected", "thrust")
            return
        if use_att:
            q = np.array([float(x) for x in msg.q])
            yaw_ff = 0.0 if mask & 4 else float(msg.body_yaw_rate)
            norm = float(np.linalg.norm(q)) if _finite(*q) else math.nan
            if not (math.isfinite(norm) and norm > 0.5 and math.isfinite(yaw_ff)):
                self.count("non-finite setpoint rejected", "attitude quaternion")
                return
            self.sp_kind, self.sp_q, self.sp_yaw_ff = "attitude", q / norm, yaw_ff
        else:
            r = np.array([msg.body_roll_rate, msg.body_pitch_rate, 0.0 if mask & 4 else msg.body_yaw_rate], float)
            if not _finite(*r):
                self.count("non-finite setpoint rejected", "body rates")
                return
            self.sp_kind, self.sp_rates = "rates", r
        if thrust is not None:
            self.sp_thrust = min(max(thrust, 0.0), 1.0)
        self.commander.setpoint(self.t)

    def _on_actuator_target(self, msg: Any) -> None:
        if self.profile != "px4-1.13":
            self.counters["SET_ACTUATOR_CONTROL_TARGET ignored (px4-1.14)"] = (
                self.counters.get("SET_ACTUATOR_CONTROL_TARGET ignored (px4-1.14)", 0) + 1
            )
            return
        if msg.group_mlx != 0:
            self.count("SET_ACTUATOR_CONTROL_TARGET for a group other than 0 ignored", f"group {msg.group_mlx}")
            return
        c = [float(x) for x in msg.controls[:4]]
        if not _finite(*c):
            self.count("non-finite setpoint rejected", "actuator controls")
            return
        self.sp_kind = "actuator"
        self.sp_controls = np.array([*np.clip(c[:3], -1.0, 1.0), min(max(c[3], 0.0), 1.0)])
        self.commander.setpoint(self.t)

    def _on_command(self, msg: Any) -> None:
        cmd = int(msg.command)
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        landed = self.vehicle.landed
        cm = self.commander
        if cmd == CMD_ARM_DISARM:
            if p[0] == 1.0:
                result = cm.arm(self.t, landed)
                if result == pm.ACCEPTED:
                    self.rate_ctrl.reset()
            elif p[0] == 0.0:
                result = cm.disarm(self.t, landed, forced=p[1] == FORCE_MAGIC)
            else:
                result = pm.DENIED
            self._ack(msg, cmd, result)
        elif cmd == CMD_DO_SET_MODE:
            if not _finite(p[0], p[1], p[2]) or not int(p[0]) & pm.FLAG_CUSTOM_MODE_ENABLED:
                self._ack(msg, cmd, pm.DENIED)
                return
            self._ack(msg, cmd, cm.set_mode(pm.Mode(int(p[1]), int(p[2])), self.t))
        elif cmd == CMD_NAV_LAND:
            self._ack(msg, cmd, cm.set_mode(pm.AUTO_LAND, self.t))
        elif cmd == CMD_NAV_RETURN_TO_LAUNCH:
            self._ack(msg, cmd, cm.set_mode(pm.AUTO_RTL, self.t))
        elif cmd == CMD_SET_MESSAGE_INTERVAL:
            self._ack(msg, cmd, self._set_interval(p[0], p[1]))
        elif cmd == CMD_GET_MESSAGE_INTERVAL:
            ok = _msg_id(p[0]) is not None
            self._ack(msg, cmd, pm.ACCEPTED if ok else pm.DENIED)
            if ok:
                self._send_interval(int(p[0]))
        elif cmd == CMD_REQUEST_MESSAGE:
            if not _finite(p[0], p[1]):
                self._ack(msg, cmd, pm.DENIED)
                return
            mid = int(p[0])
            if mid == MESSAGE_INTERVAL:
                if _msg_id(p[1]) is None:
                    self._ack(msg, cmd, pm.DENIED)
                    return
                self._ack(msg, cmd, pm.ACCEPTED)
                self._send_interval(int(p[1]))
            elif mid == AUTOPILOT_VERSION:
                self._ack(msg, cmd, pm.ACCEPTED)
                self._send_autopilot_version()
            elif mid in self.streams:
                self._ack(msg, cmd, pm.ACCEPTED)
                self._emit(mid)
            else:
                self._ack(msg, cmd, pm.FAILED)
        elif cmd == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(msg, cmd, pm.ACCEPTED)
            self._send_autopilot_version()
        else:
            self.counters["unsupported command"] = self.counters.get("unsupported command", 0) + 1
            self._ack(msg, cmd, pm.UNSUPPORTED)

    def _set_interval(self, mid_f: float, interval_us: float) -> int:
        if not _finite(mid_f, interval_us) or int(mid_f) not in self.streams:
            return pm.FAILED
        s = self.streams[int(mid_f)]
        if interval_us < 0:
            s.interval = 0.0
        elif interval_us == 0:
            s.interval = s.default
        else:
            s.interval = max(interval_us * 1e-6, self.dt)  # at most the physics rate
        s.next_t = self.t
        return pm.ACCEPTED

    def _send_interval(self, mid: int) -> None:
        s = self.streams.get(mid)
        interval_us = -1 if s is None or s.interval <= 0.0 else min(round(s.interval * 1e6), 2**31 - 1)
        self.mav.message_interval_send(mid, interval_us)

    def _send_autopilot_version(self) -> None:
        caps = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        )
        if self.profile == "px4-1.13":
            caps |= CAP_SET_ACTUATOR_TARGET
        version = (1 << 24) | ((14 if self.profile == "px4-1.14" else 13) << 16) | 0xFF  # 1.x.0 release
        self.mav.autopilot_version_send(caps, version, version, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)

    # -- time -----------------------------------------------------------------------------------------------
    def advance(self, duration: float) -> None:
        """Run physics, control and telemetry for ``duration`` [s] of simulated time."""
        n = max(1, round(duration / self.dt))
        for _ in range(n):
            self.step()

    def tick(self) -> None:
        """One control period (lockstep)."""
        for _ in range(self.substeps):
            self.step()

    def step(self) -> None:
        """One physics step of dt = 1/physics_rate_hz."""
        veh = self.vehicle
        cm = self.commander
        cm.update(self.t, veh.landed)
        st = veh.state
        q = _quat_ned(st.q)
        w = _vec_ned(st.w)
        p = _vec_ned(st.p)
        v = _vec_ned(st.v)
        if cm.mode != self._mode_seen:
            self._enter_mode(cm.mode, p, v, q)
        if not cm.armed:
            thrusts = np.zeros(veh.n_rotors)
            self.u_rel = np.zeros(veh.n_rotors)
            self.rate_ctrl.reset()
        else:
            controls = self._controls(p, v, q, w, veh.landed)
            self.u_rel = self.mixer.mix(controls, self.config.airmode)
            f = self.params.thrust_model_factor
            # armed: a rotor never stops (PX4 idles at its minimum output)
            thrusts = np.array(
                [thrust_from_command(max(command_from_relative_thrust(u, f), 1e-6), self.params) for u in self.u_rel]
            )
        self.rotor_thrust = thrusts
        veh.advance(thrusts, self.dt)
        self.t += self.dt
        self._flush_texts()
        self._telemetry()

    def _enter_mode(self, mode: pm.Mode, p: np.ndarray, v: np.ndarray, q: np.ndarray) -> None:
        self._mode_seen = mode
        # hold where the vehicle comes to rest after braking (MPC_ACC_HOR 3, MPC_ACC_DOWN/UP ~3 m/s^2)
        self._hold_p = p + v * np.abs(v) / (2.0 * BRAKE_ACCEL)
        self._hold_yaw = yaw_of(q)
        self._rtl_landing = False
        self.pos_ctrl.reset()

    def _controls(self, p: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray, landed: bool) -> np.ndarray:
        cm = self.commander
        if cm.mode == pm.OFFBOARD and cm.offboard_alive(self.t) and self.sp_kind is not None:
            if self.sp_kind == "actuator":
                return self.sp_controls
            if self.sp_kind == "rates":
                rate_sp = self.sp_rates
            else:
                rate_sp = self.att.update(q, self.sp_q, self.sp_yaw_ff)
            torque = self.rate_ctrl.update(w, rate_sp, self.dt, landed)
            return np.array([*torque, self.sp_thrust])
        # built-in behaviours: hold / position / return / land
        target = self._hold_p.copy()
        vz_sp: float | None = None
        if cm.mode == pm.AUTO_RTL:
            target[:2] = 0.0
            if not self._rtl_landing and float(np.linalg.norm(p[:2])) < 0.5 and float(np.linalg.norm(v)) < 0.5:
                self._rtl_landing = True
            if self._rtl_landing:
                vz_sp = LAND_SPEED
        elif cm.mode == pm.AUTO_LAND:
            vz_sp = LAND_SPEED
        if landed and (vz_sp is not None or target[2] > -0.1):
            self.rate_ctrl.reset()
            return np.zeros(4)  # on the ground: idle
        qd, thrust = self.pos_ctrl.update(p, v, target, self._hold_yaw, self.dt, vz_sp)
        rate_sp = self.att.update(q, qd)
        torque = self.rate_ctrl.update(w, rate_sp, self.dt, landed)
        return np.array([*torque, thrust])

    # -- telemetry ------------------------------------------------------------------------------------------
    def _telemetry(self) -> None:
        t = self.t
        for mid, s in self.streams.items():
            if s.interval > 0.0 and t + 1e-9 >= s.next_t:
                s.next_t = s.next_t + s.interval if s.next_t + s.interval > t else t + s.interval
                self._emit(mid)

    def landed_state(self) -> int:
        """MAV_LANDED_STATE: 1 on ground, 2 in air, 4 landing."""
        if self.vehicle.landed:
            return 1
        cm = self.commander
        if cm.mode == pm.AUTO_LAND or (cm.mode == pm.AUTO_RTL and self._rtl_landing):
            return 4
        return 2

    def send_heartbeat(self) -> None:
        base, custom, status = self.commander.heartbeat(self.t)
        self.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, custom, status, 3)
        self.last_heartbeat_wall = time.monotonic()

    def _emit(self, mid: int) -> None:
        mav = self.mav
        if mid == HEARTBEAT:
            self.send_heartbeat()
            return
        t_ms = int(self.t * 1000.0) & 0xFFFFFFFF
        t_us = int(self.t * 1e6)
        st = self.vehicle.state
        q = _quat_ned(st.q)
        w = _vec_ned(st.w)
        if mid == ATTITUDE:
            roll, pitch, yaw = euler_of(q)
            mav.attitude_send(t_ms, roll, pitch, yaw, w[0], w[1], w[2])
        elif mid == ATTITUDE_QUATERNION:
            mav.attitude_quaternion_send(t_ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2], [0.0] * 4)
        elif mid == LOCAL_POSITION_NED:
            p, v = _vec_ned(st.p), _vec_ned(st.v)
            mav.local_position_ned_send(t_ms, p[0], p[1], p[2], v[0], v[1], v[2])
        elif mid == ODOMETRY:
            p, v = _vec_ned(st.p), _vec_ned(st.v)
            nan21 = [math.nan] * 21
            mav.odometry_send(
                t_us, 1, 1, p[0], p[1], p[2], list(q), v[0], v[1], v[2], w[0], w[1], w[2], nan21, nan21, 0, 2, 100
            )
        elif mid == HIGHRES_IMU:
            sf, gyro = self.vehicle.imu()
            a, g = _vec_ned(sf), _vec_ned(gyro)
            mag = rotate_to_body(q, MAG_FIELD_NED_GAUSS)
            alt = self.params.sim.home_alt_m + float(st.p[2])
            pressure, temperature = baro_from_altitude(alt)
            mav.highres_imu_send(
                t_us, a[0], a[1], a[2], g[0], g[1], g[2], mag[0], mag[1], mag[2], pressure, 0.0, alt, temperature, 63, 0
            )
        elif mid == SYS_STATUS:
            sensors = 0x1 | 0x2 | 0x4 | 0x8 | 0x8000 | 0x200000  # gyro accel mag baro motors ahrs
            mav.sys_status_send(sensors, sensors, sensors, 250, 16200, -1, -1, 0, 0, 0, 0, 0, 0)
        elif mid == EXTENDED_SYS_STATE:
            mav.extended_sys_state_send(0, self.landed_state())


# -- the UDP shell ----------------------------------------------------------------------------------------
class _UdpOut:
    """File-like sink for pymavlink's encoder: each write is one datagram to the current peer."""

    def __init__(self, sock: socket.socket, peer: tuple[str, int]) -> None:
        self.sock = sock
        self.peer = peer

    def write(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, self.peer)
        except OSError:
            pass  # nobody listening yet (ICMP port unreachable) or a full buffer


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
    ap.add_argument("--max-sim-time", type=float, default=0.0, help="exit after this much simulated time [s]")
    ap.add_argument("--max-wall", type=float, default=0.0, help="exit after this many wall seconds (0: never)")
    return ap


def _recv_all(sock: socket.socket, parser: Any, core: AutopilotCore, out: _UdpOut, state: dict[str, Any]) -> int:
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
        if parser.buf_len() > 0:  # a datagram carries whole packets: leftover bytes are a truncated one
            core.count("bad data (garbage, truncated or bad CRC)", f"{parser.buf_len()} trailing bytes")
        _reset_parser(parser)
        for msg in msgs:
            if msg.get_type() not in ("BAD_DATA",) and not state["peer_learned"]:
                out.peer = addr
                state["peer_learned"] = True
            if core.handle(msg):
                ticks += 1
                if state["lockstep"]:
                    core.tick()
    return ticks


def _reset_parser(parser: Any) -> None:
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
        c = config.commander
        c = pm.CommanderParams(
            offboard_loss_timeout=c.offboard_loss_timeout if args.of_loss_t is None else args.of_loss_t,
            failsafe=pm.FailsafeAction(args.failsafe) if args.failsafe else c.failsafe,
            disarm_preflight=c.disarm_preflight,
            disarm_land=c.disarm_land,
        )
        airmode = config.airmode if args.airmode is None else args.airmode
        config = AutopilotConfig(config.attitude, config.rate, config.scale_rate_gains, airmode, c, config.rates_hz)
    if not (args.rate > 0 and math.isfinite(args.rate)):
        print("sitl autopilot: --rate must be > 0", file=sys.stderr)
        return 2
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((args.host, args.port))
    except OSError as exc:
        print(f"sitl autopilot: cannot bind {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 2
    sock.setblocking(False)
    out = _UdpOut(sock, args.peer)
    mav = mavlink.MAVLink(out, srcSystem=SYSID, srcComponent=COMPID)
    parser = mavlink.MAVLink(None, srcSystem=0, srcComponent=0)
    parser.robust_parsing = True
    core = AutopilotCore(params, mav, args.profile, config, args.rate)
    stop: dict[str, Any] = {"now": False}

    def _stop(*_: Any) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    port = sock.getsockname()[1]
    print(
        f"sitl autopilot ready port={port} peer={args.peer[0]}:{args.peer[1]} profile={args.profile} "
        f"vehicle={params.name} {'lockstep' if args.lockstep else 'realtime'}",
        file=sys.stderr,
        flush=True,
    )
    state: dict[str, Any] = {"peer_learned": False, "lockstep": args.lockstep, "last_tick_wall": time.monotonic()}
    if args.max_wall > 0:
        deadline = time.monotonic() + args.max_wall
        stop["deadline"] = deadline
    core.send_heartbeat()
    core.streams[HEARTBEAT].next_t = core.streams[HEARTBEAT].interval  # that was the stream's first one
    try:
        if args.lockstep:
            _run_lockstep(sock, parser, core, out, state, stop, args.max_sim_time, args.lockstep_idle)
        else:
            _run_realtime(sock, parser, core, out, state, stop, args.max_sim_time)
    finally:
        sock.close()
        if core.counters:
            summary = ", ".join(f"{k}: {v}" for k, v in sorted(core.counters.items()))
            print(f"sitl autopilot: counted {summary}", file=sys.stderr, flush=True)
    return 0


def _stopping(stop: dict[str, Any]) -> bool:
    return bool(stop["now"]) or ("deadline" in stop and time.monotonic() >= stop["deadline"])


def _run_lockstep(
    sock: socket.socket,
    parser: Any,
    core: AutopilotCore,
    out: _UdpOut,
    state: dict[str, Any],
    stop: dict[str, Any],
    max_sim_time: float,
    idle: float,
) -> None:
    dt = core.dt
    free_since: tuple[float, float] | None = None  # (wall, sim) when the clock started running on its own
    while not _stopping(stop):
        if max_sim_time > 0 and core.t >= max_sim_time:
            return
        now = time.monotonic()
        wait = max(0.0, 1.0 - (now - core.last_heartbeat_wall))
        if free_since is not None:
            wait = min(wait, dt)
        elif idle > 0:
            wait = min(wait, max(0.0, state["last_tick_wall"] + idle - now))
        try:
            ready, _, _ = select.select([sock], [], [], min(wait, 0.2))
        except InterruptedError:
            continue
        if ready and _recv_all(sock, parser, core, out, state) > 0:
            state["last_tick_wall"] = time.monotonic()
            free_since = None
        now = time.monotonic()
        if idle > 0 and now - state["last_tick_wall"] >= idle:
            if free_since is None:
                free_since = (now, core.t)
            due = free_since[1] + (now - free_since[0])
            budget = 0
            while core.t + 0.5 * dt <= due and budget < 50:
                core.step()
                budget += 1
        if time.monotonic() - core.last_heartbeat_wall >= 1.0:
            core.send_heartbeat()  # the clock may stand still: keep the link visibly alive


def _run_realtime(
    sock: socket.socket,
    parser: Any,
    core: AutopilotCore,
    out: _UdpOut,
    state: dict[str, Any],
    stop: dict[str, Any],
    max_sim_time: float,
) -> None:
    dt = core.dt
    t0 = time.monotonic()
    sim0 = core.t
    while not _stopping(stop):
        if max_sim_time > 0 and core.t >= max_sim_time:
            return
        now = time.monotonic()
        due = sim0 + (now - t0)
        if due - core.t > 0.25:  # fell far behind (machine busy): drop the backlog instead of spiralling
            t0 = now - (core.t - sim0)
            due = core.t
        budget = 0
        while core.t + 0.5 * dt <= due and budget < 50:
            core.step()
            budget += 1
        timeout = max(0.0, (core.t + dt - sim0) - (time.monotonic() - t0))
        try:
            ready, _, _ = select.select([sock], [], [], min(timeout, dt))
        except InterruptedError:
            continue
        if ready:
            _recv_all(sock, parser, core, out, state)
