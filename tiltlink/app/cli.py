"""``tiltlink``: the command line. ``run`` flies one mission through the bridge; ``demo`` starts the built-in
SITL and flies the error-recovery manoeuvre; ``review``, ``replay``, ``experiment`` are dispatched lazily.

Every expected failure ends with one ``tiltlink: error: ...`` line and a non-zero exit code.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from tiltlink import __version__

if TYPE_CHECKING:
    from tiltlink.log import FlightRecorder

LAZY = {
    "review": "tiltlink.review.summary",
    "replay": "tiltlink.review.replay",
    "experiment": "tiltlink.experiments",
}


def _err(text: str) -> None:
    print(f"tiltlink: error: {text}", file=sys.stderr, flush=True)


def _scenario_options(items: Sequence[str]) -> dict[str, Any]:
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


def add_flight_arguments(ap: argparse.ArgumentParser, output_default: str | None) -> None:
    """The options ``run`` and ``demo`` share."""
    ap.add_argument(
        "--output",
        choices=("motors", "torque-thrust", "rates"),
        default=output_default,
        help="setpoint type: motors (HIL_ACTUATOR_CONTROLS to a simulator), torque-thrust "
        "(SET_ACTUATOR_CONTROL_TARGET, PX4 <= 1.13), rates (SET_ATTITUDE_TARGET, PX4 1.14+)",
    )
    ap.add_argument("--law", choices=("tilt", "conventional"), default="tilt", help="attitude law (21) or (35)")
    ap.add_argument(
        "--allocation", choices=("prioritized", "clip", "px4"), default="prioritized", help="rotor allocation"
    )
    ap.add_argument("--rate", type=float, default=None, help="control rate [Hz] (default 1000 motors, 250 else)")
    ap.add_argument("--record", metavar="PATH", default=None, help="MCAP log path (default logs/<scenario>-<UTC>.mcap)")
    ap.add_argument("--no-record", action="store_true", help="do not record a log")
    ap.add_argument("--max-age", type=float, default=0.05, help="telemetry older than this is stale [s]")
    ap.add_argument("--grace", type=float, default=0.2, help="hold the last command this long on bad telemetry [s]")
    ap.add_argument("-q", "--quiet", action="store_true", help="only errors and the summary")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tiltlink", description="PX4/MAVLink offboard bridge, tilt-prioritized control")
    ap.add_argument("--version", action="version", version=f"tiltlink {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser("run", help="fly one mission through the bridge against PX4 or a simulator")
    add_flight_arguments(run, "rates")
    run.add_argument(
        "--connect",
        metavar="URL",
        default=None,
        help="pymavlink connection string (default udpin:127.0.0.1:14540 for PX4, "
        "tcp:127.0.0.1:4560 for --output motors)",
    )
    run.add_argument("--config", metavar="FILE", default="configs/hummingbird.toml", help="vehicle and gains (TOML)")
    run.add_argument("--scenario", default="hover", help="hover, step, flip, reorient, or a CSV file (t,x,y,z,yaw)")
    run.add_argument(
        "--scenario-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario parameter, e.g. dx=2 yaw_deg=135 duration=6 (repeatable)",
    )
    run.add_argument("--takeoff", type=float, default=2.0, help="takeoff duration [s]")
    run.add_argument(
        "--lockstep",
        action="store_true",
        help="the peer's clock advances one step per setpoint: control on each telemetry arrival, staleness on the "
        "peer's clock (default for --output motors, as PX4's simulators run; the SITL autopilot's --lockstep)",
    )
    run.add_argument(
        "--realtime",
        action="store_true",
        help="real time: timer-driven at --rate, staleness on the wall clock (default for rates and torque-thrust, "
        "as against a real PX4)",
    )
    run.add_argument("--target-system", type=int, default=1, help="MAVLink system id to listen to (default 1)")
    run.add_argument("--target-component", type=int, default=0, help="component id to listen to (0 = any)")
    run.add_argument("--heartbeat-timeout", type=float, default=10.0, help="wait this long for a heartbeat [s]")
    run.add_argument("--peer-timeout", type=float, default=1.5, help="peer lost after this long without heartbeat [s]")
    run.add_argument("--reconnect", action="store_true", help="after peer loss wait for it and resume")
    run.add_argument("--telemetry-rate", type=float, default=None, help="telemetry rate to request [Hz]")
    run.add_argument("--max-rate", type=float, default=30.0, help="rates mode: body-rate clamp [rad/s]")
    demo = sub.add_parser("demo", help="built-in SITL + error-recovery manoeuvre in lockstep; prints a summary")
    add_flight_arguments(demo, "motors")
    demo.add_argument("--realtime", action="store_true", help="pace by the wall clock instead of lockstep")
    demo.add_argument("--config", metavar="FILE", default=None, help="vehicle (default configs/hummingbird.toml)")
    for name in LAZY:
        sub.add_parser(name, help=f"see tiltlink {name} --help", add_help=False)
    return ap


def make_recorder(args: argparse.Namespace, scenario: str, meta: dict[str, str]) -> tuple[FlightRecorder, str | None]:
    """The Recorder for --record/--no-record, and its path (None when not recording).

    Default path: ``logs/<scenario>-<UTC time YYYYmmdd-HHMMSS>.mcap``."""
    from tiltlink.log import NullRecorder
    from tiltlink.log.metadata import default_log_path
    from tiltlink.log.recorder import Recorder

    if args.no_record:
        return NullRecorder(), None
    path = args.record or str(default_log_path(scenario))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    return Recorder(path, meta), path


def cmd_run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from tiltlink.bridge.loop import BridgeOptions
    from tiltlink.control.config import ConfigError, load_config
    from tiltlink.control.controller import Controller, ControllerOptions, VehicleState
    from tiltlink.control.reference import Mission, Reference, make_scenario

    if args.lockstep and args.realtime:
        _err("--lockstep and --realtime exclude each other")
        return 2
    try:
        config = load_config(args.config)
    except (ConfigError, OSError) as exc:
        _err(f"config: {exc}")
        return 2
    try:
        scenario = make_scenario(args.scenario, **_scenario_options(args.scenario_option))
    except (ValueError, OSError) as exc:
        _err(f"scenario: {exc}")
        return 2
    opts = BridgeOptions(
        output=args.output,
        connect=args.connect,
        rate=args.rate,
        lockstep=args.lockstep or (args.output == "motors" and not args.realtime),
        law=args.law,
        allocation=args.allocation,
        max_age=args.max_age,
        grace=args.grace,
        peer_timeout=args.peer_timeout,
        heartbeat_timeout=args.heartbeat_timeout,
        target_system=args.target_system,
        target_component=args.target_component,
        reconnect=args.reconnect,
        max_rate=args.max_rate,
        telemetry_rate=args.telemetry_rate,
    )
    try:
        controller = Controller(config, ControllerOptions(law=args.law, allocation=args.allocation))
    except ValueError as exc:
        _err(str(exc))
        return 2
    mission = Mission(scenario, takeoff=args.takeoff)
    return fly(opts, config, controller, mission, VehicleState, Reference, args, argv)


def fly(
    opts: Any,
    config: Any,
    controller: Any,
    mission: Any,
    state_type: Any,
    ref_type: Any,
    args: argparse.Namespace,
    argv: Sequence[str],
    summary_extra: dict[str, Any] | None = None,
    log_name: str | None = None,
) -> int:
    """Run one Bridge flight with recording; print the summary JSON on stdout; return the exit code."""
    from tiltlink.bridge.loop import Bridge, BridgeError
    from tiltlink.link.mavlink.transport import LinkError
    from tiltlink.log.metadata import flight_metadata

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
        )
        rec, path = make_recorder(args, log_name or name, meta)
    except (OSError, ValueError) as exc:
        _err(f"cannot record: {exc}")
        return 2
    say = (lambda s: None) if args.quiet else None
    try:
        bridge = Bridge(opts, config, controller, mission, state_type, ref_type, recorder=rec, say=say)
    except (ValueError, LinkError) as exc:
        rec.close()
        _err(str(exc))
        return 2
    code = 0
    try:
        with rec:
            try:
                stats = bridge.run()
            except BridgeError as exc:
                rec.event(bridge._t_ns(), "ERROR", str(exc))
                _err(str(exc))
                code = exc.code
                stats = bridge.stats
    except OSError as exc:
        _err(f"recording failed: {exc}")
        return 2
    summary = stats.summary()
    summary["exit_code"] = code
    summary["ignored_messages"] = bridge.link.ignored
    summary["telemetry_hz"] = bridge.link.meter.rates()
    summary["telemetry_hz_peer_clock"] = bridge.tel.flight_rates()
    summary["requested_hz"] = opts.telemetry_rate or opts.control_rate
    if path:
        summary["log"] = path
    if summary_extra:
        summary.update(summary_extra)
    if not args.quiet:
        print(human_summary(summary, name, opts), flush=True)
    print(json.dumps(summary), flush=True)
    return code


def _f(x: Any, fmt: str) -> str:
    return "n/a" if x is None else format(x, fmt)


def human_summary(s: dict[str, Any], scenario: str, opts: Any) -> str:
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
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list and args_list[0] in LAZY:
        try:
            mod = importlib.import_module(LAZY[args_list[0]])
        except ImportError as exc:
            _err(f"'{args_list[0]}' is not available in this build ({exc})")
            return 2
        return int(mod.main(args_list[1:]) or 0)
    ap = build_parser()
    args = ap.parse_args(args_list)
    if args.command is None:
        ap.print_help()
        return 2
    try:
        from tiltlink.log.recorder import exit_on_sigterm

        exit_on_sigterm()
    except ImportError:
        pass
    try:
        if args.command == "run":
            return cmd_run(args, args_list)
        if args.command == "demo":
            from tiltlink.app.demo import run_demo

            return run_demo(args, args_list)
    except KeyboardInterrupt:
        _err("interrupted")
        return 130
    except Exception as exc:  # a bug, not an expected failure: still one line, the traceback on request
        if os.environ.get("TILTLINK_DEBUG"):
            raise
        _err(f"internal error: {type(exc).__name__}: {exc} (run with TILTLINK_DEBUG=1 for the traceback)")
        return 1
    ap.print_help()
    return 2


if __name__ == "__main__":
    sys.exit(main())
