"""One flight from the command line: options -> Bridge over the chosen link -> recorded log -> summary.

``run_command`` is ``tiltlink run``; ``fly`` is shared with ``tiltlink demo``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tiltlink.app.console import err
from tiltlink.app.signals import landing_on_signals
from tiltlink.bridge.flight import Bridge
from tiltlink.bridge.options import BridgeError, BridgeOptions
from tiltlink.bridge.recording import LOG_TIME
from tiltlink.control.config import ConfigError, VehicleConfig, load_config
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.link.errors import LinkError
from tiltlink.link.factory import make_link
from tiltlink.log import FlightRecorder, NullRecorder
from tiltlink.log.live import LiveServer, LiveUnavailable
from tiltlink.log.metadata import default_log_path, flight_metadata
from tiltlink.log.recorder import Recorder
from tiltlink.wire.signing import SigningKeyError, key_from_file, unreadable_key_file


def scenario_options(items: Sequence[str]) -> dict[str, Any]:
    """``--scenario-option KEY=VALUE`` items as keyword arguments (numbers)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--scenario-option {item!r}: expected KEY=VALUE")
        try:
            out[key.strip().replace("-", "_")] = float(value)
        except ValueError:
            raise ValueError(f"--scenario-option {item!r}: VALUE must be a number") from None
    return out


def make_recorder(args: argparse.Namespace, scenario: str, meta: dict[str, str]) -> tuple[FlightRecorder, str | None]:
    """The Recorder for --record/--no-record (and --live: a `LiveServer` it tees to), and its path (None when
    not recording).

    Default path: ``logs/<scenario>-<UTC time YYYYmmdd-HHMMSS>.mcap``."""
    live_port = getattr(args, "live", None)
    if args.no_record:
        if live_port is not None:
            raise ValueError("--live serves the recording's channels: it needs recording (drop --no-record)")
        return NullRecorder(), None
    path = args.record or str(default_log_path(scenario))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    live = None
    if live_port is not None:
        live = LiveServer(port=live_port)  # LiveUnavailable: no foxglove-sdk, port in use
        print(f"tiltlink: live view on {live.url} (Foxglove: Open connection > Foxglove WebSocket)", file=sys.stderr)
    return Recorder(path, meta, mirror=live), path


def link_options_error(args: argparse.Namespace, zenoh: bool, xrce: bool = False) -> str | None:
    """Why ``--signing-key`` / ``--zenoh-config`` / ``--px4-version`` / ``--no-thrust-hint`` do not fit the chosen
    link (None if they do)."""
    if args.signing_key is not None and zenoh:
        return "--signing-key signs MAVLink; over Zenoh use --zenoh-config (TLS, access control)"
    if args.signing_key is not None and xrce:
        return "--signing-key signs MAVLink; PX4's uXRCE-DDS bridge has no signing"
    if getattr(args, "px4_version", None) is not None and not xrce:
        return "--px4-version picks uXRCE-DDS message layouts: it needs --connect xrce:udp:HOST:PORT"
    if getattr(args, "no_thrust_hint", False) and not (zenoh or xrce):
        return "--no-thrust-hint is for PX4's uORB bridges: it needs --connect zenoh:... or xrce:..."
    if args.signing_key is not None and args.output == "motors":
        return ("--signing-key is for the MAVLink link to an autopilot (--output rates or torque-thrust); "
                "PX4's simulator link (--output motors) is not signed")  # fmt: skip
    if args.zenoh_config is not None and not zenoh:
        return "--zenoh-config needs --connect zenoh:LOCATOR"
    return None


def params_file_for(log_path: str) -> str:
    """Where ``--px4-rate-gains match`` keeps PX4's original values: ``<log without .mcap>-px4-params.json``."""
    stem = log_path[: -len(".mcap")] if log_path.endswith(".mcap") else log_path
    return f"{stem}-px4-params.json"


