"""MAVLink 2 signing (issue 14 item 8): the key file, the receive rules, both implementations (tiltlink's and the
SITL's) against each other and against pymavlink, the link dropping and counting what is not correctly signed,
and the command-line errors. No processes here; the flights are in test_signing_e2e.py."""

from __future__ import annotations

import hashlib
import itertools
import socket
import time

import pytest

from sitl.autopilot import signing as sitl_signing
from tiltlink.app.cli import main as tiltlink_main
from tiltlink.link.mavlink.framing import FramePacker, FrameParser, mavlink, new_parser
from tiltlink.link.mavlink.signing import (
    IFLAG_SIGNED,
    MAX_BEHIND,
    Signing,
    SigningKeyError,
    key_from_text,
    load_key,
    strip_signature,
)
from tiltlink.link.mavlink.transport import Link

KEY = hashlib.sha256(b"test key").digest()
OTHER = hashlib.sha256(b"another key").digest()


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
    ("content", "why"), [(b"", "empty"), (b" \n\n", "empty"), (b"\xff\xfe\x00\x01" * 8, "not text")]
)
def test_a_bad_key_file_is_one_line_naming_it(tmp_path, content: bytes, why: str) -> None:
    p = tmp_path / "key"
    p.write_bytes(content)
    for load, error in ((load_key, SigningKeyError), (sitl_signing.load_key, sitl_signing.KeyFileError)):
        with pytest.raises(error) as exc:
            load(str(p))
        assert why in str(exc.value) and str(p) in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_key(tmp_path / "missing")


def test_both_sides_read_a_key_file_alike(tmp_path) -> None:
    for text in ("passphrase with spaces\n", KEY.hex() + "\n"):
        p = tmp_path / "k"
        p.write_text(text)
        assert load_key(p) == sitl_signing.load_key(str(p))


# -- the frame and the two implementations ---------------------------------------------------------------
def test_tiltlink_and_sitl_sign_the_same_frame_to_the_same_bytes_and_pymavlink_accepts_both() -> None:
    a, b = Signing(KEY), sitl_signing.Signing(KEY)
    a.timestamp = b.timestamp = 10**14  # far ahead of the wall clock: both use timestamp + 1
    fa, fb = a.sign_packed(heartbeat()), b.sign_packed(heartbeat())
    assert fa == fb and fa[2] & IFLAG_SIGNED and len(fa) == len(heartbeat()) + 13
    assert int.from_bytes(fa[-12:-6], "little") == 10**14 + 1
    rx = mavlink.MAVLink(None)
    rx.signing.secret_key = KEY
    rx.signing.timestamp = 10**14
    (msg,) = rx.parse_buffer(fa)
    assert msg.get_type() == "HEARTBEAT" and msg._signed  # pymavlink's own check passes


def test_frames_pymavlink_signs_are_accepted_by_both_checkers() -> None:
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    tx.signing.secret_key = KEY
    tx.signing.sign_outgoing = True
    tx.signing.link_id = 3
    tx.signing.timestamp = Signing(KEY).timestamp  # the wall clock, as MAVProxy starts
    frames = [mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(tx) for _ in range(3)]
    for checker in (Signing(KEY), sitl_signing.Signing(KEY)):
        assert [checker.check(f, 1, 1) for f in frames] == [None, None, None]


def test_packer_signed_frame_equals_pymavlink_pack_signed_afterwards() -> None:
    packer = FramePacker(mavlink.MAVLINK_MSG_ID_HEARTBEAT)
    values = (6 << 16, 2, 12, 0x81, 4, 3)  # wire order: custom_mode, type, autopilot, base_mode, status, version
    s1, s2 = Signing(KEY), Signing(KEY)
    s1.timestamp = s2.timestamp = 10**14
    assert s1.sign(packer.pack(values, 0, 1, 1, IFLAG_SIGNED)) == s2.sign_packed(heartbeat())


def test_the_log_keeps_the_frame_without_its_signature() -> None:
    signed = Signing(KEY).sign_packed(heartbeat())
    assert strip_signature(signed) == heartbeat()
    assert parse(strip_signature(signed))[0] == heartbeat()  # a valid frame (CRC recomputed)
    assert strip_signature(heartbeat()) == heartbeat()


