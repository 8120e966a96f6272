"""The SITL's shipped vehicles (hummingbird of Table I, SIH quad-x) as `sitl.dynamics.Vehicle`s, and helpers to put
one in the air and read its attitude. The fixtures ``hb`` and ``sih`` (tests/conftest.py) load them."""

from __future__ import annotations

import numpy as np

from sitl.config import VehicleParams
from sitl.dynamics import State, Vehicle
from tests.harness.paths import ROOT

HUMMINGBIRD = ROOT / "configs" / "hummingbird.toml"
SIH = ROOT / "configs" / "sih_quadx.toml"


def airborne(p: VehicleParams, z: float = 100.0, **kw: object) -> Vehicle:
    s = State(p=np.array([0.0, 0.0, z]), u=np.zeros(p.n_rotors))
    for k, v in kw.items():
        setattr(s, k, np.asarray(v, dtype=float))
    return Vehicle(p, s)


def hover_thrusts(v: Vehicle, tau: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    p = v.params
    return np.linalg.solve(v.mixer(), [p.mass * p.gravity, *tau])


def rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
