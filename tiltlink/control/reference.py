"""References: what the vehicle should do at time t, as pure functions of time: the :class:`Reference` value and
the :class:`Scenario` interface.

A :class:`Reference` is position-level (p, v, a, yaw, yaw rate: the position loop (48)-(52) turns it into an
attitude reference) or, when ``q_d`` is set, attitude-level (q_d, ω_d, ω̇_d in B_d and the collective thrust f; a
``None`` f means "hold altitude with (49)").

Where the references are: the scenarios (``hover``, ``step``, ``reorient``, a CSV trajectory, and
``make_scenario``) in :mod:`tiltlink.control.scenarios`; the flip of Sec. VI-B2 in :mod:`tiltlink.control.flip`;
a real flight's takeoff, scenario and landing (:class:`~tiltlink.control.mission.Mission`) and the interrupted
flight's way down (``Landing``) in :mod:`tiltlink.control.mission`.

For set-point references ω_d = (0, 0, yaw rate) and ω̇_d = 0 (the nominal manoeuvre is hover).
"""

from __future__ import annotations

from typing import NamedTuple

from tiltlink.control.quat import Quat, Vec3

ZERO: Vec3 = (0.0, 0.0, 0.0)


class Reference(NamedTuple):
    p: Vec3  # [m] desired position, inertial (z up)
    v: Vec3 = ZERO  # [m/s]
    a: Vec3 = ZERO  # [m/s²] feed-forward acceleration
    yaw: float = 0.0  # [rad] desired yaw about the thrust axis, (52)
    yaw_rate: float = 0.0  # [rad/s]
    q_d: Quat | None = None  # attitude-level override
    w_d: Vec3 = ZERO  # [rad/s] in B_d (attitude-level only)
    dw_d: Vec3 = ZERO  # [rad/s²] in B_d (attitude-level only)
    f: float | None = None  # [N] collective thrust (attitude-level only); None: hold altitude via (49)


class Scenario:
    """A named reference over ``[0, duration]`` that starts hovering at ``start`` (position, yaw)."""

    name: str = "scenario"
    duration: float = 5.0
    start: tuple[Vec3, float] = ((0.0, 0.0, 1.0), 0.0)

    def reference(self, t: float) -> Reference:
        raise NotImplementedError


def quintic(s: float) -> tuple[float, float, float]:
    """Quintic 0 -> 1 on s in [0, 1]: value, first and second derivative (zero rate and acceleration at ends)."""
    s = min(max(s, 0.0), 1.0)
    return (
        s * s * s * (10.0 - 15.0 * s + 6.0 * s * s),
        30.0 * s * s * (1.0 - s) ** 2,
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )
