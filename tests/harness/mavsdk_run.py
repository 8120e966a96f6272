"""Runs MAVSDK-Python's example scripts (tests/harness/mavsdk_examples/) against a SITL, logic unchanged.

Each example is executed as written except for three things at load time: ``from mavsdk`` imports
``mavsdk_grpc`` (the gRPC API the examples are written for), ``System()`` connects to the test's own
``mavsdk_server`` (started by PID, listening where the SITL's ``--peer`` points), and ``asyncio.sleep`` is
scaled by ``time_scale`` so the hold times shrink. ``no_health_wait`` also drops the examples' wait for
"global position ok and home ok" (for when the SITL does not send those streams).
"""

from __future__ import annotations

import asyncio
import re
import types
from pathlib import Path
from typing import Any

EXAMPLES = Path(__file__).resolve().parent / "mavsdk_examples"
_HEALTH_WAIT = re.compile(
    r'\n    print\("Waiting for drone to have a global position estimate\.\.\."\)\n'
    r"    async for health in drone\.telemetry\.health\(\):\n.*?\n            break\n",
    re.S,
)


class _ScaledAsyncio(types.ModuleType):
    """``asyncio`` with ``sleep`` scaled."""

    def __init__(self, scale: float) -> None:
        super().__init__("asyncio")
        self._scale = scale

    def __getattr__(self, name: str) -> Any:
        return getattr(asyncio, name)

    async def sleep(self, delay: float, result: Any = None) -> Any:  # type: ignore[override]
        return await asyncio.sleep(delay * self._scale, result)


def load_example(name: str, grpc_port: int, time_scale: float = 1.0, no_health_wait: bool = False) -> Any:
    """The example ``name`` (file stem) as a module whose ``run()`` talks to mavsdk_server on ``grpc_port``."""
    import mavsdk_grpc

    src = (EXAMPLES / f"{name}.py").read_text()
    src = src.replace("from mavsdk import", "from mavsdk_grpc import").replace("from mavsdk.", "from mavsdk_grpc.")
    if no_health_wait:
        src, n = _HEALTH_WAIT.subn("\n", src)
        assert n == 1, f"{name}: no health wait found"
    mod = types.ModuleType(f"mavsdk_example_{name}")
    exec(compile(src, str(EXAMPLES / f"{name}.py"), "exec"), mod.__dict__)

    def system() -> Any:
        return mavsdk_grpc.System(mavsdk_server_address="127.0.0.1", port=grpc_port)

    mod.System = system  # type: ignore[attr-defined]
    mod.asyncio = _ScaledAsyncio(time_scale)  # type: ignore[attr-defined]
    return mod
