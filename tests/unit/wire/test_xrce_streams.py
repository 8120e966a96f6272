"""DDS-XRCE stream state: serial-number wrap-around, reliable delivery under loss / duplication / reorder,
retransmission on ACKNACK, fragment reassembly, time-sync arithmetic."""

from __future__ import annotations

import random

import pytest

from tiltlink.wire.xrce.data_payloads import Fragment
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.fragments import FragmentAssembler, reassembled_submessages, split_into_fragments
from tiltlink.wire.xrce.message import Submessage, encode_submessages
from tiltlink.wire.xrce.seqnum import seq_add, seq_cmp, seq_distance, seq_lt, seq_sub
from tiltlink.wire.xrce.session_payloads import Time, Timestamp
from tiltlink.wire.xrce.streams import BestEffortInput, BestEffortOutput, ReliableInput, ReliableOutput
from tiltlink.wire.xrce.timesync import client_offset_ns, round_trip_ns, timestamp_reply


def test_serial_numbers_wrap() -> None:
    assert seq_add(65535, 1) == 0 and seq_sub(0, 1) == 65535
    assert seq_lt(65535, 0) and not seq_lt(0, 65535)
    assert seq_cmp(65530, 3) == -1 and seq_cmp(3, 65530) == 1 and seq_cmp(7, 7) == 0
    assert seq_distance(65534, 2) == 4
    assert seq_cmp(0, 32768) == 1  # exactly half apart: "after", as eProsima's client decides


def test_best_effort_input_drops_old_and_duplicates_across_the_wrap() -> None:
    stream = BestEffortInput()
    accepted = [s for s in (0, 1, 1, 3, 2, 4) if stream.accept(s)]
    assert accepted == [0, 1, 3, 4] and stream.stale == 2
    late = BestEffortInput(adopt_first=True)
    assert [s for s in (65533, 65534, 65533, 65535, 0, 1) if late.accept(s)] == [65533, 65534, 65535, 0, 1]
    assert not BestEffortInput().accept(65530)  # a fresh stream expects 0: 65530 is before it
    out = BestEffortOutput(first_seq=65535)
    assert [out.take() for _ in range(3)] == [65535, 0, 1]


def test_reliable_input_in_order_and_acknack() -> None:
    stream: ReliableInput[str] = ReliableInput()
    assert stream.receive(0, "a") == ["a"]
    assert stream.acknack() == (1, 0)  # the golden first ACKNACK
    assert stream.receive(0, "a") == [] and stream.duplicates == 1


def test_reliable_input_loss_reorder_duplication() -> None:
    stream: ReliableInput[int] = ReliableInput()
    assert stream.receive(0, 0) == [0]
    assert stream.receive(2, 2) == []
    assert stream.receive(4, 4) == []
    assert stream.acknack() == (1, 0b0101)  # 1 and 3 missing, 2 and 4 held
    assert stream.receive(2, 2) == [] and stream.duplicates == 1
    assert stream.receive(1, 1) == [1, 2]
    assert stream.receive(3, 3) == [3, 4]
    assert stream.acknack() == (5, 0) and stream.up_to_date


def test_reliable_input_heartbeat_announces_loss() -> None:
    """PX4's HEARTBEAT(5, 5) when message 5 was lost: the ACKNACK asks for it (golden: first 5, bitmap 0001)."""
    stream: ReliableInput[int] = ReliableInput()
    for s in range(5):
        stream.receive(s, s)
    assert stream.on_heartbeat(5, 5) == []
    assert stream.acknack() == (5, 0x0001) and not stream.up_to_date


def test_reliable_input_skips_what_the_sender_no_longer_holds() -> None:
    stream: ReliableInput[int] = ReliableInput()
    stream.receive(0, 0)
    stream.receive(3, 3)
    assert stream.on_heartbeat(3, 3) == [3]  # 1 and 2 are gone for good
    assert stream.acknack() == (4, 0)


def test_reliable_input_window_and_wrap() -> None:
    stream: ReliableInput[int] = ReliableInput(window=4, last_handled=65533)
    assert stream.receive(65534, 1) == [1]
    assert stream.receive(3, 9) == [] and stream.out_of_window == 1  # 5 ahead of 65535 > window 4
    assert stream.receive(0, 3) == []
    assert stream.receive(65535, 2) == [2, 3]
    assert stream.acknack() == (1, 0)


