"""The bandwidth a serial link needs, against what its baud rate carries: pure arithmetic, no I/O.

A UART carries baud / 10 bytes per second in each direction (8N1: a start bit, 8 data bits, a stop bit) and the
two directions are independent, so each is budgeted on its own and the busier one is what the line can take.
A configuration that plans more than ``MAX_LOAD`` of a direction is refused: the rest is the margin for what is
not counted (parameter and command traffic, PX4's hardware-only streams, retransmissions), and a line driven
at 100 % queues frames in the driver, which is latency before it is loss.

Flows that scale with the control (or telemetry) rate are ``per_cycle``, up to their ``cap_hz`` (PX4's
LOCAL_POSITION_NED is asked for at most 100 Hz); the others (heartbeats, PX4's own onboard MAVLink streams, its
fixed uXRCE-DDS publications) are fixed, and those the autopilot sends unasked are ``own``. ``Budget.fitting_rate``
is the highest rate at which every direction stays within ``MAX_LOAD``, what the refusal names.

Frame sizes (the links compute them from their encoders): MAVLink 2 is 12 bytes around the payload (10 header,
2 CRC; trailing zero bytes of the payload are not sent, so the full payload is an upper bound), uXRCE-DDS over
serial is the XRCE datagram plus ``tiltlink.wire.xrce.serial_framing.FRAME_OVERHEAD`` and its escapes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tiltlink.link.mavlink.streams import POSITION_MAX_HZ
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.uorb import layout
from tiltlink.wire.xrce.serial_framing import FRAME_OVERHEAD

__all__ = [
    "MAVLINK2_OVERHEAD",
    "MAX_LOAD",
    "PX4_ONBOARD_STREAMS",
    "PX4_XRCE_PUBLICATIONS",
    "Budget",
    "Flow",
    "mavlink_budget",
    "xrce_budget",
    "xrce_serial_bytes",
]

MAX_LOAD = 0.9
"""The fraction of a direction a configuration may plan to use."""
MAVLINK2_OVERHEAD = 12
"""[bytes] MAVLink 2 header (10) + CRC (2), unsigned; signing adds 13."""
_ESCAPE_SHARE = 2 / 256
"""Escaped bytes (0x7E, 0x7D) among uniformly random ones: each costs one byte more."""
XRCE_DATA_HEADER = 12
"""[bytes] an XRCE datagram of one sample: message header 4, submessage header 4, request id + object id 4."""


def xrce_serial_bytes(datagram: int) -> float:
    """[bytes] on the line for one XRCE datagram of ``datagram`` bytes, framed for serial (escapes on average)."""
    return (datagram + FRAME_OVERHEAD) * (1.0 + _ESCAPE_SHARE)


PX4_XRCE_PUBLICATIONS = (370.0, 41_000.0)
"""(datagrams/s, bytes/s) PX4 main's default uXRCE-DDS publications sent (dds_topics.yaml as built: odometry and
sensor_combined 99 Hz, attitude, local and global position 50 Hz, GPS, status, control mode, failsafe flags,
battery, ...), measured over UDP on PX4 SITL; fixed by PX4's build, not requested by the agent."""


@dataclass(frozen=True)
class Flow:
    """One stream on the line: ``frame_bytes`` per message at ``rate_hz``; ``inbound``: vehicle -> tiltlink;
    ``per_cycle``: its rate is the requested rate (scales with it), never above ``cap_hz``; ``own``: the
    autopilot sends it unasked."""

    name: str
    frame_bytes: float
    rate_hz: float
    inbound: bool
    per_cycle: bool = True
    cap_hz: float = math.inf
    own: bool = False

    def bytes_at(self, scale: float) -> float:
        """[bytes/s] when the requested rate is ``scale`` times the budget's."""
        hz = self.rate_hz * scale if self.per_cycle else self.rate_hz
        return self.frame_bytes * min(hz, self.cap_hz)

    @property
    def bytes_per_second(self) -> float:
        return self.bytes_at(1.0)


