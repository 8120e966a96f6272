"""``--through mavlink|zenoh|xrce``: the same closed loop, but through the bridge against the SITL in lockstep.

Each case starts a built-in SITL role as a child process on a free port and flies a
:class:`tiltlink.control.mission.Mission` around the case's scenario with :class:`tiltlink.bridge.flight.Bridge`
in ``motors`` output mode at 1 kHz, keeping what the bridge logs (the recorder topics) in memory:

- ``mavlink``: the simulator role (``python -m sitl sim``, PX4's HIL protocol on TCP, one physics step per
  HIL_ACTUATOR_CONTROLS);
- ``zenoh``: the autopilot role with PX4's Zenoh bridge (``python -m sitl autopilot --link zenoh --lockstep``,
  actuator_motors in OFFBOARD, one physics step per set point), a client of the router the bridge embeds;
- ``xrce``: the autopilot role as PX4's uXRCE-DDS client (``python -m sitl autopilot --link xrce --lockstep``,
  actuator_motors + the thrust hint in OFFBOARD, one physics step per set point) of the bridge, its agent.

The scenario phase of that log becomes a :class:`~tiltlink.experiments.runner.Trace` with t = 0 at the
scenario start, so the metrics and claims are computed by exactly the same code as in-process.

The autopilot roles run with ``--estimator ideal``: they report the true state, as the paper's flights had a
motion-capture state, so the comparison with the in-process simulation measures the link, not an estimator's
errors (the ``sim`` role always sends the truth).

What differs from in-process: the state comes back over the link (MAVLink HIL_STATE_QUATERNION: float32
attitude and rates, position as lat/lon in 1e-7 deg, i.e. about 1 cm, velocity in cm/s; Zenoh
vehicle_odometry: float32 throughout), the vehicle takes off from the ground first, and the plant is the
SITL's vehicle file (no "realistic" variant here).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np

from tiltlink.control.config import VehicleConfig
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.reference import Scenario
from tiltlink.experiments.runner import Trace, TraceLog
from tiltlink.log import CycleRecord, WireEvent, WireRecord
from tiltlink.log.cycle import record_cycle
from tiltlink.log.wire_schema import wire_prefix

RATE = 1000.0  # [Hz]


class MemoryRecorder:
    """A `tiltlink.log.FlightRecorder` that keeps the bridge's per-cycle topics in lists (and events as text)."""

    TOPICS = ("/tiltlink/state", "/tiltlink/reference", "/tiltlink/errors", "/tiltlink/control")
    enabled = True

    def __init__(self) -> None:
        self.topics: dict[str, list[dict[str, Any]]] = {t: [] for t in self.TOPICS}
        self.events: list[str] = []

    def log(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        if topic in self.topics:
            self.topics[topic].append(msg)

    def log_wire(self, direction: str, t_ns: int, record: WireRecord, t_flight_ns: int | None = None) -> None:
        wire_prefix(record.protocol, direction)  # refuse what a Recorder refuses; frames are not kept

    def log_frames(
        self, events: Sequence[WireEvent], log_shift_ns: int, flight_shift_ns: int, at_ns: int | None = None
    ) -> None:
        for direction, _, record in events:
            wire_prefix(record.protocol, direction)

    def event(self, t_ns: int, level: str, text: str) -> None:
        self.events.append(f"{level}: {text}")

    def pose(
        self,
        t_ns: int,
        p: Sequence[float],
        q: Sequence[float],
        q_d: Sequence[float],
        p_ref: Sequence[float] | None = None,
    ) -> None:
        pass

    def cycle(self, cycle: CycleRecord) -> None:
        record_cycle(self, cycle)

    def flush(self) -> None:
        pass

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        pass


def trace_from_log(name: str, rec: MemoryRecorder, t_scenario: float, meta: dict[str, Any]) -> Trace:
    """The scenario phase of a bridge log as a Trace (t = 0 at the scenario start)."""
    st, ref = rec.topics["/tiltlink/state"], rec.topics["/tiltlink/reference"]
    err, ctl = rec.topics["/tiltlink/errors"], rec.topics["/tiltlink/control"]
    if not (len(st) == len(ref) == len(err) == len(ctl)):
        raise RuntimeError("the bridge log is inconsistent: topics have different lengths")
    idx = [i for i, r in enumerate(ref) if r["phase"] == "scenario"]
    if not idx:
        raise RuntimeError("the flight never reached the scenario phase: " + "; ".join(rec.events[-3:]))
    log = TraceLog(len(idx))
    for k, i in enumerate(idx):
        s, r, e, c = st[i], ref[i], err[i], ctl[i]
        log.t[k] = s["t"] - t_scenario
        log.p[k], log.v[k], log.q[k], log.w[k] = s["p"], s["v"], s["q"], s["w"]
        log.p_ref[k], log.q_d[k], log.w_d[k] = r["p"], r["q_d"], r["w_d"]
        log.v_des[k], log.v_app[k], log.u[k] = c["v_des"], c["v_applied"], c["u"]
        log.flags[k] = (c["tilt_limited"], c["thrust_limited"], c["yaw_limited"])
        log.red[k], log.yaw[k] = math.radians(e["red_deg"]), math.radians(e["yaw_deg"])
    return log.trace(name, meta)


def run_vehicle_through(
    link: str,
    name: str,
    config: VehicleConfig,
    options: ControllerOptions,
    scenario: Scenario,
    config_path: str | Path,
    rate: float = RATE,
) -> Trace:
    """Fly ``scenario`` (inside a Mission) through the bridge over ``link`` ("mavlink", "zenoh", "xrce") in
    lockstep."""
    from tiltlink.bridge.flight import Bridge
    from tiltlink.bridge.options import BridgeOptions
    from tiltlink.experiments.sitl_process import SitlProcess, free_tcp_port, free_udp_port
    from tiltlink.link.factory import make_link

    if link not in ("mavlink", "zenoh", "xrce"):
        raise ValueError(f"--through {link!r}: choose process, mavlink, zenoh or xrce")
    mission = Mission(scenario, takeoff=1.5, settle=1.0, land=1.5)
    rec = MemoryRecorder()
    if link == "mavlink":
        argv = ["sim", "--config", str(config_path), "--port", "0", "--rate", f"{rate:g}", "--max-wall", "300"]
    elif link == "xrce":
        port = free_udp_port()
        argv = ["autopilot", "--link", "xrce", "--config", str(config_path), "--agent", f"127.0.0.1:{port}",
                "--rate", f"{rate:g}", "--lockstep", "--estimator", "ideal"]  # fmt: skip
    else:
        port = free_tcp_port()
        argv = ["autopilot", "--link", "zenoh", "--config", str(config_path), "--connect", f"tcp/127.0.0.1:{port}",
                "--retry", "0.2", "--rate", f"{rate:g}", "--lockstep", "--estimator", "ideal"]  # fmt: skip
    with SitlProcess(argv) as sitl:
        if link == "mavlink":
            url = f"tcp:127.0.0.1:{sitl.wait_ready()}"
        else:
            url = f"zenoh:tcp/127.0.0.1:{port}" if link == "zenoh" else f"xrce:udp:127.0.0.1:{port}"
        opts = BridgeOptions(output="motors", connect=url, rate=rate, lockstep=True, heartbeat_timeout=20.0)
        bridge = Bridge(opts, lambda: make_link(opts, config.geometry), Controller(config, options), mission,
                        recorder=rec, say=lambda s: None)  # fmt: skip
        bridge.run()
    plant = {
        "mavlink": "python -m sitl sim (HIL over TCP, lockstep)",
        "zenoh": "python -m sitl autopilot --link zenoh (PX4's Zenoh bridge, actuator_motors, lockstep)",
        "xrce": "python -m sitl autopilot --link xrce (PX4's uXRCE-DDS client, actuator_motors, lockstep)",
    }[link]
    meta = {"plant": plant, "through": link, "rate_hz": rate}
    # recorded times are on the flight clock, the mission's on the clock since arming
    tr = trace_from_log(name, rec, mission.t_scenario + (bridge.t_arm or 0.0), meta)
    return _resample(tr, 1.0 / rate)


def _resample(tr: Trace, dt: float) -> Trace:
    """Keep the samples as flown; only check that the control period is the expected one."""
    if len(tr.t) > 2 and not np.allclose(np.diff(tr.t), dt, atol=0.25 * dt):
        tr.meta["irregular_period"] = True
    return tr