# -- the receive rules -----------------------------------------------------------------------------------
@pytest.mark.parametrize("impl", [Signing, sitl_signing.Signing], ids=["tiltlink", "sitl"])
def test_unsigned_mavlink1_forged_replayed_and_old_frames_are_dropped_and_counted(impl) -> None:
    tx, rx = impl(KEY), impl(KEY)
    good = tx.sign_packed(heartbeat())
    assert rx.check(good, 1, 1) is None
    assert rx.check(good, 1, 1) == "replayed"  # the same frame again
    assert rx.check(heartbeat(), 1, 1) == "unsigned"
    mav1 = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(new_parser(1, 1), force_mavlink1=True)
    assert rx.check(mav1, 1, 1) == "mavlink1"
    assert rx.check(impl(OTHER).sign_packed(heartbeat()), 1, 1) == "bad signature"
    tampered = bytearray(tx.sign_packed(heartbeat()))
    tampered[-7] ^= 1  # the timestamp's top byte: the signature no longer matches
    assert rx.check(bytes(tampered), 1, 1) == "bad signature"
    old = pymavlink_signed(rx.timestamp - MAX_BEHIND - 100_000, src=7)  # a new stream from 61 s ago
    assert rx.check(old, 7, 1) == "too old"
    assert rx.check(pymavlink_signed(rx.timestamp - MAX_BEHIND + 100_000, src=8), 8, 1) is None  # 59 s: accepted
    assert rx.check(tx.sign_packed(heartbeat()), 1, 1) is None  # the real sender still gets through
    counts = rx.rejected
    assert {k: counts.get(k, 0) for k in ("replayed", "unsigned", "mavlink1", "bad signature", "too old")} == {
        "replayed": 1, "unsigned": 1, "mavlink1": 1, "bad signature": 2, "too old": 1,
    }  # fmt: skip
    assert rx.accepted == 3


@pytest.mark.parametrize("impl", [Signing, sitl_signing.Signing], ids=["tiltlink", "sitl"])
def test_a_forged_far_future_timestamp_does_not_lock_the_real_sender_out(impl) -> None:
    """pymavlink stores a stream's timestamp before comparing signatures: one forged frame with a timestamp
    years ahead then makes every real frame 'old'. Here the stream moves only on a matching signature."""
    tx, rx = impl(KEY), impl(KEY)
    assert rx.check(tx.sign_packed(heartbeat()), 1, 1) is None
    forged = impl(OTHER)
    forged.timestamp = tx.timestamp + 10**12
    assert rx.check(forged.sign_packed(heartbeat()), 1, 1) == "bad signature"
    assert rx.check(tx.sign_packed(heartbeat()), 1, 1) is None


def test_outgoing_timestamps_increase_and_never_fall_behind_the_wall_clock() -> None:
    s = Signing(KEY)
    stamps = [int.from_bytes(s.sign_packed(heartbeat())[-12:-6], "little") for _ in range(100)]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    wall = int((time.time() - 1420070400) * 1e5)
    assert abs(stamps[-1] - wall) < 100_000  # within a second of the wall clock (units of 10 us)
    s.timestamp = 0  # an accepted peer far behind cannot pull ours back below the wall clock
    assert int.from_bytes(s.sign_packed(heartbeat())[-12:-6], "little") >= wall


# -- the link --------------------------------------------------------------------------------------------
def test_the_link_drops_what_is_not_correctly_signed_before_locking_onto_anyone() -> None:
    link = Link("udpin:127.0.0.1:0", signing=Signing(KEY))
    link.open()
    port = link.sock.getsockname()[1]  # type: ignore[union-attr]
    vehicle, intruder = Signing(KEY), Signing(OTHER)
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as autopilot,
    ):
        attacker.bind(("127.0.0.1", 0))
        autopilot.bind(("127.0.0.1", 0))
        for frame in (heartbeat(), intruder.sign_packed(heartbeat())):
            attacker.sendto(frame, ("127.0.0.1", port))
        time.sleep(0.05)
        assert link.poll(0.2) == [] and link.locked is None and link.peer is None  # nobody learned, no conflict
        good = vehicle.sign_packed(heartbeat())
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
        autopilot.sendto(Signing(OTHER).sign_packed(heartbeat()), ("127.0.0.1", port))
        got = link.conn.poll(0.5)
    link.close()
    assert [m.get_type() for m in got] == ["HEARTBEAT"]  # as PX4 without a key: the signature is not checked
    assert link.signing is None and "--signing-key" in link.telemetry_needed
    assert wire_record(got[0]).raw == heartbeat()  # what a log keeps: no signature block (the spec asks so)
