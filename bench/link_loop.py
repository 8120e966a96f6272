"""One harness for the real-time link benchmarks: the bridge against one of the SITL's PX4 roles, one hover.

``fly(link, rate, duration, output, record=False)`` starts the SITL's role for ``link`` on a free loopback port
and flies one hover mission in real time (timer-driven, as against a real PX4):

- ``mavlink``: ``python -m sitl autopilot --profile px4-1.14`` on UDP;
- ``zenoh``: ``python -m sitl autopilot --link zenoh``, a client of the router the bridge embeds;
- ``xrce``: ``python -m sitl autopilot --link xrce``, PX4's uXRCE-DDS client of the bridge as its agent.

It returns, per run:

- ``latency_us_p50`` / ``p99``: from the bridge's wake-up with the newest telemetry to its set point leaving
  (``send`` returned) [us];
- ``late_fraction``: control cycles more than one period late;
- ``telemetry_age_us_p50``: age of the attitude sample a set point was computed from, at the send [us];
- ``msgs_in_per_s`` / ``msgs_out_per_s``: messages received (all topics / MAVLink messages) and sent (samples /
  MAVLink messages), per s; over XRCE also ``datagrams_in_per_s`` / ``datagrams_out_per_s``
  (UDP datagrams both ways, session traffic included: time sync, acknowledgements, heartbeats);
- ``bridge_cpu_percent`` / ``sitl_cpu_percent``: CPU time per wall time of each process;
- ``cpu_us_per_cycle``: the bridge process's CPU time (all its threads: a Zenoh link's embedded router and the
  recorder's writer count) per control cycle over the flight [us]; ``cycles`` the cycles it ran there;
- ``skipped_deadlines``: timer deadlines that passed without a cycle of their own (0 where the code under test
  does not count them);
- ``connect_s``: the link's ``open`` (first contact to the vehicle_status it waits for) [s]; over XRCE also
  ``session_s`` (PX4's CREATE_CLIENT accepted) and ``first_sample_s`` (its first telemetry sample, after its
  500-sample time sync and its entities) from the start of ``open``.

With ``record`` the flight is recorded as ``tiltlink run`` records it (a ``Recorder`` to a temporary MCAP file,
removed afterwards); ``recorded_messages`` is what it wrote.

Rates and CPU are taken over the flight (``flight_s``: from ``open`` returning to the landing), not the connect,
so that XRCE's 6 s of time sync do not dilute them; ``msgs_in_per_s`` counts every message received in that
window (``msgs_in_by_name_per_s`` per name), not the mean rates per name of the whole run (a burst of 30
PARAM_VALUE answers at connect made those sum to 8 000/s where 800/s arrived).

``ratios(a, b)``: run ``a``'s figures divided by run ``b``'s. The machine's load matters: compare only within
one run.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.data import CONFIGS_DIR
from tiltlink.experiments.sitl_process import SitlProcess, free_tcp_port, free_udp_port
from tiltlink.link.factory import make_link
from tiltlink.log import FlightRecorder, NullRecorder
from tiltlink.log.recorder import Recorder
from tiltlink.log.stats import percentile

CONFIG = CONFIGS_DIR / "sih_quadx.toml"  # the code under test's own (bench.cpu --baseline: each side its own)
LINKS = ("mavlink", "zenoh", "xrce")
COMPARED = ("latency_us_p50", "latency_us_p99", "bridge_cpu_percent", "sitl_cpu_percent")


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far (Linux /proc), NaN elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def sitl_for(link: str, rate: float) -> tuple[list[str], str]:
    """The SITL's argv (after ``python -m sitl``) and the bridge's ``--connect`` URL for ``link``."""
    common = ["--config", str(CONFIG), "--rate", f"{rate:g}"]
    if link == "zenoh":
        port = free_tcp_port()
        return (["autopilot", "--link", "zenoh", *common, "--connect", f"tcp/127.0.0.1:{port}", "--retry", "0.2"],
                f"zenoh:tcp/127.0.0.1:{port}")  # fmt: skip
    port = free_udp_port()
    if link == "xrce":
        return ["autopilot", "--link", "xrce", *common, "--agent", f"127.0.0.1:{port}"], f"xrce:udp:127.0.0.1:{port}"
    if link == "mavlink":
        return (["autopilot", *common, "--profile", "px4-1.14", "--port", "0", "--peer", f"127.0.0.1:{port}"],
                f"udpin:127.0.0.1:{port}")  # fmt: skip
    raise ValueError(f"unknown link {link!r} (one of {', '.join(LINKS)})")


class Meter:
    """What the harness measures around the link: set-point telemetry ages [s] and the open's milestones [s]."""

    def __init__(self) -> None:
        self.ages: list[float] = []
        self.open_start = 0.0
        self.connect_s = float("nan")
        self.session_s = float("nan")
        self.first_sample_s = float("nan")
        self.samples_out = 0  # XRCE: samples given to PX4's readers
        self.sitl_pid = 0
        self.opened: dict[str, float] = {}  # counters when open returned: the flight window starts there
        self.opened_by_name: dict[str, int] = {}  # messages received per name when open returned


