"""`tiltlink replay LOG`: re-run the controller on a recorded flight and check it reproduces the set points.

For every recorded control cycle the recorded state (``/tiltlink/state``) and reference
(``/tiltlink/reference``) are fed to a `Controller` built from the recorded vehicle config (metadata
``config_toml``) and controller options (``controller_options``, else ``law`` / ``allocation``); the output
must equal the recorded ``/tiltlink/control`` bit for bit: desired and applied virtual input, rotor thrusts,
allocation flags, and the commands as sent (through the recorded output mode's encoder). JSON floats read back
exactly, so any difference is a change in the control code or its configuration: a regression test. With the
position integral on (``position_integral`` in the options) its state is carried from cycle to cycle from the
first recorded one, as the bridge carries it, on the state's recorded ``t_control`` (the controller's clock).
The encoder normalizes with PX4's allocator units when the flight read them (metadata record ``tiltlink.px4``).

Reference reconstruction: the recorded reference holds p, v, a, yaw and the attitude reference actually tracked
(q_d, w_d, dw_d). When the recorder also stored ``yaw_rate``, ``override`` and ``f`` the reference is rebuilt
exactly; otherwise the position-level reference (yaw rate = w_d_z) is tried first, then the attitude-level
one (q_d, w_d, dw_d; thrust from the altitude loop, then the recorded desired thrust).

Telemetry: the recorded MAVLink frames received (``/mavlink/in/<NAME>``, or ``/mavlink/in`` in older logs: the
exact bytes) are decoded again and fed, in file order, through `tiltlink.link.mavlink.telemetry.Telemetry`;
before each cycle its position, velocity, attitude and rates must equal the recorded state bit for bit, so a
change in the decoding or frame conversion is caught too (``--no-telemetry-check`` skips this, e.g. for a log
whose link reconnected mid-flight).

Exit codes: 0 every cycle reproduced; 1 a cycle differs (the first one is reported); 2 the log cannot be
replayed (unreadable, no config, no control cycles).
"""

from __future__ import annotations

import argparse
import base64
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tiltlink.control.config import ConfigError, VehicleConfig, load_config, parse_config
from tiltlink.control.controller import Controller, ControllerOptions, ControlOutput, VehicleState
from tiltlink.control.reference import Reference
from tiltlink.link.mavlink.outputs import MODES, OutputEncoder
from tiltlink.log.read import LogError, LogFile, read_log
from tiltlink.progress import bar
from tiltlink.px4.units import AllocatorUnits
from tiltlink.px4.vehicle_check import METADATA as PX4_METADATA

DEFAULT_MAX_RATE = 30.0  # [rad/s] the bridge's default rates-mode clamp, when the log does not say


@dataclasses.dataclass
class Mismatch:
    """The first cycle whose replayed output differs from the recording."""

    cycle: int
    t: float
    field: str
    recorded: Any
    replayed: Any

    def describe(self) -> str:
        return (
            f"cycle {self.cycle} (t = {self.t:.6f} s): {self.field} differs\n"
            f"  recorded: {self.recorded}\n  replayed: {self.replayed}"
        )


@dataclasses.dataclass
class ReplayResult:
    cycles: int
    matched: int
    mismatch: Mismatch | None
    warning: str | None
    reference_mode: dict[str, int]  # how each cycle's reference was rebuilt: exact / position / attitude
    telemetry_checked: int = 0  # cycles whose state was re-derived from the recorded frames
    telemetry_mismatch: Mismatch | None = None

    @property
    def ok(self) -> bool:
        return self.mismatch is None and self.telemetry_mismatch is None and self.cycles > 0


class ReplayError(Exception):
    """The log lacks what a replay needs."""


def _tuple(xs: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(x) for x in xs)


def recorded_config(log: LogFile) -> VehicleConfig:
    """The vehicle config stored in the log's metadata."""
    text = log.tiltlink_metadata.get("config_toml")
    if not text:
        raise ReplayError(f"{log.path}: no vehicle config in the metadata (config_toml); use --config FILE")
    return parse_config(text, where=f"{log.path}:config_toml")


