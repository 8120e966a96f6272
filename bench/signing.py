"""What MAVLink 2 signing costs: per frame, and in a closed-loop flight.

    python -m bench.signing [--frames 20000] [--duration 3] [--no-flight]

Prints one JSON object:

- ``sign_us`` / ``check_us``: signing one SET_ATTITUDE_TARGET (the bridge's set point, ``FramePacker`` + signature)
  and checking one ATTITUDE_QUATERNION (SHA-256 of the frame, the stream's timestamp) [µs per frame], best of 5;
- ``pack_us`` / ``pack_signed_us``: the set point packed without and with its signature [µs];
- ``parse_us`` / ``parse_checked_us``: one telemetry datagram (ATTITUDE_QUATERNION) split by ``FrameParser``
  without a key, and split and checked with one [µs];
- ``flight``: ``tiltlink``'s bridge in lockstep, ``rates`` output at 250 Hz, against ``python -m sitl autopilot``
  without and with ``--signing-key`` (the same hover), alternated twice: real-time factor and wall time per
  control cycle [µs] of each run (CPU time means little here: in lockstep both processes spin between steps).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.mavlink_framing import FramePacker, FrameParser
from tiltlink.wire.signing import IFLAG_SIGNED, Signing, wall_timestamp

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "hummingbird.toml"
KEY = hashlib.sha256(b"bench").digest()


def _best_us(fn: Callable[[], Any], n: int) -> float:
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return round(best * 1e6, 3)


def per_frame(n: int) -> dict[str, float]:
    packer = FramePacker(mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET)
    # wire order: time_boot_ms, q[4], body roll/pitch/yaw rate, thrust, target system, component, type_mask
    values = (1234, 1.0, 0.0, 0.0, 0.0, 0.1, -0.2, 0.3, 0.55, 1, 1, 0x80)
    tx = Signing(KEY, wall_timestamp(time.time()))
    telemetry = Signing(KEY, wall_timestamp(time.time()))
    msg = mavlink.MAVLink_attitude_quaternion_message(1000, 1.0, 0.0, 0.0, 0.0, 0.01, 0.02, 0.03, [0.0] * 4)
    plain = msg.pack(new_parser(1, 1))
    frames = [telemetry.sign_packed(plain, wall_timestamp(time.time())) for _ in range(5 * n + 10)]
    rx = Signing(KEY, wall_timestamp(time.time()))
    it = iter(frames)
    parser = FrameParser()
    out = {
        "pack_us": _best_us(lambda: packer.pack(values, 0, 255, 190), n),
        "pack_signed_us": _best_us(
            lambda: tx.sign(packer.pack(values, 0, 255, 190, IFLAG_SIGNED), wall_timestamp(time.time())), n
        ),
        "parse_us": _best_us(lambda: parser.feed(plain, keep_tail=False), n),
        "parse_checked_us": _best_us(
            lambda: [rx.check(f[0], f[2], f[3]) for f in parser.feed(next(it), keep_tail=False)], n
        ),
    }
    out["sign_us"] = round(out["pack_signed_us"] - out["pack_us"], 3)
    out["check_us"] = round(out["parse_checked_us"] - out["parse_us"], 3)
    assert rx.rejected_total() == 0, rx.rejected
    return out


def flight(signed: bool, duration: float) -> dict[str, Any]:
    from tiltlink.bridge import Bridge, BridgeOptions
    from tiltlink.control.config import load_config
    from tiltlink.control.controller import Controller
    from tiltlink.control.mission import Mission
    from tiltlink.control.scenarios import make_scenario
    from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
    from tiltlink.link.factory import make_link

    peer = free_udp_port()
    argv = ["autopilot", "--config", str(CONFIG), "--port", "0", "--peer", f"127.0.0.1:{peer}", "--lockstep"]
    with tempfile.NamedTemporaryFile("w", suffix=".key") as f:
        f.write(KEY.hex() + "\n")
        f.flush()
        if signed:
            argv += ["--signing-key", f.name]
        sitl = SitlProcess(argv)
        try:
            sitl.wait_ready()
            cfg = load_config(CONFIG)
            opts = BridgeOptions(
                output="rates", connect=f"udpin:127.0.0.1:{peer}", rate=250.0, lockstep=True,
                signing_key=KEY if signed else None,
            )  # fmt: skip
            mission = Mission(make_scenario("hover", duration=duration), takeoff=1.0)
            bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, say=lambda s: None)
            stats = bridge.run()
        finally:
            sitl.stop()
    s = stats.summary()
    sg = bridge.link.signing  # type: ignore[attr-defined]
    return {
        "signed": signed,
        "realtime_factor": s["realtime_factor"],
        "wall_us_per_cycle": round(s["flight_wall_time_s"] / max(1, stats.control_cycles) * 1e6, 1),
        "control_cycles": stats.control_cycles,
        "final_pos_err_m": s["final_pos_err_m"],
        "frames_accepted": sg.accepted if sg is not None else None,
        "frames_rejected": sg.rejected_total() if sg is not None else None,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.signing", description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=20000, help="frames per timing loop")
    ap.add_argument("--duration", type=float, default=3.0, help="hover length of each flight [s]")
    ap.add_argument("--no-flight", action="store_true", help="per-frame costs only")
    args = ap.parse_args(argv)
    out: dict[str, Any] = per_frame(args.frames)
    if not args.no_flight:
        out["flight"] = [flight(signed, args.duration) for signed in (False, True, False, True)]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
