"""``python -m bench.faults``: the limits of the MAVLink link, measured through the UDP fault proxy.

Each run is one real-time hover of ``tiltlink run --output rates`` against ``python -m sitl autopilot`` with the
proxy between them (tiltlink.experiments.faulty_flight), one fault at a time, both directions unless said:
loss, one-way delay, jitter, duplication, reordering, a blackout (with ``--reconnect``), and the first frame of
every message kind lost (each direction). A flight "flies" when it exits 0 with a final position error < 5 cm;
a delay is "flagged" when the bridge refuses it as stale (exit 6). A sweep stops at its first failure. Prints
one JSON object: per fault, what each value gave and the limit. About 4 minutes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from tiltlink.experiments.fault_proxy import Faults
from tiltlink.experiments.faulty_flight import FlightResult, faulty_flight

# MAVLink ids whose first frame is dropped in the "single lost frame" runs
DOWN_IDS = frozenset((0, 31, 32, 77, 111, 245, 253))  # HEARTBEAT, ATT_Q, LPN, COMMAND_ACK, TIMESYNC, EXT_SYS, TEXT
UP_IDS = frozenset((0, 76, 82, 111))  # HEARTBEAT, COMMAND_LONG, SET_ATTITUDE_TARGET, TIMESYNC


def _outcome(r: FlightResult) -> dict[str, Any]:
    return {"exit": r.code, "final_err_m": None if r.final_error == float("inf") else round(r.final_error, 4),
            "flew": r.flew(), "flagged_stale": r.code == 6 and any("stale" in s for s in r.stderr)}  # fmt: skip


def _sweep(name: str, values: list[float], make: Any, seed: int, out: dict[str, Any], **kw: Any) -> None:
    tried: dict[str, Any] = {}
    limit = None
    for v in values:
        down, up = make(v)
        r = faulty_flight(down=down, up=up, seed=seed, **kw)
        tried[f"{v:g}"] = o = _outcome(r)
        print(f"bench.faults: {name} {v:g}: {o}", file=sys.stderr, flush=True)
        if not o["flew"]:
            break
        limit = v
    out[name] = {"tried": tried, "max_flown": limit}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.faults", description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="fewer values per fault")
    args = ap.parse_args(argv)
    t0 = time.monotonic()
    q = args.quick
    out: dict[str, Any] = {"flight": "hover 2 s at 1 m (blackouts: 5 s), rates output, 250 Hz, real time"}
    both = lambda f: (f, f)  # noqa: E731
    _sweep("loss_each_way", [0.2] if q else [0.05, 0.1, 0.2, 0.3], lambda v: both(Faults(loss=v)), args.seed, out)
    _sweep("loss_down_only", [0.2, 0.4], lambda v: (Faults(loss=v), None), args.seed, out)
    delays = [0.02, 0.04, 0.05, 0.1] if not q else [0.04, 0.1]
    flagged: dict[str, Any] = {}
    for d in delays:  # every delay must be flown or flagged
        o = _outcome(faulty_flight(down=Faults(delay=d), up=Faults(delay=d), seed=args.seed))
        flagged[f"{d:g}"] = o
        print(f"bench.faults: delay each way {d:g}: {o}", file=sys.stderr, flush=True)
    out["delay_each_way"] = {
        "tried": flagged,
        "max_flown": max([float(k) for k, o in flagged.items() if o["flew"]], default=None),
        "all_flown_or_flagged": all(o["flew"] or o["flagged_stale"] for o in flagged.values()),
    }
    _sweep("jitter_each_way", [0.005, 0.02] if not q else [0.01], lambda v: both(Faults(jitter=v)), args.seed, out)
    _sweep("duplicate_each_way", [0.5], lambda v: both(Faults(duplicate=v)), args.seed, out)
    _sweep("reorder_each_way", [0.2], lambda v: both(Faults(reorder=v)), args.seed, out)
    tried: dict[str, Any] = {}
    limit = None
    for b in [0.3, 1.5] if q else [0.3, 0.75, 1.5, 3.0]:
        r = faulty_flight(blackout=(2.5, b), hover=5.0, bridge_args=["--reconnect"], seed=args.seed)
        tried[f"{b:g}"] = o = {**_outcome(r), "reconnects": r.summary.get("reconnects")}
        print(f"bench.faults: blackout {b:g} s: {o}", file=sys.stderr, flush=True)
        if o["flew"] and (limit is None or b > limit):
            limit = b
    out["blackout_reconnect"] = {"tried": tried, "max_recovered": limit, "failsafe": "rtl (the SITL's default)"}
    single: dict[str, Any] = {}
    for direction, ids in (("down", DOWN_IDS), ("up", UP_IDS)):
        f = Faults(drop_first=ids)
        r = faulty_flight(down=f if direction == "down" else None, up=f if direction == "up" else None)
        single[direction] = {**_outcome(r), "ids": sorted(ids), "dropped": r.proxy[direction]["lost"]}
        print(f"bench.faults: first frame of each kind lost ({direction}): {single[direction]}", file=sys.stderr)
    out["first_frame_of_each_kind_lost"] = single
    out["wall_s"] = round(time.monotonic() - t0, 1)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