@dataclass(frozen=True)
class Budget:
    """The flows of one link configuration at ``rate_hz`` over a line of ``baud``."""

    baud: int
    rate_hz: float
    flows: tuple[Flow, ...]

    @property
    def capacity(self) -> float:
        """[bytes/s] per direction."""
        return self.baud / 10.0

    def used(self, inbound: bool) -> float:
        """[bytes/s] planned in one direction."""
        return sum(f.bytes_per_second for f in self.flows if f.inbound == inbound)

    def load(self, inbound: bool) -> float:
        return self.used(inbound) / self.capacity

    @property
    def peak(self) -> float:
        """The busier direction's share of the line."""
        return max(self.load(True), self.load(False))

    @property
    def fits(self) -> bool:
        return self.peak <= MAX_LOAD

    def _fits_at(self, rate_hz: float) -> bool:
        room = MAX_LOAD * self.capacity
        return all(sum(f.bytes_at(rate_hz / self.rate_hz) for f in self.flows if f.inbound == inbound) <= room
                   for inbound in (True, False))  # fmt: skip

    @property
    def own_bytes(self) -> float:
        """[bytes/s] in from what the autopilot sends unasked."""
        return sum(f.bytes_per_second for f in self.flows if f.inbound and f.own)

    def fitting_rate(self) -> float:
        """[Hz] the highest rate at which both directions stay within MAX_LOAD (0 when the fixed flows alone do
        not fit; inf when it fits at any rate): each direction's use grows with the rate, piecewise linearly
        (capped flows), so bisection finds it."""
        if not self._fits_at(0.0):
            return 0.0
        hi = self.rate_hz
        while self._fits_at(hi):
            hi *= 2.0
            if hi > 1e9:
                return math.inf
        lo = 0.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self._fits_at(mid) else (lo, mid)
        return lo

    def line(self) -> str:
        """What is printed at connect, e.g. ``921600 baud: 31 % used at 250 Hz (in 31 %, out 12 %)``."""
        return (f"{self.baud} baud: {100 * self.peak:.0f} % used at {self.rate_hz:g} Hz "
                f"(in {100 * self.load(True):.0f} %, out {100 * self.load(False):.0f} %)")  # fmt: skip

    def refusal(self) -> str:
        """Why this configuration cannot be flown, and which rate would fit (one line)."""
        worst = max((True, False), key=self.load)
        names = ", ".join(f.name for f in self.flows if f.inbound == worst and f.per_cycle) or "fixed flows"
        rate = self.fitting_rate()
        if rate <= 0.0:
            fix = "no rate fits: a faster baud rate is needed"
        else:
            fix = f"at most {math.floor(rate)} Hz fits (--rate, --telemetry-rate) or a faster baud rate"
        return (f"{self.baud} baud cannot carry {self.rate_hz:g} Hz: {'in' if worst else 'out'} needs "
                f"{self.used(worst) / 1e3:.1f} kB/s ({names}) of {self.capacity / 1e3:.1f} kB/s "
                f"({100 * self.load(worst):.0f} %, limit {100 * MAX_LOAD:.0f} %); {fix}")  # fmt: skip


def _mavlink_frame(msg_id: int, signed: bool) -> int:
    """[bytes] a MAVLink 2 frame of ``msg_id`` with its whole payload (extensions included)."""
    return MAVLINK2_OVERHEAD + mavlink.mavlink_map[msg_id].unpacker.size + (13 if signed else 0)


PX4_ONBOARD_STREAMS: tuple[tuple[int, float], ...] = (
    (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5.0),
    (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 5.0),
    (mavlink.MAVLINK_MSG_ID_TIMESYNC, 10.0),
    (mavlink.MAVLINK_MSG_ID_ALTITUDE, 10.0),
    (mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, 10.0),
    (mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 10.0),
    (mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, 10.0),
    (mavlink.MAVLINK_MSG_ID_VFR_HUD, 10.0),
    (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 7.8),
    (mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, 1.0),
    (mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS, 1.0),
    (mavlink.MAVLINK_MSG_ID_PING, 1.0),
    (mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0.5),
    (mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, 0.5),
    (mavlink.MAVLINK_MSG_ID_VIBRATION, 0.5),
)
"""(message id, Hz) PX4's onboard mode sends on its own and tiltlink leaves at PX4's default (docs/px4.md's
telemetry-rates table, as PX4 SITL with SIH sends them; TIMESYNC is PX4's own 10 Hz of requests): about
3.7 kB/s, 4 % of 921600 baud. Hardware streams (ESC, distance sensor, ...) flow only with that hardware and
are not counted."""

