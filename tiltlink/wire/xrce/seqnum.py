"""16-bit sequence numbers with serial-number arithmetic (RFC 1982 style), as DDS-XRCE 1.0 and eProsima's client
compare them: ``a`` is before ``b`` when ``b`` is less than half the number space (32768) ahead of it, so 65535 is
before 0. Streams start "just before 0" (65535) so that 0 is the first newer number.
"""

from __future__ import annotations

SEQ_MODULUS = 1 << 16
SEQ_HALF = SEQ_MODULUS >> 1
SEQ_BEFORE_FIRST = SEQ_MODULUS - 1  # the "last handled" of a fresh stream: 0 is the first newer one


def seq_add(seq: int, n: int) -> int:
    return (seq + n) % SEQ_MODULUS


def seq_sub(seq: int, n: int) -> int:
    return (seq - n) % SEQ_MODULUS


def seq_distance(older: int, newer: int) -> int:
    """How many steps forward from ``older`` to ``newer`` (0..65535)."""
    return (newer - older) % SEQ_MODULUS


def seq_cmp(a: int, b: int) -> int:
    """-1 if ``a`` is before ``b``, 0 if equal, 1 if after (exactly half apart counts as after, as in the client)."""
    if a == b:
        return 0
    return -1 if 0 < seq_distance(a, b) < SEQ_HALF else 1


def seq_lt(a: int, b: int) -> bool:
    return seq_cmp(a, b) < 0


def seq_le(a: int, b: int) -> bool:
    return seq_cmp(a, b) <= 0
