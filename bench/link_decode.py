"""The MAVLink link's receive cost per message, by message type: ``python -m bench.link_decode`` prints JSON.

One ``MavlinkLink`` (the bridge's, as against PX4 in real time) bound on a loopback UDP port; a second socket in
this process sends it frames packed by pymavlink, one datagram per message as PX4 sends them, and the link's
``poll(0)`` takes each (read, frame, filter, decode, route, telemetry). Timed per message type, without and with
recording (``record_wire`` and the ``drain_records`` the bridge runs after each cycle, which builds the log's
``WireRecord``). Times are process CPU time [us per message] (``time.process_time`` around the link's work only,
not the sender's), best of ``--repeat`` interleaved runs, so a loaded machine disturbs them little.

``per_cycle_us``: the sum of rate x cost over a stream set at a control rate (``--rate``), per control cycle:
``px4_onboard_defaults`` is what PX4's onboard link sends before the bridge asks for anything, with attitude
and position raised to the control rate (what the bridge asked for until it also turned streams off);
``bridge_requested`` is what the bridge asks for now (``tiltlink.link.mavlink.streams``, when present).
"""

from __future__ import annotations

import argparse
import json
import math
import socket
import time
from pathlib import Path
from typing import Any

from tiltlink.control.config import load_config
from tiltlink.link.mavlink.vehicle import MavlinkLink
from tiltlink.wire.mavlink import mavlink, new_parser

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "sih_quadx.toml"

#: PX4's onboard-link default rates [Hz] of the messages this bench sends (PX4 SITL with SIH, observed)
ONBOARD_HZ = {
    "ATTITUDE": 100.0,
    "ATTITUDE_QUATERNION": 50.0,
    "HIGHRES_IMU": 50.0,
    "GLOBAL_POSITION_INT": 50.0,
    "LOCAL_POSITION_NED": 30.0,
    "ODOMETRY": 30.0,
    "ALTITUDE": 10.0,
    "ATTITUDE_TARGET": 10.0,
    "POSITION_TARGET_LOCAL_NED": 10.0,
    "SERVO_OUTPUT_RAW": 10.0,
    "VFR_HUD": 10.0,
    "TIMESYNC": 10.0,
    "GPS_RAW_INT": 8.0,
    "SYS_STATUS": 5.0,
    "EXTENDED_SYS_STATE": 5.0,
    "HEARTBEAT": 1.0,
}


def sample_messages() -> dict[str, Any]:
    """One pymavlink message per type, with plausible values (hovering 1 m up, disarmed)."""
    m = mavlink
    nan21 = [math.nan] * 21
    return {
        "ATTITUDE": m.MAVLink_attitude_message(1000, 0.01, -0.02, 1.5, 0.001, 0.002, -0.003),
        "ATTITUDE_QUATERNION": m.MAVLink_attitude_quaternion_message(
            1000, 0.7, 0.01, -0.02, 0.71, 0.001, 0.002, -0.003, [0.0] * 4
        ),
        "HIGHRES_IMU": m.MAVLink_highres_imu_message(
            1000000, 0.1, 0.2, -9.8, 0.001, 0.002, 0.003, 0.2, 0.0, 0.4, 1013.0, 0.0, 489.0, 20.0, 63, 0
        ),
        "GLOBAL_POSITION_INT": m.MAVLink_global_position_int_message(
            1000, 473977413, 85455928, 489386, 1000, 1, -2, 3, 9000
        ),
        "LOCAL_POSITION_NED": m.MAVLink_local_position_ned_message(1000, 0.1, 0.2, -1.0, 0.01, 0.02, -0.03),
        "ODOMETRY": m.MAVLink_odometry_message(
            1000000,
            1,
            1,
            0.1,
            0.2,
            -1.0,
            [0.7, 0.01, -0.02, 0.71],
            0.01,
            0.02,
            -0.03,
            0.001,
            0.002,
            -0.003,
            nan21,
            nan21,
            0,
            2,
            100,
        ),
        "ALTITUDE": m.MAVLink_altitude_message(1000000, 489.0, 489.0, 1.0, 1.0, 1.0, math.nan),
        "ATTITUDE_TARGET": m.MAVLink_attitude_target_message(1000, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5),
        "POSITION_TARGET_LOCAL_NED": m.MAVLink_position_target_local_ned_message(
            1000, 1, 0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        ),
        "SERVO_OUTPUT_RAW": m.MAVLink_servo_output_raw_message(1000, 0, 1500, 1500, 1500, 1500, 900, 900, 900, 900),
        "VFR_HUD": m.MAVLink_vfr_hud_message(0.1, 0.1, 90, 50, 489.0, 0.0),
        "TIMESYNC": m.MAVLink_timesync_message(0, 123456789),
        "GPS_RAW_INT": m.MAVLink_gps_raw_int_message(
            1000000, 3, 473977413, 85455928, 489386, 70, 100, 10, 65535, 10, 489386, 300, 400, 100, 0, 0
        ),
        "SYS_STATUS": m.MAVLink_sys_status_message(
            50348079, 50413615, 320915519, 140, 16200, -1, 100, 0, 0, 0, 0, 0, 0
        ),
        "EXTENDED_SYS_STATE": m.MAVLink_extended_sys_state_message(0, 1),
        "HEARTBEAT": m.MAVLink_heartbeat_message(2, 12, 29, 0x03040000, 3, 3),
    }


