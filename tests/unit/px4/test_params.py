"""PX4's parameters (issue 13): the MAVLink parameter client against an in-thread fake PX4, the pure vehicle
check and unit conversions, the keep / match / restore policy, and ``tiltlink px4-params restore``."""

from __future__ import annotations

import dataclasses
import json
import math
import struct
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.harness.fake_px4_params import SIH_PARAMS, FakePx4
from tests.harness.paths import ROOT
from tiltlink.app.cli import main
from tiltlink.bridge.options import EXIT_USAGE, BridgeError, BridgeOptions
from tiltlink.bridge.vehicle_params import VehicleParams
from tiltlink.control.config import load_config
from tiltlink.experiments.sitl_process import free_udp_port
from tiltlink.link.errors import ParamError, ParamMissing
from tiltlink.link.mavlink.inbox import Connection
from tiltlink.link.mavlink.params import ParamClient
from tiltlink.log import NullRecorder
from tiltlink.px4.params_file import read_params_file
from tiltlink.px4.units import allocator_units, rotors_of
from tiltlink.px4.vehicle import (
    LOOP_PARAMS,
    Px4Vehicle,
    layout_mismatch,
    matched_rate_params,
    rate_loop_fractions,
    rotor_params,
)
from tiltlink.px4.vehicle_check import VehicleMismatch, check_vehicle, read_vehicle_params
from tiltlink.wire.params import INT32, REAL32, decode_value, encode_value, f32

SIH = load_config(ROOT / "configs" / "sih_quadx.toml")
SIH_VALUES = {k: v for k, (v, _) in SIH_PARAMS.items()}


# -- bytewise encoding ----------------------------------------------------------------------------------------
def test_int32_travels_bytewise_as_px4_sends_it() -> None:
    wire = encode_value(2, INT32)  # NAV_RCL_ACT = 2 reads as 2.8e-45 as a float, as PX4 sends it
    assert 2.7e-45 < wire < 2.9e-45
    assert decode_value(wire, INT32) == 2 and isinstance(decode_value(wire, INT32), int)
    assert decode_value(encode_value(-7, INT32), INT32) == -7
    assert decode_value(0.15, REAL32) == pytest.approx(0.15)
    big = 2**31 - 1
    assert decode_value(struct.unpack("<f", struct.pack("<i", big))[0], INT32) == big
    with pytest.raises(ValueError):
        encode_value(1.5, INT32)


# -- the client against a fake PX4 ----------------------------------------------------------------------------
@pytest.fixture
def px4() -> Iterator[tuple[FakePx4, Connection]]:
    port = free_udp_port()
    conn = Connection.to(f"udpin:127.0.0.1:{port}", target_system=1)
    conn.open()
    with FakePx4(port) as fake:
        conn.wait_heartbeat(3.0)
        yield fake, conn
    conn.close()


def test_read_by_name_decodes_floats_and_bytewise_integers_and_keeps_telemetry(px4: tuple[FakePx4, Connection]) -> None:
    _, conn = px4
    seen: list[str] = []

    def tick(dt: float) -> None:  # what the bridge's tick does: every message still reaches telemetry
        seen.extend(m.get_type() for m in conn.poll(dt))

    client = ParamClient(conn, tick)
    assert client.get("CA_ROTOR_COUNT") == 4 and isinstance(client.get("CA_ROTOR_COUNT"), int)
    assert client.get("MC_ROLLRATE_P") == pytest.approx(0.15)
    v = client.read("NAV_RCL_ACT")
    assert (v.value, v.param_type) == (2, INT32)
    t_end = time.monotonic() + 0.3
    while time.monotonic() < t_end:  # reads back to back while the fake streams attitude at 100 Hz
        assert client.get("COM_OF_LOSS_T") == pytest.approx(1.0)
    assert "ATTITUDE_QUATERNION" in seen and "HEARTBEAT" in seen
    assert "PARAM_VALUE" in seen  # the answers themselves are returned too (and recorded), not swallowed


