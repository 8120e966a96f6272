"""The SITL's serial line (``sitl.serial_line.SerialLine``) on a pty: more than the line carries is dropped whole
at the transmit buffer, as PX4 drops what its UART cannot take, and what does go out are whole frames in order."""

from __future__ import annotations

import os
import select
import time
from pathlib import Path

from sitl.serial_line import TX_BUFFER, SerialLine


def _read_for(fd: int, seconds: float) -> bytes:
    """What arrives on ``fd`` within ``seconds``."""
    got = bytearray()
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0 and select.select([fd], [], [], left)[0]:
        try:
            data = os.read(fd, 4096)
        except BlockingIOError:
            continue
        if not data:
            break
        got += data
    return bytes(got)


def test_a_burst_beyond_the_transmit_buffer_is_dropped_whole_and_the_rest_goes_out_in_order(tmp_path: Path) -> None:
    link = tmp_path / "ttyPX4"
    line = SerialLine(f"pty:{link}", 9600)  # 960 bytes/s: the writer drains about nothing during the burst
    fd = os.open(link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        frames = [bytes([65 + i % 26]) * 100 for i in range(100)]  # 10 kB offered, 100 bytes a frame
        accepted = [f for f in frames if line.sendto(f) == len(f)]
        assert line.dropped_frames == len(frames) - len(accepted)
        assert TX_BUFFER // 100 <= len(accepted) <= TX_BUFFER // 100 + 2, len(accepted)
        got = _read_for(fd, 0.3)
        sent = b"".join(accepted)
        assert got and sent.startswith(got), "what goes out is the accepted frames, whole and in order"
        assert len(got) < len(sent), "paced: the line has not carried 4 kB at 9600 baud in 0.3 s"
    finally:
        os.close(fd)
        line.close()
    assert not link.is_symlink()
