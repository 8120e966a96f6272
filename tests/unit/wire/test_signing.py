"""MAVLink 2 signing (tiltlink.wire.signing, used by both tiltlink's link and the SITL's autopilot): the key file,
golden vectors from the spec's definition and from pymavlink's own signing, the receive rules, the link dropping
and counting what is not correctly signed, and the command-line errors of both sides. No processes here; the
flights are in tests/e2e/test_signing_bridge_sitl.py."""

from __future__ import annotations

import hashlib
import socket
import time

import pytest
from pymavlink.generator.mavcrc import x25crc_slow

from tiltlink.app.cli import main as tiltlink_main
from tiltlink.link.mavlink.transport import Link
from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.mavlink_framing import FramePacker, FrameParser
from tiltlink.wire.signing import (
    IFLAG_SIGNED,
    MAX_BEHIND,
    Signing,
    SigningKeyError,
    key_from_file,
    key_from_text,
    strip_signature,
    wall_timestamp,
)

KEY = hashlib.sha256(b"test key").digest()
OTHER = hashlib.sha256(b"another key").digest()
WALL = wall_timestamp(time.time())  # the wall clock, as a signing timestamp, once for this module


def signer(key: bytes = KEY) -> Signing:
    return Signing(key, WALL)


def heartbeat(src: int = 1, seq: int = 0) -> bytes:
    mav = new_parser(src, 1)
    mav.seq = seq
    return mavlink.MAVLink_heartbeat_message(2, 12, 0x81, 6 << 16, 4, 3).pack(mav)


def pymavlink_signed(timestamp: int, src: int = 1, key: bytes = KEY) -> bytes:
    """A HEARTBEAT signed by pymavlink with exactly ``timestamp`` (it does not floor it at the wall clock)."""
    tx = mavlink.MAVLink(None, srcSystem=src, srcComponent=1)
    tx.signing.secret_key = key
    tx.signing.sign_outgoing = True
    tx.signing.timestamp = timestamp
    return mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(tx)


def parse(frame: bytes) -> tuple[bytes, int, int, int]:
    (out,) = FrameParser().feed(frame, keep_tail=False)
    return out


# -- key file --------------------------------------------------------------------------------------------
def test_passphrase_is_hashed_as_mavproxy_does_and_hex_is_the_key_itself() -> None:
    assert key_from_text("correct horse\n") == hashlib.sha256(b"correct horse").digest()
    assert key_from_text(KEY.hex().upper() + "\n") == KEY
    assert key_from_text("  " + KEY.hex() + "  ") == KEY


@pytest.mark.parametrize(
    ("content", "why"), [(b"", "empty"), (b" \n\n", "empty"), (b"\xff\xfe\x00\x01" * 8, "not text"), (b"ab\x00", "NUL")]
)
def test_a_bad_key_file_is_one_line_naming_it(content: bytes, why: str) -> None:
    with pytest.raises(SigningKeyError) as exc:
        key_from_file(content, "/tmp/the-key")
    msg = str(exc.value)
    assert why in msg and msg.startswith("--signing-key /tmp/the-key: ") and "\n" not in msg


def test_a_key_file_is_its_text() -> None:
    assert key_from_file(b"passphrase with spaces\n", "k") == hashlib.sha256(b"passphrase with spaces").digest()
    assert key_from_file(KEY.hex().encode() + b"\n", "k") == KEY


# -- golden vectors ----------------------------------------------------------------------------------------
#: HEARTBEAT (2, 12, 0x81, OFFBOARD, 4, 3) from system 1, component 1, seq 0, link id 5, timestamp 0x0123456789AB,
#: signed by pymavlink 2.4 with KEY
PYMAVLINK_SIGNED = bytes.fromhex("fd09010000010100000000000600020c810403356905ab89674523018aea8adda7da")


def test_signing_a_frame_gives_the_bytes_pymavlink_signs() -> None:
    s = Signing(KEY, 0x0123456789AB - 1, link_id=5)
    assert s.sign_packed(heartbeat(), 0) == PYMAVLINK_SIGNED
    assert signer().check(PYMAVLINK_SIGNED, 1, 1) == "too old"  # 2015 + 2.3 years: a stream from long ago
    assert Signing(KEY, 0x0123456789AB).check(PYMAVLINK_SIGNED, 1, 1) is None


def test_the_signature_is_the_spec_definition() -> None:
    """signature = first 48 bits of SHA-256(key + header + payload + CRC + link id + timestamp), with the signed
    flag in the header and the CRC (pymavlink's pure-Python X.25) over the re-flagged header and payload."""
    plain = heartbeat()
    body = bytearray(plain[:-2])
    body[2] |= 0x01
    crc = x25crc_slow(bytes(body[1:]) + bytes((mavlink.MAVLink_heartbeat_message.crc_extra,))).crc
    ts = 10**14 + 1
    block = bytes(body) + crc.to_bytes(2, "little") + bytes((7,)) + ts.to_bytes(6, "little")
    want = block + hashlib.sha256(KEY + block).digest()[:6]
    assert Signing(KEY, 10**14, link_id=7).sign_packed(plain, 0) == want


