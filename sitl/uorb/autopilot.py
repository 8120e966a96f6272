"""The autopilot as PX4 runs it behind its uORB bridges (Zenoh, uXRCE-DDS), without sockets: decoded samples
(ROS topic name, field dict) in, field dicts out through a ``publish`` callback (ROS topic name, fields).

:class:`UorbAutopilot` is the MAVLink role's :class:`~sitl.autopilot.core.AutopilotCore` (vehicle, commander,
rate loop, mixer, built-in failsafe modes) with PX4's uORB inputs instead of MAVLink messages:

- ``offboard_control_mode`` is the offboard proof of life (PX4 needs it faster than 2 Hz) and picks the set
  point that is flown, by PX4's priority: body_rate > thrust_and_torque > direct_actuator. One asking for
  position, velocity, acceleration or attitude control is counted and is no proof of life (not simulated).
- ``vehicle_rates_setpoint`` [rad/s FRD, thrust_body z negative = up] feeds the PX4-like rate loop;
  ``vehicle_thrust_setpoint`` + ``vehicle_torque_setpoint`` (normalized, FRD) go through PX4 v1.14+'s control
  allocator (normalization and sequential desaturation: sitl.px4.mixer, ``normalization="allocator"``);
  ``actuator_motors`` drives the rotors directly: motor i is rotor i of the vehicle file (PX4's actuator order),
  thrust = u_max (f c^2 + (1 - f) c) for control c (the file's thrust curve), NaN = stopped. PX4 v1.14's
  ``actuator`` flag (before the split into thrust_and_torque / direct_actuator) is direct actuator control.
- ``/fmu/in/mode_completed`` (an external mode's completion) goes out again on ``/fmu/out/mode_completed``, as
  both are PX4's one uORB topic ``mode_completed``.
- ``vehicle_command`` (addressed to this system id or 0, component 1 or 0; anything else is dropped without an
  ack, as PX4's commander does) is queued and handled by :meth:`process_commands`, which the bridge calls at
  the commander's 100 Hz: COMPONENT_ARM_DISARM, DO_SET_MODE, NAV_LAND, NAV_RETURN_TO_LAUNCH by the MAVLink
  role's handlers (the same rules), anything else UNSUPPORTED; each answered on ``vehicle_command_ack``.

Landed: with ``land_detector="px4"`` the commander (auto-disarm, disarm refused in the air) reads PX4's land
detector (sitl.px4.land_detector) fed with the throttle PX4's vehicle_thrust_setpoint would carry: the SITL's
own collective thrust, except in OFFBOARD with direct_actuator, where it is the last
``/fmu/in/vehicle_thrust_setpoint`` received (or zero), as on PX4; ``distance_sensor`` gives it a valid distance
to the ground. With ``"contact"`` landed is the vehicle's ground contact.

Non-finite set points and unknown topics are counted and reported once on stderr, never fatal. Set points with
non-finite numbers are rejected (motor NaN excepted: it means stopped). :meth:`receive` returns True for a set
point message (actuator_motors, vehicle_torque_setpoint, vehicle_rates_setpoint): a lockstep tick.

Lockstep is a handshake: the autopilot publishes one step's state, the client answers it with one set point,
the autopilot simulates one control period with it (:meth:`lockstep_tick`) and publishes the next step.

- A step's telemetry is published once the period is simulated, the per-step streams (vehicle_odometry, the
  whole state) first, then the periodic ones due at that time, all stamped with the step's time. A sample
  stamped with a physics substep's time, or an attitude ahead of the odometry of its step, would make a client
  that steps on its telemetry's clock answer one step twice, and every extra answer in flight delays each set
  point by one more period (the divergence seen over Zenoh).
- A set point stamped (``timestamp_sample``; ``timestamp`` for vehicle_rates_setpoint) with the time of an
  earlier step is a repeat: the client's resend after a wait, or an answer overtaken by one for a later step.
  It replaces the set point but simulates nothing, and the step's per-step telemetry goes out again, so a
  client that lost it gets it; a set point stamped 0 (a client that does not stamp) steps every time.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sitl.autopilot.commands import HANDLERS
from sitl.autopilot.common import (
    CMD_ARM_DISARM,
    CMD_DO_SET_MODE,
    CMD_NAV_LAND,
    CMD_NAV_RETURN_TO_LAUNCH,
    COMPID,
    vec_ned,
)
from sitl.autopilot.config import AutopilotConfig
from sitl.autopilot.core import AutopilotCore
from sitl.config import VehicleParams
from sitl.dynamics import thrust_from_command
from sitl.px4 import modes as pm
from sitl.px4.land_detector import LAND_DETECTORS, LandDetector, LandDetectorInput, LandState
from sitl.uorb.telemetry import Publish, Rates, UorbTelemetry
from tiltlink.wire.mavlink import mavlink

__all__ = ["COMMANDS", "INPUT_TOPICS", "LAND_DETECTORS", "UorbAutopilot", "UorbCommand", "is_repeat"]

COMMANDS = (CMD_ARM_DISARM, CMD_DO_SET_MODE, CMD_NAV_LAND, CMD_NAV_RETURN_TO_LAUNCH)
"""The vehicle_command ids handled (by sitl.autopilot.commands); any other is answered UNSUPPORTED."""
_ACK = "/fmu/out/vehicle_command_ack"
_MODE_COMPLETED = "/fmu/out/mode_completed"
INPUT_TOPICS = (
    "/fmu/in/offboard_control_mode",
    "/fmu/in/actuator_motors",
    "/fmu/in/vehicle_thrust_setpoint",
    "/fmu/in/vehicle_torque_setpoint",
    "/fmu/in/vehicle_rates_setpoint",
    "/fmu/in/vehicle_command",
    "/fmu/in/mode_completed",
)
"""The /fmu/in topics this autopilot reads."""
_UNSUPPORTED_OCM = ("position", "velocity", "acceleration", "attitude")


def is_repeat(stamp_us: int, t: float, period: float) -> bool:
    """Whether a set point stamped ``stamp_us`` [us] answers a step before the one at ``t`` [s] (steps
    ``period`` [s] apart; half a period of tolerance for the client's rounding). Stamp 0: unstamped, never a
    repeat."""
    return 0 < stamp_us < round((t - 0.5 * period) * 1e6)


def _answered_stamp(m: dict[str, Any]) -> int:
    """The step a set point answers: its timestamp_sample, or its timestamp where it has none [us]."""
    return int(m.get("timestamp_sample", m["timestamp"]))


class _Discard:
    """A file for pymavlink's encoder that drops everything (the core's MAVLink side has no peer here)."""

    def write(self, buf: bytes) -> None:
        pass


@dataclass(frozen=True)
class UorbCommand:
    """A vehicle_command as the MAVLink role's command handlers see it."""

    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    source_system: int
    source_component: int