def frames(count: int) -> dict[str, list[bytes]]:
    """``count`` frames per type as PX4 would send them (system 1, component 1, sequence numbers running)."""
    mav = new_parser(1, 1)
    out: dict[str, list[bytes]] = {}
    for name, msg in sample_messages().items():
        out[name] = []
        for _ in range(count):
            out[name].append(bytes(msg.pack(mav)))
            mav.seq = (mav.seq + 1) & 0xFF
    return out


def _link() -> tuple[MavlinkLink, socket.socket]:
    geometry = load_config(CONFIG).geometry
    link = MavlinkLink("rates", geometry, "udpin:127.0.0.1:0", lockstep=False)
    link.conn.open()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    tx.connect(link.transport.sock.getsockname())  # type: ignore[union-attr]
    # as after the vehicle's first heartbeat: locked onto the sender's address
    link.transport.locked = link.transport.peer = tx.getsockname()
    return link, tx


def time_type(link: MavlinkLink, tx: socket.socket, batch: list[bytes], record: bool) -> float:
    """CPU time [us] per message of the link's poll (and drain, when recording) for ``batch``."""
    poll, drain, counts = link.poll, link.drain_records, link.transport.meter.counts
    spent = 0.0
    for frame in batch:
        seen = sum(counts.values())
        tx.send(frame)
        t0 = time.process_time()
        poll(0.0)
        while sum(counts.values()) == seen:  # loopback delivery is immediate, but be sure it was taken
            poll(0.0)
        if record:
            drain()
        spent += time.process_time() - t0
    return spent / len(batch) * 1e6


def requested_hz(rate: float) -> dict[str, float] | None:
    """What the bridge asks for at control rate ``rate`` [Hz] (None when this code has no stream plan)."""
    try:
        from tiltlink.link.mavlink import streams  # absent before the stream plan
    except ImportError:
        return None
    plan = dict(ONBOARD_HZ)
    for msg_id, hz in streams.telemetry_plan(rate).items():
        name = mavlink.mavlink_map[msg_id].msgname
        if hz > 0:
            plan[name] = hz
        else:
            plan.pop(name, None)
    return plan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.link_decode", description=__doc__.split("\n")[0])
    ap.add_argument("--count", type=int, default=2000, help="messages per type and run")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved runs; the best counts")
    ap.add_argument("--rate", type=float, default=250.0, help="control rate [Hz] for per_cycle_us")
    args = ap.parse_args(argv)
    batches = frames(args.count)
    best: dict[str, dict[str, float]] = {"plain": {}, "recording": {}}
    link, tx = _link()
    rec_link, rec_tx = _link()
    rec_link.record_wire()
    try:
        for batch in batches.values():  # warm-up: caches, first decodes
            time_type(link, tx, batch[:50], False)
            time_type(rec_link, rec_tx, batch[:50], True)
        for _ in range(args.repeat):
            for name, batch in batches.items():
                for mode, (lk, s) in (("plain", (link, tx)), ("recording", (rec_link, rec_tx))):
                    us = time_type(lk, s, batch, mode == "recording")
                    best[mode][name] = round(min(best[mode].get(name, math.inf), us), 2)
    finally:
        for lk, s in ((link, tx), (rec_link, rec_tx)):
            lk.close()
            s.close()
    before = dict(ONBOARD_HZ, ATTITUDE_QUATERNION=args.rate, LOCAL_POSITION_NED=args.rate)
    plans = {"px4_onboard_defaults": before}
    now = requested_hz(args.rate)
    if now is not None:
        plans["bridge_requested"] = now
    per_cycle = {
        plan: {mode: round(sum(hz * best[mode][n] for n, hz in rates.items()) / args.rate, 1) for mode in best}
        | {"msgs_per_s": round(sum(rates.values()), 1)}
        for plan, rates in plans.items()
    }
    print(json.dumps({"us_per_message": best, "rate_hz": args.rate, "per_cycle_us": per_cycle}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
