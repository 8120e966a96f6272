"""``tiltlink review RUN.mcap --ulog PX4.ulg``: a ULog written here from the layout PX4's documentation gives
(header, flag bits, formats, info, subscriptions, data), read back with pyulog, aligned with a recording on
wall-clock time (and on the boot clock when there is no UTC) and compared: PX4's topics are made from the
recorded flight itself, so every difference must come out (almost) zero and the failsafe must be found."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path
from typing import Any

import pytest

from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log import CycleRecord
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.review.px4log import compare, read_ulog
from tiltlink.review.report import main as review

UNIX0_NS = 1_760_000_000_000_000_000  # the flight's wall-clock start [ns]
BOOT_S = 5.0  # with UTC, PX4 booted 5 s before the flight clock's zero: only the wall clock aligns the logs
CYCLES = 800
FAILSAFE_AT_S = 0.3

_PACK = {"uint64_t": "Q", "float": "f", "bool": "?", "uint8_t": "B", "int8_t": "b", "uint32_t": "I"}


class UnixLog:
    """Records demo_flight on Unix log times, with t the flight clock (as a real-time bridge does)."""

    enabled = True

    def __init__(self, rec: Recorder) -> None:
        self.rec = rec

    def event(self, t_ns: int, level: str, text: str) -> None:
        self.rec.event(t_ns + UNIX0_NS, level, text)

    def cycle(self, cycle: CycleRecord) -> None:
        self.rec.cycle(cycle._replace(t_ns=cycle.t_ns + UNIX0_NS, t_flight_ns=cycle.t_ns))

    def log_wire(self, direction: str, t_ns: int, record: Any) -> None:
        self.rec.log_wire(direction, t_ns + UNIX0_NS, record, t_ns)


class ULogWriter:
    """The ULog layout of PX4's "ULog File Format" page: 16-byte header (magic ``ULog``, 0x01 0x12 0x35, version,
    uint64 start [us]), then messages of (uint16 size, uint8 type, payload): ``B`` flag bits, ``F`` formats
    (``name:type field;...``), ``I`` info, and in the data section ``A`` subscriptions and ``D`` data."""

    def __init__(self, start_us: int) -> None:
        self.buf = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", start_us))
        self._msg(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
        self.formats: dict[str, list[tuple[str, str, int]]] = {}
        self.ids: dict[str, int] = {}
        self.rows: list[tuple[int, str, list[Any]]] = []

    def _msg(self, kind: bytes, payload: bytes) -> None:
        self.buf += struct.pack("<HB", len(payload), kind[0]) + payload

    def info(self, key: str, value: str) -> None:
        k = f"char[{len(value)}] {key}".encode()
        self._msg(b"I", bytes([len(k)]) + k + value.encode())

    def topic(self, name: str, fields: list[tuple[str, str, int]]) -> None:
        """fields: (type, name, array length or 0); the first is ``uint64_t timestamp``."""
        self.formats[name] = fields
        spec = "".join(f"{t}[{n}] {f};" if n else f"{t} {f};" for t, f, n in fields)
        self._msg(b"F", f"{name}:{spec}".encode())

    def data(self, name: str, values: list[Any]) -> None:
        self.rows.append((int(values[0]), name, values))

    def bytes(self) -> bytes:
        for i, name in enumerate(self.formats):
            self.ids[name] = i
            self._msg(b"A", struct.pack("<BH", 0, i) + name.encode())
        for _, name, values in sorted(self.rows, key=lambda r: r[0]):
            fmt = "<" + "".join(f"{n or 1}{_PACK[t]}" for t, _, n in self.formats[name])
            flat: list[Any] = []
            for v, (_, _, n) in zip(values, self.formats[name], strict=True):
                flat += list(v) if n else [v]
            self._msg(b"D", struct.pack("<H", self.ids[name]) + struct.pack(fmt, *flat))
        return bytes(self.buf)


def _ned(v: list[float]) -> list[float]:
    return [v[0], -v[1], -v[2]]


def write_px4_ulog(path: Path, log_path: Path, utc: bool = True) -> None:
    """PX4's topics of the recorded flight, every 4th cycle (250 Hz), stamped on PX4's boot clock."""
    log = read_log(log_path)
    states, ctls = log.messages("/tiltlink/state"), log.messages("/tiltlink/control")
    boot = BOOT_S if utc else 0.0  # without UTC, PX4's boot clock is the flight clock (as over MAVLink)
    w = ULogWriter(0)
    w.info("sys_name", "PX4")
    w.topic("vehicle_attitude", [("uint64_t", "timestamp", 0), ("float", "q", 4)])
    w.topic("vehicle_local_position", [("uint64_t", "timestamp", 0), ("float", "x", 0), ("float", "y", 0),
                                       ("float", "z", 0)])  # fmt: skip
    w.topic("vehicle_rates_setpoint", [("uint64_t", "timestamp", 0), ("float", "roll", 0), ("float", "pitch", 0),
                                       ("float", "yaw", 0), ("float", "thrust_body", 3)])  # fmt: skip
    w.topic("actuator_motors", [("uint64_t", "timestamp", 0), ("float", "control", 12)])
    w.topic("vehicle_status", [("uint64_t", "timestamp", 0), ("uint8_t", "nav_state", 0), ("bool", "failsafe", 0)])
    w.topic("failsafe_flags", [("uint64_t", "timestamp", 0), ("uint32_t", "mode_req_offboard_signal", 0),
                               ("bool", "offboard_control_signal_lost", 0), ("bool", "battery_low", 0)])  # fmt: skip
    allocator = [("uint64_t", "timestamp", 0), ("bool", "torque_setpoint_achieved", 0)]
    allocator += [("bool", "thrust_setpoint_achieved", 0), ("int8_t", "actuator_saturation", 16)]
    w.topic("control_allocator_status", allocator)
    if utc:
        w.topic("sensor_gps", [("uint64_t", "timestamp", 0), ("uint64_t", "time_utc_usec", 0)])
    for k in range(0, len(states), 4):
        st, ctl = states[k], ctls[k]
        ts = round((st["t"] + boot) * 1e6) + 1  # PX4's boot clock [us], just after the cycle
        q = st["q"]
        w.data("vehicle_attitude", [ts, [q[0], q[1], -q[2], -q[3]]])
        w.data("vehicle_local_position", [ts, *_ned(st["p"])])
        w.data("vehicle_rates_setpoint", [ts, *_ned(ctl["rates_sp"]), [0.0, 0.0, -0.5]])
        w.data("actuator_motors", [ts, [*ctl["commands"], *([math.nan] * 8)]])
        on = st["t"] >= FAILSAFE_AT_S
        w.data("vehicle_status", [ts, 14, on])
        w.data("failsafe_flags", [ts, 7, on, False])
        sat = [1 if ctl["tilt_limited"] else 0] * 4 + [0] * 12
        w.data("control_allocator_status", [ts, not ctl["tilt_limited"], not ctl["thrust_limited"], sat])
        if utc and k % 200 == 0:
            w.data("sensor_gps", [ts, ts + (UNIX0_NS // 1000) - round(boot * 1e6)])  # UTC = our log time
    path.write_bytes(w.bytes())


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ulog") / "rt.mcap"
    with Recorder(path, {**demo_metadata(), "log_time": "unix"}) as rec:
        demo_flight(UnixLog(rec), cycles=CYCLES)  # type: ignore[arg-type]
    return path


def test_pyulog_reads_the_documented_layout(flight: Path, tmp_path: Path) -> None:
    ulg = tmp_path / "px4.ulg"
    write_px4_ulog(ulg, flight)
    ulog = read_ulog(ulg)
    names = {d.name for d in ulog.data_list}
    assert {"vehicle_attitude", "control_allocator_status", "sensor_gps"} <= names
    att = ulog.get_dataset("vehicle_attitude")
    assert len(att.data["timestamp"]) == CYCLES // 4 and "q[3]" in att.data
    assert ulog.msg_info_dict["sys_name"] == "PX4"


@pytest.mark.parametrize("utc", [True, False], ids=["utc", "boot-clock"])
def test_px4_log_is_aligned_and_compared(flight: Path, tmp_path: Path, utc: bool) -> None:
    ulg = tmp_path / "px4.ulg"
    write_px4_ulog(ulg, flight, utc=utc)
    log = read_log(flight)
    s = compare(log, read_ulog(ulg), ulg).summary
    al = s["alignment"]
    assert al["method"] == ("utc" if utc else "boot_clock")
    assert al["offset_s"] == pytest.approx(-BOOT_S if utc else 0.0, abs=1e-5)
    assert s["topics"]["vehicle_attitude"] == CYCLES // 4
    assert max(s["rates"]["diff_rms_rad_s"]) < 1e-5  # float32 in the ULog: PX4 flew what tiltlink commanded
    assert max(s["motors"]["vs_commanded_rms"]) < 1e-6
    errs = log.messages("/tiltlink/errors")
    assert s["attitude"]["red_max_deg"] == pytest.approx(max(abs(m["red_deg"]) for m in errs), abs=0.05)
    assert s["attitude"]["yaw_max_deg"] == pytest.approx(max(abs(m["yaw_deg"]) for m in errs), abs=0.05)
    assert s["attitude"]["vs_tiltlink_state_max_deg"] < 1e-3
    assert s["position"]["err_max_m"] == pytest.approx(max(m["pos_norm"] for m in errs), abs=1e-4)
    fs = s["failsafe"]
    assert fs["failsafe"] and fs["first_failsafe_s"] == pytest.approx(FAILSAFE_AT_S, abs=0.005)
    assert list(fs["flags_set"]) == ["offboard_control_signal_lost"]  # the bitmask mode_req_* is not a flag
    tilt = sum(1 for m in log.messages("/tiltlink/control") if m["tilt_limited"]) / CYCLES
    assert s["saturation"]["torque_not_achieved_fraction"] == pytest.approx(tilt, abs=0.02)


def test_review_cli_shows_the_px4_log(flight: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ulg = tmp_path / "px4.ulg"
    write_px4_ulog(ulg, flight)
    assert review([str(flight), "--ulog", str(ulg), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["px4"]["alignment"]["method"] == "utc" and out["px4"]["failsafe"]["failsafe"] is True
    assert review([str(flight), "--ulog", str(ulg), "--plot", str(tmp_path / "f.png")]) == 0
    text = capsys.readouterr().out
    assert "PX4 log (ULog)" in text and "YES at 0.30 s" in text and "offboard_control_signal_lost" in text
    assert (tmp_path / "f.png").stat().st_size > 0 and (tmp_path / "f-px4.png").stat().st_size > 0
    (tmp_path / "bad.ulg").write_bytes(b"not a ulog")
    assert review([str(flight), "--ulog", str(tmp_path / "bad.ulg")]) == 2


def test_the_px4_figure_labels_every_panel_and_draws_ours_over_px4s(
    flight: Path, tmp_path: Path, figures: list[Any]
) -> None:
    ulg = tmp_path / "px4.ulg"
    write_px4_ulog(ulg, flight)
    assert review([str(flight), "--ulog", str(ulg), "--plot", str(tmp_path / "f.png")]) == 0
    px4 = figures[-1]  # the review figure, then PX4's
    assert "PX4's log" in px4.get_suptitle() and "wall-clock" in px4.get_suptitle()
    for ax in px4.axes:
        assert ax.get_ylabel() and ax.get_title()
        assert ax.get_legend() is not None
        ours = [line for line in ax.get_lines() if "tiltlink" in line.get_label()]
        theirs = [line for line in ax.get_lines() if "PX4" in line.get_label()]
        assert ours and theirs, ax.get_title()
    rates = px4.axes[0]
    ours = next(line for line in rates.get_lines() if line.get_label().startswith("tiltlink"))
    assert ours.get_zorder() > rates.get_lines()[0].get_zorder() and ours.get_linestyle() == "--"
    assert [t.get_text() for t in px4.axes[-1].get_yticklabels()] == ["tiltlink: no", "tiltlink: yes", "PX4: no",
                                                                     "PX4: yes"]  # fmt: skip
