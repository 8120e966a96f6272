"""Flight recorder: every control cycle to an MCAP file that Foxglove Studio, PlotJuggler and `tiltlink review`
can open.

Format: MCAP (``mcap`` records, written by `tiltlink.log.writer`), JSON message encoding, one JSON Schema
per channel (see `tiltlink.log.schemas`), zstd-compressed chunks, publish_time = log_time [ns]. A metadata record
named ``tiltlink`` holds the version, command line, vehicle config and gains (`flight_metadata`).

Durability: chunks are kept small (``chunk_size`` bytes uncompressed) and the writer is flushed to the OS at
least every ``flush_interval_s`` seconds (by the logging call itself, or by a background thread when the loop
is idle), so after ``kill -9`` at most that much is missing; the same thread fsyncs the file about once a
second (``os.fsync`` releases the GIL), so a power cut loses at most about one second more. The reader
(`tiltlink.log.read`) needs no summary or index, so such a file is read up to its last complete chunk.
`close` (or leaving the ``with`` block, including on KeyboardInterrupt / SystemExit) writes the summary and
footer. While a Recorder is open, SIGTERM (if it still had its default action) raises SystemExit in the main
thread, so ``kill PID`` also unwinds the ``with`` block and finishes the file.

Cost: one JSON encode (``orjson`` when installed, else the standard library; both write floats that read
back bit for bit) and one ``struct.pack`` per message; see ``python -m bench.recorder``.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime
import functools
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from tiltlink import __version__
from tiltlink.log.schemas import LOG_LEVELS, TOPICS, schema_bytes
from tiltlink.log.writer import ChunkedWriter

try:  # optional accelerator: about 10x faster than json for float-heavy messages; NaN -> null; exact floats
    import orjson as _orjson
except ImportError:  # pragma: no cover - depends on the environment
    _orjson = None


def _make_json_encode() -> Callable[[Any], str]:
    """Compact standard-library JSON encoder that refuses NaN; built once (``JSONEncoder.encode`` builds its C
    encoder on every call, about 30 % of its cost for our messages)."""
    c_make = getattr(json.encoder, "c_make_encoder", None)
    if c_make is None:  # pragma: no cover - pure-Python json
        return json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode

    def default(o: Any) -> Any:
        raise TypeError(f"{type(o).__name__} is not JSON serializable")

    c_encode = c_make(None, default, json.encoder.encode_basestring_ascii, None, ":", ",", False, False, False)
    return lambda obj: "".join(c_encode(obj, 0))


_json_encode = _make_json_encode()

METADATA_NAME = "tiltlink"
PROFILE = ""  # no ROS profile: plain JSON channels
LIBRARY = f"tiltlink {__version__}"

Vec = Sequence[float]


def _finite(value: Any) -> Any:
    """Replace non-finite floats by None (JSON has no NaN/Infinity), recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, bytes | bytearray):
        return base64.b64encode(bytes(value)).decode("ascii")
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _finite(value.tolist())
    return value