class UorbAutopilot(AutopilotCore):
    """AutopilotCore fed by PX4's uORB topics (see the module docstring)."""

    def __init__(
        self,
        params: VehicleParams,
        publish: Publish,
        rates: Rates,
        *,
        sysid: int = 1,
        config: AutopilotConfig | None = None,
        control_rate_hz: float = 250.0,
        angular_velocity: bool = False,
        land_detector: str = "px4",
        distance_sensor: bool = False,
        silent: frozenset[str] = frozenset(),
        report: Callable[[str], None] | None = None,
    ) -> None:
        super().__init__(
            params, mavlink.MAVLink(_Discard(), srcSystem=sysid, srcComponent=COMPID), "px4-1.14", config,
            control_rate_hz, report, normalization="allocator",
        )  # fmt: skip
        if land_detector not in LAND_DETECTORS:
            raise ValueError(f"land_detector must be one of {LAND_DETECTORS}, got {land_detector!r}")
        self.sysid = sysid
        self.publish = publish
        self.uorb_telemetry = UorbTelemetry(self, publish, rates, angular_velocity, silent)
        self.land_detector = LandDetector(distance_sensor=distance_sensor) if land_detector == "px4" else None
        self.distance_sensor = distance_sensor
        self.thrust_in = 0.0
        """-z of the last /fmu/in/vehicle_thrust_setpoint (what PX4's land detector reads in direct_actuator)."""
        self.sp_motors = [math.nan] * params.n_rotors
        self.sp_controls = np.zeros(4)
        self.pending: list[UorbCommand] = []
        self.sp_stamp_us = 0
        """The step the last set point message answers [us] (0: unstamped); see :meth:`lockstep_tick`."""
        self._say = report or (lambda s: print(s, file=sys.stderr, flush=True))
        on: dict[str, Callable[[dict[str, Any]], bool]] = {
            "/fmu/in/offboard_control_mode": self._on_offboard_control_mode,
            "/fmu/in/actuator_motors": self._on_actuator_motors,
            "/fmu/in/vehicle_thrust_setpoint": self._on_thrust,
            "/fmu/in/vehicle_torque_setpoint": self._on_torque,
            "/fmu/in/vehicle_rates_setpoint": self._on_rates,
            "/fmu/in/vehicle_command": self._on_command,
            "/fmu/in/mode_completed": self._on_mode_completed,
        }
        self._handlers = on

    # -- input ----------------------------------------------------------------------------------------------
    def receive_fields(self, topic: str, fields: dict[str, Any]) -> bool:
        """One decoded sample of ROS topic ``topic``; True if it was a set point message (a lockstep tick).
        Never raises."""
        handler = self._handlers.get(topic)
        if handler is None:
            self.count("sample on a topic this autopilot does not subscribe to", topic[:100])
            return False
        try:
            return handler(fields)
        except Exception as exc:  # a hostile message must never take the autopilot down
            self.count(f"message that could not be handled ({topic})", repr(exc)[:80])
            return False

    def _on_offboard_control_mode(self, m: dict[str, Any]) -> bool:
        wanted = [name for name in _UNSUPPORTED_OCM if m[name]]
        if wanted:
            self.count("offboard_control_mode for a control this SITL does not fly (no proof of life)",
                       "+".join(wanted))  # fmt: skip
            return False
        if m["body_rate"]:
            kind = "rates"
        elif m.get("thrust_and_torque"):
            kind = "actuator"
        elif m.get("direct_actuator", m.get("actuator")):
            kind = "motors"
        else:
            self.count("offboard_control_mode with no control selected (no proof of life)")
            return False
        if kind != self.sp_kind:
            self.rate_ctrl.reset()
        self.sp_kind = kind
        self.commander.setpoint(self.t)
        return False

    def _on_actuator_motors(self, m: dict[str, Any]) -> bool:
        self.sp_stamp_us = _answered_stamp(m)
        c = [float(x) for x in m["control"][: self.params.n_rotors]]
        if any(math.isinf(x) for x in c):
            self.count("non-finite setpoint rejected", "actuator_motors (inf)")
            return True
        if m["reversible_flags"]:
            self.count("reversible motors are not simulated (flags ignored)", f"flags {m['reversible_flags']:#x}")
        self.sp_motors = c
        return True

    def _on_thrust(self, m: dict[str, Any]) -> bool:
        xyz = [float(x) for x in m["xyz"]]
        if not all(math.isfinite(x) for x in xyz):
            self.count("non-finite setpoint rejected", "vehicle_thrust_setpoint")
            return False
        self.sp_controls[3] = self.thrust_in = min(max(-xyz[2], 0.0), 1.0)
        return False

    def _on_torque(self, m: dict[str, Any]) -> bool:
        self.sp_stamp_us = _answered_stamp(m)
        xyz = [float(x) for x in m["xyz"]]
        if not all(math.isfinite(x) for x in xyz):
            self.count("non-finite setpoint rejected", "vehicle_torque_setpoint")
            return True
        self.sp_controls[:3] = np.clip(xyz, -1.0, 1.0)
        return True

    def _on_rates(self, m: dict[str, Any]) -> bool:
        self.sp_stamp_us = _answered_stamp(m)
        r = [float(m["roll"]), float(m["pitch"]), float(m["yaw"])]
        tb = [float(x) for x in m["thrust_body"]]
        if not all(math.isfinite(x) for x in r + tb):
            self.count("non-finite setpoint rejected", "vehicle_rates_setpoint")
            return True
        self.sp_rates = np.array(r)
        self.sp_thrust = min(max(-tb[2], 0.0), 1.0)
        if m["reset_integral"]:
            self.rate_ctrl.reset()
        return True

    def _on_command(self, m: dict[str, Any]) -> bool:
        if m["target_system"] not in (0, self.sysid) or m["target_component"] not in (0, COMPID):
            self.count("vehicle_command for another system or component (dropped, no ack)",
                       f"{m['command']} to {m['target_system']}/{m['target_component']}")  # fmt: skip
            return False
        cmd = UorbCommand(int(m["command"]), m["param1"], m["param2"], m["param3"], m["param4"],
                           int(m["source_system"]), int(m["source_component"]))  # fmt: skip
        self.pending.append(cmd)
        return False

    def _on_mode_completed(self, m: dict[str, Any]) -> bool:
        """An external mode's completion: on PX4 both bridged mode_completed topics are the one uORB topic, so it
        goes out again on /fmu/out/mode_completed, stamped on arrival."""
        self.publish(_MODE_COMPLETED, {"timestamp": round(self.t * 1e6), "result": int(m["result"]),
                                       "nav_state": int(m["nav_state"])})  # fmt: skip
        return False

    # -- commands (the commander's 100 Hz cycle) ------------------------------------------------------------
    def process_commands(self) -> int:
        """Handle the queued vehicle_commands now (each answered); returns how many."""
        cmds, self.pending = self.pending, []
        for cmd in cmds:
            try:
                if cmd.command in COMMANDS:
                    HANDLERS[cmd.command](self, cmd, cmd.command, [cmd.param1, cmd.param2, cmd.param3, cmd.param4])
                else:
                    self.counters["unsupported command"] = self.counters.get("unsupported command", 0) + 1
                    self.ack(cmd, cmd.command, pm.UNSUPPORTED)
            except Exception as exc:
                self.count("vehicle_command that could not be handled", repr(exc)[:80])
        self._flush_texts()
        self.uorb_telemetry.update_status()
        return len(cmds)

    def ack(self, msg: Any, command: int, result: int) -> None:
        """vehicle_command_ack to the sender of ``msg`` (a :class:`UorbCommand`), as PX4's commander fills it."""
        self.publish(_ACK, {
            "timestamp": round(self.t * 1e6), "command": command, "result": result, "result_param1": 0,
            "result_param2": 0, "target_system": msg.source_system, "target_component": msg.source_component,
            "from_external": False,
        })  # fmt: skip

    # -- landed -------------------------------------------------------------------------------------------
    @property
    def dist_bottom(self) -> float | None:
        """[m] the distance to the ground a distance sensor reports, or None without one."""
        return max(float(self.vehicle.state.p[2]), 0.0) if self.distance_sensor else None

    @property
    def land(self) -> LandState:
        """The land detector's last verdict (from ground contact without a detector)."""
        if self.land_detector is not None:
            return self.land_detector.state
        c = self.vehicle.landed
        return LandState(c, c, c, c, False, False, False, True, False)

    def landed(self) -> bool:
        return self.land_detector.landed if self.land_detector is not None else self.vehicle.landed

    def _direct_actuator(self) -> bool:
        cm = self.commander
        return self.sp_kind == "motors" and cm.mode == pm.OFFBOARD and not cm.offboard_lost(self.t)

    def _detect_landing(self) -> None:
        if self.land_detector is None:
            return
        cm = self.commander
        st = self.estimate  # PX4's land detector reads the estimator's velocities and rates
        v = vec_ned(st.v)
        offboard = cm.mode == pm.OFFBOARD and not cm.offboard_lost(self.t) and self.sp_kind is not None
        landing = cm.mode == pm.AUTO_LAND or (cm.mode == pm.AUTO_RTL and self.navigator.rtl_landing)
        self.land_detector.update(self.t, LandDetectorInput(
            armed=cm.armed, throttle=self.thrust_in if self._direct_actuator() else self.collective,
            hover_throttle=self.hover_thrust, vz=float(v[2]), v_xy=math.hypot(float(v[0]), float(v[1])),
            rate_xy=math.hypot(float(st.w[0]), float(st.w[1])), dist_bottom=self.dist_bottom,
            climb_rate_control=not offboard or self.sp_kind == "trajectory",
            descending=landing or self.vehicle.landed,
        ))  # fmt: skip

    # -- time -----------------------------------------------------------------------------------------------
    def armed_thrusts(self, p: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray, landed: bool) -> np.ndarray:
        if self._direct_actuator():
            thrusts = np.array([thrust_from_command(c, self.params) for c in self.sp_motors])
            self.u_rel = thrusts / self.params.u_max
            return thrusts
        return super().armed_thrusts(p, v, q, w, landed)

    def publish_due(self) -> None:
        self._detect_landing()
        self._flush_texts()
        if not self.uorb_telemetry.per_step:  # lockstep: the step's telemetry goes out after the period (tick)
            self.uorb_telemetry.update()

    def tick(self) -> None:
        """One control period (lockstep), then its telemetry: the per-step streams first, then the periodic
        ones due, all stamped with the step's time (the module docstring says why)."""
        super().tick()
        tel = self.uorb_telemetry
        if tel.per_step:
            tel.emit_step()
            tel.update()

    def lockstep_tick(self) -> bool:
        """Lockstep, after a set point message: one control period (:meth:`tick`) when it answers the current
        step; for a repeat (stamped with an earlier step's time) only the step's per-step telemetry again.
        True when the clock advanced."""
        if is_repeat(self.sp_stamp_us, self.t, self.control_period):
            self.uorb_telemetry.emit_step()
            return False
        self.tick()
        return True

    def _flush_texts(self) -> None:
        for _severity, text in self.commander.texts:
            self._say(f"sitl autopilot: {text}")
        self.commander.texts.clear()