def test_unknown_name_is_param_error_and_silence_a_timeout_with_a_clear_line(px4: tuple[FakePx4, Connection]) -> None:
    fake, conn = px4
    client = ParamClient(conn, tries=3, timeout=0.1)
    with pytest.raises(ParamMissing, match="PARAM_ERROR DOES_NOT_EXIST"):
        client.get("NO_SUCH_PARAM")
    fake.silent.add("MC_ROLLRATE_P")
    with pytest.raises(ParamError) as exc:
        client.get("MC_ROLLRATE_P")
    assert "PX4 did not answer PARAM_REQUEST_READ MC_ROLLRATE_P after 3 tries (0.3 s)" in str(exc.value)
    assert fake.requests.count(("READ", "MC_ROLLRATE_P")) == 3


def test_a_lost_request_is_retried(px4: tuple[FakePx4, Connection]) -> None:
    fake, conn = px4
    fake.drop_first.add("MC_YAWRATE_P")
    assert ParamClient(conn, timeout=0.1).get("MC_YAWRATE_P") == pytest.approx(0.2)
    assert fake.requests.count(("READ", "MC_YAWRATE_P")) == 2


def test_read_many_keeps_a_window_in_flight_retries_the_lost_and_names_what_is_missing(
    px4: tuple[FakePx4, Connection],
) -> None:
    fake, conn = px4
    names = ["CA_ROTOR_COUNT", "MC_ROLLRATE_P", "MC_YAWRATE_P", "COM_OF_LOSS_T", "NAV_RCL_ACT"] * 2  # repeats once
    fake.drop_first.add("MC_YAWRATE_P")
    values = ParamClient(conn, timeout=0.2).get_many(names)
    assert values == {"CA_ROTOR_COUNT": 4, "MC_ROLLRATE_P": pytest.approx(0.15), "MC_YAWRATE_P": pytest.approx(0.2),
                      "COM_OF_LOSS_T": pytest.approx(1.0), "NAV_RCL_ACT": 2}  # fmt: skip
    assert isinstance(values["NAV_RCL_ACT"], int)
    assert fake.requests.count(("READ", "MC_YAWRATE_P")) == 2 and fake.requests.count(("READ", "MC_ROLLRATE_P")) == 1
    with pytest.raises(ParamMissing, match="NO_SUCH_PARAM with PARAM_ERROR DOES_NOT_EXIST"):
        ParamClient(conn, timeout=0.2).get_many(["MC_ROLLRATE_P", "NO_SUCH_PARAM"])
    fake.silent.update({"MC_PITCHRATE_P", "MC_PITCHRATE_I"})
    with pytest.raises(ParamError, match=r"MC_PITCHRATE_P \(and 1 more\) after 2 tries \(0.2 s\)"):
        ParamClient(conn, tries=2, timeout=0.1).get_many(["MC_PITCHRATE_P", "MC_PITCHRATE_I", "MC_ROLLRATE_P"])


def test_set_checks_the_echo_value_and_type(px4: tuple[FakePx4, Connection]) -> None:
    fake, conn = px4
    client = ParamClient(conn, timeout=0.2)
    assert client.set("MC_YAWRATE_P", 0.5) == pytest.approx(0.5)
    assert fake.params["MC_YAWRATE_P"] == (f32(0.5), REAL32)
    assert client.set("NAV_RCL_ACT", 3) == 3 and fake.params["NAV_RCL_ACT"] == (3, INT32)  # bytewise both ways
    fake.wrong_echo.add("MC_ROLLRATE_P")
    with pytest.raises(ParamError, match=r"PARAM_SET MC_ROLLRATE_P = 0\.2: PX4 echoed 0\.7"):
        client.set("MC_ROLLRATE_P", 0.2)


# -- pure: config against vehicle, units, gains -----------------------------------------------------------------
def _vehicle(**changes: float) -> Px4Vehicle:
    return Px4Vehicle.from_params({**SIH_VALUES, **changes})


def test_sih_config_agrees_with_px4s_sih_airframe() -> None:
    assert layout_mismatch(_vehicle(), SIH.geometry) is None
    assert [(round(x, 6), round(y, 6)) for x, y in SIH.geometry.positions] == [(0.2, -0.2), (-0.2, 0.2),
                                                                              (0.2, 0.2), (-0.2, -0.2)]  # fmt: skip
    units = allocator_units(SIH.geometry, _vehicle().rotors)
    assert units.roll == pytest.approx(2 * math.sqrt(2) * 0.2 * 5) and units.pitch == pytest.approx(2.828, abs=1e-3)
    assert units.yaw == pytest.approx(0.400) and units.thrust == pytest.approx(20.0)
    assert allocator_units(SIH.geometry) == pytest.approx(units)  # the config's own geometry gives the same


