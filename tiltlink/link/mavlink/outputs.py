"""ControlOutput -> the MAVLink setpoint of each output mode, with the documented normalizations.

Every command leaving here is finite and inside its range; each normalization is the exact inverse of what
the receiving side applies (the built-in SITL, PX4), so the torque the law asked for is the torque the vehicle
gets whenever it is attainable.

``motors`` (HIL_ACTUATOR_CONTROLS to a simulator): per rotor i, relative thrust rel_i = u_i / u_max [-] and
command c_i in [0, 1] solving f c^2 + (1 - f) c = rel_i, with f = ``thrust_model_factor`` (PX4 THR_MDL_FAC):
c = 2 rel / ((1 - f) + sqrt((1 - f)^2 + 4 f rel)) (the positive root, free of cancellation).
Channel order = config rotor order.

``torque-thrust`` (SET_ACTUATOR_CONTROL_TARGET group 0, PX4 <= v1.13, body FRD):
roll = s_rp tau_x / T_max, pitch = s_rp tau_y / T_max, yaw = s_y tau_z / T_max, throttle = s_t f / T_max, with
T_max = u_max [N] and the scales of PX4's v1.13 mixer generator for the geometry (:func:`px4_v113_scales`: the
pseudo-inverse M of the FRD effectiveness, s_rp = max(|M_roll|, |M_pitch|) / sqrt(n/2), s_y = max |M_yaw|,
s_t = mean of M_thrust). For the plus and X quads this is roll = tau_x / (2 L T_max), pitch = tau_y / (2 L T_max),
yaw = tau_z / (4 kappa T_max), throttle = f / (4 T_max) (L arm length [m], kappa [N m / N]). Roll, pitch, yaw
are clamped to [-1, 1], throttle to [0, 1]. The applied (allocated) f and tau are sent, so PX4's mixer
reproduces the rotor thrusts exactly. Once PX4's CA_ROTOR* are read (``use_units``), each axis is divided by the
physical size of PX4's own normalized unit instead (``tiltlink.px4.units``; the same numbers when PX4's
geometry is the config's).

``rates`` (SET_ATTITUDE_TARGET, PX4 v1.14+, body FRD): body rates
omega_sp = omega_d + K_d^-1 (P terms of (21)) [rad/s], computed by the controller
(``ControlOutput.rates_sp``) and clamped to +-``max_rate``; thrust = f_des / (n u_max) in [0, 1] (f_des over
PX4's own thrust unit once its CA_ROTOR* are read); type_mask 128 (ignore attitude). With an autopilot whose
rate loop is proportional with gain K_d, tau = K_d (omega_sp - omega) = k_p q~ + K_d (omega_d - omega): law (21)
is reproduced (``--px4-rate-gains match`` makes PX4's so). Lost: the prioritized allocation (it runs on the
vehicle, with PX4's own desaturation), rotor-lag compensation and the controller's feed-forward terms
J omega_d_dot and omega x J omega.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tiltlink.control.controller import ControlOutput
from tiltlink.control.geometry import Geometry
from tiltlink.px4.setpoints import clamp, motor_command, motor_thrust, rates_thrust, torque_thrust_setpoint
from tiltlink.px4.units import AllocatorUnits
from tiltlink.wire.frames import body_flu_to_frd
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.mavlink_framing import FramePacker

MODES = ("motors", "torque-thrust", "rates")

#: SET_ATTITUDE_TARGET type_mask: use body rates and thrust, ignore the attitude quaternion.
ATTITUDE_TARGET_RATES_THRUST = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE  # 128
#: HIL_ACTUATOR_CONTROLS mode: MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.
HIL_MODE_ARMED = 129
HIL_MODE_DISARMED = 1
#: HIL_ACTUATOR_CONTROLS flags bit 0: lockstep.
HIL_FLAG_LOCKSTEP = 1
_ZEROS16 = (0.0,) * 16


def px4_v113_scales(geometry: Geometry) -> tuple[float, float, float]:
    """(s_rp, s_y, s_t) [1/m, N/(N m), -] of PX4's v1.13 multirotor mixer generator for this rotor geometry.

    The FRD effectiveness of rotor i (at x_i forward, y_i left, spin s_i = +1 cw) per newton is
    (tau_x, tau_y, tau_z, f) = (y_i, x_i, -s_i kappa, 1); M = pinv of that 4 x n matrix. The generator normalizes
    roll and pitch by one shared divisor, yaw by its largest entry and thrust by its mean, so that a control c_j
    means a wrench c_j T_max / s_j.
    """
    rotors = zip(geometry.positions, geometry.spin, strict=True)
    a = np.array([(y, x, -s * geometry.kappa, 1.0) for (x, y), s in rotors]).T
    m = np.linalg.pinv(a)
    n = a.shape[1]
    s_rp = max(float(np.linalg.norm(m[:, 0])), float(np.linalg.norm(m[:, 1]))) / math.sqrt(n / 2.0)
    s_y = float(np.max(np.abs(m[:, 2])))
    thrust = m[:, 3][np.abs(m[:, 3]) > 1e-9]
    return s_rp, s_y, float(np.mean(thrust))


def torque_thrust_controls(
    f: float, tau: Sequence[float], scales: tuple[float, float, float], u_max: float
) -> tuple[float, float, float, float]:
    """Group-0 (roll, pitch, yaw, throttle) for collective thrust f [N] and body FLU torque tau [N m]."""
    tx, ty, tz = body_flu_to_frd((tau[0], tau[1], tau[2]))
    s_rp, s_y, s_t = scales
    return (
        clamp(s_rp * tx / u_max, -1.0, 1.0),
        clamp(s_rp * ty / u_max, -1.0, 1.0),
        clamp(s_y * tz / u_max, -1.0, 1.0),
        clamp(s_t * f / u_max, 0.0, 1.0),
    )


def torque_thrust_from_controls(
    controls: Sequence[float], scales: tuple[float, float, float], u_max: float
) -> tuple[float, tuple[float, float, float]]:
    """Inverse of ``torque_thrust_controls``: (f [N], tau FLU [N m]) as the SITL applies it. For tests."""
    roll, pitch, yaw, thr = controls[0], controls[1], controls[2], controls[3]
    s_rp, s_y, s_t = scales
    tau_frd = (roll * u_max / s_rp, pitch * u_max / s_rp, yaw * u_max / s_y)
    return thr * u_max / s_t, body_flu_to_frd(tau_frd)


class OutputEncoder:
    """Turns a ControlOutput into the commands and the MAVLink message of one output mode.

    ``commands(out)`` -> the numbers sent (tuple, in the message's units, FRD where applicable);
    ``idle()`` -> the commands while disarmed / on the ground; ``message(commands, t_us, armed)`` -> the
    pymavlink message to send.
    """

    def __init__(
        self,
        mode: str,
        geometry: Geometry,
        target_system: int = 1,
        target_component: int = 1,
        max_rate: float = 30.0,
        lockstep: bool = True,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown output mode {mode!r}; choose one of {', '.join(MODES)}")
        if mode == "torque-thrust" and geometry.n_rotors != 4:
            raise ValueError("torque-thrust output needs 4 rotors (PX4's group-0 scaling)")
        self.mode = mode
        self.n = int(geometry.n_rotors)
        self.u_min = float(geometry.u_min)
        self.u_max = float(geometry.u_max)
        self.fac = float(geometry.thrust_model_factor)
        self.tt_scales = px4_v113_scales(geometry)  # torque-thrust normalization
        self.tt_units: AllocatorUnits | None = None  # PX4's own units (use_units), replacing tt_scales
        self.thrust_unit = self.n * self.u_max  # rates: [N] per unit of normalized thrust
        self.max_rate = float(max_rate)
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.hil_flags = HIL_FLAG_LOCKSTEP if lockstep else 0
        self._hil_pad = (0.0,) * (16 - self.n)
        self._act_pad = (0.0,) * 4
        msg_id = {
            "motors": mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS,
            "torque-thrust": mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
            "rates": mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
        }[mode]
        self.packer = FramePacker(msg_id)

    def use_units(self, units: AllocatorUnits) -> None:
        """Normalize with PX4's units as PX4 derives them from its CA_ROTOR* (``tiltlink.px4.units.allocator_units``):
        ``rates`` thrust = f / units.thrust, ``torque-thrust`` every axis. Called at connect time, before flying."""
        self.thrust_unit = float(units.thrust)
        if self.mode == "torque-thrust":
            self.tt_units = units

    def commands(self, out: ControlOutput) -> tuple[float, ...]:
        """The commands of this mode for ControlOutput ``out`` (finite, in range)."""
        if self.mode == "motors":
            u_max, fac = self.u_max, self.fac
            return tuple(motor_command(u, u_max, fac) for u in out.u)
        if self.mode == "torque-thrust":
            if self.tt_units is not None:
                return torque_thrust_setpoint(out.f, out.tau, self.tt_units)
            return torque_thrust_controls(out.f, out.tau, self.tt_scales, self.u_max)
        return rates_thrust(out.rates_sp, out.f_des, 1, self.thrust_unit, self.max_rate)

    def idle(self) -> tuple[float, ...]:
        """Commands on the ground / disarmed: motors stopped, zero torque and thrust, zero rates."""
        if self.mode == "motors":
            return (0.0,) * self.n
        return (0.0, 0.0, 0.0, 0.0)

    def wire(self, commands: Sequence[float], time_usec: int, armed: bool = True) -> tuple:
        """The payload of ``message(...)`` in wire order, for ``self.packer`` (the fast path; same bytes)."""
        if self.mode == "motors":
            controls = tuple(commands) + self._hil_pad if armed else _ZEROS16
            return (time_usec, self.hil_flags, *controls, HIL_MODE_ARMED if armed else HIL_MODE_DISARMED)
        if self.mode == "torque-thrust":
            return (time_usec, *commands, *self._act_pad, 0, self.target_system, self.target_component)
        p, q, r, thrust = commands
        return (
            (time_usec // 1000) & 0xFFFFFFFF,
            1.0, 0.0, 0.0, 0.0,
            p, q, r, thrust,
            self.target_system, self.target_component, ATTITUDE_TARGET_RATES_THRUST,
        )  # fmt: skip

    def message(self, commands: Sequence[float], time_usec: int, armed: bool = True) -> Any:
        """The MAVLink message carrying ``commands``."""
        if self.mode == "motors":
            controls = tuple(commands) + self._hil_pad if armed else (0.0,) * 16
            return mavlink.MAVLink_hil_actuator_controls_message(
                time_usec, controls, HIL_MODE_ARMED if armed else HIL_MODE_DISARMED, self.hil_flags
            )
        if self.mode == "torque-thrust":
            return mavlink.MAVLink_set_actuator_control_target_message(
                time_usec, 0, self.target_system, self.target_component, tuple(commands) + self._act_pad
            )
        p, q, r, thrust = commands
        return mavlink.MAVLink_set_attitude_target_message(
            (time_usec // 1000) & 0xFFFFFFFF,
            self.target_system,
            self.target_component,
            ATTITUDE_TARGET_RATES_THRUST,
            (1.0, 0.0, 0.0, 0.0),
            p,
            q,
            r,
            thrust,
        )


__all__ = [
    "MODES",
    "OutputEncoder",
    "motor_command",
    "motor_thrust",
    "px4_v113_scales",
    "rates_thrust",
    "torque_thrust_controls",
    "torque_thrust_from_controls",
]