def run_command(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``tiltlink run``: one mission through the bridge against PX4 or a simulator."""
    zenoh = bool(args.connect) and args.connect.startswith("zenoh:")
    xrce = bool(args.connect) and args.connect.startswith("xrce:")
    if args.connect is not None and not args.connect.strip():
        err("--connect: empty connection string (give one, or leave the option out for the default)")
        return 2
    if args.lockstep and args.realtime:
        err("--lockstep and --realtime exclude each other")
        return 2
    problem = link_options_error(args, zenoh, xrce)
    if problem:
        err(problem)
        return 2
    signing_key = None
    if args.signing_key is not None:
        try:
            signing_key = key_from_file(Path(args.signing_key).read_bytes(), args.signing_key)
        except OSError as exc:
            err(str(unreadable_key_file(args.signing_key, exc)))
            return 2
        except SigningKeyError as exc:
            err(str(exc))
            return 2
    if args.zenoh_config is not None:
        from tiltlink.link.zenoh.session import load_config_file  # only this option needs the zenoh package

        try:
            load_config_file(args.zenoh_config)
        except LinkError as exc:
            err(str(exc))
            return 2
    try:
        config = load_config(args.config)
    except (ConfigError, OSError) as exc:
        err(f"config: {exc}")
        return 2
    try:
        scenario = make_scenario(args.scenario, **scenario_options(args.scenario_option))
    except (ValueError, OSError) as exc:
        err(f"scenario: {exc}")
        return 2
    opts = BridgeOptions(
        output=args.output,
        connect=args.connect,
        rate=args.rate,
        lockstep=args.lockstep or (args.output == "motors" and not args.realtime and not (zenoh or xrce)),
        law=args.law,
        allocation=args.allocation,
        max_age=args.max_age,
        max_position_age=args.max_position_age,
        grace=args.grace,
        peer_timeout=args.peer_timeout,
        heartbeat_timeout=args.heartbeat_timeout,
        target_system=args.target_system,
        target_component=args.target_component,
        reconnect=args.reconnect,
        max_rate=args.max_rate,
        telemetry_rate=args.telemetry_rate,
        zenoh_domain=args.zenoh_domain,
        embed_router=not args.no_router,
        signing_key=signing_key,
        zenoh_config=args.zenoh_config,
        px4_version=args.px4_version,
        thrust_hint=not args.no_thrust_hint,
        vehicle_check=not args.skip_vehicle_check,
        px4_rate_gains=args.px4_rate_gains,
    )
    try:
        options = ControllerOptions(
            law=args.law, allocation=args.allocation, position_integral=args.position_integral == "on"
        )
        controller = Controller(config, options)
    except ValueError as exc:
        err(str(exc))
        return 2
    mission = Mission(scenario, takeoff=args.takeoff)
    return fly(opts, config, controller, mission, args, argv)


def fly(
    opts: BridgeOptions,
    config: VehicleConfig,
    controller: Controller,
    mission: Mission,
    args: argparse.Namespace,
    argv: Sequence[str],
    summary_extra: dict[str, Any] | None = None,
    log_name: str | None = None,
) -> int:
    """Run one Bridge flight with recording; print the summary for people (JSON too with ``--json``) on stdout;
    return the exit code."""
    name = getattr(mission.scenario, "name", "flight")
    try:
        meta = flight_metadata(
            config,
            controller.options,
            output=args.output,
            scenario=name,
            command_line=["tiltlink", *argv],
            max_rate=opts.max_rate,
            control_rate=opts.control_rate,
            log_time=LOG_TIME[opts.lockstep],
        )
        rec, path = make_recorder(args, log_name or name, meta)
    except (OSError, ValueError, LiveUnavailable) as exc:
        err(f"cannot record: {exc}")
        return 2
    if opts.px4_rate_gains == "match" and opts.params_file is None:
        opts = dataclasses.replace(opts, params_file=params_file_for(path or str(default_log_path(log_name or name))))
    say = (lambda s: None) if args.quiet else None
    try:
        bridge = Bridge(opts, lambda: make_link(opts, config.geometry), controller, mission, recorder=rec, say=say)
    except (ValueError, LinkError) as exc:
        rec.close()
        err(str(exc))
        return 2
    code = 0
    stats = bridge.stats
    finish_error: OSError | None = None
    try:
        with rec:
            try:
                with landing_on_signals(bridge):
                    stats = bridge.run()
            except BridgeError as exc:
                rec.event(bridge.t_ns(), "ERROR", str(exc))
                err(str(exc))
                code = exc.code
    except OSError as exc:  # the log could not be finished (disk full): the flight's outcome stands
        finish_error = exc
    summary = stats.summary()
    summary["exit_code"] = code
    rec_error = getattr(rec, "error", None) or finish_error  # recording stopped after a write error
    summary["recording_error"] = str(rec_error) if rec_error is not None else None
    summary["ignored_messages"] = bridge.link.ignored
    signing = getattr(bridge.link, "signing", None)  # MAVLink with --signing-key
    summary["signing"] = signing.summary() if signing is not None else None
    summary["telemetry_hz"] = bridge.link.rates()
    summary["telemetry_hz_peer_clock"] = bridge.tel.flight_rates()
    summary["requested_hz"] = opts.telemetry_rate or opts.control_rate
    if path:
        summary["log"] = path
    if summary_extra:
        summary.update(summary_extra)
    if code == 0 or stats.control_cycles:  # a failure before flying is its error line only
        print(human_summary(summary, name, opts), flush=True)
    if args.json:
        print(json.dumps(summary), flush=True)
    return code


def _f(x: Any, fmt: str) -> str:
    return "n/a" if x is None else format(x, fmt)


def human_summary(s: dict[str, Any], scenario: str, opts: BridgeOptions) -> str:
    """The short summary for people: errors, saturation, timing (the JSON line after it has everything)."""
    mode = "lockstep" if opts.lockstep else "real time"
    lines = [
        f"summary: {scenario}, {opts.law} law, {opts.allocation} allocation, {opts.output} output, {mode}, "
        f"exit {s['exit_code']}",
        f"  errors: max reduced-attitude {_f(s['max_reduced_err_deg'], '.1f')} deg, max yaw "
        f"{_f(s['max_yaw_err_deg'], '.1f')} deg; at the end: position {_f(s['final_pos_err_m'], '.4f')} m, "
        f"reduced {_f(s['final_reduced_err_deg'], '.2f')} deg, yaw {_f(s['final_yaw_err_deg'], '.2f')} deg",
        f"  saturation: tilt-limited {100 * s['tilt_limited_fraction']:.1f} %, thrust-limited "
        f"{100 * s['thrust_limited_fraction']:.1f} %, yaw-limited {100 * s['yaw_limited_fraction']:.1f} % of cycles",
        f"  timing: {s['control_cycles']} control cycles, {s['flight_time_s']:.1f} s flown in "
        f"{s['flight_wall_time_s']:.1f} s wall ({_f(s['realtime_factor'], '.1f')}x real time); "
        f"Controller.step p50 {_f(s['compute_us_p50'], '.0f')} us, p99 {_f(s['compute_us_p99'], '.0f')} us; "
        f"telemetry-in to setpoint-out p50 {_f(s['latency_us_p50'], '.0f')} us, "
        f"p99 {_f(s['latency_us_p99'], '.0f')} us; late {100 * s['late_fraction']:.2f} %; held {s['held_cycles']}",
    ]
    if s.get("log"):
        lines.append(f"  log: {s['log']}")
    if s.get("signing") is not None:
        sg = s["signing"]
        dropped = ", ".join(f"{k} {v}" for k, v in sg.items() if k != "accepted") or "none"
        lines.append(f"  signing: {sg['accepted']} signed frames accepted; dropped: {dropped}")
    if s.get("recording_error"):
        lines.append(f"  RECORDING FAILED: {s['recording_error']} (the log ends there)")
    return "\n".join(lines)


__all__ = ["fly", "human_summary", "make_recorder", "params_file_for", "run_command", "scenario_options"]