def test_a_swapped_rotor_or_spin_or_count_is_refused_naming_the_rotor() -> None:
    swapped = _vehicle(CA_ROTOR2_PY=1.0, CA_ROTOR3_PY=-1.0, CA_ROTOR2_PX=-1.0, CA_ROTOR3_PX=1.0)
    line = layout_mismatch(swapped, SIH.geometry)
    assert line is not None and "\n" not in line
    assert line.startswith("rotor 2 disagrees: config FRD (+0.200, -0.200) m cw, PX4 CA_ROTOR2 PX -1 PY +1")
    spin = layout_mismatch(_vehicle(CA_ROTOR0_KM=-0.05), SIH.geometry)
    assert spin is not None and spin.startswith("rotor 0 disagrees") and "ccw, PX4" in spin and "(cw)" in spin
    six = Px4Vehicle(rotors_of(SIH.geometry) + rotors_of(SIH.geometry)[:2], {})
    assert layout_mismatch(six, SIH.geometry) == "PX4 has CA_ROTOR_COUNT 6, the config 4 rotors"
    # a vehicle twice as big with the same order and spins passes (ratios, not metres)
    assert layout_mismatch(Px4Vehicle(tuple(r._replace(px=3 * r.px, py=3 * r.py) for r in _vehicle().rotors), {}),
                           SIH.geometry) is None  # fmt: skip
    # the hummingbird's plus layout is not PX4's quad-x
    hb = load_config(ROOT / "configs" / "hummingbird.toml")
    assert str(layout_mismatch(_vehicle(), hb.geometry)).startswith("rotor 0 disagrees")


def test_rate_gains_against_kd_and_the_matched_values() -> None:
    units = allocator_units(SIH.geometry, _vehicle().rotors)
    fr = rate_loop_fractions(_vehicle(), SIH.attitude, units)
    assert [round(100 * f) for f in fr] == [94, 94, 33]  # PX4 0.424 vs K_d 0.45, 0.080 vs 0.240
    m = matched_rate_params(SIH.attitude, units)
    assert m["MC_ROLLRATE_P"] * units.roll == pytest.approx(SIH.attitude.kd_xy)
    assert m["MC_YAWRATE_P"] * units.yaw == pytest.approx(SIH.attitude.kd_z) and m["MC_YAWRATE_P"] == pytest.approx(0.6)
    assert all(m[f"MC_{a}RATE_{t}"] == 0.0 for a in ("ROLL", "PITCH", "YAW") for t in ("I", "D", "FF"))
    assert all(m[f"MC_{a}RATE_K"] == 1.0 for a in ("ROLL", "PITCH", "YAW")) and m["MC_YAW_TQ_CUTOFF"] == 0.0
    matched = _vehicle(**m)
    assert rate_loop_fractions(matched, SIH.attitude, units) == pytest.approx((1.0, 1.0, 1.0))


def test_the_check_reads_the_count_then_its_rotors_then_the_rate_loop() -> None:
    asked: list[tuple[str, ...]] = []

    def get_many(names: tuple[str, ...]) -> dict[str, float | int]:
        asked.append(names)
        return {n: SIH_VALUES[n] for n in names}

    values = read_vehicle_params(get_many, with_geometry=True)
    assert asked[0] == ("CA_ROTOR_COUNT",) and asked[1] == rotor_params(4) and asked[2] == LOOP_PARAMS
    check = check_vehicle(values, SIH.geometry, SIH.attitude, with_geometry=True)
    assert check.units.thrust == pytest.approx(20.0) and [round(100 * f) for f in check.fractions] == [94, 94, 33]
    assert check.metadata("keep")["rate_loop_fraction_of_kd"]["yaw"] == pytest.approx(0.08 / 0.24, abs=5e-3)
    asked.clear()
    loop_only = read_vehicle_params(get_many, with_geometry=False)
    assert asked == [LOOP_PARAMS]
    assert check_vehicle(loop_only, SIH.geometry, SIH.attitude, with_geometry=False).units_line.endswith(
        "(the config's geometry: --skip-vehicle-check)"
    )
    with pytest.raises(VehicleMismatch, match=r"^config against the vehicle: rotor 1 disagrees"):
        check_vehicle({**values, "CA_ROTOR1_KM": -0.05}, SIH.geometry, SIH.attitude, with_geometry=True)