def recorded_options(log: LogFile) -> ControllerOptions:
    """The controller options stored in the log's metadata."""
    meta = log.tiltlink_metadata
    if "controller_options" in meta:
        raw = json.loads(meta["controller_options"])
        known = {f.name for f in dataclasses.fields(ControllerOptions)}
        return ControllerOptions(**{k: v for k, v in raw.items() if k in known})
    kwargs = {k: meta[k] for k in ("law", "allocation") if meta.get(k)}
    return ControllerOptions(**kwargs)


def recorded_units(log: LogFile) -> AllocatorUnits | None:
    """PX4's allocator units the flight's encoder used (the ``tiltlink.px4`` metadata record's ``units``: the
    bridge normalizes by them once it has read PX4's CA_ROTOR*), or None when the flight read no PX4 parameters."""
    text = log.metadata.get(PX4_METADATA, {}).get("units")
    if not text:
        return None
    try:
        units = json.loads(text)
        return AllocatorUnits(*(float(units[k]) for k in AllocatorUnits._fields))
    except (ValueError, TypeError, KeyError) as exc:
        raise ReplayError(f"{log.path}: unreadable {PX4_METADATA} units {text!r}: {exc}") from None


def _encoder(log: LogFile, config: VehicleConfig) -> OutputEncoder | None:
    """The flight's encoder: its output mode, rates clamp and (when the flight read PX4's parameters) PX4's units.

    Without the recorded units the thrust of ``rates`` would be over n u_max, not PX4's thrust unit: the same
    number to within a rounding (13.6 N vs 13.599999999999998 N from float32 CA_ROTORn_CT = 3.4), which is a
    difference in the last bit of a command, so no cycle would reproduce."""
    meta = log.tiltlink_metadata
    mode = meta.get("output")
    if mode not in MODES:
        return None
    max_rate = float(meta.get("max_rate", DEFAULT_MAX_RATE))
    enc = OutputEncoder(mode, config.geometry, max_rate=max_rate)
    units = recorded_units(log)
    if units is not None:
        enc.use_units(units)
    return enc


def _candidates(ref: dict[str, Any], ctl: dict[str, Any]) -> list[tuple[str, Reference]]:
    p, v, a, yaw = _tuple(ref["p"]), _tuple(ref["v"]), _tuple(ref["a"]), float(ref["yaw"])
    q_d, w_d, dw_d = _tuple(ref["q_d"]), _tuple(ref["w_d"]), _tuple(ref["dw_d"])
    if "override" in ref:
        yaw_rate = float(ref.get("yaw_rate", w_d[2]))
        if ref["override"]:
            f = ref.get("f") if ref.get("has_f", True) else None  # logs before has_f wrote f = null
            return [("exact", Reference(p, v, a, yaw, yaw_rate, q_d, w_d, dw_d, None if f is None else float(f)))]
        return [("exact", Reference(p, v, a, yaw, yaw_rate))]
    return [
        ("position", Reference(p, v, a, yaw, w_d[2])),
        ("attitude", Reference(p, v, a, yaw, w_d[2], q_d, w_d, dw_d, None)),
        ("attitude", Reference(p, v, a, yaw, w_d[2], q_d, w_d, dw_d, float(ctl["v_des"][0]))),
    ]


def _compare(out: ControlOutput, cmds: tuple[float, ...] | None, ctl: dict[str, Any]) -> tuple[str, Any, Any] | None:
    """The first field that differs (name, recorded, replayed), or None."""
    checks: list[tuple[str, Any, Any]] = [
        ("v_des", ctl["v_des"], [out.f_des, *out.tau_des]),
        ("v_applied", ctl["v_applied"], [out.f, *out.tau]),
        ("u", ctl["u"], list(out.u)),
        ("tilt_limited", ctl["tilt_limited"], bool(out.tilt_limited)),
        ("thrust_limited", ctl["thrust_limited"], bool(out.thrust_limited)),
        ("yaw_limited", ctl["yaw_limited"], bool(out.yaw_limited)),
    ]
    if cmds is not None:
        checks.append(("commands", ctl["commands"], list(cmds)))
    if "rates_sp" in ctl:
        checks.append(("rates_sp", ctl["rates_sp"], list(out.rates_sp)))
    for name, rec, rep in checks:
        if isinstance(rec, list):
            if len(rec) != len(rep) or any(float(x) != float(y) for x, y in zip(rec, rep, strict=False)):
                return name, rec, rep
        elif rec != rep:
            return name, rec, rep
    return None


