"""The sweep's Monte Carlo engine: cases × chunks of initial conditions, in-process or on a Dask cluster.

A *case* is a law, saturation on/off and a plant (:class:`Plant`: how the simulated vehicle differs from the
controller's model; the controller always keeps the config's). The initial conditions are drawn once, from the
seed, by the caller; the work is cut into chunks of consecutive runs and every chunk is integrated by the compiled
kernel (:mod:`tiltlink.control.kernel`). Each run depends only on its own initial condition and case, so the
result is the same, bit for bit, for any chunk size, any number of workers and in-process (tested).

* In-process (:func:`run_cases` without a cluster): chunk after chunk, each spread over the cores
  (``kernel.run_parallel``).
* On Dask (``scheduler="tcp://HOST:8786"``, or ``workers=N`` for a local cluster of N one-thread processes): one
  task per chunk (``kernel.run_serial``: Dask does the spreading). A chunk's initial conditions travel inside
  its task, so a task lost with a killed worker is simply run again elsewhere (Dask's own fault handling) and
  gives the same numbers. Workers need tiltlink importable (``pip install tiltlink``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from tiltlink.control import batch as vz
from tiltlink.control.config import VehicleConfig
from tiltlink.control.laws import AttitudeGains
from tiltlink.extras import missing_extra
from tiltlink.progress import bar, wrap

try:  # the [sweep] extra; without it every chunk takes the NumPy path (the same numbers, bit for bit)
    import numba

    from tiltlink.control import kernel
except ImportError:
    numba = None
    kernel = None  # type: ignore[assignment]

NO_NUMBA = (
    "tiltlink: numba is not installed: the sweep runs on the NumPy path (the same numbers, about 12x slower on "
    "two cores); pip install 'tiltlink[sweep]'"
)

__all__ = [
    "DEFAULT_CHUNK",
    "Case",
    "ClusterError",
    "Model",
    "Plant",
    "Raw",
    "collect",
    "compiled",
    "connect",
    "integrate_numpy",
    "make_model",
    "run_cases",
    "run_chunk",
    "submit",
    "wait",
]

DEFAULT_CHUNK = 1000
FIRST_CALL = "the first chunk loads or compiles the kernel (compiling: ~20 s, once)"
"""Runs per chunk: about a second of one core at the full horizon, small enough to balance, large to amortize."""


class ClusterError(RuntimeError):
    """The Dask cluster cannot be used (unreachable scheduler, dask.distributed missing); one line."""


@dataclass(frozen=True)
class Plant:
    """The simulated vehicle's deviation from the controller's model (all 1 / 0: the paper's ideal plant).

    ``inertia``: factors on (J_xx, J_yy, J_zz); ``arm_length``, ``kappa``: factors on the roll/pitch and yaw
    torque per unit rotor thrust difference (eq. (9) with the plant's l and κ; the allocation keeps the
    config's); ``rotor_lag``: first-order rotor time constant T [s] (0: instantaneous rotors, as the paper).
    """

    inertia: tuple[float, float, float] = (1.0, 1.0, 1.0)
    arm_length: float = 1.0
    kappa: float = 1.0
    rotor_lag: float = 0.0

    def row(self, inertia: tuple[float, float, float], dt: float) -> np.ndarray:
        """The kernel's plant row (:data:`tiltlink.control.kernel.PLANT_COLUMNS`) for the nominal inertia."""
        T = self.rotor_lag
        lag = (math.exp(-0.5 * dt / T), math.exp(-dt / T)) if T > 0.0 else (0.0, 0.0)  # as sitl.dynamics
        j = [inertia[i] * self.inertia[i] for i in range(3)]
        return np.array([*j, self.arm_length, self.arm_length, self.kappa, *lag], dtype=float)


@dataclass(frozen=True)
class Case:
    law: str  # "tilt" (21) or "conventional" (35)
    saturation: bool  # the prioritized allocation (41)-(47) at hover thrust, or the torque as demanded
    plant: Plant = Plant()


@dataclass(frozen=True)
class Model:
    """The controller's numbers and the loop's, taken from a config once (small, picklable: sent with tasks)."""

    ctl: tuple[float, ...]  # kp_xy, kd_xy, kp_z, kd_z, J_xx, J_yy, J_zz
    alloc: tuple[float, ...]  # l, κ, τ_max,xy (41), 4 u_min, 4 u_max, -4 u_max, -4 u_min
    inertia: tuple[float, float, float]
    thrust: float  # [N] collective thrust asked of the allocation (hover)
    dt: float
    steps: int
    tol: float  # [rad] the 1° tolerance
    lim2: float  # tan²(tol / 2)


class Raw(NamedTuple):
    """Per-run outputs of a case: final q (n, 4), ω (n, 3), last time outside the tolerance (n,) [s] for both
    angles and for φ_red alone."""

    q: np.ndarray
    w: np.ndarray
    t_out: np.ndarray
    t_red: np.ndarray


def make_model(cfg: VehicleConfig, horizon: float, dt: float, tol_deg: float) -> Model:
    g, a = cfg.geometry, cfg.attitude
    tol = float(np.radians(tol_deg))
    return Model(
        ctl=(a.kp_xy, a.kd_xy, a.kp_z, a.kd_z, *cfg.inertia),
        alloc=(
            g.arm_length,
            g.kappa,
            (g.u_max - g.u_min) * g.arm_length,
            4.0 * g.u_min,
            4.0 * g.u_max,
            -4.0 * g.u_max,
            -4.0 * g.u_min,
        ),
        inertia=cfg.inertia,
        thrust=cfg.hover_thrust,
        dt=dt,
        steps=round(horizon / dt),
        tol=tol,
        lim2=math.tan(0.5 * tol) ** 2,
    )


def compiled() -> bool:
    """Whether the compiled kernel is there (numba installed); else :func:`run_chunk` takes the NumPy path."""
    return kernel is not None


def integrate_numpy(model: Model, case: Case, q0: np.ndarray, w0: np.ndarray, progress: bool | None = False) -> Raw:
    """The NumPy batch path (:mod:`tiltlink.control.batch`, all runs one array step at a time) of one case: the
    reference the compiled kernel is held to, bit for bit. ``progress``: a bar of the steps (None: on a terminal)."""
    kp_xy, kd_xy, kp_z, kd_z, *_ = model.ctl
    gains = AttitudeGains(kp_xy, kd_xy, kp_z, kd_z)
    arm, kappa, _, four_u_min, four_u_max = model.alloc[:5]
    u_min, u_max = four_u_min / 4.0, four_u_max / 4.0  # exact: the model holds 4 u
    law = vz.tilt_prioritized if case.law == "tilt" else vz.conventional
    row = case.plant.row(model.inertia, model.dt)
    j_plant, scale, (a_half, a_one) = row[0:3], row[3:6], row[6:8]
    q, w = q0.copy(), w0.copy()
    n, dt = len(q), model.dt
    q_d = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    f = np.full(n, model.thrust)
    last_out = np.zeros(n)  # last time the run was outside the tolerance
    last_red = np.zeros(n)  # ... the reduced attitude alone
    tau_plant = np.zeros((n, 3))  # the lagged plant torque (rotors at hover at t = 0)
    label = f"NumPy sweep, {case.law}{' + sat' if case.saturation else ''}"
    for k in wrap(range(model.steps), label, progress, unit="step", miniters=max(1, model.steps // 100)):
        tau = law(q, w, q_d, gains, model.inertia)
        if case.saturation:
            _, tau, _ = vz.allocate_plus(f, tau, arm, kappa, u_min, u_max)
        c = scale * tau  # the plant's l and κ (9)
        if a_one != 0.0:  # first-order rotor lag, exact along the step (as sitl.dynamics)
            d = tau_plant - c
            t1, tau_plant = tau_plant, c + a_one * d
            q, w = vz.rk4_attitude_staged(q, w, t1, c + a_half * d, tau_plant, j_plant, dt)
        else:
            q, w = vz.rk4_attitude(q, w, c, j_plant, dt)
        q_e = vz.attitude_error(q, q_d)
        red_out = vz.reduced_angle(q_e) >= model.tol
        out = red_out | (vz.yaw_angle(q_e) >= model.tol)
        last_out[out] = (k + 1) * dt
        last_red[red_out] = (k + 1) * dt
    return Raw(q, w, last_out, last_red)


def run_chunk(model: Model, case: Case, q0: np.ndarray, w0: np.ndarray, parallel: bool = False) -> Raw:
    """Integrate the runs (q0, w0) of one case over the horizon with the compiled kernel (the NumPy path without
    numba); set point q_d = I."""
    if kernel is None:
        return integrate_numpy(model, case, q0, w0)
    n = len(q0)
    q_d = np.zeros((n, 4))
    q_d[:, 0] = 1.0
    plant = np.tile(case.plant.row(model.inertia, model.dt), (n, 1))
    out = kernel.empty_outputs(n)
    law = kernel.LAW_TILT if case.law == "tilt" else kernel.LAW_CONVENTIONAL
    if parallel:
        # threads take 16 vehicle pairs at a time instead of one fixed half each: on a shared machine a thread
        # whose core is busy elsewhere does less, rather than holding up the call
        with numba.parallel_chunksize(16):
            kernel.run_parallel(*_args(model, case, q0, w0, q_d, law, plant, out))
    else:
        kernel.run_serial(*_args(model, case, q0, w0, q_d, law, plant, out))
    return Raw(*out)


def _args(model: Model, case: Case, q0: np.ndarray, w0: np.ndarray, q_d: np.ndarray, law: int, plant: np.ndarray,
          out: tuple[np.ndarray, ...]) -> tuple[Any, ...]:  # fmt: skip
    return (np.ascontiguousarray(q0, dtype=float), np.ascontiguousarray(w0, dtype=float), q_d, law, case.saturation,
            np.array(model.ctl), np.array(model.alloc), plant, model.thrust, model.dt, model.steps, model.tol,
            model.lim2, *out)  # fmt: skip


def _chunks(n: int, chunk: int) -> list[tuple[int, int]]:
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    return [(lo, min(n, lo + chunk)) for lo in range(0, n, chunk)]


def _join(parts: list[Raw]) -> Raw:
    return Raw(*(np.concatenate([getattr(p, f) for p in parts]) for f in Raw._fields))


def run_cases(
    model: Model,
    cases: Mapping[str, Case],
    q0: np.ndarray,
    w0: np.ndarray,
    chunk: int = DEFAULT_CHUNK,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
    timeout: float = 10.0,
) -> dict[str, Raw]:
    """Every case on every initial condition: in-process, on the Dask scheduler at ``scheduler``, or on a local
    cluster of ``workers`` processes. ``progress``: a bar of the chunks done on stderr (None: on a terminal only,
    :mod:`tiltlink.progress`), in-process and on Dask alike."""
    if kernel is None:
        print(NO_NUMBA, file=sys.stderr)
    if scheduler is None and workers is None:
        return _in_process(model, cases, q0, w0, chunk, progress)
    with connect(scheduler, workers, timeout) as client:
        pending = submit(client, model, cases, q0, w0, chunk)
        wait(pending, progress)
        return collect(client, pending)


def _in_process(
    model: Model, cases: Mapping[str, Case], q0: np.ndarray, w0: np.ndarray, chunk: int, progress: bool | None
) -> dict[str, Raw]:
    spans = _chunks(len(q0), chunk)
    out: dict[str, Raw] = {}
    with bar(len(cases) * len(spans), "sweep", progress, unit="chunk") as shown:
        shown.set_postfix_str(FIRST_CALL)
        for name, case in cases.items():
            parts = []
            for lo, hi in spans:
                parts.append(run_chunk(model, case, q0[lo:hi], w0[lo:hi], parallel=True))
                shown.set_postfix_str(name, refresh=False)  # the case at work
                shown.update()
            out[name] = _join(parts)
    return out


# -- Dask ----------------------------------------------------------------------------------------------------


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int | None, timeout: float = 10.0) -> Iterator[Any]:
    """A ``distributed.Client`` on the scheduler at ``scheduler`` or on a fresh local cluster of ``workers``
    one-thread processes (closed on exit). Raises :class:`ClusterError` (one line) if it cannot be had."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # the [sweep] extra
        raise ClusterError(str(missing_extra("sweep", "--scheduler / --workers", exc))) from None
    cluster = None
    if scheduler is not None:
        quiet = logging.getLogger("distributed")
        level = quiet.level
        quiet.setLevel(logging.CRITICAL)  # the retries' warnings: the one error below says it
        try:
            client = Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError, ValueError):
            raise ClusterError(f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s") from None
        finally:
            quiet.setLevel(level)
    else:
        if workers is None or workers < 1:
            raise ValueError(f"--workers must be >= 1, got {workers}")
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)  # fmt: skip
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class Pending(NamedTuple):
    futures: list[Any]
    layout: list[tuple[str, int]]  # (case name, chunk count) in submission order


def submit(
    client: Any, model: Model, cases: Mapping[str, Case], q0: np.ndarray, w0: np.ndarray, chunk: int = DEFAULT_CHUNK
) -> Pending:
    """One task per (case, chunk); the task holds its initial conditions (so Dask can rerun it anywhere)."""
    spans = _chunks(len(q0), chunk)
    futures, layout = [], []
    for name, case in cases.items():
        for lo, hi in spans:
            futures.append(client.submit(run_chunk, model, case, q0[lo:hi].copy(), w0[lo:hi].copy(), pure=True))
        layout.append((name, len(spans)))
    return Pending(futures, layout)


def wait(pending: Pending, progress: bool | None = None) -> None:
    """Wait for every task, with a bar of the tasks done on stderr (None: on a terminal only). A task whose
    worker died is rerun by Dask and counted when it finishes; a failed task ends the wait (collect raises)."""
    from distributed import as_completed

    with bar(len(pending.futures), "sweep (Dask)", progress, unit="task") as shown:
        shown.set_postfix_str(FIRST_CALL)
        for _future in as_completed(pending.futures):
            shown.set_postfix_str("", refresh=False)
            shown.update()


def collect(client: Any, pending: Pending) -> dict[str, Raw]:
    """Wait for every task (reruns of lost ones included) and join the chunks in run order."""
    results = client.gather(pending.futures)
    out, k = {}, 0
    for name, count in pending.layout:
        out[name] = _join(results[k : k + count])
        k += count
    return out
