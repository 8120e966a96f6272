"""The SITL's simulator messages through the fast framing (tiltlink.wire.mavlink_framing): byte-identical to
pymavlink's, and the actuator reader parses what pymavlink parses."""

from __future__ import annotations

import math
import random

import fastcrc
import numpy as np
import pytest
from pymavlink.generator.mavcrc import x25crc_slow

from sitl import hil
from sitl.config import load_vehicle
from sitl.dynamics import State, Vehicle
from tiltlink.wire.mavlink import Outbox, mavlink, mcrf4xx
from tiltlink.wire.mavlink_framing import split_actuator_frames

HB = load_vehicle("configs/hummingbird.toml")


def _random_vehicle(rng: random.Random, seed: int) -> tuple[Vehicle, Vehicle]:
    q = np.array([rng.uniform(-1, 1) for _ in range(4)])
    st = State(
        p=np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.choice([0.0, rng.uniform(0, 50)])]),
        v=np.array([rng.uniform(-400, 400) for _ in range(3)]),  # beyond int16 cm/s: saturation
        q=q,
        w=np.array([rng.uniform(-5, 5) for _ in range(3)]),
    )
    pair = Vehicle(HB, seed=seed), Vehicle(HB, seed=seed)
    for v in pair:
        v.state = st
    for _ in range(rng.randint(0, 3)):
        th = [rng.uniform(0, HB.u_max) for _ in range(HB.n_rotors)]
        for v in pair:
            v.advance(th, 0.001)
    return pair


def test_frames_equal_pymavlink_send() -> None:
    rng = random.Random(1)
    out = Outbox()
    enc = mavlink.MAVLink(out, srcSystem=hil.SIM_SYSTEM_ID, srcComponent=hil.SIM_COMPONENT_ID)
    for k in range(500):
        a, b = _random_vehicle(rng, k)
        t_us = rng.randint(0, 2**40)
        seq = enc.seq
        enc.send(hil.hil_sensor_msg(a, t_us))
        enc.send(hil.hil_state_msg(a, t_us))
        mine = hil.SENSOR_FRAME.pack(hil.hil_sensor_values(b, t_us), seq, 1, 200)
        mine += hil.STATE_FRAME.pack(hil.hil_state_values(b, t_us), (seq + 1) & 0xFF, 1, 200)
        assert mine == bytes(out.buf), k
        out.buf.clear()


def test_crc_equals_pymavlink() -> None:
    """The framing's checksum is fastcrc's CRC-16/MCRF4XX, the one pymavlink itself uses, and equals pymavlink's
    pure-Python x25crc bit for bit from any starting register."""
    assert mcrf4xx is fastcrc.crc16.mcrf4xx
    assert mavlink.mcrf4xx is fastcrc.crc16.mcrf4xx  # pymavlink found fastcrc: one CRC code everywhere
    rng = random.Random(2)
    for _ in range(500):
        data = bytes(rng.randrange(256) for _ in range(rng.randint(0, 100)))
        assert mcrf4xx(data) == mavlink.x25crc(data).crc
        assert mcrf4xx(data) == x25crc_slow(data).crc
        init = rng.randrange(0x10000)
        slow = x25crc_slow()
        slow.crc = init
        slow.accumulate(data)
        assert mcrf4xx(data, init) == slow.crc


def _actuator_frame(rng: random.Random, out: Outbox, enc: mavlink.MAVLink) -> bytes:
    c = [rng.choice([0.0, rng.uniform(-2, 2), math.nan, math.inf, -math.inf]) for _ in range(16)]
    m = mavlink.MAVLink_hil_actuator_controls_message(rng.randint(0, 2**50), c, rng.choice([0, 1, 129]), 1)
    enc.send(m)
    frame = bytes(out.buf)
    out.buf.clear()
    return frame


def test_actuator_frames_parse_like_pymavlink() -> None:
    rng = random.Random(3)
    out = Outbox()
    enc = mavlink.MAVLink(out, srcSystem=255, srcComponent=190)
    for _ in range(300):
        frame = _actuator_frame(rng, out, enc)
        (fast,), used = split_actuator_frames(frame)
        ref = mavlink.MAVLink(None).parse_buffer(frame)[0]
        assert used == len(frame)
        assert (fast.time_usec, fast.flags, fast.mode) == (ref.time_usec, ref.flags, ref.mode)
        assert (fast.get_srcSystem(), fast.get_srcComponent()) == (ref.get_srcSystem(), ref.get_srcComponent())
        assert all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(fast.controls, ref.controls))


@pytest.mark.parametrize("cut", ["corrupt", "partial", "other"])
def test_actuator_fast_path_leaves_the_rest_to_pymavlink(cut: str) -> None:
    rng = random.Random(4)
    out = Outbox()
    enc = mavlink.MAVLink(out, srcSystem=255, srcComponent=190)
    good = _actuator_frame(rng, out, enc)
    tail = _actuator_frame(rng, out, enc)
    if cut == "corrupt":
        tail = tail[:20] + bytes((tail[20] ^ 1,)) + tail[21:]
    elif cut == "partial":
        tail = tail[:30]
    else:
        enc.send(mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 4, 3))
        tail = bytes(out.buf)
    msgs, used = split_actuator_frames(good + tail)
    assert len(msgs) == 1 and used == len(good)


def test_imu_values_equal_imu_arrays() -> None:
    import dataclasses

    sim = dataclasses.replace(
        HB.sim, accel_noise_density=0.01, gyro_noise_density=0.002, accel_bias=(0.1, -0.2, 0.05),
        gyro_bias=(0.001, 0.0, -0.003), seed=7,
    )  # fmt: skip
    params = dataclasses.replace(HB, sim=sim)
    rng = random.Random(5)
    a, b = Vehicle(params), Vehicle(params)
    for _ in range(200):
        th = [rng.uniform(0, HB.u_max) for _ in range(HB.n_rotors)]
        dt = rng.choice([0.0, 0.001, 0.004])
        for v in (a, b):
            v.advance(th, dt)
        acc, gyr = a.imu()
        assert b.imu_values() == (tuple(acc.tolist()), tuple(gyr.tolist()))