def _messages_in(vehicle: Any) -> dict[str, int]:
    """Messages received so far per name (the link's rate meter: MAVLink ``transport.meter``, else ``meter``)."""
    rates = getattr(vehicle, "meter", None) or getattr(getattr(vehicle, "transport", None), "meter", None)
    return dict(rates.counts) if rates is not None else {}


def _counters(vehicle: Any, meter: Meter) -> dict[str, float]:
    """The cumulative figures a rate is taken of: wall, both processes' CPU, samples sent, datagrams, messages
    received."""
    agent = getattr(vehicle, "agent", None)
    return {
        "msgs_in": float(sum(_messages_in(vehicle).values())),
        "wall": time.monotonic(),
        "cpu": time.process_time(),
        "sitl_cpu": _cpu_seconds(meter.sitl_pid),
        "sent": float(meter.samples_out if agent is not None else getattr(vehicle, "sent", 0)),
        "dg_in": float(agent.datagrams_in if agent is not None else 0),
        "dg_out": float(agent.datagrams_out if agent is not None else 0),
    }


def _instrument(vehicle: Any, meter: Meter) -> Any:
    """Wrap ``vehicle``'s send_setpoint (telemetry age) and open (connect time; XRCE: its milestones)."""
    send, open_, tel = vehicle.send_setpoint, vehicle.open, vehicle.telemetry

    def counted(commands: tuple[float, ...], time_usec: int, armed: bool) -> None:
        send(commands, time_usec, armed)
        meter.ages.append(time.monotonic() - tel.arr_att)

    def timed_open(timeout: float) -> str:
        meter.open_start = time.monotonic()
        said = open_(timeout)
        meter.connect_s = time.monotonic() - meter.open_start
        meter.opened = _counters(vehicle, meter)
        meter.opened_by_name = _messages_in(vehicle)
        return said

    vehicle.send_setpoint = counted
    vehicle.open = timed_open
    agent = getattr(vehicle, "agent", None)
    if agent is not None:  # XRCE: when the session came up and when its first sample was resolved
        handle = agent.handle

        def watched(data: bytes, addr: Any, *arrival: float) -> Any:
            out = handle(data, addr, *arrival)  # (a baseline's Agent.handle may take no arrival time)
            now = time.monotonic() - meter.open_start
            if meter.session_s != meter.session_s and agent.session.connected:
                meter.session_s = now
            if meter.first_sample_s != meter.first_sample_s and agent.resolved is not None:
                meter.first_sample_s = now
            return out

        publish = agent.publish

        def published(topic: str, body: bytes) -> bool:
            ok = publish(topic, body)
            meter.samples_out += ok
            return ok

        agent.handle = watched
        agent.publish = published
    return vehicle