# -- the policy (bridge layer) against an in-memory parameter service ----------------------------------------
class MemParams:
    def __init__(self, values: dict[str, float | int]) -> None:
        self.values = dict(values)
        self.log: list[tuple[str, float | int]] = []
        self.fail_set: set[str] = set()

    def get(self, name: str) -> float | int:
        if name not in self.values:
            raise ParamMissing(f"PX4 answered PARAM_REQUEST_READ {name} with PARAM_ERROR DOES_NOT_EXIST (1)")
        return self.values[name]

    def get_many(self, names: Iterable[str]) -> dict[str, float | int]:
        return {name: self.get(name) for name in names}

    def set(self, name: str, value: float | int) -> float | int:
        if name in self.fail_set:
            raise ParamError(f"PX4 did not answer PARAM_SET {name} after 3 tries (1.5 s)")
        self.values[name] = value
        self.log.append((name, value))
        return value


class MemLink:
    simulator = False
    url = "udpin:127.0.0.1:0"

    def __init__(self, params: MemParams | None) -> None:
        self.svc = params
        self.units: Any = None

    def parameters(self, tick: Any) -> MemParams | None:
        return self.svc

    @property
    def encoder(self) -> MemLink:  # only its use_units
        return self

    def use_units(self, units: Any) -> None:
        self.units = units

    def poll(self, timeout: float) -> int:
        return 0


class MetaRecorder(NullRecorder):
    def __init__(self) -> None:
        super().__init__()
        self.meta: dict[str, Any] = {}

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        self.meta[name] = data


def _policy(tmp_path: Path, **opts: Any) -> tuple[VehicleParams, list[tuple[str, str]], MetaRecorder]:
    said: list[tuple[str, str]] = []
    rec = MetaRecorder()
    o = dataclasses.replace(BridgeOptions(output="rates"), params_file=str(tmp_path / "run-px4-params.json"), **opts)
    return VehicleParams(o, SIH.geometry, SIH.attitude, lambda t, lvl="INFO": said.append((lvl, t)), rec), said, rec


def test_keep_reports_and_changes_nothing(tmp_path: Path) -> None:
    vp, said, rec = _policy(tmp_path)
    svc, link = MemParams(SIH_VALUES), None
    link = MemLink(svc)
    vp.connect(link, lambda dt: None)  # type: ignore[arg-type]
    text = "\n".join(t for _, t in said)
    assert "1 normalized roll torque = 2.83 N m, pitch 2.83 N m, yaw 0.40 N m, thrust 20.0 N" in text
    assert "roll 94 %, pitch 94 %, yaw 33 %" in text and "yaw torque low-pass 2 Hz" in text
    assert svc.log == [] and link.units.thrust == pytest.approx(20.0)
    assert rec.meta["tiltlink.px4"]["units"]["yaw"] == pytest.approx(0.4)
    assert not (tmp_path / "run-px4-params.json").exists()


def test_match_saves_originals_first_sets_kd_and_restores_everything(tmp_path: Path) -> None:
    vp, _, rec = _policy(tmp_path, px4_rate_gains="match")
    svc = MemParams(SIH_VALUES)
    vp.connect(MemLink(svc), lambda dt: None)  # type: ignore[arg-type]
    saved = read_params_file(str(tmp_path / "run-px4-params.json"))
    assert saved["MC_YAWRATE_P"] == pytest.approx(0.2) and saved["MC_YAW_TQ_CUTOFF"] == 2.0 and len(saved) == 16
    assert svc.values["MC_YAWRATE_P"] == pytest.approx(0.6) and svc.values["MC_ROLLRATE_I"] == 0.0
    assert rec.meta["tiltlink.px4"]["originals"] == saved
    assert vp.restore() is True
    assert {k: svc.values[k] for k in saved} == saved
    n = len(svc.log)
    assert vp.restore() is True and len(svc.log) == n  # idempotent: a second exit path sets nothing again