def replay(
    log: LogFile,
    config: VehicleConfig | None = None,
    options: ControllerOptions | None = None,
    progress: bool | None = False,
) -> ReplayResult:
    """Re-run the controller over every recorded cycle of ``log``; stop at the first difference. ``progress``:
    a bar of the cycles replayed on stderr (None: on a terminal only, :mod:`tiltlink.progress`)."""
    config = config or recorded_config(log)
    options = options or recorded_options(log)
    controller = Controller(config, options)
    enc = _encoder(log, config)
    states = log.messages("/tiltlink/state")
    refs = log.messages("/tiltlink/reference")
    ctls = log.messages("/tiltlink/control")
    n = min(len(states), len(refs), len(ctls))
    if n == 0:
        raise ReplayError(f"{log.path}: no recorded control cycles to replay")
    modes: dict[str, int] = {}
    integral = None  # the position integrator (ControllerOptions.position_integral), carried as the bridge does
    with bar(n, f"replay {Path(log.path).name}", progress, unit="cycle", miniters=max(1, n // 200)) as shown:
        for i in range(n):
            st, ref, ctl = states[i], refs[i], ctls[i]
            if not (st["t"] == ref["t"] == ctl["t"]):
                raise ReplayError(f"{log.path}: state/reference/control out of step at cycle {i} (t = {st['t']})")
            t_state = float(st.get("t_control", st["t"]))  # the controller's clock (older logs: the flight clock)
            state = VehicleState(t_state, _tuple(st["p"]), _tuple(st["v"]), _tuple(st["q"]), _tuple(st["w"]))
            first: tuple[str, Any, Any] | None = None
            for mode, reference in _candidates(ref, ctl):
                out = controller.step(state, reference, integral)
                cmds = enc.commands(out) if enc is not None else None
                diff = _compare(out, cmds, ctl)
                if diff is None:
                    modes[mode] = modes.get(mode, 0) + 1
                    integral = out.integral
                    break
                first = first or diff
            else:
                assert first is not None
                return ReplayResult(n, i, Mismatch(i, float(st["t"]), *first), log.warning, modes)
            shown.update()
    return ReplayResult(n, n, None, log.warning, modes)


#: set-point messages: a cycle's last frame when the recorder caller logs its frames after the cycle
_SETPOINT_NAMES = frozenset(
    {"SET_ATTITUDE_TARGET", "SET_ACTUATOR_CONTROL_TARGET", "SET_POSITION_TARGET_LOCAL_NED", "HIL_ACTUATOR_CONTROLS"}
)


def check_telemetry(log: LogFile) -> tuple[int, Mismatch | None]:
    """Decode the recorded received frames again and compare the telemetry state with every recorded state.

    A recorder caller may log the frames a cycle used before the cycle's messages, or (to keep the set-point
    latency low) right after them, followed by the cycle's set-point frame; both orders are tried and the one
    that explains more states is reported. Returns (states compared, first mismatch or None). States recorded
    before any telemetry are skipped.
    """
    best: tuple[int, Mismatch | None] = (0, None)
    for deferred in (False, True):
        result = _check_telemetry(log, deferred)
        if result[1] is None:
            return result
        if best[1] is None or result[0] > best[0]:
            best = result
    return best


def _frame_limits(log: LogFile, deferred: bool) -> list[int]:
    """For each state, the file position before which every received frame had been processed."""
    state_order = log.order.get("/tiltlink/state", [])
    if not deferred:
        return list(state_order)
    out_order = [f.order for f in log.frames("mavlink", "out") if f.msg.get("name") in _SETPOINT_NAMES]
    limits = []
    k = 0
    for i, so in enumerate(state_order):
        while k < len(out_order) and out_order[k] < so:
            k += 1
        nxt = state_order[i + 1] if i + 1 < len(state_order) else None
        limit = out_order[k] if k < len(out_order) else None
        if limit is None or (nxt is not None and nxt < limit):
            limit = -1  # no set-point frame of this cycle: its frames are unknown
        limits.append(limit)
    return limits


def _check_telemetry(log: LogFile, deferred: bool) -> tuple[int, Mismatch | None]:
    from tiltlink.link.mavlink.telemetry import Telemetry
    from tiltlink.wire.mavlink import mavlink

    received = log.frames("mavlink", "in")
    frames = [f.msg for f in received]
    frame_order = [f.order for f in received]
    states = log.messages("/tiltlink/state")
    limits = _frame_limits(log, deferred)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    tel = Telemetry()
    j = 0
    compared = 0
    for i, st in enumerate(states):
        limit = limits[i]
        if limit < 0:  # skip: which frames this cycle used is not in the log
            continue
        while j < len(frames) and frame_order[j] < limit:
            msg = parser.parse_char(base64.b64decode(frames[j]["raw"]))
            if msg is not None and msg.get_type() != "BAD_DATA":
                tel.update(msg, 0.0)
            j += 1
        if not (tel.have_attitude or tel.have_position):
            continue
        for name in ("p", "v", "q", "w"):  # the samples (p_meas/v_meas when the loop brought p, v forward)
            rec = [float(x) for x in st.get(f"{name}_meas", st[name])]
            rep = [float(x) for x in getattr(tel, name)]
            if rec != rep:
                return compared, Mismatch(i, float(st["t"]), f"state.{name} (from the recorded frames)", rec, rep)
        compared += 1
    return compared, None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tiltlink replay",
        description="Re-run the controller on a recorded flight; exit 0 when every set point is reproduced "
        "bit for bit, 1 at the first cycle that differs.",
    )
    p.add_argument("log", help="MCAP log written by tiltlink run")
    p.add_argument("--config", metavar="FILE", help="use this vehicle config instead of the recorded one")
    p.add_argument("--law", choices=("tilt", "conventional"), help="override the recorded attitude law")
    p.add_argument("--allocation", help="override the recorded allocation (prioritized, clip, px4)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument(
        "--no-telemetry-check", action="store_true", help="do not re-derive the states from the recorded frames"
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tiltlink replay``; returns the exit code (0 reproduced, 1 differs, 2 cannot replay)."""
    args = build_parser().parse_args(argv)
    try:
        log = read_log(args.log)
        config = load_config(args.config) if args.config else recorded_config(log)
        options = recorded_options(log)
        overrides = {k: getattr(args, k) for k in ("law", "allocation") if getattr(args, k)}
        if overrides:
            options = dataclasses.replace(options, **overrides)
        result = replay(log, config, options, progress=False if args.json else None)
        if not args.no_telemetry_check and log.frames("mavlink", "in"):
            result.telemetry_checked, result.telemetry_mismatch = check_telemetry(log)
    except (LogError, ReplayError, ConfigError, ValueError) as exc:
        print(f"tiltlink replay: {exc}", file=sys.stderr)
        return 2
    if result.warning:
        print(f"warning: {result.warning}", file=sys.stderr)
    if args.json:
        print(
            json.dumps(
                {
                    "file": str(Path(args.log)),
                    "ok": result.ok,
                    "cycles": result.cycles,
                    "matched": result.matched,
                    "reference_mode": result.reference_mode,
                    "mismatch": dataclasses.asdict(result.mismatch) if result.mismatch else None,
                    "telemetry_checked": result.telemetry_checked,
                    "telemetry_mismatch": (
                        dataclasses.asdict(result.telemetry_mismatch) if result.telemetry_mismatch else None
                    ),
                    "complete_log": result.warning is None,
                }
            )
        )
    else:
        if result.mismatch is None:
            print(f"replay: all {result.cycles} control cycles reproduced bit for bit ({args.log})")
        else:
            print(f"replay: {result.matched} of {result.cycles} cycles reproduced; first difference at")
            print(result.mismatch.describe())
        if result.telemetry_mismatch is not None:
            print("replay: the states do not follow from the recorded telemetry frames; first difference at")
            print(result.telemetry_mismatch.describe())
        elif result.telemetry_checked:
            print(f"replay: {result.telemetry_checked} states re-derived from the recorded frames bit for bit")
    return 0 if result.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