def test_frames_pymavlink_signs_are_accepted() -> None:
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    tx.signing.secret_key = KEY
    tx.signing.sign_outgoing = True
    tx.signing.link_id = 3
    tx.signing.timestamp = WALL  # the wall clock, as MAVProxy starts
    frames = [mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(tx) for _ in range(3)]
    checker = signer()
    assert [checker.check(f, 1, 1) for f in frames] == [None, None, None]


def test_pymavlink_accepts_what_is_signed_here() -> None:
    fa = Signing(KEY, 10**14).sign_packed(heartbeat(), WALL)  # far ahead of the wall clock: timestamp + 1
    assert fa[2] & IFLAG_SIGNED and len(fa) == len(heartbeat()) + 13
    assert int.from_bytes(fa[-12:-6], "little") == 10**14 + 1
    rx = mavlink.MAVLink(None)
    rx.signing.secret_key = KEY
    rx.signing.timestamp = 10**14
    (msg,) = rx.parse_buffer(fa)
    assert msg.get_type() == "HEARTBEAT" and msg._signed  # pymavlink's own check passes


def test_packer_signed_frame_equals_pymavlink_pack_signed_afterwards() -> None:
    packer = FramePacker(mavlink.MAVLINK_MSG_ID_HEARTBEAT)
    values = (6 << 16, 2, 12, 0x81, 4, 3)  # wire order: custom_mode, type, autopilot, base_mode, status, version
    s1, s2 = Signing(KEY, 10**14), Signing(KEY, 10**14)
    assert s1.sign(packer.pack(values, 0, 1, 1, IFLAG_SIGNED), WALL) == s2.sign_packed(heartbeat(), WALL)


def test_the_log_keeps_the_frame_without_its_signature() -> None:
    signed = signer().sign_packed(heartbeat(), WALL)
    assert strip_signature(signed) == heartbeat()
    assert parse(strip_signature(signed))[0] == heartbeat()  # a valid frame (CRC recomputed)
    assert strip_signature(heartbeat()) == heartbeat()


# -- the receive rules -----------------------------------------------------------------------------------
def test_unsigned_mavlink1_forged_replayed_and_old_frames_are_dropped_and_counted() -> None:
    tx, rx = signer(), signer()
    good = tx.sign_packed(heartbeat(), WALL)
    assert rx.check(good, 1, 1) is None
    assert rx.check(good, 1, 1) == "replayed"  # the same frame again
    assert rx.check(heartbeat(), 1, 1) == "unsigned"
    mav1 = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(new_parser(1, 1), force_mavlink1=True)
    assert rx.check(mav1, 1, 1) == "mavlink1"
    assert rx.check(signer(OTHER).sign_packed(heartbeat(), WALL), 1, 1) == "bad signature"
    tampered = bytearray(tx.sign_packed(heartbeat(), WALL))
    tampered[-7] ^= 1  # the timestamp's top byte: the signature no longer matches
    assert rx.check(bytes(tampered), 1, 1) == "bad signature"
    old = pymavlink_signed(rx.timestamp - MAX_BEHIND - 100_000, src=7)  # a new stream from 61 s ago
    assert rx.check(old, 7, 1) == "too old"
    assert rx.check(pymavlink_signed(rx.timestamp - MAX_BEHIND + 100_000, src=8), 8, 1) is None  # 59 s: accepted
    assert rx.check(tx.sign_packed(heartbeat(), WALL), 1, 1) is None  # the real sender still gets through
    counts = rx.rejected
    assert {k: counts.get(k, 0) for k in ("replayed", "unsigned", "mavlink1", "bad signature", "too old")} == {
        "replayed": 1, "unsigned": 1, "mavlink1": 1, "bad signature": 2, "too old": 1,
    }  # fmt: skip
    assert rx.accepted == 3


def test_a_forged_far_future_timestamp_does_not_lock_the_real_sender_out() -> None:
    """pymavlink stores a stream's timestamp before comparing signatures: one forged frame with a timestamp
    years ahead then makes every real frame 'old'. Here the stream moves only on a matching signature."""
    tx, rx = signer(), signer()
    assert rx.check(tx.sign_packed(heartbeat(), WALL), 1, 1) is None
    forged = signer(OTHER)
    forged.timestamp = tx.timestamp + 10**12
    assert rx.check(forged.sign_packed(heartbeat(), WALL), 1, 1) == "bad signature"
    assert rx.check(tx.sign_packed(heartbeat(), WALL), 1, 1) is None


