"""The autopilot itself, without sockets: decoded MAVLink messages and time steps in, telemetry out.

:class:`AutopilotCore` holds the vehicle (sitl.dynamics), PX4's commander (sitl.px4.modes: arming, modes,
OFFBOARD rules, offboard-loss failsafe, auto-disarm), its controllers and mixer (sitl.px4.control,
sitl.px4.mixer) and the telemetry (sitl.autopilot.streams). Setpoints are handled here; commands by the table
in sitl.autopilot.commands. Frames inside: the paper's (world NWU, body FLU); on the wire: NED / FRD.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable

import numpy as np

from sitl.autopilot.commands import CommandMessage, handle_command
from sitl.autopilot.common import CMD_DO_SET_MODE, SYSID, finite, for_us, quat_ned, vec_ned
from sitl.autopilot.config import PROFILES, AutopilotConfig
from sitl.autopilot.ground import MISSION_MESSAGES, StatusText, answer_ftp, answer_mission
from sitl.autopilot.offboard_position import decode_local_ned
from sitl.autopilot.param_defaults import build_params
from sitl.autopilot.param_protocol import PARAM_MESSAGES, handle_param_message
from sitl.autopilot.streams import Telemetry
from sitl.autopilot.tuning import apply_params
from sitl.config import VehicleParams
from sitl.dynamics import State, Vehicle, thrust_from_command
from sitl.estimator import Estimator, EstimatorParams
from sitl.px4 import modes as pm
from sitl.px4.control import AttitudeControl, RateControl, scaled_rate_gains, yaw_of
from sitl.px4.mixer import Px4Mixer, command_from_relative_thrust
from sitl.px4.navigator import Navigator
from sitl.px4.position import MPCParams, PositionControl, TrajectorySetpoint
from sitl.truth_log import TruthLog
from tiltlink.wire.mavlink import mavlink

__all__ = ["AutopilotCore"]

_OTHER_SETPOINTS = {
    "SET_ACTUATOR_CONTROL_TARGET_V2",
    "HIL_ACTUATOR_CONTROLS", "ACTUATOR_OUTPUT_STATUS", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE",
}  # fmt: skip


class AutopilotCore:
    """Commander + controllers + vehicle + telemetry, driven by decoded MAVLink messages and time steps.

    ``mav`` is a pymavlink ``MAVLink`` encoder (srcSystem 1, srcComponent 1) whose file sends to the peer.

    The vehicle (the plant) moves on the true state; PX4's controllers, modes, land detector and telemetry read
    :attr:`estimate`, the state PX4's estimator reports: the truth until :meth:`use_estimator` gives it an
    estimator's errors (sitl.estimator; the command line does by default). ``truth_log`` (sitl.truth_log), when
    set, records the truth and the estimate as the physics steps.
    """

    def __init__(
        self,
        params: VehicleParams,
        mav: mavlink.MAVLink,
        profile: str = "px4-1.14",
        config: AutopilotConfig | None = None,
        control_rate_hz: float = 250.0,
        report: Callable[[str], None] | None = None,
        normalization: str = "mixer",
    ) -> None:
        """``normalization``: how normalized torque and thrust map to rotors (sitl.px4.mixer): "mixer" (PX4
        v1.13's mixer files, the MAVLink role) or "allocator" (v1.14+'s control allocator)."""
        if profile not in PROFILES:
            raise ValueError(f"unknown profile {profile!r} (expected one of {', '.join(PROFILES)})")
        self.params = params
        self.mav = mav
        self.profile = profile
        self.config = config or AutopilotConfig()
        self.vehicle = Vehicle(params, seed=params.sim.seed)
        self.dt = 1.0 / params.sim.physics_rate_hz
        self.control_period = 1.0 / control_rate_hz
        self.substeps = max(1, round(self.control_period / self.dt))
        self.t = 0.0
        self.commander = pm.Commander(self.config.commander)
        self.mixer = Px4Mixer(params.positions, params.spin, params.kappa, params.u_max, normalization)
        self.att = AttitudeControl(self.config.attitude)
        rg = self.config.rate
        if self.config.scale_rate_gains:
            rg = scaled_rate_gains(params.inertia, self.mixer.torque_authority(), rg)
        self.rate_ctrl = RateControl(rg)
        n = params.n_rotors
        self.hover_thrust = params.mass * params.gravity / (n * params.u_max)
        self.mpc = MPCParams()
        """MPC_*, MIS_TAKEOFF_ALT ... (PX4 defaults); position controller and navigator read it every step."""
        self.pos_ctrl = PositionControl(self.mpc, self.hover_thrust)
        self.navigator = Navigator(self.mpc, params.sim.home_alt_m)
        self.airmode = self.config.airmode
        self.thr_mdl_fac = params.thrust_model_factor
        cfg = self.config
        self.param_table = build_params(
            params, cfg.attitude, rg, cfg.commander, airmode=cfg.airmode,
            yaw_torque_cutoff_hz=cfg.yaw_torque_cutoff_hz, ca_km=cfg.ca_km, ca_ct=cfg.ca_ct,
        )  # fmt: skip
        """PX4's parameters (sitl.autopilot.param_defaults); a PARAM_SET changes the behaviour at once."""
        apply_params(self.param_table, self)
        self.param_table.listen(lambda _name, _value: apply_params(self.param_table, self))
        self.statustext = StatusText(mav)
        self.counters: dict[str, int] = {}
        self._reported: set[str] = set()
        self._report = report or (lambda s: print(s, file=sys.stderr, flush=True))
        self.telemetry = Telemetry(mav, self, self.config.rates_hz, self.dt)
        # offboard setpoint: kind in {"rates", "attitude", "actuator", "trajectory"}
        self.sp_trajectory = TrajectorySetpoint()
        self.sp_kind: str | None = None
        self.sp_rates = np.zeros(3)
        self.sp_q = np.array([1.0, 0.0, 0.0, 0.0])
        self.sp_yaw_ff = 0.0
        self.sp_thrust = 0.0
        self.sp_controls = np.zeros(4)
        self._mode_seen: pm.Mode | None = None
        self._refused_at: dict[str, float] = {}
        self.rotor_thrust = np.zeros(n)
        self.u_rel = np.zeros(n)
        self.collective = 0.0
        """The normalized collective thrust [0, 1] PX4's controllers last commanded (vehicle_thrust_setpoint)."""
        self.estimator: Estimator | None = None
        """PX4's estimator errors (None: the true state is reported)."""
        self.truth_log: TruthLog | None = None
        self._estimate = self.vehicle.state
        self._estimate_of: tuple[float, ...] | None = self.vehicle.values

    # -- the state estimate ---------------------------------------------------------------------------------
    def use_estimator(self, params: EstimatorParams | None, seed: int = 0) -> None:
        """Report the truth with the errors of an estimator of ``params`` seeded with ``seed`` (None: the truth)."""
        self.estimator = None if params is None else Estimator(params, seed)
        self._estimate_of = None

    @property
    def estimate(self) -> State:
        """The state PX4's estimator reports now, in the paper's frames (computed once per physics step)."""
        values = self.vehicle.values
        if values is not self._estimate_of:
            truth = self.vehicle.state
            self._estimate = truth if self.estimator is None else self.estimator.estimate(truth)
            self._estimate_of = values
        return self._estimate

    # -- helpers ------------------------------------------------------------------------------------------
    def count(self, kind: str, detail: str = "") -> None:
        """Count a kind of bad/ignored input; report the first of each kind on stderr and to the peer
        (a STATUSTEXT, WARNING, chunked when long)."""
        self.counters[kind] = self.counters.get(kind, 0) + 1
        if kind not in self._reported:
            self._reported.add(kind)
            extra = f" ({detail})" if detail else ""
            self._report(f"sitl autopilot: {kind}{extra}; further ones are counted silently")
            self.statustext.send(pm.SEVERITY_WARNING, f"SITL: {kind}{extra}")

    def ack(self, msg: CommandMessage | mavlink.MAVLink_set_mode_message, command: int, result: int) -> None:
        """COMMAND_ACK to the sender of ``msg``."""
        self.mav.command_ack_send(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def refuse(self, text: str) -> None:
        """A message refused as PX4 refuses it: counted, on stderr once, and to the client as a STATUSTEXT
        (critical, in PX4's words, at most once a simulated second per text)."""
        self.counters[text] = self.counters.get(text, 0) + 1
        if text not in self._reported:
            self._reported.add(text)
            self._report(f"sitl autopilot: {text}; further ones are counted silently")
        last = self._refused_at.get(text)
        if last is None or self.t - last >= 1.0:
            self._refused_at[text] = self.t
            self.commander.texts.append((pm.SEVERITY_CRITICAL, text))

    def _flush_texts(self) -> None:
        self.commander.texts.extend(self.navigator.texts)
        self.navigator.texts.clear()
        for severity, text in self.commander.texts:
            self.statustext.send(severity, text)
        self.commander.texts.clear()

    # -- input ----------------------------------------------------------------------------------------------
    def handle(self, msg: mavlink.MAVLink_message) -> bool:
        """Act on one decoded message; returns True if it is a setpoint message for us (a lockstep tick)."""
        try:
            return self._handle(msg)
        except Exception as exc:  # a hostile message must never take the autopilot down
            self.count(f"message that could not be handled ({msg.get_type()})", repr(exc))
            return False
        finally:
            self._flush_texts()

    def _handle(self, msg: mavlink.MAVLink_message) -> bool:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            self.count("bad data (garbage, truncated or bad CRC)", str(getattr(msg, "reason", ""))[:60])
            return False
        if mtype.startswith("UNKNOWN"):
            self.count("unknown message id", mtype)
            return False
        # addressed messages: (handler, is a lockstep tick)
        addressed = {
            "SET_ATTITUDE_TARGET": (self._on_attitude_target, True),
            "SET_ACTUATOR_CONTROL_TARGET": (self._on_actuator_target, True),
            "SET_POSITION_TARGET_LOCAL_NED": (self._on_position_target, True),
            "COMMAND_LONG": (self._on_command, False),
            "COMMAND_INT": (self._on_command, False),
            "FILE_TRANSFER_PROTOCOL": (self._on_ftp, False),
        }.get(mtype)
        if addressed is None and (mtype in PARAM_MESSAGES or mtype in MISSION_MESSAGES):
            addressed = (self._on_ground_request, False)
        if addressed is not None:
            if not for_us(msg.target_system, msg.target_component):
                what = f"{mtype} {msg.command}" if mtype.startswith("COMMAND") else mtype
                self.count("message for another system or component", what)
                return False
            handler, tick = addressed
            handler(msg)
            return tick
        if mtype == "SET_MODE":
            if msg.target_system not in (0, SYSID):
                self.count("message for another system or component", mtype)
                return False
            if not msg.base_mode & pm.FLAG_CUSTOM_MODE_ENABLED:
                self.ack(msg, CMD_DO_SET_MODE, pm.DENIED)
                return False
            result = self.commander.set_mode(pm.mode_from_custom(int(msg.custom_mode)), self.t)
            self.ack(msg, CMD_DO_SET_MODE, result)
            return False
        if mtype == "SET_POSITION_TARGET_GLOBAL_INT":
            self.refuse("SET_POSITION_TARGET_GLOBAL_INT is not supported by this SITL (use LOCAL_NED)")
            return False
        if mtype in _OTHER_SETPOINTS:
            self.count("setpoint message not supported by this SITL (ignored, no proof of life)", mtype)
            return False
        if mtype == "TIMESYNC":
            if msg.tc1 == 0:
                self.mav.timesync_send(int(self.t * 1e9), msg.ts1)
            return False
        return False

    def _on_command(self, msg: CommandMessage) -> None:
        handle_command(self, msg)

    def _on_ground_request(self, msg: mavlink.MAVLink_message) -> None:
        """PARAM_* (sitl.autopilot.param_protocol) and MISSION_* (sitl.autopilot.ground)."""
        if msg.get_type() in PARAM_MESSAGES:
            handle_param_message(self.mav, self.param_table, msg)
        elif answer_mission(self.mav, msg, self.statustext) == "upload refused":
            self.counters["mission upload refused"] = self.counters.get("mission upload refused", 0) + 1

    def _on_ftp(self, msg: mavlink.MAVLink_file_transfer_protocol_message) -> None:
        answer_ftp(self.mav, msg)
        self.count("MAVLink FTP request refused (no file system: use PARAM_REQUEST_LIST)", f"opcode {msg.payload[3]}")

    def _on_attitude_target(self, msg: mavlink.MAVLink_set_attitude_target_message) -> None:
        mask = int(msg.type_mask)
        use_att = not mask & 128
        use_rates = not (mask & 1 or mask & 2)
        thrust: float | None = None if mask & 64 else float(msg.thrust)
        tb = getattr(msg, "thrust_body", None)
        if mask & 32 and tb is not None:
            thrust = -float(tb[2])
        if not use_att and not use_rates:
            self.count("SET_ATTITUDE_TARGET ignoring both attitude and rates", f"type_mask {mask}")
            return
        if thrust is not None and not math.isfinite(thrust):
            self.count("non-finite setpoint rejected", "thrust")
            return
        if use_att:
            q = np.array([float(x) for x in msg.q])
            yaw_ff = 0.0 if mask & 4 else float(msg.body_yaw_rate)
            norm = float(np.linalg.norm(q)) if finite(*q) else math.nan
            if not (math.isfinite(norm) and norm > 0.5 and math.isfinite(yaw_ff)):
                self.count("non-finite setpoint rejected", "attitude quaternion")
                return
            self.sp_kind, self.sp_q, self.sp_yaw_ff = "attitude", q / norm, yaw_ff
        else:
            r = np.array([msg.body_roll_rate, msg.body_pitch_rate, 0.0 if mask & 4 else msg.body_yaw_rate], float)
            if not finite(*r):
                self.count("non-finite setpoint rejected", "body rates")
                return
            self.sp_kind, self.sp_rates = "rates", r
        if thrust is not None:
            self.sp_thrust = min(max(thrust, 0.0), 1.0)
        self.commander.setpoint(self.t)

    def _on_position_target(self, msg: mavlink.MAVLink_set_position_target_local_ned_message) -> None:
        sp = decode_local_ned(msg, quat_ned(self.estimate.q))
        if isinstance(sp, str):
            self.refuse(sp)
            return
        self.sp_kind, self.sp_trajectory = "trajectory", sp
        self.commander.setpoint(self.t)

    def _on_actuator_target(self, msg: mavlink.MAVLink_set_actuator_control_target_message) -> None:
        if self.profile != "px4-1.13":
            self.counters["SET_ACTUATOR_CONTROL_TARGET ignored (px4-1.14)"] = (
                self.counters.get("SET_ACTUATOR_CONTROL_TARGET ignored (px4-1.14)", 0) + 1
            )
            return
        if msg.group_mlx != 0:
            self.count("SET_ACTUATOR_CONTROL_TARGET for a group other than 0 ignored", f"group {msg.group_mlx}")
            return
        c = [float(x) for x in msg.controls[:4]]
        if not finite(*c):
            self.count("non-finite setpoint rejected", "actuator controls")
            return
        self.sp_kind = "actuator"
        self.sp_controls = np.array([*np.clip(c[:3], -1.0, 1.0), min(max(c[3], 0.0), 1.0)])
        self.commander.setpoint(self.t)

    # -- time -----------------------------------------------------------------------------------------------
    def advance(self, duration: float) -> None:
        """Run physics, control and telemetry for ``duration`` [s] of simulated time."""
        n = max(1, round(duration / self.dt))
        for _ in range(n):
            self.step()

    def tick(self) -> None:
        """One control period (lockstep), then the streams that go out per step (``telemetry.step_period``): a
        client's cycle, which runs on the attitude, then always finds the same step's position before it instead
        of whichever sub-step datagram it happened to read first."""
        for _ in range(self.substeps):
            self.step()
        if self.telemetry.step_period > 0.0:
            self.telemetry.update(step_end=True)

    def step(self) -> None:
        """One physics step of dt = 1/physics_rate_hz."""
        veh = self.vehicle
        cm = self.commander
        cm.update(self.t, self.landed())
        st = self.estimate  # PX4's controllers fly on the estimator's output
        q = quat_ned(st.q)
        w = vec_ned(st.w)
        p = vec_ned(st.p)
        v = vec_ned(st.v)
        if cm.mode != self._mode_seen:
            self._enter_mode(cm.mode, p, v, q)
        if not cm.armed:
            thrusts = np.zeros(veh.n_rotors)
            self.u_rel = np.zeros(veh.n_rotors)
            self.rate_ctrl.reset()
        else:
            thrusts = self.armed_thrusts(p, v, q, w, veh.landed)
        self.rotor_thrust = thrusts
        veh.advance(thrusts, self.dt)
        self.t += self.dt
        if self.estimator is not None:
            self.estimator.step(self.dt)
            self._estimate_of = None
        log = self.truth_log
        if log is not None and log.due(self.t):
            log.write(self.t, veh.state, self.estimate)
        self.publish_due()

    def armed_thrusts(self, p: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray, landed: bool) -> np.ndarray:
        """Rotor thrusts [N] while armed, from the state (NED/FRD): controls, mixer, thrust curve; sets u_rel."""
        controls = self._controls(p, v, q, w, landed)
        self.collective = float(controls[3])
        self.u_rel = self.mixer.mix(controls, self.airmode)
        f = self.thr_mdl_fac
        # armed: a rotor never stops (PX4 idles at its minimum output)
        return np.array(
            [thrust_from_command(max(command_from_relative_thrust(u, f), 1e-6), self.params) for u in self.u_rel]
        )

    def publish_due(self) -> None:
        """After a physics step: the commander's STATUSTEXTs, then the telemetry that is due."""
        self._flush_texts()
        self.telemetry.update()

    def _enter_mode(self, mode: pm.Mode, p: np.ndarray, v: np.ndarray, q: np.ndarray) -> None:
        self._mode_seen = mode
        self.navigator.enter(mode, p, v, yaw_of(q))
        self.pos_ctrl.reset()

    def _controls(self, p: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray, landed: bool) -> np.ndarray:
        cm = self.commander
        if cm.mode == pm.OFFBOARD and not cm.offboard_lost(self.t) and self.sp_kind is not None:
            if self.sp_kind == "actuator":
                return self.sp_controls
            if self.sp_kind == "trajectory":
                qd, thrust, yaw_ff = self.pos_ctrl.update(self.sp_trajectory, p, v, yaw_of(q), self.dt, landed=landed)
                rate_sp = self.att.update(q, qd, yaw_ff)
                return np.array([*self.rate_ctrl.update(w, rate_sp, self.dt, landed), thrust])
            if self.sp_kind == "rates":
                rate_sp = self.sp_rates
            else:
                rate_sp = self.att.update(q, self.sp_q, self.sp_yaw_ff)
            torque = self.rate_ctrl.update(w, rate_sp, self.dt, landed)
            return np.array([*torque, self.sp_thrust])
        # built-in behaviours (sitl.px4.navigator): takeoff / hold / land / return
        nav = self.navigator.update(cm.mode, p, v, self.t, landed)
        if nav.completed:
            cm.set_mode(pm.AUTO_LOITER, self.t)  # takeoff done: PX4's commander moves on to Hold
        if nav.idle:
            self.rate_ctrl.reset()
            self.pos_ctrl.reset()
            return np.zeros(4)  # on the ground: idle
        qd, thrust, yaw_ff = self.pos_ctrl.update(
            nav.setpoint, p, v, yaw_of(q), self.dt, nav.speed_up, nav.speed_xy, landed=landed
        )
        rate_sp = self.att.update(q, qd, yaw_ff)
        torque = self.rate_ctrl.update(w, rate_sp, self.dt, landed)
        return np.array([*torque, thrust])

    # -- what the telemetry reports -------------------------------------------------------------------------
    def landed(self) -> bool:
        """What the commander takes for landed (auto-disarm, disarm refused in the air): here the vehicle's ground
        contact; the uORB roles put PX4's land detector in between (sitl.px4.land_detector)."""
        return self.vehicle.landed

    def landed_state(self) -> int:
        """MAV_LANDED_STATE: 1 on ground, 2 in air, 3 taking off, 4 landing."""
        if self.vehicle.landed:
            return 1
        cm = self.commander
        if cm.mode == pm.AUTO_TAKEOFF and cm.armed:
            return 3
        if cm.mode == pm.AUTO_LAND or (cm.mode == pm.AUTO_RTL and self.navigator.rtl_landing):
            return 4
        return 2