def _stamp(t_ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": max(sec, 0), "nsec": nsec if sec >= 0 else 0}


def _raise_system_exit(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def exit_on_sigterm() -> None:
    """Make SIGTERM raise SystemExit(143) in the main thread, so ``with Recorder(...)`` closes the file.

    `Recorder` does this itself while it is open (when SIGTERM had its default action); call this from an
    entry point that wants it for the whole process. Ctrl-C already raises KeyboardInterrupt.
    """
    signal.signal(signal.SIGTERM, _raise_system_exit)


class _Keeper(threading.Thread):
    """Background durability: every ``flush_interval_s`` [s] flush the recorder if the control loop has not
    (e.g. while it waits for telemetry), and every ``fsync_interval_s`` [s] fsync the file (releases the GIL)."""

    def __init__(self, recorder: Recorder, flush_interval_s: float, fsync_interval_s: float) -> None:
        super().__init__(name="tiltlink-recorder", daemon=True)
        self._rec = recorder
        self._flush_interval_s = flush_interval_s
        self._fsync_interval_s = fsync_interval_s
        self._stop_event = threading.Event()

    def run(self) -> None:
        rec = self._rec
        last_sync = time.monotonic()
        tick = min(self._flush_interval_s, self._fsync_interval_s or self._flush_interval_s) / 2.0
        while not self._stop_event.wait(tick):
            try:
                rec._flush_if_stale()
                now = time.monotonic()
                if self._fsync_interval_s and now - last_sync >= self._fsync_interval_s:
                    os.fsync(rec._fd)
                    last_sync = now
            except (OSError, ValueError):
                return

    def stop(self) -> None:
        self._stop_event.set()
        self.join(timeout=5.0)


class Recorder:
    """Write a tiltlink flight log (MCAP).

    Args:
        path: output file; parent directories are created.
        metadata: the ``tiltlink`` metadata record (values converted to str; dicts/lists as JSON).
        chunk_size: uncompressed chunk size [bytes]; small chunks keep each zstd compression short.
        flush_interval_s: the writer is flushed to the OS at least this often [s].
        fsync_interval_s: a background thread fsyncs the file this often [s]; 0 disables it.
        clock_origin_ns: log time [ns] of flight-clock zero; MAVLink frames get ``t = (t_ns - origin) / 1e9``
            [s]. Settable later as the attribute ``clock_origin_ns``.
        encoder: "auto" (orjson when installed, else json), "json" or "orjson".
        writer: "lean" (`tiltlink.log.writer.ChunkedWriter`, chunks compressed off the control thread) or
            "mcap" (``mcap.writer.Writer``, about 2-3 us more per message, compression inline).
        handle_sigterm: when SIGTERM still has its default action (kill the process) and this is the main
            thread, make it raise SystemExit(143) until `close`, so ``kill PID`` finishes the file like Ctrl-C.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        metadata: dict[str, Any],
        *,
        chunk_size: int = 64 * 1024,
        flush_interval_s: float = 0.5,
        fsync_interval_s: float = 1.0,
        clock_origin_ns: int = 0,
        encoder: str = "auto",
        handle_sigterm: bool = True,
        writer: str = "lean",
    ) -> None:
        if writer not in ("lean", "mcap"):
            raise ValueError(f"writer must be 'lean' or 'mcap', got {writer!r}")
        if encoder not in ("auto", "json", "orjson"):
            raise ValueError(f"encoder must be auto, json or orjson, got {encoder!r}")
        if encoder == "orjson" and _orjson is None:
            raise ValueError("encoder 'orjson' requested but orjson is not installed (pip install orjson)")
        self.clock_origin_ns = int(clock_origin_ns)
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # closed in close()
        if writer == "lean":
            self._writer: Any = ChunkedWriter(self._file, chunk_size=chunk_size)
        elif writer == "mcap":  # the mcap library's own Writer: same file format, slower per message
            from mcap.writer import CompressionType, Writer

            self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        use_orjson = _orjson is not None and encoder != "json"
        self.encoder = "orjson" if use_orjson else "json"
        self._encode: Callable[[Any], bytes] = (
            functools.partial(_orjson.dumps, option=_orjson.OPT_SERIALIZE_NUMPY) if use_orjson else self._encode_slow
        )
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        schema_ids: dict[str, int] = {}
        for topic, schema in TOPICS.items():
            name = str(schema["title"])
            if name not in schema_ids:
                schema_ids[name] = self._writer.register_schema(name, "jsonschema", schema_bytes(schema))
            cid = self._writer.register_channel(topic, "json", schema_ids[name])
            self._channels[topic] = cid
            self._seq[cid] = 0
        meta = {str(k): v if isinstance(v, str) else json.dumps(_finite(v)) for k, v in metadata.items()}
        meta.setdefault("version", __version__)
        self._writer.add_metadata(METADATA_NAME, meta)
        self._writer.flush()  # header, schemas, channels and metadata reach the file at once
        self.messages = 0
        self.error: BaseException | None = None  # set when a write failed and recording stopped
        self._dirty = False
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._last_flush_ns = time.monotonic_ns()
        self._closed = False  # True: messages are no longer accepted
        self._finished = False  # close() ran
        self._fd = self._file.fileno()
        self._lock = threading.Lock()
        self._keeper = _Keeper(self, flush_interval_s, fsync_interval_s)
        self._keeper.start()
        self._sigterm_installed = False
        if (
            handle_sigterm
            and threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
        ):
            signal.signal(signal.SIGTERM, _raise_system_exit)
            self._sigterm_installed = True

    # --- writing -------------------------------------------------------------------------------------------
    def _write(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        try:
            data = self._encode(msg)
        except (ValueError, TypeError):  # NaN / Infinity (stored as null), bytes, numpy scalars, ...
            data = self._encode_slow(msg)
        cid = self._channels[topic]
        seq = self._seq[cid] + 1
        self._seq[cid] = seq
        with self._lock:
            try:
                self._writer.add_message(cid, t_ns, data, t_ns, seq)
                self._dirty = True
                self.messages += 1
                if time.monotonic_ns() - self._last_flush_ns >= self._flush_interval_ns:
                    self._flush_locked()
            except OSError as exc:  # disk full, file gone: stop recording, keep flying
                self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        """Stop recording after a write error; the flight goes on. ``self.error`` keeps the reason."""
        if self.error is None:
            self.error = exc
            print(f"tiltlink: recording stopped: {exc} ({self.path})", file=sys.stderr, flush=True)
        self._closed = True

    @staticmethod
    def _encode_slow(msg: Any) -> bytes:
        """Standard-library JSON; non-finite floats become null, bytes base64, unknown objects str."""
        try:
            return _json_encode(msg).encode()
        except (ValueError, TypeError):
            return json.dumps(_finite(msg), separators=(",", ":"), allow_nan=False, default=str).encode()

    def log(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        """Record ``msg`` on ``topic`` (one of `tiltlink.log.schemas.TOPICS`) at log time ``t_ns`` [ns]."""
        if self._closed:
            return
        if topic not in self._channels:
            raise ValueError(f"unknown topic {topic!r}; expected one of {sorted(self._channels)}")
        self._write(topic, t_ns, msg)

    enabled = True

    def log_wire(self, direction: str, t_ns: int, record: Any) -> None:
        if self._closed:
            return
        self._write(
            f"/{record.protocol}/{direction}",
            t_ns,
            {"t": (t_ns - self.clock_origin_ns) * 1e-9, "msgid": record.msgid, "name": record.name,
             "sysid": record.sysid, "compid": record.compid,
             "raw": base64.b64encode(bytes(record.raw)).decode("ascii"), "fields": record.fields},
        )  # fmt: skip

    def log_mavlink(self, direction: str, t_ns: int, raw: bytes, msg: Any) -> None:
        """Record one MAVLink frame: ``raw`` the exact bytes, ``msg`` the pymavlink message [t_ns in ns].

        ``direction`` is ``"in"`` (received) or ``"out"`` (sent).
        """
        if self._closed:
            return
        if direction not in ("in", "out"):
            raise ValueError(f"direction must be 'in' or 'out', got {direction!r}")
        fields = msg.to_dict()
        fields.pop("mavpackettype", None)
        self._write(
            "/mavlink/" + direction,
            t_ns,
            {
                "t": (t_ns - self.clock_origin_ns) * 1e-9,
                "msgid": msg.get_msgId(),
                "name": msg.get_type(),
                "sysid": msg.get_srcSystem(),
                "compid": msg.get_srcComponent(),
                "raw": base64.b64encode(bytes(raw)).decode("ascii"),
                "fields": fields,
            },
        )

    def event(self, t_ns: int, level: str, text: str) -> None:
        """Record an event (connect, arm, mode change, failsafe, STATUSTEXT, warning) as foxglove.Log.

        ``level`` is DEBUG, INFO, WARN, ERROR or FATAL.
        """
        if self._closed:
            return
        try:
            lvl = LOG_LEVELS[level.upper()]
        except KeyError:
            raise ValueError(f"unknown log level {level!r}; expected one of {sorted(LOG_LEVELS)}") from None
        self._write(
            "/events",
            t_ns,
            {"timestamp": _stamp(t_ns), "level": lvl, "message": str(text), "name": "tiltlink", "file": "", "line": 0},
        )
        if lvl >= LOG_LEVELS["WARN"]:
            self.flush()  # warnings and failsafes reach the disk at once

    def cycle(
        self,
        t_ns: int,
        state: Any,
        ref: Any,
        out: Any,
        phase: str,
        cmds: Sequence[float],
        timing: dict[str, Any],
        exact_reference: bool = True,
    ) -> None:
        """Record one control cycle (see :func:`record_cycle`)."""
        if not self._closed:
            record_cycle(self, t_ns, state, ref, out, phase, cmds, timing, exact_reference)

    def pose(self, t_ns: int, p: Vec, q: Vec, q_d: Vec) -> None:
        """Record the vehicle pose as /tf (world -> base_link) and the desired attitude as /setpoint.

        ``p`` position [m] (NWU), ``q`` and ``q_d`` quaternions (w, x, y, z) body -> world.
        """
        if self._closed:
            return
        stamp = _stamp(t_ns)
        position = {"x": p[0], "y": p[1], "z": p[2]}
        self._write(
            "/tf",
            t_ns,
            {
                "timestamp": stamp,
                "parent_frame_id": "world",
                "child_frame_id": "base_link",
                "translation": position,
                "rotation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]},
            },
        )
        self._write(
            "/setpoint",
            t_ns,
            {
                "timestamp": stamp,
                "frame_id": "world",
                "pose": {"position": position, "orientation": {"x": q_d[1], "y": q_d[2], "z": q_d[3], "w": q_d[0]}},
            },
        )

    # --- durability ----------------------------------------------------------------------------------------
    def _flush_locked(self) -> None:
        self._writer.flush()  # finishes the chunk and flushes the file object
        self._dirty = False
        self._last_flush_ns = time.monotonic_ns()

    def _flush_if_stale(self) -> None:
        with self._lock:
            if (
                not self._closed
                and self._dirty
                and time.monotonic_ns() - self._last_flush_ns >= self._flush_interval_ns
            ):
                self._flush_locked()

    def flush(self) -> None:
        """Finish the chunk in progress and hand everything to the OS (not fsync)."""
        with self._lock:
            if not self._closed:
                try:
                    self._flush_locked()
                except OSError as exc:
                    self._fail(exc)

    def close(self) -> None:
        """Write the summary and footer and close the file. Idempotent. After a write error the file is only
        closed (it is then read up to its last complete chunk)."""
        if self._finished:
            return
        self._finished = True
        if self._sigterm_installed and threading.current_thread() is threading.main_thread():
            if signal.getsignal(signal.SIGTERM) is _raise_system_exit:
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
            self._sigterm_installed = False
        self._keeper.stop()
        with self._lock:
            self._closed = True
        try:
            if self.error is None:
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
        except OSError as exc:
            self._fail(exc)
        finally:
            try:
                self._file.close()
            except OSError as exc:
                self._fail(exc)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __del__(self) -> None:
        if not getattr(self, "_finished", True) and not sys.is_finalizing():
            try:
                self.close()
            except Exception:
                pass


def record_cycle(
    rec: Any,
    t_ns: int,
    state: Any,
    ref: Any,
    out: Any,
    phase: str,
    cmds: Sequence[float],
    timing: dict[str, Any],
    exact_reference: bool = True,
) -> None:
    """Record one control cycle on ``rec`` (anything with ``log`` and ``pose``): /tiltlink/state, reference,
    errors, control, timing, and the pose (/tf, /setpoint).

    ``state`` a VehicleState, ``ref`` a Reference, ``out`` a ControlOutput, ``cmds`` the commands as sent,
    ``timing`` the /tiltlink/timing fields other than ``t``. The reference carries ``yaw_rate``,
    ``override`` and ``f`` as well, so that ``tiltlink replay`` rebuilds it exactly (``exact_reference=False``
    leaves them out, as a producer that fills only the contract's fields would).
    """
    t = t_ns * 1e-9
    p = state.p
    rp = ref.p
    e = (rp[0] - p[0], rp[1] - p[1], rp[2] - p[2])
    log = rec.log
    log("/tiltlink/state", t_ns, {"t": t, "p": p, "v": state.v, "q": state.q, "w": state.w})
    reference = {
        "t": t,
        "phase": phase,
        "p": rp,
        "v": ref.v,
        "a": ref.a,
        "yaw": ref.yaw,
        "q_d": out.q_d,
        "w_d": out.w_d,
        "dw_d": out.dw_d,
    }
    if exact_reference:
        reference.update(yaw_rate=ref.yaw_rate, override=ref.q_d is not None, f=ref.f)
    log("/tiltlink/reference", t_ns, reference)
    log(
        "/tiltlink/errors",
        t_ns,
        {
            "t": t,
            "red_deg": math.degrees(out.red_err),
            "yaw_deg": math.degrees(out.yaw_err),
            "pos": e,
            "pos_norm": math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]),
        },
    )
    log(
        "/tiltlink/control",
        t_ns,
        {
            "t": t,
            "v_des": (out.f_des, *out.tau_des),
            "v_applied": (out.f, *out.tau),
            "u": out.u,
            "commands": cmds,
            "tilt_limited": bool(out.tilt_limited),
            "thrust_limited": bool(out.thrust_limited),
            "yaw_limited": bool(out.yaw_limited),
            "rates_sp": out.rates_sp,
        },
    )
    log("/tiltlink/timing", t_ns, {"t": t, **timing})
    rec.pose(t_ns, p, state.q, out.q_d)


class NullRecorder:
    """Recorder with the same methods that records nothing (``--no-record``)."""

    path = None
    messages = 0
    enabled = False

    def log_wire(self, direction: str, t_ns: int, record: Any) -> None:
        """Do nothing."""

    def __init__(self, path: str | os.PathLike[str] | None = None, metadata: dict[str, Any] | None = None) -> None:
        pass

    def log(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        """Do nothing."""

    def log_mavlink(self, direction: str, t_ns: int, raw: bytes, msg: Any) -> None:
        """Do nothing."""

    def event(self, t_ns: int, level: str, text: str) -> None:
        """Do nothing."""

    def cycle(
        self,
        t_ns: int,
        state: Any,
        ref: Any,
        out: Any,
        phase: str,
        cmds: Sequence[float],
        timing: dict[str, Any],
        exact_reference: bool = True,
    ) -> None:
        """Do nothing."""

    def pose(self, t_ns: int, p: Vec, q: Vec, q_d: Vec) -> None:
        """Do nothing."""

    def flush(self) -> None:
        """Do nothing."""

    def close(self) -> None:
        """Do nothing."""

    def __enter__(self) -> NullRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        pass


def flight_metadata(
    config: Any,
    options: Any,
    *,
    output: str,
    scenario: str,
    command_line: Sequence[str] | None = None,
    start_time: float | None = None,
    **extra: Any,
) -> dict[str, str]:
    """The ``tiltlink`` metadata record for a flight: everything `tiltlink replay` needs to rebuild the
    controller (config TOML, controller options, output mode) plus what a reader wants to see first.

    ``config`` is a `tiltlink.control.config.VehicleConfig`, ``options`` a
    `tiltlink.control.controller.ControllerOptions`; ``extra`` (e.g. ``max_rate=30.0``,
    ``control_rate=1000``) is stored too, dicts/lists as JSON.
    """
    geometry = config.geometry
    opts = dataclasses.asdict(options) if dataclasses.is_dataclass(options) else dict(vars(options))
    when = time.time() if start_time is None else start_time
    meta: dict[str, Any] = {
        "version": __version__,
        "command_line": json.dumps(list(sys.argv if command_line is None else command_line)),
        "config_path": str(config.path),
        "config_toml": str(config.text),
        "vehicle": str(config.name),
        "gains": {
            "attitude": dataclasses.asdict(config.attitude),
            "position": dataclasses.asdict(config.position),
        },
        "output": output,
        "law": str(opts.get("law", "")),
        "allocation": str(opts.get("allocation", "")),
        "controller_options": opts,
        "scenario": scenario,
        "start_time": datetime.datetime.fromtimestamp(when, datetime.UTC).isoformat(),
        "u_min": repr(float(geometry.u_min)),
        "u_max": repr(float(geometry.u_max)),
        "n_rotors": str(int(geometry.n_rotors)),
    }
    meta.update(extra)
    return {k: v if isinstance(v, str) else json.dumps(_finite(v)) for k, v in meta.items()}


def default_log_path(scenario: str, when: float | None = None, directory: str = "logs") -> Path:
    """``logs/<scenario>-<YYYYmmdd-HHMMSS>.mcap`` (UTC) for a scenario name or CSV path."""
    stem = Path(scenario).stem
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(time.time() if when is None else when))
    return Path(directory) / f"{stem}-{stamp}.mcap"