def test_a_reconnect_keeps_px4s_originals_not_ours(tmp_path: Path) -> None:
    vp, _, _ = _policy(tmp_path, px4_rate_gains="match")
    svc = MemParams(SIH_VALUES)
    vp.connect(MemLink(svc), lambda dt: None)  # type: ignore[arg-type]
    vp.connect(MemLink(svc), lambda dt: None)  # type: ignore[arg-type]  # reads the matched values back
    assert read_params_file(str(tmp_path / "run-px4-params.json"))["MC_YAWRATE_P"] == pytest.approx(0.2)
    vp.restore()
    assert svc.values["MC_YAWRATE_P"] == pytest.approx(0.2)


def test_refusals_are_one_line_exit_2(tmp_path: Path) -> None:
    vp, _, _ = _policy(tmp_path)
    bad = MemParams({**SIH_VALUES, "CA_ROTOR1_KM": -0.05})
    with pytest.raises(BridgeError) as exc:
        vp.connect(MemLink(bad), lambda dt: None)  # type: ignore[arg-type]
    assert exc.value.code == EXIT_USAGE and "\n" not in str(exc.value)
    assert str(exc.value).startswith("config against the vehicle: rotor 1 disagrees")
    missing = MemParams({k: v for k, v in SIH_VALUES.items() if not k.startswith("CA_")})
    with pytest.raises(BridgeError, match=r"CA_ROTOR_COUNT .*pass --skip-vehicle-check") as exc:
        vp.connect(MemLink(missing), lambda dt: None)  # type: ignore[arg-type]
    assert exc.value.code == EXIT_USAGE
    vp2, said, _ = _policy(tmp_path, vehicle_check=False)
    vp2.connect(MemLink(missing), lambda dt: None)  # type: ignore[arg-type]
    assert any("--skip-vehicle-check" in t for _, t in said)
    vp3, said, _ = _policy(tmp_path, px4_rate_gains="match")
    with pytest.raises(BridgeError, match="no parameter service"):
        vp3.connect(MemLink(None), lambda dt: None)  # type: ignore[arg-type]
    vp4, said, _ = _policy(tmp_path)
    vp4.connect(MemLink(None), lambda dt: None)  # type: ignore[arg-type]
    assert said == [("WARN", "vehicle check skipped: no parameter service over udpin:127.0.0.1:0")]


def test_a_failed_set_restores_what_was_set_and_a_failed_restore_names_the_command(tmp_path: Path) -> None:
    vp, _, _ = _policy(tmp_path, px4_rate_gains="match")
    svc = MemParams(SIH_VALUES)
    svc.fail_set.add("MC_YAWRATE_P")
    with pytest.raises(
        BridgeError, match=r"--px4-rate-gains match: PX4 did not answer PARAM_SET MC_YAWRATE_P after 3 tries \(1\.5 s\)"
    ):
        vp.connect(MemLink(svc), lambda dt: None)  # type: ignore[arg-type]
    assert svc.values["MC_ROLLRATE_P"] == pytest.approx(0.15)  # put back at once
    vp2, said, _ = _policy(tmp_path, px4_rate_gains="match")
    svc2 = MemParams(SIH_VALUES)
    vp2.connect(MemLink(svc2), lambda dt: None)  # type: ignore[arg-type]
    svc2.fail_set.add("MC_ROLLRATE_P")
    assert vp2.restore() is False
    assert any(lvl == "ERROR" and f"tiltlink px4-params restore {tmp_path}/run-px4-params.json" in t
               for lvl, t in said)  # fmt: skip


# -- tiltlink px4-params restore ------------------------------------------------------------------------------
def test_restore_command_sets_the_file_back(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    port = free_udp_port()
    path = tmp_path / "x-px4-params.json"
    path.write_text(json.dumps({"originals": {"MC_YAWRATE_P": 0.2, "NAV_RCL_ACT": 2}}))
    with FakePx4(port) as fake:
        fake.params["MC_YAWRATE_P"] = (0.5, REAL32)
        fake.params["NAV_RCL_ACT"] = (5, INT32)
        code = main(["px4-params", "restore", str(path), "--connect", f"udpin:127.0.0.1:{port}"])
        assert code == 0, capsys.readouterr()
        assert fake.params["MC_YAWRATE_P"] == (f32(0.2), REAL32) and fake.params["NAV_RCL_ACT"] == (2, INT32)
    assert "restored 2 parameters" in capsys.readouterr().out
    (tmp_path / "bad.json").write_text("{}")
    assert main(["px4-params", "restore", str(tmp_path / "bad.json")]) == 2
