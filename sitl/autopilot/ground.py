"""What a ground station asks for that this SITL does not have, answered at once so clients fail fast:
MAVLink FTP, the mission protocol, and long STATUSTEXTs.

- FILE_TRANSFER_PROTOCOL: every request is answered with a NAK (opcode 129) of size 2 whose data[0] is
  MAV_FTP_ERR_FAILERRNO (2) and data[1] the file-system errno ENOENT (2), as PX4's FTP server answers for a
  file its SD card does not hold; TerminateSession and ResetSessions (1, 2) are ACKed (opcode 128; nothing is
  open). A plain ERR_FAIL would not do: MAVProxy 1.8.75 reads ERR_FAIL to a retried OpenFileRO as "already
  open" (an ArduPilot quirk) and goes on to read, delaying its fallback by seconds.
  The seq_number is the request's + 1 and req_opcode echoes it (mavlink.io/en/services/ftp.html). A client
  that tried PX4's parameter file (``@PARAM/param.pck``) falls back to PARAM_REQUEST_LIST.
- MISSION_REQUEST_LIST: MISSION_COUNT 0 with the request's mission_type (PX4 at rest: no mission).
- MISSION_COUNT > 0 (an upload): MISSION_ACK MAV_MISSION_UNSUPPORTED (3) plus a STATUSTEXT saying why;
  MISSION_COUNT 0 (an empty upload) and MISSION_CLEAR_ALL: MISSION_ACK ACCEPTED.
- STATUSTEXT longer than 50 bytes goes out in chunks (MAVLink 2 ``id`` != 0, ``chunk_seq`` from 0); the last
  chunk is shorter than 50 bytes (NUL-padded), or an empty chunk follows when the text is a multiple of 50.
"""

from __future__ import annotations

from tiltlink.wire.mavlink import mavlink

__all__ = ["MISSION_MESSAGES", "StatusText", "answer_ftp", "answer_mission"]

FTP_ACK, FTP_NAK = 128, 129
FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS = 1, 2
FTP_ERR_FAILERRNO, ENOENT = 2, 2
MISSION_ACCEPTED, MISSION_UNSUPPORTED = 0, 3
MISSION_MESSAGES = frozenset({"MISSION_REQUEST_LIST", "MISSION_COUNT", "MISSION_CLEAR_ALL"})
TEXT_LEN = 50
"""STATUSTEXT.text [bytes]."""
SEVERITY_WARNING = 4


def answer_ftp(mav: mavlink.MAVLink, msg: mavlink.MAVLink_file_transfer_protocol_message) -> int:
    """Reply to one FTP request (see the module docstring); returns the request's opcode."""
    payload = bytes(msg.payload)
    if len(payload) < 12:
        payload = payload + bytes(12 - len(payload))
    seq = int.from_bytes(payload[0:2], "little")
    session, opcode = payload[2], payload[3]
    reply = bytearray(251)
    reply[0:2] = ((seq + 1) & 0xFFFF).to_bytes(2, "little")
    reply[2] = session
    reply[5] = opcode
    if opcode in (FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS):
        reply[3] = FTP_ACK
    else:
        reply[3], reply[4], reply[12], reply[13] = FTP_NAK, 2, FTP_ERR_FAILERRNO, ENOENT
    mav.file_transfer_protocol_send(0, msg.get_srcSystem(), msg.get_srcComponent(), list(reply))
    return opcode


def answer_mission(mav: mavlink.MAVLink, msg: mavlink.MAVLink_message, say: StatusText) -> str:
    """Reply to MISSION_REQUEST_LIST / MISSION_COUNT / MISSION_CLEAR_ALL; returns what was answered."""
    mtype = msg.get_type()
    mission_type = int(getattr(msg, "mission_type", 0))
    sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
    if mtype == "MISSION_REQUEST_LIST":
        mav.mission_count_send(sysid, compid, 0, mission_type)
        return "count 0"
    if mtype == "MISSION_COUNT" and int(msg.count) > 0:
        mav.mission_ack_send(sysid, compid, MISSION_UNSUPPORTED, mission_type)
        say.send(SEVERITY_WARNING, "Mission upload refused: this SITL flies no missions (OFFBOARD only)")
        return "upload refused"
    mav.mission_ack_send(sysid, compid, MISSION_ACCEPTED, mission_type)
    return "accepted"


class StatusText:
    """STATUSTEXT sender that chunks long texts (MAVLink 2 ``id`` / ``chunk_seq``)."""

    def __init__(self, mav: mavlink.MAVLink) -> None:
        self.mav = mav
        self._next_id = 1

    def send(self, severity: int, text: str) -> int:
        """Send ``text`` (UTF-8); returns the number of STATUSTEXT messages used."""
        raw = text.encode()
        if len(raw) <= TEXT_LEN:
            self.mav.statustext_send(severity, raw, 0, 0)
            return 1
        ident = self._next_id
        self._next_id = self._next_id % 0xFFFF + 1  # 1..65535; 0 means "a single message"
        chunks = [raw[i : i + TEXT_LEN] for i in range(0, len(raw), TEXT_LEN)]
        if len(chunks[-1]) == TEXT_LEN:
            chunks.append(b"")  # the terminating NUL chunk
        for seq, chunk in enumerate(chunks):
            self.mav.statustext_send(severity, chunk, ident, seq)
        return len(chunks)