def test_reliable_output_history_heartbeat_and_retransmission() -> None:
    out: ReliableOutput[tuple[int, str]] = ReliableOutput(window=4)
    sent = [out.push(lambda seq, t=t: (seq, t)) for t in "abcd"]
    assert sent == [(0, "a"), (1, "b"), (2, "c"), (3, "d")]
    assert out.full and out.heartbeat() == (0, 3)
    with pytest.raises(XrceError, match="window full"):
        out.push(lambda seq: (seq, "e"))
    assert out.on_acknack(2, 0b01) == [(2, "c")]  # 0, 1 acknowledged; 2 asked again
    assert out.heartbeat() == (2, 3) and out.in_flight == 2
    assert out.on_acknack(2, 0b11) == [(2, "c"), (3, "d")]
    assert out.on_acknack(1, 0) == [] and out.in_flight == 2  # an old ACKNACK changes nothing
    assert out.on_acknack(9, 0) == [] and out.stale_acks == 1  # acknowledges what was never sent
    assert out.on_acknack(4, 0) == [] and out.heartbeat() is None


def test_reliable_pair_over_a_lossy_reordering_link_delivers_everything_once() -> None:
    rng = random.Random(7)
    sender: ReliableOutput[tuple[int, int]] = ReliableOutput(window=16, first_seq=65500)
    receiver: ReliableInput[int] = ReliableInput(last_handled=65499)
    delivered: list[int] = []
    wire: list[tuple[int, int]] = []
    value = 0
    for _ in range(400):
        while value < 300 and not sender.full:
            wire.append(sender.push(lambda seq, v=value: (seq, v)))
            value += 1
        rng.shuffle(wire)
        arriving = [m for m in wire if rng.random() > 0.3]
        arriving += [m for m in arriving if rng.random() < 0.1]  # duplicates
        wire = []
        for seq, v in arriving:
            delivered += receiver.receive(seq, v)
        hb = sender.heartbeat()
        if hb is not None:
            delivered += receiver.on_heartbeat(*hb)
        if rng.random() > 0.3:  # the ACKNACK may be lost too
            wire += sender.on_acknack(*receiver.acknack())
    assert delivered == list(range(300))
    assert sender.heartbeat() is None


def test_fragments_reassemble_in_order_and_through_a_reordering_reliable_stream() -> None:
    subs = [Submessage(1, 0x05, bytes(range(200))), Submessage(7, 0x01, b"\x01\x02\x03")]
    content = encode_submessages(subs)
    pieces = split_into_fragments(content, 60)
    assert len(pieces) == 4 and [p.last for p in pieces] == [False, False, False, True]
    assembler = FragmentAssembler()
    joined = [assembler.add(p) for p in pieces]
    assert joined[:3] == [None, None, None] and reassembled_submessages(joined[3]) == tuple(subs)

    stream: ReliableInput[Fragment] = ReliableInput()
    order = [2, 0, 3, 1, 2]
    out = []
    for i in order:
        for piece in stream.receive(i, pieces[i]):
            done = assembler.add(piece)
            if done is not None:
                out.append(done)
    assert [reassembled_submessages(d) for d in out] == [tuple(subs)]


def test_fragment_size_bound() -> None:
    assembler = FragmentAssembler(max_size=100)
    assembler.add(Fragment(bytes(60)))
    with pytest.raises(XrceError, match="over 100 bytes"):
        assembler.add(Fragment(bytes(60)))
    assert assembler.pending == 0
    assert assembler.add(Fragment(b"ok", last=True)) == b"ok"


def test_time_sync_arithmetic() -> None:
    """Client clock = agent clock + 2 s, 1 ms each way, 0.2 ms in the agent."""
    t0 = 10_000_000_000
    request = Timestamp(Time.from_ns(t0))
    t1 = t0 - 2_000_000_000 + 1_000_000
    reply = timestamp_reply(request, receive_ns=t1, transmit_ns=t1 + 200_000)
    assert reply.originate == request.transmit and reply.receive.to_ns() == t1
    t3 = t1 + 200_000 + 2_000_000_000 + 1_000_000
    assert client_offset_ns(reply, t3) == 2_000_000_000
    assert round_trip_ns(reply, t3) == 2_000_000
    assert Time.from_ns(-1) == Time(-1, 999_999_999)
