"""FRAGMENT reassembly and splitting. A submessage list too long for one message travels as FRAGMENT pieces in
consecutive messages of a reliable stream (which delivers them in order, see ``streams.ReliableInput``); the piece
flagged last completes it, and the joined pieces are parsed as submessages again, 4-aligned from their start.

PX4 never needed it (every CREATE fitted its 512-byte MTU) but the standard and the client allow it, so an agent
must accept it; the size bound keeps a peer from growing the buffer without end.
"""

from __future__ import annotations

from tiltlink.wire.xrce.data_payloads import Fragment
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.message import Submessage, decode_submessages

DEFAULT_MAX_REASSEMBLED = 64 * 1024


class FragmentAssembler:
    __slots__ = ("max_size", "parts", "size")

    def __init__(self, max_size: int = DEFAULT_MAX_REASSEMBLED) -> None:
        self.max_size = max_size
        self.parts: list[bytes] = []
        self.size = 0

    @property
    def pending(self) -> int:
        """Bytes held waiting for the last piece."""
        return self.size

    def add(self, fragment: Fragment) -> bytes | None:
        """The joined bytes when ``fragment`` is the last piece, else None. Over ``max_size``: the partial message
        is dropped and ``XrceError`` raised."""
        if self.size + len(fragment.data) > self.max_size:
            held = self.size
            self.reset()
            raise XrceError(f"fragmented message over {self.max_size} bytes ({held} + {len(fragment.data)}): dropped")
        self.parts.append(fragment.data)
        self.size += len(fragment.data)
        if not fragment.last:
            return None
        joined = b"".join(self.parts)
        self.reset()
        return joined

    def reset(self) -> None:
        self.parts = []
        self.size = 0


def reassembled_submessages(joined: bytes) -> tuple[Submessage, ...]:
    return decode_submessages(joined)


def split_into_fragments(content: bytes, piece_size: int) -> list[Fragment]:
    """``content`` (framed submessages) in pieces of at most ``piece_size`` bytes, the last one flagged."""
    if piece_size < 1:
        raise ValueError(f"piece size {piece_size} must be positive")
    if not content:
        return [Fragment(b"", last=True)]
    pieces = [content[i : i + piece_size] for i in range(0, len(content), piece_size)]
    return [Fragment(p, last=i == len(pieces) - 1) for i, p in enumerate(pieces)]
