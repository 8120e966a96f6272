"""``tiltlink px4-params restore FILE``: put PX4's parameters back from the file ``--px4-rate-gains match`` wrote
before changing anything (``logs/<run>-px4-params.json``), e.g. after the bridge was killed with kill -9.

Every value is set with PARAM_SET and its echo checked (value and type, integers bytewise); exit 0 when all
were restored, 2 for a bad file, 3 when the autopilot does not answer, 4 when a parameter was not restored.
"""

from __future__ import annotations

import argparse

from tiltlink.app.console import err
from tiltlink.link.errors import LinkError, ParamError
from tiltlink.link.mavlink.inbox import Connection
from tiltlink.link.mavlink.params import ParamClient
from tiltlink.px4.params_file import read_params_file


def restore_command(args: argparse.Namespace) -> int:
    try:
        originals = read_params_file(args.file)
    except (OSError, ValueError) as exc:
        err(f"px4-params restore: {exc}")
        return 2
    conn = Connection.to(args.connect, args.target_system)
    try:
        conn.open(timeout=args.heartbeat_timeout)
        hb = conn.wait_heartbeat(args.heartbeat_timeout)
        print(f"tiltlink: {hb.get_type()} from system {hb.get_srcSystem()} on {conn.url}; restoring "
              f"{len(originals)} parameters from {args.file}", flush=True)  # fmt: skip
        client = ParamClient(conn)
        for name, value in originals.items():
            try:
                echo = client.set(name, value)
            except ParamError as exc:
                err(f"px4-params restore: {exc} (the others after it were not set)")
                return 4
            print(f"  {name} = {echo:g}", flush=True)
    except LinkError as exc:
        err(f"px4-params restore: {exc}")
        return 3
    finally:
        conn.close()
    print(f"tiltlink: restored {len(originals)} parameters", flush=True)
    return 0


__all__ = ["restore_command"]
