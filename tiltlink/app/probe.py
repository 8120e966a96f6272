"""``tiltlink probe --connect URL [--config NAME] [--json]``: what is at the other end, in a few seconds, before
anyone flies. Read-only: nothing is armed, no mode is asked for, no parameter is written.

Over MAVLink: the heartbeat, AUTOPILOT_VERSION (MAV_CMD_REQUEST_MESSAGE, then the older
REQUEST_AUTOPILOT_CAPABILITIES), the parameters of the vehicle check (rotor geometry and rate loop, the check of
``tiltlink run``) and of an offboard loss. Over Zenoh (``zenoh:LOCATOR``): PX4's liveliness tokens, which tell
its topics, their message type hashes and so which outputs it subscribes to; PX4's Zenoh bridge carries no
parameters, so the vehicle check needs the MAVLink link. Exit 0 ready, 3 not ready, 2 bad input (a config that
does not load, a URL where nothing answers).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from tiltlink.app.console import err
from tiltlink.control.config import ConfigError, VehicleConfig, load_config
from tiltlink.link.errors import LinkError, ParamError
from tiltlink.px4.readiness import (
    CAP_SET_ACTUATOR_TARGET,
    OFFBOARD_LOSS_PARAMS,
    Readiness,
    mavlink_outputs,
    offboard_loss,
    px4_version,
)
from tiltlink.px4.vehicle_check import VehicleMismatch, check_vehicle, read_vehicle_params

__all__ = ["add_probe_arguments", "probe_command"]

VERSION_WAIT = 1.0  # [s] per AUTOPILOT_VERSION request
KD_TOLERANCE = 0.05  # PX4's rate P within 5 % of K_d counts as matched
CAP_NAMES = {CAP_SET_ACTUATOR_TARGET: "SET_ACTUATOR_TARGET"}  # RESERVED3 in today's common.xml; PX4 v1.13 sets it


def add_probe_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--connect", metavar="URL", default="udpin:127.0.0.1:14540", help="as for tiltlink run")
    ap.add_argument("--config", metavar="FILE|NAME", default="hummingbird", help="the vehicle to check PX4 against")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout instead of lines")
    ap.add_argument("--timeout", type=float, default=5.0, help="wait this long for the first answer [s]")
    ap.add_argument("--target-system", type=int, default=1, help="MAVLink system id of the autopilot")
    ap.add_argument("--zenoh-domain", type=int, default=0, help="Zenoh: PX4's ZENOH_DOMAIN_ID")
    ap.add_argument("--no-router", action="store_true", help="Zenoh: do not run a router when none answers")


def _probe_mavlink(args: argparse.Namespace, cfg: VehicleConfig, r: Readiness, found: dict[str, Any]) -> None:
    from tiltlink.link.mavlink.inbox import Connection
    from tiltlink.link.mavlink.params import ParamClient
    from tiltlink.wire.mavlink import mavlink

    conn = Connection.to(args.connect, args.target_system)
    conn.open(timeout=args.timeout)  # LinkError: a bad URL, an address that cannot be bound or reached
    try:
        hb = conn.wait_heartbeat(args.timeout)
        autopilot = mavlink.enums["MAV_AUTOPILOT"].get(int(hb.autopilot))
        vtype = mavlink.enums["MAV_TYPE"].get(int(hb.type))
        r.protocol = "MAVLink"
        r.autopilot = autopilot.name.removeprefix("MAV_AUTOPILOT_") if autopilot else str(hb.autopilot)
        found["heartbeat"] = {"system": hb.get_srcSystem(), "component": hb.get_srcComponent(),
                              "type": vtype.name.removeprefix("MAV_TYPE_") if vtype else int(hb.type)}  # fmt: skip
        if int(hb.autopilot) == mavlink.MAV_AUTOPILOT_INVALID:  # a simulator (PX4's HIL peer), no autopilot
            r.autopilot = "a simulator (no autopilot: tiltlink plays it, HIL)"
            r.outputs = ("motors",)
            r.notes.append("vehicle check: a simulator has no PX4 parameters; the config is the vehicle")
            return
        versions: list[Any] = []

        def tick(dt: float) -> None:
            versions.extend(m for m in conn.poll(dt) if m.get_type() == "AUTOPILOT_VERSION")

        for command, params in ((mavlink.MAV_CMD_REQUEST_MESSAGE, (148,)),
                                (mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,))):  # fmt: skip
            try:
                conn.command_long(command, params, timeout=0.5, retries=2, tick=tick)
            except LinkError:
                pass
            deadline = time.monotonic() + VERSION_WAIT
            while not versions and time.monotonic() < deadline:
                tick(0.01)
            if versions:
                break
        version = None
        caps = None
        if versions:
            version, text = px4_version(versions[-1].flight_sw_version)
            caps = int(versions[-1].capabilities)
            names = [
                CAP_NAMES.get(bit, e.name.removeprefix("MAV_PROTOCOL_CAPABILITY_"))
                for bit, e in mavlink.enums["MAV_PROTOCOL_CAPABILITY"].items()
                if bit & caps and not e.name.endswith("ENUM_END")
            ]
            found["version"] = text
            found["capabilities"] = names
        else:
            r.notes.append("no AUTOPILOT_VERSION: the outputs assume PX4 v1.14 or later")
        r.outputs = mavlink_outputs(version, caps)
        client = ParamClient(conn, tick=tick, tries=3, timeout=0.4)

        def get_many(names: tuple[str, ...]) -> dict[str, float | int]:
            return {n: v.value for n, v in client.read_many(names).items()}

        try:
            values = read_vehicle_params(get_many, with_geometry=True)
            check = check_vehicle(values, cfg.geometry, cfg.attitude, with_geometry=True)
            found["vehicle_check"] = f"{len(check.vehicle.rotors)} rotors match the config; {check.units_line}"
            found["rate_loop"] = check.rate_loop_line
            r.rate_gains_match = all(abs(f - 1.0) <= KD_TOLERANCE for f in check.fractions)
        except VehicleMismatch as exc:
            r.problems.append(str(exc))
            values = {}
        except ParamError as exc:
            r.problems.append(f"vehicle check: {exc}")
            values = {}
        loss: dict[str, float | int] = {}
        for name in OFFBOARD_LOSS_PARAMS:
            try:
                loss[name] = values[name] if name in values else client.read(name).value
            except ParamError:
                pass
        found["offboard_loss"], line = offboard_loss(loss)
        found["offboard_loss_line"] = line
    finally:
        conn.close()


def _probe_zenoh(args: argparse.Namespace, r: Readiness, found: dict[str, Any]) -> None:
    import zenoh

    from tiltlink.link.uorb_setpoints import OFFBOARD_CONTROL_MODE, SETPOINT_TOPICS
    from tiltlink.link.zenoh.session import open_session, parse_locator
    from tiltlink.wire.zenoh_names import ZENOH_TOPICS, parse_token, token_key

    opened = open_session(parse_locator(args.connect), embed_router=not args.no_router)
    endpoints: dict[tuple[str, str], Any] = {}

    def on_token(sample: zenoh.Sample) -> None:
        ep = parse_token(str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.PUT and ep is not None and ep.domain == args.zenoh_domain:
            endpoints.setdefault((ep.kind, ep.topic), ep)

    try:
        sub = opened.session.liveliness().declare_subscriber(token_key(args.zenoh_domain), on_token, history=True)
        deadline = time.monotonic() + args.timeout
        while ("MP", "/fmu/out/vehicle_status") not in endpoints and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)  # the rest of PX4's tokens
        sub.undeclare()
    finally:
        opened.session.close()
    if not endpoints:
        raise LinkError(
            f"no PX4 (domain {args.zenoh_domain}) within {args.timeout:g} s: no liveliness token. Is PX4 running "
            "with ZENOH_ENABLE=1 and pointed at this locator?"
        )
    r.protocol = "Zenoh"
    r.autopilot = "PX4 (Zenoh bridge)"
    zids = sorted({ep.zid for ep in endpoints.values()})
    found["zenoh"] = {"zid": zids, "publishes": sorted(t for k, t in endpoints if k == "MP"),
                      "subscribes": sorted(t for k, t in endpoints if k == "MS")}  # fmt: skip
    other = sorted(
        t
        for (_, t), ep in endpoints.items()
        if t in ZENOH_TOPICS and ep.type_hash.removeprefix("RIHS01_") != ZENOH_TOPICS[t].type_hash
    )
    found["version"] = (
        "PX4 main's message layouts (type hashes match tiltlink's)" if not other
        else f"message layouts other than PX4 main's: {', '.join(other)} (tiltlink speaks main's)"
    )  # fmt: skip
    subscribed = {t for k, t in endpoints if k == "MS"} - set(other)
    needed = {OFFBOARD_CONTROL_MODE, "/fmu/in/vehicle_command"}
    r.outputs = tuple(m for m, topics in SETPOINT_TOPICS.items() if needed | set(topics) <= subscribed)
    if other:
        r.problems.append(f"PX4's {', '.join(other)} differ from the layouts tiltlink speaks")
    r.notes.append("vehicle check: PX4's Zenoh bridge carries no parameters; probe over MAVLink to check the rotors")


def _print(r: Readiness, found: dict[str, Any]) -> None:
    print(f"tiltlink probe: {r.protocol} answered on {r.url}: {r.autopilot} {found.get('version', '')}".rstrip())
    if "heartbeat" in found:
        hb = found["heartbeat"]
        print(f"  heartbeat: system {hb['system']} component {hb['component']}, {hb['type']}")
    if found.get("capabilities"):
        print(f"  capabilities: {', '.join(found['capabilities'])}")
    if "zenoh" in found:
        z = found["zenoh"]
        print(f"  Zenoh: PX4 {', '.join(z['zid'])}: {len(z['publishes'])} topics out, {len(z['subscribes'])} in")
    for key in ("vehicle_check", "rate_loop", "offboard_loss_line"):
        if key in found:
            print(f"  {key.replace('_line', '').replace('_', ' ')}: {found[key]}")
    print(f"  outputs on this link: {', '.join(r.outputs) or 'none'}")
    for line in r.notes:
        print(f"  note: {line}")
    for line in r.problems:
        print(f"  problem: {line}")


def probe_command(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(args.config)
    except (ConfigError, OSError) as exc:
        err(f"probe: config: {exc}")
        return 2
    r = Readiness(url=args.connect, config=args.config)
    found: dict[str, Any] = {}
    try:
        if args.connect.startswith("zenoh:"):
            _probe_zenoh(args, r, found)
        else:
            _probe_mavlink(args, cfg, r, found)
    except LinkError as exc:
        if not r.protocol:  # nothing answered: bad input
            err(f"probe: {args.connect}: {exc}")
            return 2
        r.problems.append(str(exc))
    extra = [f"--target-system {args.target_system}"] if args.target_system != 1 else []
    verdict = r.verdict(extra)
    if args.json:
        doc = {"url": r.url, "config": r.config, "protocol": r.protocol, "autopilot": r.autopilot, **found,
               "outputs": list(r.outputs), "notes": r.notes, "problems": r.problems, "ready": r.ready,
               "verdict": verdict}  # fmt: skip
        print(json.dumps(doc))
    else:
        _print(r, found)
        print(verdict)
    sys.stdout.flush()
    return 0 if r.ready else 3