def fly(link: str, rate: float, duration: float, output: str, record: bool = False) -> dict[str, Any]:
    """One real-time hover of ``duration`` [s] at ``rate`` [Hz] over ``link``, recorded when ``record``; the
    figures of the module doc."""
    with tempfile.TemporaryDirectory(prefix="tiltlink-bench-") as tmp:
        rec: FlightRecorder = Recorder(Path(tmp) / "flight.mcap", {"bench": "link_loop"}) if record else NullRecorder()
        try:
            run = _fly(link, rate, duration, output, rec)
        finally:
            rec.close()
        if record:
            run["recorded_messages"] = getattr(rec, "messages", None)
    return run


def _fly(link: str, rate: float, duration: float, output: str, rec: FlightRecorder) -> dict[str, Any]:
    cfg = load_config(CONFIG)
    argv, url = sitl_for(link, rate)
    opts = BridgeOptions(output=output, connect=url, rate=rate, lockstep=False, heartbeat_timeout=20.0)
    mission = Mission(make_scenario("hover", duration=duration), takeoff=1.0, settle=0.5, land=1.0)
    meter = Meter()
    sitl = SitlProcess(argv)
    meter.sitl_pid = sitl.proc.pid
    try:
        if link == "mavlink":
            sitl.wait_ready()
        bridge = Bridge(opts, lambda: _instrument(make_link(opts, cfg.geometry), meter), Controller(cfg), mission,
                        recorder=rec, say=lambda s: None)  # fmt: skip
        stats = bridge.run()
        end = _counters(bridge.link, meter)
        by_name = _messages_in(bridge.link)
    finally:
        sitl.stop()
    s = stats.summary()
    ages = [a for a in meter.ages if a < 1.0]
    flown = {k: end[k] - meter.opened[k] for k in end}
    wall = max(flown["wall"], 1e-9)
    run: dict[str, Any] = {
        "latency_us_p50": s["latency_us_p50"],
        "latency_us_p99": s["latency_us_p99"],
        "late_fraction": s["late_fraction"],
        "telemetry_age_us_p50": round((percentile(ages, 50) or 0.0) * 1e6, 1),
        "control_cycles": s["control_cycles"],
        "cycles": s["cycles"],
        "cpu_us_per_cycle": round(1e6 * flown["cpu"] / max(1, s["cycles"]), 1),
        "skipped_deadlines": s.get("skipped_deadlines", 0),
        "msgs_in_per_s": round(flown["msgs_in"] / wall, 1),
        "msgs_in_by_name_per_s": {
            n: round((c - meter.opened_by_name.get(n, 0)) / wall, 1)
            for n, c in sorted(by_name.items(), key=lambda kv: -kv[1])
            if c > meter.opened_by_name.get(n, 0)
        },
        "msgs_out_per_s": round(flown["sent"] / wall, 1),
        "bridge_cpu_percent": round(100.0 * flown["cpu"] / wall, 1),
        "sitl_cpu_percent": round(100.0 * flown["sitl_cpu"] / wall, 1),
        "connect_s": round(meter.connect_s, 3),
        "flight_s": round(wall, 2),
        "final_pos_err_m": s["final_pos_err_m"],
        "sitl": "python -m sitl " + " ".join(argv),
    }
    if getattr(bridge.link, "agent", None) is not None:
        run["datagrams_in_per_s"] = round(flown["dg_in"] / wall, 1)
        run["datagrams_out_per_s"] = round(flown["dg_out"] / wall, 1)
        run["session_s"] = round(meter.session_s, 3)
        run["first_sample_s"] = round(meter.first_sample_s, 3)
    return run


def ratios(a: dict[str, Any], b: dict[str, Any], keys: tuple[str, ...] = COMPARED) -> dict[str, float | None]:
    """``a[k] / b[k]`` per key, rounded; None where either is zero or missing."""
    return {k: round(a[k] / b[k], 2) if a.get(k) and b.get(k) else None for k in keys}
