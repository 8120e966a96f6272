"""``tiltlink``: the command line. ``run`` flies one mission through the bridge; ``demo`` starts the built-in
SITL and flies the error-recovery manoeuvre; ``review``, ``replay``, ``experiment`` are dispatched lazily.

Every expected failure ends with one ``tiltlink: error: ...`` line and a non-zero exit code.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from tiltlink import __version__
from tiltlink.app.arg_types import int_in, positive
from tiltlink.app.console import err
from tiltlink.app.probe import add_probe_arguments
from tiltlink.app.signals import exit_on_sigterm
from tiltlink.data import DEFAULT_CONFIG
from tiltlink.extras import EXTRAS, installed_extras, missing_extra
from tiltlink.log.live import DEFAULT_PORT
from tiltlink.wire.uorb import PX4_VERSIONS

LAZY = {
    "review": "tiltlink.review.report",
    "replay": "tiltlink.review.replay",
    "experiment": "tiltlink.app.experiment",
}
LAZY_HELP = {
    "review": "summarize, compare, plot or export a flight log (errors, timing, saturation, events)",
    "replay": "re-run the controller on a log and check it reproduces every cycle bit for bit",
    "experiment": "the paper's experiments (Fig. 4-12) and the convergence sweep, with claims as numbers",
}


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
    ap.add_argument(
        "--position-integral",
        choices=("on", "off"),
        default="on",
        help="integral action in the position loop (beyond the paper's PD loop (48)): removes the hold's offset "
        "that an estimator's velocity bias or tilt error leaves (docs/results.md#the-hold-under-an-erring-estimator)",
    )
    ap.add_argument("--rate", type=positive, default=None, help="control rate [Hz] (default 1000 motors, 250 else)")
    ap.add_argument("--record", metavar="PATH", default=None, help="MCAP log path (default logs/<scenario>-<UTC>.mcap)")
    ap.add_argument("--no-record", action="store_true", help="do not record a log")
    ap.add_argument("--max-age", type=positive, default=0.05, help="attitude/rates older than this are stale [s]")
    ap.add_argument(
        "--max-position-age",
        type=positive,
        default=0.1,
        help="position/velocity older than this is stale (at least --max-age) [s]",
    )
    ap.add_argument("--grace", type=positive, default=0.2, help="hold the last command this long on bad telemetry [s]")
    ap.add_argument(
        "--live",
        nargs="?",
        type=int,
        const=DEFAULT_PORT,
        default=None,
        metavar="PORT",
        help=f"serve the recorded channels live to Foxglove on ws://127.0.0.1:PORT (default {DEFAULT_PORT}) "
        "while flying (needs foxglove-sdk)",
    )
    ap.add_argument("-q", "--quiet", action="store_true", help="only errors and the summary")
    ap.add_argument("--json", action="store_true", help="also print the summary as one JSON line (last on stdout)")


def version_line() -> str:
    """``tiltlink 0.1.0 (extras: sweep, plot; not installed: live)``."""
    have = installed_extras()
    missing = [e for e in EXTRAS if e not in have]
    return (
        f"tiltlink {__version__} (extras: {', '.join(have) or 'none'}; not installed: {', '.join(missing) or 'none'})"
    )


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tiltlink", description="PX4/MAVLink offboard bridge, tilt-prioritized control")
    ap.add_argument("--version", action="version", version=version_line())
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    fmt = argparse.ArgumentDefaultsHelpFormatter
    run = sub.add_parser(
        "run", help="fly one mission through the bridge against PX4 or a simulator", formatter_class=fmt
    )
    add_flight_arguments(run, "rates")
    run.add_argument(
        "--connect",
        metavar="URL",
        default=None,
        help="pymavlink connection string (default udpin:127.0.0.1:14540 for PX4, "
        "tcp:127.0.0.1:4560 for --output motors), zenoh:LOCATOR for PX4's Zenoh bridge "
        "(e.g. zenoh:tcp/127.0.0.1:7447), or xrce:udp:HOST:PORT to be the agent of PX4's uXRCE-DDS client "
        "(e.g. xrce:udp:0.0.0.0:8888, PX4 v1.14+); serial:PATH[:BAUD][:crtscts] or xrce:serial:... on a UART",
    )
    run.add_argument(
        "--px4-version",
        choices=PX4_VERSIONS,
        default=None,
        help="uXRCE-DDS: PX4's message layouts of this version (default: from PX4's topic names and services)",
    )
    run.add_argument(
        "--no-thrust-hint",
        action="store_true",
        help="Zenoh / uXRCE-DDS, --output motors: do not send vehicle_thrust_setpoint beside actuator_motors (PX4's "
        "land detector then reads zero throttle and, without a distance sensor, disarms in the air)",
    )
    run.add_argument(
        "--zenoh-domain", type=int_in(0, 232), default=0, metavar="N", help="Zenoh: PX4's ZENOH_DOMAIN_ID (0)"
    )
    run.add_argument(
        "--no-router",
        action="store_true",
        help="Zenoh: do not run a router in this process when none answers at the locator",
    )
    run.add_argument(
        "--zenoh-config",
        metavar="FILE",
        default=None,
        help="Zenoh: a Zenoh JSON5 config as the session's base (TLS, authentication, access control in Zenoh's "
        "syntax); tiltlink sets the mode and adds the --connect locator",
    )
    run.add_argument(
        "--signing-key",
        metavar="FILE",
        default=None,
        help="MAVLink 2 signing: sign every frame and accept only correctly signed ones (FILE: 64 hex digits, or a "
        "passphrase hashed with SHA-256 as MAVProxy's 'signing setup' does). PX4 before v1.18 does not sign",
    )
    run.add_argument(
        "--config", metavar="FILE|NAME", default=DEFAULT_CONFIG, help="vehicle and gains: a TOML file or the name of "
        "a bundled config (tiltlink configs lists them)",
    )  # fmt: skip
    run.add_argument("--scenario", default="hover", help="hover, step, flip, reorient, or a CSV file (t,x,y,z,yaw)")
    run.add_argument(
        "--scenario-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario parameter, e.g. dx=2 yaw_deg=135 duration=6 (repeatable)",
    )
    run.add_argument("--takeoff", type=positive, default=2.0, help="takeoff duration [s]")
    run.add_argument(
        "--lockstep",
        action="store_true",
        help="the peer's clock advances one step per setpoint: control on each telemetry arrival, staleness on the "
        "peer's clock (default for --output motors over MAVLink, as PX4's simulators run; the SITL autopilot's "
        "--lockstep)",
    )
    run.add_argument(
        "--realtime",
        action="store_true",
        help="real time: timer-driven at --rate, staleness on the wall clock (default for rates and torque-thrust, "
        "as against a real PX4)",
    )
    run.add_argument(
        "--target-system", type=int_in(1, 255), default=1, help="MAVLink system id to listen to (default 1)"
    )
    run.add_argument("--target-component", type=int_in(0, 255), default=0, help="component id to listen to (0 = any)")
    run.add_argument("--heartbeat-timeout", type=positive, default=10.0, help="wait this long for a heartbeat [s]")
    run.add_argument(
        "--peer-timeout", type=positive, default=1.5, help="peer lost after this long without heartbeat [s]"
    )
    run.add_argument("--reconnect", action="store_true", help="after peer loss wait for it and resume")
    run.add_argument("--telemetry-rate", type=positive, default=None, help="telemetry rate to request [Hz]")
    run.add_argument("--max-rate", type=positive, default=30.0, help="rates mode: body-rate clamp [rad/s]")
    run.add_argument(
        "--px4-rate-gains",
        choices=("keep", "match"),
        default="keep",
        help="keep: PX4's rate loop as it is (says how far from the law's K_d); match: set MC_*RATE_P to K_d "
        "(I, D, FF 0, K 1, MC_YAW_TQ_CUTOFF 0) before arming and restore PX4's values on every exit",
    )
    run.add_argument(
        "--skip-vehicle-check",
        action="store_true",
        help="do not read PX4's CA_ROTOR* / rate-loop parameters at connect (autopilots that do not expose them)",
    )
    demo = sub.add_parser(
        "demo", help="built-in SITL + error-recovery manoeuvre in lockstep; prints a summary", formatter_class=fmt
    )
    add_flight_arguments(demo, "motors")
    demo.add_argument("--realtime", action="store_true", help="pace by the wall clock instead of lockstep")
    demo.add_argument(
        "--link",
        choices=("mavlink", "zenoh", "xrce"),
        default="mavlink",
        help="mavlink (default): the SITL's HIL / MAVLink roles; zenoh: the SITL's PX4 Zenoh bridge and a router "
        "in this process; xrce: the SITL's PX4 uXRCE-DDS client with this process as its agent",
    )
    demo.add_argument(
        "--config", metavar="FILE|NAME", default=DEFAULT_CONFIG, help="vehicle: a TOML file or a bundled config's name"
    )
    demo.add_argument(
        "--signing",
        action="store_true",
        help="MAVLink 2 signing on both sides with a fresh random key (a temporary file given to the SITL too); "
        "needs --output rates or torque-thrust",
    )
    probe = sub.add_parser(
        "probe", help="read-only: what answers at URL, its version, the vehicle check, the outputs it takes, a verdict",
        formatter_class=fmt,
    )  # fmt: skip
    add_probe_arguments(probe)
    sub.add_parser(
        "configs", help="list the bundled vehicle configs (--config NAME): mass, arm, rotors, thrust, airframe"
    )
    for name in LAZY:
        sub.add_parser(name, help=f"{LAZY_HELP[name]} (tiltlink {name} --help)", add_help=False)
    px4p = sub.add_parser("px4-params", help="put PX4's parameters back from a <run>-px4-params.json file",
                          formatter_class=fmt)  # fmt: skip
    px4p_sub = px4p.add_subparsers(dest="px4_params_command", metavar="ACTION", required=True)
    restore = px4p_sub.add_parser(
        "restore", help="set every parameter of FILE on the autopilot (after a kill -9 of a match run)",
        formatter_class=fmt,
    )  # fmt: skip
    restore.add_argument("file", metavar="FILE", help="logs/<run>-px4-params.json written by --px4-rate-gains match")
    restore.add_argument("--connect", metavar="URL", default="udpin:127.0.0.1:14540", help="as for tiltlink run")
    restore.add_argument("--target-system", type=int_in(1, 255), default=1, help="MAVLink system id of the autopilot")
    restore.add_argument("--heartbeat-timeout", type=positive, default=10.0, help="wait this long for a heartbeat [s]")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list and args_list[0] in LAZY:
        try:
            mod = importlib.import_module(LAZY[args_list[0]])
        except ImportError as exc:
            err(f"'{args_list[0]}' is not available in this build ({exc})")
            return 2
        return int(mod.main(args_list[1:]) or 0)
    ap = build_parser()
    args = ap.parse_args(args_list)
    if args.command is None:
        ap.print_help()
        return 2
    if getattr(args, "live", None) is not None and "live" not in installed_extras():  # before a SITL starts
        err(str(missing_extra("live", "--live")))
        return 2
    exit_on_sigterm()
    try:
        if args.command == "run":
            from tiltlink.app.flight import run_command

            return run_command(args, args_list)
        if args.command == "demo":
            from tiltlink.app.demo import run_demo

            return run_demo(args, args_list)
        if args.command == "probe":
            from tiltlink.app.probe import probe_command

            return probe_command(args)
        if args.command == "configs":
            from tiltlink.app.configs import configs_command

            return configs_command()
        if args.command == "px4-params":
            from tiltlink.app.px4_params import restore_command

            return restore_command(args)
    except KeyboardInterrupt:
        err("interrupted")
        return 130
    except Exception as exc:  # a bug, not an expected failure: still one line, the traceback on request
        if os.environ.get("TILTLINK_DEBUG"):
            raise
        err(f"internal error: {type(exc).__name__}: {exc} (run with TILTLINK_DEBUG=1 for the traceback)")
        return 1
    ap.print_help()
    return 2


if __name__ == "__main__":
    sys.exit(main())
