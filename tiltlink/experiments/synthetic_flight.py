"""Recording cost at 1 kHz: ``python -m bench.recorder`` prints one JSON object.

A closed-loop demo flight (the hummingbird of Table I, ``step`` scenario, rigid body integrated at the
control rate) runs the work of one bridge cycle: pack and parse the telemetry frames (ATTITUDE_QUATERNION,
LOCAL_POSITION_NED) into `Telemetry`, `Controller.step`, encode the commands, pack the set-point frame. It
runs unpaced (as fast as possible), with `NullRecorder` and with `Recorder`, recording exactly what the bridge
records per cycle (state, reference, errors, control, timing, pose, two MAVLink frames in and one out: 10
messages).

Printed: ``msgs_per_s`` (messages recorded per second of recording work), ``loop_overhead_fraction`` (added
time per cycle / the 1 ms cycle period, with the default encoder: orjson when installed),
``loop_overhead_fraction_stdlib_json`` (the same with the standard-library encoder),
``loop_overhead_fraction_mcap_writer`` (default encoder, the mcap library's own ``Writer``), ``overhead_vs_work``
(added time / the cycle's own work), the per-cycle times [us] and the file size per second of flight.
Times are process CPU time (``time.process_time``: all threads, so the recorder's background flushes count),
best of three interleaved runs, so other processes on a shared machine disturb them little.

`demo_flight` is reused by the tests to produce a realistic log.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from tiltlink.control import quat
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions, VehicleState
from tiltlink.control.reference import Mission, make_scenario
from tiltlink.link.mavlink.outputs import OutputEncoder
from tiltlink.link.mavlink.telemetry import Telemetry
from tiltlink.log import CycleTiming, FlightRecorder, NullRecorder, WireRecord
from tiltlink.log.metadata import flight_metadata
from tiltlink.log.recorder import Recorder
from tiltlink.wire.frames import body_flu_to_frd, quat_nwu_flu_to_ned_frd, vec_nwu_to_ned
from tiltlink.wire.mavlink import field_types, mavlink

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "hummingbird.toml"


def wire_record(msg: Any) -> WireRecord:
    """The log record of a pymavlink message (packed or parsed, so that ``get_msgbuf`` is its exact bytes)."""
    fields = msg.to_dict()
    fields.pop("mavpackettype", None)
    return WireRecord(
        "mavlink",
        msg.get_msgId(),
        msg.get_type(),
        msg.get_srcSystem(),
        msg.get_srcComponent(),
        bytes(msg.get_msgbuf()),
        fields,
        field_types(msg),
    )


def demo_flight(
    rec: FlightRecorder,
    cycles: int = 2000,
    rate_hz: float = 1000.0,
    scenario: str = "step",
    options: ControllerOptions | None = None,
    config_path: str | Path = CONFIG,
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
        out = ctl.step(state, ref)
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
            rec.cycle(t_ns, state, ref, out, phase, cmds, timing, exact_reference=exact_reference)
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
        load_config(CONFIG),
        options or ControllerOptions(),
        output="motors",
        scenario=scenario,
        command_line=["bench.recorder", "demo"],
        max_rate=30.0,
        control_rate=1000.0,
    )


def main() -> int:
    cycles = int(os.environ.get("BENCH_CYCLES", "3000"))
    period = 1e-3
    # warm-up (imports, caches)
    demo_flight(NullRecorder(), cycles=200, events=False)
    runs_null: list[float] = []
    runs_rec: dict[str, list[float]] = {"auto": [], "json": [], "mcap-writer": []}
    size = 0
    messages = 0
    encoder = ""
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(3):  # interleaved, best of 3: the machine is shared
            t0 = time.process_time()
            demo_flight(NullRecorder(), cycles=cycles, events=False)
            runs_null.append(time.process_time() - t0)
            for kind, runs in runs_rec.items():
                path = Path(tmp) / f"bench{i}{kind}.mcap"
                t0 = time.process_time()
                options: dict[str, str] = {"writer": "mcap"} if kind == "mcap-writer" else {"encoder": kind}
                with Recorder(path, demo_metadata(), **options) as rec:  # type: ignore[arg-type]
                    demo_flight(rec, cycles=cycles, events=False)
                    messages = rec.messages
                runs.append(time.process_time() - t0)
                if kind == "auto":
                    size = path.stat().st_size
                    encoder = rec.encoder
    t_null, t_rec = min(runs_null) / cycles, min(runs_rec["auto"]) / cycles
    added = max(0.0, t_rec - t_null)
    added_json = max(0.0, min(runs_rec["json"]) / cycles - t_null)
    added_mcap = max(0.0, min(runs_rec["mcap-writer"]) / cycles - t_null)
    result = {
        "msgs_per_s": (messages / cycles) / added if added > 0 else math.inf,
        "loop_overhead_fraction": added / period,
        "overhead_vs_work": added / t_null,
        "cycle_work_us": t_null * 1e6,
        "cycle_recording_us": added * 1e6,
        "msgs_per_cycle": messages / cycles,
        "bytes_per_flight_s": size / (cycles * period),
        "cycles": cycles,
        "encoder": encoder,
        "loop_overhead_fraction_stdlib_json": added_json / period,
        "loop_overhead_fraction_mcap_writer": added_mcap / period,
    }
    json.dump(result, sys.stdout)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
