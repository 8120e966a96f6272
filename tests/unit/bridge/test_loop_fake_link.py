"""The bridge loop against an in-memory ``VehicleLink``: no sockets, no sleeps, the flight clock is the fake's.

The fake is a PX4-like autopilot in lockstep: each set point advances its clock by one step and produces one
attitude + position sample of a vehicle resting at (0, 0, ``z``) (NED in, as a real link would convert). It
answers the handshake, records everything, and can be told to send NaN from a given step on, or to go silent.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import ClassVar

import pytest

from tests.harness.paths import CONFIGS
from tiltlink.bridge import EXIT_HANDSHAKE, EXIT_PEER_LOST, EXIT_TELEMETRY, Bridge, BridgeError, BridgeOptions, Stage
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControlOutput, PositionIntegral, VehicleState
from tiltlink.control.mission import Mission
from tiltlink.control.reference import Reference
from tiltlink.control.scenarios import make_scenario
from tiltlink.link.arrival import poll_until
from tiltlink.link.errors import OffboardError, PeerLost
from tiltlink.link.state import TelemetryState
from tiltlink.link.vehicle import Commands, Tick, VehicleLink
from tiltlink.wire.frames import Quat
from tiltlink.wire.record import WireEvent

CONFIG = load_config(CONFIGS / "hummingbird.toml")
DT = 0.004


class FakeLink:
    """A lockstep PX4 stand-in in memory (implements VehicleLink)."""

    url = "fake:0"
    simulator = False
    ignored = 0
    sent = 0
    telemetry_needed = "the fake sends attitude and position"
    waiting_for = "the fake"
    lockstep_clock = False

    def __init__(self, nan_from_step: int | None = None, silent_from_step: int | None = None) -> None:
        self.telemetry = TelemetryState(max_age=0.05)
        self.t = 0.0
        self.steps = 0
        self.pending = 1  # the first sample comes unasked
        self.nan_from_step = nan_from_step
        self.silent_from_step = silent_from_step
        self.events: list[str] = []
        self.setpoints: list[tuple[float, Commands]] = []
        self._armed = False
        self._offboard = False
        self.alive_at = 0.0

    # VehicleLink
    def open(self, timeout: float) -> str:
        self.events.append("open")
        return "fake autopilot"

    def close(self) -> None:
        self.events.append("close")

    def request_telemetry(self, rate_hz: float, tick: Tick) -> list[str]:
        self.events.append(f"telemetry {rate_hz:g}")
        return []

    def take_until(self, end: float) -> int:
        return poll_until(self.poll, end)

    def poll(self, timeout: float) -> int:
        n = 0
        silent = self.silent_from_step is not None and self.steps >= self.silent_from_step
        while self.pending and not silent:
            self.pending -= 1
            bad = self.nan_from_step is not None and self.steps >= self.nan_from_step
            q = (math.nan, 0.0, 0.0, 0.0) if bad else (1.0, 0.0, 0.0, 0.0)
            tel = self.telemetry
            tel.attitude(q, (0.0, 0.0, 0.0))
            tel.position((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            tel.t_att = tel.t_pos = self.t
            tel.note_first_samples()
            n += 2
        return n

    @property
    def encoder(self) -> FakeLink:  # the fake is its own encoder
        return self

    def commands(self, out: ControlOutput) -> Commands:
        return (out.f, *out.tau)

    def idle(self) -> Commands:
        return (0.0, 0.0, 0.0, 0.0)

    def hold(self, last: Commands, q: Quat, hover_force: float) -> Commands:
        return last

    def send_setpoint(self, commands: Commands, time_usec: int, armed: bool) -> None:
        self.setpoints.append((self.t, commands))
        self.steps += 1
        self.t = self.steps * DT
        self.pending += 1

    def keepalive(self) -> None:
        pass

    def check_alive(self, now: float, timeout: float) -> None:
        pass

    def mark_alive(self, now: float) -> None:
        self.alive_at = now

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def offboard(self) -> bool:
        return self._offboard

    @property
    def mode(self) -> str:
        return "OFFBOARD" if self.offboard else "HOLD"

    def status_texts(self) -> Sequence[tuple[str, str]]:
        return ()

    def start_offboard(self, tick: Tick) -> None:
        self.events.append(f"offboard after {len(self.setpoints)} setpoints")
        self._offboard = True

    def arm(self, tick: Tick) -> None:
        self.events.append("arm")
        self._armed = True

    def disarm(self, tick: Tick) -> None:
        self.events.append("disarm")
        self._armed = False

    def rates(self, min_count: int = 5) -> dict[str, float]:
        return {}

    def rates_report(self, requested_hz: float) -> str:
        return "fake rates"

    def record_wire(self) -> None:
        raise AssertionError("not recording")

    def drain_records(self) -> list[WireEvent]:
        raise AssertionError("not recording")

    wire_dropped = 0

    def parameters(self, tick: Tick | None) -> None:
        return None  # no parameter service: the vehicle check is skipped (said)

    def use_units(self, units: object) -> None:
        raise AssertionError("no parameters, no PX4 units")


def _bridge(link: VehicleLink, **kw: object) -> Bridge:
    opts = BridgeOptions(output="rates", rate=1.0 / DT, lockstep=True, prestream=0.2, **kw)  # type: ignore[arg-type]
    mission = Mission(make_scenario("hover", duration=0.5), takeoff=0.3, settle=0.1, land=0.3)
    said: list[str] = []
    b = Bridge(opts, lambda: link, Controller(CONFIG), mission, say=said.append)
    b.said = said  # type: ignore[attr-defined]
    return b


def test_the_loop_flies_a_fake_link_through_the_whole_handshake():
    link = FakeLink()
    bridge = _bridge(link)
    stats = bridge.run()
    assert link.events[:2] == ["open", "telemetry 250"]
    offboard = next(e for e in link.events if e.startswith("offboard"))
    assert int(offboard.split()[2]) >= 50  # 0.2 s at 250 Hz streamed before asking for OFFBOARD
    assert link.events.index(offboard) < link.events.index("arm") < link.events.index("disarm")
    assert link.events[-1] == "close"
    flight = bridge.mission.duration
    assert stats.control_cycles == pytest.approx(flight / DT, abs=3)  # one cycle per lockstep step
    assert stats.flight_time == pytest.approx(flight, abs=2 * DT)
    # every flying set point is the controller's, finite; hover at rest on the ground: thrust near m g
    fs = [c[0] for t, c in link.setpoints if c[0] > 0.0]
    assert fs and all(math.isfinite(f) for f in fs)
    assert stats.held == 0 and "landed and disarmed" in bridge.said  # type: ignore[attr-defined]


def test_nan_telemetry_holds_the_last_command_for_grace_then_stops():
    link = FakeLink(nan_from_step=300)  # 1.2 s: flying
    bridge = _bridge(link, grace=0.1)
    with pytest.raises(BridgeError) as info:
        bridge.run()
    assert info.value.code == EXIT_TELEMETRY and "not finite" in str(info.value)
    after = [c for t, c in link.setpoints if t >= 300 * DT]
    assert len(set(after)) == 1, "the last safe command is held unchanged"
    assert len(after) == pytest.approx(0.1 / DT, abs=2)  # for grace on the flight clock, then no more
    assert bridge.stats.held == len(after)


def test_a_link_that_goes_silent_is_lost_after_peer_timeout():
    class Silent(FakeLink):
        def check_alive(self, now: float, timeout: float) -> None:
            if self.silent_from_step is not None and self.steps >= self.silent_from_step:
                raise PeerLost("fake: silent")

    link = Silent(silent_from_step=200)
    with pytest.raises(BridgeError) as info:
        _bridge(link).run()
    assert info.value.code == EXIT_PEER_LOST and "silent" in str(info.value)


def test_a_refused_arm_is_a_handshake_error_with_the_reason():
    class Refusing(FakeLink):
        def arm(self, tick: Tick) -> None:
            raise OffboardError("COMMAND_DENIED", "the autopilot refused to arm (TEMPORARILY_REJECTED)")

    with pytest.raises(BridgeError) as info:
        _bridge(Refusing()).run()
    assert info.value.code == EXIT_HANDSHAKE and "COMMAND_DENIED" in str(info.value)


def test_leaving_offboard_mid_flight_ends_the_flight():
    class Pilot(FakeLink):
        @property
        def offboard(self) -> bool:
            return self._offboard and self.steps < 250

    with pytest.raises(BridgeError) as info:
        _bridge(Pilot()).run()
    assert info.value.code == EXIT_HANDSHAKE and "left OFFBOARD (HOLD)" in str(info.value)


def test_interrupt_while_flying_lands_where_the_vehicle_is():
    class Interrupting(FakeLink):
        bridge: Bridge | None = None

        def send_setpoint(self, commands: Commands, time_usec: int, armed: bool) -> None:
            super().send_setpoint(commands, time_usec, armed)
            if self.steps == 300 and self.bridge is not None:
                self.bridge.interrupt("SIGTERM")

    link = Interrupting()
    bridge = _bridge(link)
    link.bridge = bridge
    with pytest.raises(BridgeError) as info:
        bridge.run()
    assert info.value.code == 130 and "landed and disarmed" in str(info.value)
    assert "disarm" in link.events and bridge.landing is not None


# -- issue 13: PX4's rate loop matched before arming and restored on every exit path -----------------------------
class _Params:
    """An in-memory parameter service with PX4's names, for CONFIG's rotors (closed over by the fake link)."""

    def __init__(self) -> None:
        from tiltlink.px4.units import rotors_of

        self.values: dict[str, float | int] = {"CA_ROTOR_COUNT": 4}
        for i, r in enumerate(rotors_of(CONFIG.geometry)):
            self.values.update({f"CA_ROTOR{i}_PX": r.px, f"CA_ROTOR{i}_PY": r.py, f"CA_ROTOR{i}_KM": r.km,
                                f"CA_ROTOR{i}_CT": r.ct})  # fmt: skip
        for a in ("ROLL", "PITCH", "YAW"):
            self.values.update({f"MC_{a}RATE_{t}": v for t, v in zip("P I D K FF".split(), (0.15, 0.2, 0.003, 1, 0))})
        self.values.update({"MC_YAW_TQ_CUTOFF": 2.0, "MPC_THR_HOVER": 0.5, "THR_MDL_FAC": 0.0, "COM_OF_LOSS_T": 1.0})
        self.original = dict(self.values)

    def get(self, name: str) -> float | int:
        return self.values[name]

    def get_many(self, names: Iterable[str]) -> dict[str, float | int]:
        return {name: self.values[name] for name in names}

    def set(self, name: str, value: float | int) -> float | int:
        self.values[name] = value
        return value


def _with_params(base: type[FakeLink]) -> type[FakeLink]:
    class WithParams(base):  # type: ignore[valid-type,misc]
        svc = _Params()
        units: object = None
        at_arm: ClassVar[dict[str, float | int]] = {}

        def parameters(self, tick: Tick | None) -> _Params:
            return self.svc

        def use_units(self, units: object) -> None:
            self.units = units

        def arm(self, tick: Tick) -> None:
            type(self).at_arm = dict(self.svc.values)
            super().arm(tick)

    WithParams.svc = _Params()
    return WithParams


@pytest.mark.parametrize("ending", ["landing", "peer lost", "refused arm", "interrupt"])
def test_match_is_set_before_arming_and_restored_on_every_exit_path(ending: str, tmp_path: Path) -> None:
    class Ending(FakeLink):
        def check_alive(self, now: float, timeout: float) -> None:
            if ending == "peer lost" and self.steps >= 200:
                raise PeerLost("fake: silent")

        def arm(self, tick: Tick) -> None:
            if ending == "refused arm":
                raise OffboardError("COMMAND_DENIED", "the autopilot refused to arm (TEMPORARILY_REJECTED)")
            super().arm(tick)

    cls = _with_params(Ending)
    link = cls()
    bridge = _bridge(link, px4_rate_gains="match", params_file=str(tmp_path / "p.json"))
    if ending == "interrupt":
        orig_pump = bridge.loop.pump

        def pump(received: int) -> None:
            orig_pump(received)
            if bridge.stage is Stage.FLYING and bridge.landing is None and link.steps > 150:
                bridge.interrupt("SIGTERM")

        bridge.loop.pump = pump  # type: ignore[method-assign]
    if ending == "landing":
        bridge.run()
    else:
        with pytest.raises(BridgeError):
            bridge.run()
    svc = cls.svc
    assert svc.values == svc.original, ending  # every original back
    assert (tmp_path / "p.json").exists() and link.units is not None
    if ending != "refused arm":
        assert cls.at_arm["MC_YAWRATE_P"] != svc.original["MC_YAWRATE_P"]  # matched before arming
        assert cls.at_arm["MC_YAWRATE_I"] == 0.0 and cls.at_arm["MC_YAW_TQ_CUTOFF"] == 0.0
    assert any("restored (16 values)" in s for s in bridge.said)  # type: ignore[attr-defined]


# -- issue 26: an estimator blow-up of the position never reaches the law ------------------------------------------
class BlowUp(FakeLink):
    """Position first, then attitude, each stamped like a real link's; the position is 1e31 m (an estimator
    blow-up, with the autopilot's own timestamps) on steps ``bad``."""

    def __init__(self, bad: range) -> None:
        super().__init__()
        self.bad = bad

    def poll(self, timeout: float) -> int:
        n = 0
        while self.pending:
            self.pending -= 1
            tel = self.telemetry
            p = (1e31, 1e31, -1e31) if self.steps in self.bad else (0.0, 0.0, 0.0)
            tel.position(p, (0.0, 0.0, 0.0))
            tel.stamp_position(self.t, self.t)
            tel.attitude((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # good: must not make the bad position usable
            tel.stamp_attitude(self.t, self.t)
            n += 2
        return n


def test_a_short_position_blow_up_holds_the_last_safe_command_then_control_resumes():
    link = BlowUp(bad=range(300, 320))  # 80 ms while flying, shorter than grace
    bridge = _bridge(link, grace=0.2)
    bridge.run()
    before = link.setpoints[299][1]
    during = [c for t, c in link.setpoints[300:320]]
    assert during == [before] * 20, "every set point while the position is bad is the last safe one"
    assert bridge.stats.held == 20
    assert link.setpoints[320][1] != before, "control resumes with the first good position"
    assert any("position beyond" in s for s in bridge.said)  # type: ignore[attr-defined]
    assert "landed and disarmed" in bridge.said  # type: ignore[attr-defined]


def test_a_long_position_blow_up_stops_streaming_after_grace():
    link = BlowUp(bad=range(300, 550))  # 1 s, as an estimator blow-up seen on a real PX4
    bridge = _bridge(link, grace=0.2)
    with pytest.raises(BridgeError) as info:
        bridge.run()
    assert info.value.code == EXIT_TELEMETRY and "position beyond" in str(info.value)
    after = [c for t, c in link.setpoints[300:]]
    assert set(after) == {link.setpoints[299][1]}, "nothing computed from the bad position is ever sent"
    assert len(after) == pytest.approx(0.2 / DT, abs=2)


# -- a position sample older than the attitude is flown at the attitude's time -------------------------------------
class SlowPosition(FakeLink):
    """Attitude (level) every step, position only every third step (as PX4's 100 Hz or slower local position under
    a 250 Hz loop), of a vehicle moving north at 1 m/s: the newest position lags the attitude by 0, 1 or 2 steps."""

    def poll(self, timeout: float) -> int:
        n = 0
        while self.pending:
            self.pending -= 1
            tel = self.telemetry
            if self.steps % 3 == 0:
                tel.position((self.t, 0.0, 0.0), (1.0, 0.0, 0.0))
                tel.stamp_position(self.t, self.t)
                n += 1
            tel.attitude((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            tel.stamp_attitude(self.t, self.t)
            n += 1
        return n


class Recording(Controller):
    """The controller, keeping every state it was given and the collective thrust it applied."""

    def __init__(self) -> None:
        super().__init__(CONFIG)
        self.seen: list[tuple[VehicleState, float, float, float]] = []  # (state, t_att [s], position lag [s], f [N])
        self.link: SlowPosition | None = None
        self.f: float | None = None

    def step(self, state: VehicleState, ref: Reference, integral: PositionIntegral | None = None) -> ControlOutput:
        assert self.link is not None
        tel = self.link.telemetry
        if self.f is not None:
            self.seen.append((state, tel.t_att, tel.t_att - tel.t_pos, self.f))
        out = super().step(state, ref, integral)
        self.f = out.f
        return out


def test_a_position_older_than_the_attitude_is_brought_forward_by_the_last_thrust():
    link = SlowPosition()
    ctrl = Recording()
    ctrl.link = link
    opts = BridgeOptions(output="rates", rate=1.0 / DT, lockstep=True, prestream=0.2)
    mission = Mission(make_scenario("hover", duration=0.5), takeoff=0.3, settle=0.1, land=0.3)
    Bridge(opts, lambda: link, ctrl, mission, say=lambda s: None).run()
    assert {round(lag / DT) for _, _, lag, _ in ctrl.seen} == {0, 1, 2}
    for state, t_att, lag, f in ctrl.seen:
        assert state.p[0] == pytest.approx(t_att, abs=1e-9)  # where it is at the attitude's time (1 m/s from 0)
        a_z = f / CONFIG.mass - CONFIG.gravity  # level: the thrust acts straight up (NWU z)
        assert state.v == pytest.approx((1.0, 0.0, a_z * lag), abs=1e-9)
        assert state.p[2] == pytest.approx(0.5 * a_z * lag * lag, abs=1e-12)