def test_outgoing_timestamps_increase_and_never_fall_behind_the_wall_clock() -> None:
    s = Signing(KEY, 1000)
    walls = [1000, 1000, 5000, 5000, 4000, 9000]  # a wall clock that stalls, jumps and steps back
    stamps = [int.from_bytes(s.sign_packed(heartbeat(), w)[-12:-6], "little") for w in walls]
    assert stamps == [1001, 1002, 5000, 5001, 5002, 9000]
    s.timestamp = 0  # an accepted peer far behind cannot pull ours back below the wall clock
    assert int.from_bytes(s.sign_packed(heartbeat(), 20_000)[-12:-6], "little") == 20_000
    s.timestamp = (1 << 48) - 1  # at the top of 48 bits: stays there
    assert int.from_bytes(s.sign_packed(heartbeat(), 0)[-12:-6], "little") == (1 << 48) - 1


def test_wall_timestamp_counts_10_us_from_2015() -> None:
    assert wall_timestamp(1420070400.0) == 0 and wall_timestamp(1420070401.5) == 150_000
    assert wall_timestamp(0.0) == 0  # before 2015: not negative


# -- the link --------------------------------------------------------------------------------------------
def test_the_link_drops_what_is_not_correctly_signed_before_locking_onto_anyone() -> None:
    link = Link("udpin:127.0.0.1:0", signing=signer())
    link.open()
    port = link.sock.getsockname()[1]  # type: ignore[union-attr]
    vehicle, intruder = signer(), signer(OTHER)
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as autopilot,
    ):
        attacker.bind(("127.0.0.1", 0))
        autopilot.bind(("127.0.0.1", 0))
        for frame in (heartbeat(), intruder.sign_packed(heartbeat(), WALL)):
            attacker.sendto(frame, ("127.0.0.1", port))
        time.sleep(0.05)
        assert link.poll(0.2) == [] and link.locked is None and link.peer is None  # nobody learned, no conflict
        good = vehicle.sign_packed(heartbeat(), WALL)
        autopilot.sendto(good, ("127.0.0.1", port))
        got = link.poll(0.5)
        assert [m.get_type() for m in got] == ["HEARTBEAT"] and link.locked == autopilot.getsockname()
        attacker.sendto(good, ("127.0.0.1", port))  # a captured frame replayed
        time.sleep(0.05)
        assert link.poll(0.2) == [] and not link.conflicts
        link.send_heartbeat()  # what we send is signed with our key
        data = autopilot.recv(300)
        assert data[2] & IFLAG_SIGNED and vehicle.check(data, 255, 190) is None
    link.close()
    assert link.signing.rejected == {  # type: ignore[union-attr]
        "mavlink1": 0, "unsigned": 1, "bad signature": 1, "replayed": 1, "too old": 0,
    }  # fmt: skip


# -- command line ----------------------------------------------------------------------------------------
def test_run_rejects_a_bad_key_file_and_options_that_do_not_fit_with_one_line(tmp_path, capsys) -> None:
    bad = tmp_path / "key.bin"
    bad.write_bytes(b"")
    assert tiltlink_main(["run", "--signing-key", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--signing-key" in err and "empty" in err
    assert tiltlink_main(["run", "--signing-key", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot read" in err
    good = tmp_path / "key.txt"
    good.write_text("pass\n")
    for argv, says in (
        (["run", "--signing-key", str(good), "--connect", "zenoh:tcp/127.0.0.1:7447"], "over Zenoh"),
        (["run", "--signing-key", str(good), "--output", "motors"], "not signed"),
        (["run", "--zenoh-config", str(good)], "needs --connect zenoh"),
        (["demo", "--signing"], "--output rates"),
    ):
        assert tiltlink_main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and says in err, (argv, err)


def test_sitl_autopilot_rejects_a_bad_key_file_with_one_line(tmp_path, capsys) -> None:
    from sitl.autopilot.server import main as sitl_main

    bad = tmp_path / "key"
    bad.write_bytes(b"\x00" * 32)
    assert sitl_main(["--signing-key", str(bad), "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not text" in err and str(bad) in err
    assert sitl_main(["--signing-key", str(bad) + ".missing", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot read" in err


def test_without_a_key_signed_frames_are_accepted_unchecked_and_the_hint_names_the_option() -> None:
    from tiltlink.control.config import load_config
    from tiltlink.link.mavlink.vehicle import MavlinkLink, wire_record

    geometry = load_config("configs/hummingbird.toml").geometry
    link = MavlinkLink("rates", geometry, "udpin:127.0.0.1:0")
    link.conn.open()
    port = link.transport.sock.getsockname()[1]  # type: ignore[union-attr]
    assert "--signing-key" not in link.telemetry_needed
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as autopilot:
        autopilot.bind(("127.0.0.1", 0))
        autopilot.sendto(signer(OTHER).sign_packed(heartbeat(), WALL), ("127.0.0.1", port))
        got = link.conn.poll(0.5)
    link.close()
    assert [m.get_type() for m in got] == ["HEARTBEAT"]  # as PX4 without a key: the signature is not checked
    assert link.signing is None and "--signing-key" in link.telemetry_needed
    assert wire_record(got[0]).raw == heartbeat()  # what a log keeps: no signature block (the spec asks so)
