"""A synthetic recorded flight without a vehicle: `demo_flight` flies a closed loop (the hummingbird of Table I,
``step`` scenario, a rigid body integrated at the control rate by explicit Euler) through the work of one bridge
cycle per step: telemetry packed and parsed as MAVLink (ATTITUDE_QUATERNION, LOCAL_POSITION_NED) into
`Telemetry`, `Controller.step`, the set point encoded and packed; and records on a `FlightRecorder` exactly what
the bridge records per cycle (state, reference, errors, control, timing, pose, two MAVLink frames in and one out).

It gives the tests a realistic log with known content in a fraction of a second and ``bench.recorder`` the
recording cost per cycle; it lives here (not in tests/ or bench/) so both import it without importing each other,
and in this layer because it drives the MAVLink link's telemetry parser and output encoder and the log together.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from tiltlink.control import quat
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions, VehicleState
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.common import DEFAULT_CONFIG
from tiltlink.link.mavlink.outputs import OutputEncoder
from tiltlink.link.mavlink.telemetry import Telemetry
from tiltlink.link.mavlink.vehicle import wire_record
from tiltlink.log import CycleRecord, CycleTiming, FlightRecorder
from tiltlink.log.metadata import flight_metadata
from tiltlink.wire.frames import body_flu_to_frd, quat_nwu_flu_to_ned_frd, vec_nwu_to_ned
from tiltlink.wire.mavlink import mavlink


def demo_flight(
    rec: FlightRecorder,
    cycles: int = 2000,
    rate_hz: float = 1000.0,
    scenario: str = "step",
    options: ControllerOptions | None = None,
    config_path: str | Path = DEFAULT_CONFIG,
    events: bool = True,
    exact_reference: bool = True,
    frames_after_cycle: bool = False,
) -> dict[str, Any]:
    """Fly ``cycles`` control cycles of a closed-loop demo and record them on ``rec`` like the bridge does.

    ``exact_reference=False`` leaves out the optional reference fields (yaw_rate, override, f), as a recorder
    caller that only fills the contract's fields would; ``frames_after_cycle=True`` logs the received frames
    after the cycle's messages, just before the set-point frame (as `tiltlink.bridge.loop` does). Returns
    ``{"cycles", "events", "work_s"}``: cycle count, events recorded and the time spent in the non-recording
    work [s].
    """
    config = load_config(config_path)
    options = options or ControllerOptions()
    ctl = Controller(config, options)
    enc = OutputEncoder("motors", config.geometry)
    mission = Mission(make_scenario(scenario), takeoff=1.5, settle=0.5, land=1.0)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    tel = Telemetry()
    m, (jx, jy, jz), g = config.mass, config.inertia, config.gravity
    dt = 1.0 / rate_hz
    p, v = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    q, w = (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    n_events = 0
    if events:
        rec.event(0, "INFO", "connected to demo vehicle")
        rec.event(0, "INFO", "armed; mode OFFBOARD")
        n_events = 2
    work = 0.0
    recording = rec.enabled
    integral = None  # the position integrator when options.position_integral
    for k in range(cycles):
        t = k * dt
        t_ns = round(t * 1e9)
        c0 = time.perf_counter()
        # telemetry frames in (as a PX4 link sends them: NED/FRD, float32), parsed and converted as the bridge does
        ms = int(t * 1e3)
        att = mavlink.MAVLink_attitude_quaternion_message(
            ms, *quat_nwu_flu_to_ned_frd(q), *body_flu_to_frd(w), [0.0, 0.0, 0.0, 0.0]
        )
        pos = mavlink.MAVLink_local_position_ned_message(ms, *vec_nwu_to_ned(p), *vec_nwu_to_ned(v))
        frames_in = []
        for m_in in (pos, att):
            raw_in = m_in.pack(mav)
            msg_in = parser.parse_char(raw_in)
            tel.update(msg_in, t)
            frames_in.append(msg_in)
        state = VehicleState(t, tel.p, tel.v, tel.q, tel.w)
        ref = mission.reference(t)
        phase = mission.phase(t)
        out = ctl.step(state, ref, integral)
        integral = out.integral
        cmds = enc.commands(out)
        msg_out = enc.message(cmds, int(t * 1e6))
        msg_out.pack(parser)
        work += time.perf_counter() - c0
        # record like tiltlink.bridge.loop does (it skips all of this when the recorder is not enabled)
        if recording:
            if not frames_after_cycle:
                for msg_in in frames_in:
                    rec.log_wire("in", t_ns, wire_record(msg_in))
            timing: CycleTiming = {"period_s": dt, "compute_s": 1e-4, "telemetry_age_s": 2e-4, "late": False}
            rec.cycle(CycleRecord(t_ns, state, ref, out, phase, cmds, timing, exact_reference))
            if frames_after_cycle:  # as tiltlink.bridge.loop does: received frames logged after the set point
                for msg_in in frames_in:
                    rec.log_wire("in", t_ns, wire_record(msg_in))
            rec.log_wire("out", t_ns, wire_record(msg_out))
        # rigid body, explicit Euler at the control rate (applied virtual input)
        a_w = quat.rotate_inv(q, (0.0, 0.0, out.f / m))
        a = (a_w[0], a_w[1], a_w[2] - g)
        if p[2] <= 0.0 and a[2] < 0.0:  # on the ground
            a, v = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        tx, ty, tz = out.tau
        wx, wy, wz = w
        dw = (
            (tx - (jz - jy) * wy * wz) / jx,
            (ty - (jx - jz) * wz * wx) / jy,
            (tz - (jy - jx) * wx * wy) / jz,
        )
        p = (p[0] + dt * v[0], p[1] + dt * v[1], max(0.0, p[2] + dt * v[2]))
        v = (v[0] + dt * a[0], v[1] + dt * a[1], v[2] + dt * a[2])
        dq = quat.hamilton_mul(q, (0.0, 0.5 * wx, 0.5 * wy, 0.5 * wz))
        qn = (q[0] + dt * dq[0], q[1] + dt * dq[1], q[2] + dt * dq[2], q[3] + dt * dq[3])
        nq = math.sqrt(sum(x * x for x in qn))
        q = (qn[0] / nq, qn[1] / nq, qn[2] / nq, qn[3] / nq)
        w = (wx + dt * dw[0], wy + dt * dw[1], wz + dt * dw[2])
    if events:
        rec.event(round(cycles * dt * 1e9), "INFO", "landed; disarmed")
        n_events += 1
    return {"cycles": cycles, "events": n_events, "work_s": work}


def demo_metadata(scenario: str = "step", options: ControllerOptions | None = None) -> dict[str, str]:
    """Metadata of a demo flight (as `tiltlink run` would write it)."""
    return flight_metadata(
        load_config(DEFAULT_CONFIG),
        options or ControllerOptions(),
        output="motors",
        scenario=scenario,
        command_line=["tiltlink.experiments.synthetic_flight", "demo"],
        max_rate=30.0,
        control_rate=1000.0,
    )


__all__ = ["demo_flight", "demo_metadata"]
