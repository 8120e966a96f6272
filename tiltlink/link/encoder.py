"""``SetpointEncoder``: a controller output -> the set point of one output mode, pure and shared by every link.

Every command leaving here is finite and inside its range; each normalization is the exact inverse of what
the receiving side applies (the built-in SITL, PX4), so the torque the law asked for is the torque the vehicle
gets whenever it is attainable. The links only pack the numbers into their messages (MAVLink:
``tiltlink.link.mavlink.outputs``; Zenoh: uORB set-point topics).

``motors`` (MAVLink HIL_ACTUATOR_CONTROLS to a simulator, Zenoh ``actuator_motors``): per rotor i, relative
thrust rel_i = u_i / u_max [-] and command c_i in [0, 1] solving f c^2 + (1 - f) c = rel_i, with
f = ``thrust_model_factor`` (PX4 THR_MDL_FAC):
c = 2 rel / ((1 - f) + sqrt((1 - f)^2 + 4 f rel)) (the positive root, free of cancellation).
Channel order = config rotor order.

``torque-thrust`` (MAVLink SET_ACTUATOR_CONTROL_TARGET group 0, PX4 <= v1.13, body FRD; over
Zenoh ``vehicle_torque_setpoint`` + ``vehicle_thrust_setpoint`` in the allocator's units from the start):
roll = s_rp tau_x / T_max, pitch = s_rp tau_y / T_max, yaw = s_y tau_z / T_max, throttle = s_t f / T_max, with
T_max = u_max [N] and the scales of PX4's v1.13 mixer generator for the geometry (:func:`px4_v113_scales`: the
pseudo-inverse M of the FRD effectiveness, s_rp = max(|M_roll|, |M_pitch|) / sqrt(n/2), s_y = max |M_yaw|,
s_t = mean of M_thrust). For the plus and X quads this is roll = tau_x / (2 L T_max), pitch = tau_y / (2 L T_max),
yaw = tau_z / (4 kappa T_max), throttle = f / (4 T_max) (L arm length [m], kappa [N m / N]). Roll, pitch, yaw
are clamped to [-1, 1], throttle to [0, 1]. The applied (allocated) f and tau are sent, so PX4's mixer
reproduces the rotor thrusts exactly. Once PX4's CA_ROTOR* are read (``use_units``), each axis is divided by the
physical size of PX4's own normalized unit instead (``tiltlink.px4.units``; the same numbers when PX4's
geometry is the config's).

``rates`` (MAVLink SET_ATTITUDE_TARGET, PX4 v1.14+; Zenoh ``vehicle_rates_setpoint``; body FRD): body rates
omega_sp = omega_d + K_d^-1 (P terms of (21)) [rad/s], computed by the controller
(``ControlOutput.rates_sp``) and clamped to +-``max_rate``; thrust = f_des / (n u_max) in [0, 1] (f_des over
PX4's own thrust unit once its CA_ROTOR* are read); type_mask 128 (ignore attitude). With an autopilot whose
rate loop is proportional with gain K_d, tau = K_d (omega_sp - omega) = k_p q~ + K_d (omega_d - omega): law (21)
is reproduced (``--px4-rate-gains match`` makes PX4's so). Lost: the prioritized allocation (it runs on the
vehicle, with PX4's own desaturation), rotor-lag compensation and the controller's feed-forward terms
J omega_d_dot and omega x J omega.

The safety gate's hold (``hold``): in ``rates`` a held body-rate set point keeps PX4's rate loop turning the
vehicle through the gate's grace and PX4's COM_OF_LOSS_T, so the hold is a level attitude at the last heading with
about hover thrust (``tiltlink.px4.setpoints.level_hold``: 8 numbers, zero rates, thrust, the attitude FRD -> NED);
the MAVLink link sends it as SET_ATTITUDE_TARGET using the attitude and ignoring the rates, the uORB links
(Zenoh, uXRCE-DDS) have no attitude set point and send its zero body rates with that thrust. ``motors`` and
``torque-thrust`` hold the last command.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tiltlink.control.controller import ControlOutput
from tiltlink.control.geometry import Geometry
from tiltlink.px4.setpoints import clamp, level_hold, motor_command, rates_thrust, torque_thrust_setpoint
from tiltlink.px4.units import AllocatorUnits
from tiltlink.wire.frames import Quat, body_flu_to_frd

MODES = ("motors", "torque-thrust", "rates")
#: the numbers one set point carries, in the output mode's own units (normalized, FRD where applicable)
Commands = tuple[float, ...]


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


class SetpointEncoder:
    """The set point of output mode ``mode`` for the vehicle ``geometry``: ``commands(out)`` -> the numbers sent
    (in the message's units, FRD where applicable), ``idle()`` -> the numbers while disarmed / on the ground.

    ``max_rate`` [rad/s]: the rates-mode clamp. ``torque_units``: normalize torque-thrust with PX4's allocator
    units from the start (Zenoh: PX4 v1.14+), else with PX4 v1.13's mixer scales until ``use_units``.
    """

    def __init__(
        self, mode: str, geometry: Geometry, max_rate: float = 30.0, torque_units: AllocatorUnits | None = None
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown output mode {mode!r}; choose one of {', '.join(MODES)}")
        if mode == "torque-thrust" and geometry.n_rotors != 4 and torque_units is None:
            raise ValueError("torque-thrust output needs 4 rotors (PX4's group-0 scaling)")
        self.mode = mode
        self.n = int(geometry.n_rotors)
        self.u_min = float(geometry.u_min)
        self.u_max = float(geometry.u_max)
        self.fac = float(geometry.thrust_model_factor)
        self.tt_scales = px4_v113_scales(geometry)  # torque-thrust normalization
        self.tt_units: AllocatorUnits | None = torque_units  # PX4's own units, replacing tt_scales
        self.thrust_unit = self.n * self.u_max  # rates: [N] per unit of normalized thrust
        self.max_rate = float(max_rate)

    def use_units(self, units: AllocatorUnits) -> None:
        """Normalize with PX4's units as PX4 derives them from its CA_ROTOR* (``px4_units.allocator_units``):
        ``rates`` thrust = f / units.thrust, ``torque-thrust`` every axis. Called at connect time, before flying."""
        self.thrust_unit = float(units.thrust)
        if self.mode == "torque-thrust":
            self.tt_units = units

    def commands(self, out: ControlOutput) -> Commands:
        """The commands of this mode for ControlOutput ``out`` (finite, in range)."""
        if self.mode == "motors":
            u_max, fac = self.u_max, self.fac
            return tuple(motor_command(u, u_max, fac) for u in out.u)
        if self.mode == "torque-thrust":
            if self.tt_units is not None:
                return torque_thrust_setpoint(out.f, out.tau, self.tt_units)
            return torque_thrust_controls(out.f, out.tau, self.tt_scales, self.u_max)
        return rates_thrust(out.rates_sp, out.f_des, 1, self.thrust_unit, self.max_rate)

    def hold(self, last: Commands, q: Quat, hover_force: float) -> Commands:
        """What the safety gate holds after ``last`` (the last safe command) at attitude ``q`` (body FLU -> NWU):
        ``rates``: a level attitude at the heading of ``q`` with ``last``'s thrust kept near the hover thrust
        ``hover_force`` [N] (``level_hold``); other modes: ``last`` itself."""
        if self.mode != "rates":
            return last
        return level_hold(q, last[3], hover_force / self.thrust_unit)

    def idle(self) -> Commands:
        """Commands on the ground / disarmed: motors stopped, zero torque and thrust, zero rates."""
        if self.mode == "motors":
            return (0.0,) * self.n
        return (0.0, 0.0, 0.0, 0.0)


__all__ = [
    "MODES",
    "Commands",
    "SetpointEncoder",
    "px4_v113_scales",
    "torque_thrust_controls",
    "torque_thrust_from_controls",
]
