"""The suite's fixtures (one conftest for all of tests/): the repository root, free TCP/UDP ports, ``spawn`` for
child processes that are always stopped by PID, ``sitl_procs`` for the SITL's roles (``python -m sitl ...``, stopped
by PID too), ``figures`` for the matplotlib figures the code closes, and the
SITL's shipped vehicles ``hb`` and ``sih``. The helpers behind them are in tests/harness/.

Every test under tests/e2e/ is marked ``e2e`` here (`pytest_collection_modifyitems`), so ``-m 'not e2e'``
selects exactly tests/unit/ even when an e2e module forgets its ``pytestmark``.
"""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest

from sitl.config import VehicleParams, load_vehicle
from tests.harness.paths import ROOT
from tests.harness.procs import Proc, free_port
from tests.harness.sitl_vehicles import HUMMINGBIRD, SIH
from tiltlink.experiments.sitl_process import SitlProcess

E2E_DIR = Path(__file__).resolve().parent / "e2e"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test collected from tests/e2e/ ``e2e``."""
    for item in items:
        if item.path.is_relative_to(E2E_DIR):
            item.add_marker(pytest.mark.e2e)


@pytest.fixture
def repo_root() -> Path:
    return ROOT


@pytest.fixture
def tcp_port() -> int:
    """A free TCP port on 127.0.0.1 (racy by nature: prefer a server's own ``--port 0`` when it has one)."""
    return free_port(socket.SOCK_STREAM)


@pytest.fixture
def udp_port() -> int:
    """A free UDP port on 127.0.0.1."""
    return free_port(socket.SOCK_DGRAM)


@pytest.fixture
def spawn() -> Iterator[Callable[..., Proc]]:
    """Factory ``spawn(args, env=None) -> Proc``; every process it started is stopped by PID at teardown."""
    procs: list[Proc] = []

    def start(args: Sequence[str], env: dict[str, str] | None = None) -> Proc:
        p = Proc(args, env)
        procs.append(p)
        return p

    try:
        yield start
    finally:
        for p in reversed(procs):
            p.stop()


@pytest.fixture
def sitl_procs() -> Iterator[Callable[[Sequence[str]], SitlProcess]]:
    """Factory ``sitl_procs(argv) -> SitlProcess`` (``python -m sitl ARGV``, e.g. tests.harness.sitl_roles'
    command lines); every SITL it started is stopped by PID at teardown, even when the test fails."""
    made: list[SitlProcess] = []

    def start(argv: Sequence[str]) -> SitlProcess:
        p = SitlProcess(argv)
        made.append(p)
        return p

    try:
        yield start
    finally:
        for p in reversed(made):
            p.stop()


@pytest.fixture
def figures(monkeypatch: pytest.MonkeyPatch) -> list[object]:
    """The matplotlib figures the code under test closes (``plt.close(fig)`` after saving), kept for inspection:
    their axes' labels, titles and legends."""
    plt = pytest.importorskip("matplotlib.pyplot")
    kept: list[object] = []
    close = plt.close

    def keep(fig: object = None) -> None:
        if fig is not None and hasattr(fig, "axes"):
            kept.append(fig)
        close(fig)

    monkeypatch.setattr(plt, "close", keep)
    return kept


@pytest.fixture(scope="module")
def hb() -> VehicleParams:
    """The SITL's hummingbird (Table I), ``configs/hummingbird.toml``."""
    return load_vehicle(HUMMINGBIRD)


@pytest.fixture(scope="module")
def sih() -> VehicleParams:
    """The SITL's SIH quad-x, ``configs/sih_quadx.toml``."""
    return load_vehicle(SIH)
