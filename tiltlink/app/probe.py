"""``tiltlink probe --connect URL [--config NAME] [--json]``: what is at the other end, in a few seconds, before
anyone flies. Read-only: nothing is armed, no mode is asked for, no parameter is written.

Over MAVLink: the heartbeat, AUTOPILOT_VERSION (MAV_CMD_REQUEST_MESSAGE, then the older
REQUEST_AUTOPILOT_CAPABILITIES), the parameters of the vehicle check (rotor geometry and rate loop, the check of
``tiltlink run``) and of an offboard loss. Over Zenoh (``zenoh:LOCATOR``): PX4's liveliness tokens, which tell
its topics, their message type hashes and so which outputs it subscribes to; PX4's Zenoh bridge carries no
parameters, so the vehicle check needs the MAVLink link. Over uXRCE-DDS (``xrce:udp:HOST:PORT``): tiltlink binds
the agent's port and answers PX4's client as its agent does (pings, CREATE_CLIENT, time sync, the CREATEs), so PX4
announces its participant, topics and readers (after its time sync: about 6 s after CREATE_CLIENT, then all at
once); their names tell the PX4 version and which outputs it takes. No sample is sent, and no parameter exists
there either. Exit 0 ready, 3 not ready, 2 bad input (a config that does not load, a URL where nothing answers,
an agent port already bound).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from tiltlink.app.arg_types import int_in, positive
from tiltlink.app.console import err
from tiltlink.control.config import ConfigError, VehicleConfig, load_config
from tiltlink.data import DEFAULT_CONFIG
from tiltlink.link.errors import LinkError, ParamError
from tiltlink.px4.readiness import (
    CAP_SET_ACTUATOR_TARGET,
    OFFBOARD_LOSS_PARAMS,
    Readiness,
    mavlink_outputs,
    offboard_loss,
    px4_version,
    uorb_missing,
    xrce_px4_version,
)
from tiltlink.px4.vehicle_check import VehicleMismatch, check_vehicle, read_vehicle_params

__all__ = ["add_probe_arguments", "probe_command"]

VERSION_WAIT = 1.0  # [s] per AUTOPILOT_VERSION request
XRCE_SETTLE = 0.5  # [s] without a new CREATE or READ_DATA after the first topic: PX4 has created them (66 in 20 ms)
XRCE_ENTITY_WAIT = 10.0  # [s] at most, after CREATE_CLIENT, for the topics (PX4's time sync before them: 6 s)
KD_TOLERANCE = 0.05  # PX4's rate P within 5 % of K_d counts as matched
CAP_NAMES = {CAP_SET_ACTUATOR_TARGET: "SET_ACTUATOR_TARGET"}  # RESERVED3 in today's common.xml; PX4 v1.13 sets it


def add_probe_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--connect", metavar="URL", default="udpin:127.0.0.1:14540", help="as for tiltlink run")
    ap.add_argument("--config", metavar="FILE|NAME", default=DEFAULT_CONFIG, help="the vehicle to check PX4 against")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout instead of lines")
    ap.add_argument("--timeout", type=positive, default=5.0, help="wait this long for the first answer [s]")
    ap.add_argument("--target-system", type=int_in(1, 255), default=1, help="MAVLink system id of the autopilot")
    ap.add_argument("--zenoh-domain", type=int_in(0, 232), default=0, help="Zenoh: PX4's ZENOH_DOMAIN_ID")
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
    needed = (OFFBOARD_CONTROL_MODE, "/fmu/in/vehicle_command")
    r.outputs = tuple(m for m, gone in uorb_missing(subscribed, SETPOINT_TOPICS, needed).items() if not gone)
    if other:
        r.problems.append(f"PX4's {', '.join(other)} differ from the layouts tiltlink speaks")
    r.notes.append("vehicle check: PX4's Zenoh bridge carries no parameters; probe over MAVLink to check the rotors")


def _probe_xrce(args: argparse.Namespace, r: Readiness, found: dict[str, Any]) -> None:
    from tiltlink.link.errors import HeartbeatTimeout
    from tiltlink.link.uorb_setpoints import OFFBOARD_CONTROL_MODE, SETPOINT_TOPICS
    from tiltlink.link.xrce.agent import Agent
    from tiltlink.link.xrce.topics import TopicError, candidates
    from tiltlink.link.xrce.vehicle import COMMAND, REQUIRED_OUT

    agent = Agent(args.connect, ())
    agent.bind()  # LinkError: the port is taken (a MicroXRCEAgent on it?), BadAddress: an unknown host
    try:
        deadline = time.monotonic() + args.timeout
        while not agent.sessions and time.monotonic() < deadline:
            agent.receive(0.05)
        if agent.sessions:  # participant, time sync (answered, not waited for), topics: until they stop coming
            settle_by = time.monotonic() + XRCE_ENTITY_WAIT
            while time.monotonic() < settle_by:
                agent.receive(0.05)
                announced = agent.topics.dds or agent.topics.others
                if announced and time.monotonic() - agent.last_entity >= XRCE_SETTLE:
                    break
    finally:
        agent.close()
    if not agent.datagrams_in:
        raise HeartbeatTimeout(
            f"no PX4 client within {args.timeout:g} s: nothing arrived. Is PX4's uxrce_dds_client running and "
            "pointed at this address (UXRCE_DDS_AG_IP / UXRCE_DDS_PRT; SITL: PX4_UXRCE_DDS_PORT)?"
        )
    r.protocol = "XRCE-DDS"
    r.autopilot = "PX4 (uXRCE-DDS client)"
    r.notes.append(
        "vehicle check: PX4's uXRCE-DDS bridge carries no parameters; probe over MAVLink to check the rotors"
    )
    if not agent.sessions:
        r.problems.append(f"PX4's client pinged but created no session within {args.timeout:g} s")
        return
    topics, routes = agent.topics, agent.session.routes
    if not (topics.dds or topics.others):
        r.problems.append(
            f"PX4's client created its session (participant {agent.participant}) but no topic within "
            f"{XRCE_ENTITY_WAIT:g} s (it creates them after its time sync, about 6 s)"
        )
        return
    publishes = sorted(t for t in topics.dds if t.startswith("/fmu/out/"))
    subscribes = sorted(t for t, dds in topics.dds.items() if dds in routes)
    found["xrce"] = {
        "client_key": (agent.session.client_key or b"").hex(), "participant": agent.participant,
        "namespace": topics.namespace, "publishes": publishes, "subscribes": subscribes, "other_topics": topics.others,
    }  # fmt: skip
    try:
        found["version"] = xrce_px4_version(candidates(topics), topics.versioned, topics.service)
    except TopicError as exc:
        found["version"] = xrce_px4_version((), topics.versioned, topics.service)
        r.problems.append(str(exc))
    missing = uorb_missing(subscribes, SETPOINT_TOPICS, (OFFBOARD_CONTROL_MODE, COMMAND))
    r.outputs = tuple(m for m, gone in missing.items() if not gone)
    found["xrce"]["missing_inputs"] = {m: list(gone) for m, gone in missing.items() if gone}
    absent = [t for t in REQUIRED_OUT if t not in publishes]
    if absent:
        r.problems.append(f"PX4 does not publish {', '.join(absent)} over uXRCE-DDS (tiltlink run needs it)")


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
    if "xrce" in found:
        x = found["xrce"]
        print(f"  uXRCE-DDS: client key {x['client_key']}, participant {x['participant']}, namespace "
              f"{x['namespace'] or 'none'}: {len(x['publishes'])} topics out, {len(x['subscribes'])} in")  # fmt: skip
        for mode, gone in x["missing_inputs"].items():
            print(f"  {mode}: PX4 reads no {', '.join(gone)}")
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
        elif args.connect.startswith("xrce:"):
            _probe_xrce(args, r, found)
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