#: the set point each output mode sends over MAVLink (as ``tiltlink.link.mavlink.outputs`` packs it)
MAVLINK_SETPOINT = {
    "motors": mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS,
    "torque-thrust": mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
    "rates": mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
}


def mavlink_budget(
    baud: int, output: str, control_rate: float, telemetry_rate: float | None = None, signed: bool = False
) -> Budget:
    """What tiltlink's MAVLink link carries: what it asks for (``tiltlink.link.mavlink.streams``:
    ATTITUDE_QUATERNION at the telemetry rate, LOCAL_POSITION_NED at that rate up to ``POSITION_MAX_HZ``; a
    simulator: HIL_STATE_QUATERNION) and, from an autopilot, the rest of PX4's onboard stream set at PX4's rates
    (``PX4_ONBOARD_STREAMS``, about 3.7 kB/s); the output's set point out at the control rate, heartbeats and
    TIMESYNC at 1 Hz each way. PX4's MAV_1_RATE may scale its streams down further; that is not modelled."""
    tel = telemetry_rate or control_rate
    m = mavlink
    if output == "motors":
        telemetry = (("HIL_STATE_QUATERNION", m.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, math.inf),)
    else:
        telemetry = (("ATTITUDE_QUATERNION", m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, math.inf),
                     ("LOCAL_POSITION_NED", m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, POSITION_MAX_HZ))  # fmt: skip
    sp = MAVLINK_SETPOINT[output]
    flows = [Flow(name, _mavlink_frame(i, signed), tel, inbound=True, cap_hz=cap) for name, i, cap in telemetry]
    flows.append(Flow(m.mavlink_map[sp].msgname, _mavlink_frame(sp, signed), control_rate, inbound=False))
    own = () if output == "motors" else PX4_ONBOARD_STREAMS
    flows += [Flow(m.mavlink_map[i].msgname, _mavlink_frame(i, signed), hz, True, per_cycle=False, own=True)
              for i, hz in own]  # fmt: skip
    for inbound in (True, False):
        for name, i in (("HEARTBEAT", m.MAVLINK_MSG_ID_HEARTBEAT), ("TIMESYNC", m.MAVLINK_MSG_ID_TIMESYNC)):
            flows.append(Flow(name, _mavlink_frame(i, signed), 1.0, inbound, per_cycle=False))
    return Budget(baud, control_rate, tuple(flows))


def _message_of(topic: str) -> str:
    """``/fmu/in/actuator_motors`` -> ``ActuatorMotors``."""
    return "".join(w.capitalize() for w in topic.rsplit("/", 1)[-1].split("_"))


def xrce_budget(
    baud: int, setpoint_topics: tuple[str, ...], control_rate: float, ocm_rate: float, px4_version: str = "main"
) -> Budget:
    """What a uXRCE-DDS link over serial carries: PX4's fixed publications in (``PX4_XRCE_PUBLICATIONS``, what
    its build publishes whatever tiltlink needs), the set-point topics out at the control rate and
    offboard_control_mode at ``ocm_rate``; time sync and pings are small and not counted."""
    datagrams, payload = PX4_XRCE_PUBLICATIONS
    flows = [Flow("PX4's publications", xrce_serial_bytes(payload / datagrams), datagrams, True, False, own=True)]
    for topic in setpoint_topics:
        body = layout(_message_of(topic), px4_version).size
        flows.append(Flow(topic.rsplit("/", 1)[-1], xrce_serial_bytes(XRCE_DATA_HEADER + body), control_rate, False))
    ocm = layout("OffboardControlMode", px4_version).size
    flows.append(Flow("offboard_control_mode", xrce_serial_bytes(XRCE_DATA_HEADER + ocm), ocm_rate, False,
                      per_cycle=ocm_rate >= control_rate))  # fmt: skip
    return Budget(baud, control_rate, tuple(flows))
