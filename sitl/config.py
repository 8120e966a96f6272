"""Vehicle files (``configs/*.toml``) as the SITL reads them: the shared schema (``tiltlink.wire.vehicle_config``:
[vehicle], [rotors], [attitude], [position], their limits and errors) plus the SITL's own ``[sim]`` table, parsed
with the same reader, so every error is one line ``FILE: table.key: why``. ``[sim.autopilot]`` (the autopilot
role's tunables) is read by :mod:`sitl.autopilot`.

Unlike tiltlink, the SITL flies any number of rotors (``layout = "custom"``) and needs no lift margin.

Frames (the paper's): body x forward, y left, z up; inertial x north, y west, z up.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from tiltlink.wire.vehicle_config import ConfigError, TableReader, VehicleFile, load_vehicle_file

__all__ = ["SimParams", "VehicleParams", "load_vehicle", "vehicle_from_file"]

# PX4's default SITL home (Zurich), the origin of HIL_STATE_QUATERNION's lat/lon/alt.
PX4_HOME_LAT_DEG = 47.397742
PX4_HOME_LON_DEG = 8.545594
PX4_HOME_ALT_M = 488.0


@dataclass(frozen=True)
class SimParams:
    """The ``[sim]`` table: simulator-only options, all optional and off by default.

    Vectors are in the paper's frames: ``wind`` in the inertial frame (x north, y west, z up), the biases
    in the body frame (x forward, y left, z up).
    """

    physics_rate_hz: float = 1000.0
    """RK4 rate [Hz]: each physics substep is 1/physics_rate_hz [s]."""
    linear_drag: float = 0.0
    """Translational drag [N/(m/s)] on the air-relative velocity (PX4 SIH style): F = -c (v - wind)."""
    angular_damping: float = 0.0
    """Rotational damping [N m/(rad/s)]: tau = -d omega."""
    gyro_noise_density: float = 0.0
    """Gyro white noise [rad/s/sqrt(Hz)]; per sample sigma = density / sqrt(sample interval [s])."""
    accel_noise_density: float = 0.0
    """Accelerometer white noise [m/s^2/sqrt(Hz)]; per sample sigma = density / sqrt(interval [s])."""
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant gyro bias [rad/s], body frame."""
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant accelerometer bias [m/s^2], body frame."""
    seed: int = 0
    """Seed of the noise and gust generators [-]: same seed, same run."""
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant wind [m/s], inertial frame; acts through ``linear_drag`` only."""
    gust_amplitude: float = 0.0
    """Gust amplitude [m/s] per inertial axis (sinusoid with a seeded phase per axis)."""
    gust_period: float = 0.0
    """Gust period [s]; required (> 0) when gust_amplitude > 0."""
    home_lat_deg: float = PX4_HOME_LAT_DEG
    """Latitude of the local origin [deg], for HIL_STATE_QUATERNION."""
    home_lon_deg: float = PX4_HOME_LON_DEG
    """Longitude of the local origin [deg]."""
    home_alt_m: float = PX4_HOME_ALT_M
    """Altitude of the local origin above mean sea level [m]; also sets the barometer's pressure."""


@dataclass(frozen=True)
class VehicleParams:
    """One vehicle: rigid body and rotors from ``[vehicle]``/``[rotors]``, simulator options from ``[sim]``."""

    name: str
    mass: float
    """[kg]"""
    inertia: tuple[float, float, float]
    """Principal moments Jxx, Jyy, Jzz [kg m^2] about the body axes."""
    gravity: float
    """[m/s^2]"""
    positions: tuple[tuple[float, float], ...]
    """Rotor positions (x forward, y left) [m], one per rotor, in output-channel order."""
    spin: tuple[int, ...]
    """+1 (CW seen from above: yaw torque +kappa u) or -1 (CCW), per rotor."""
    u_min: float
    """Minimum thrust of a running rotor [N]."""
    u_max: float
    """Maximum rotor thrust [N]."""
    kappa: float
    """Yaw reaction torque per unit thrust [N m/N]."""
    time_constant: float
    """First-order rotor lag [s]; 0 = instantaneous."""
    thrust_model_factor: float
    """PX4 THR_MDL_FAC f [-]: thrust/u_max = f c^2 + (1 - f) c for a normalized command c."""
    sim: SimParams = field(default_factory=SimParams)
    layout: str = "custom"
    """"plus", "x" or "custom" (informational; positions and spin are what count)."""
    arm_length: float = 0.0
    """Centre-to-rotor distance [m]: the given one, or for "custom" without one the largest."""

    @property
    def n_rotors(self) -> int:
        return len(self.positions)


_SIM_KEYS = set(SimParams.__dataclass_fields__)


def _sim_params(r: TableReader) -> SimParams:
    d = SimParams()
    gust_amplitude = r.number("gust_amplitude", d.gust_amplitude, lo=0.0)
    gust_period = r.number("gust_period", d.gust_period, lo=0.0)
    if gust_amplitude > 0.0 and gust_period <= 0.0:
        raise r.fail("gust_period", "must be > 0 when gust_amplitude > 0")
    linear_drag = r.number("linear_drag", d.linear_drag, lo=0.0)
    wind = r.vector3("wind", d.wind)
    if (any(wind) or gust_amplitude > 0.0) and linear_drag == 0.0:
        raise r.fail("wind" if any(wind) else "gust_amplitude", "wind acts through linear_drag, which is 0")
    return SimParams(
        physics_rate_hz=r.number("physics_rate_hz", d.physics_rate_hz, lo=0.0, lo_open=True),
        linear_drag=linear_drag,
        angular_damping=r.number("angular_damping", d.angular_damping, lo=0.0),
        gyro_noise_density=r.number("gyro_noise_density", d.gyro_noise_density, lo=0.0),
        accel_noise_density=r.number("accel_noise_density", d.accel_noise_density, lo=0.0),
        gyro_bias=r.vector3("gyro_bias", d.gyro_bias),
        accel_bias=r.vector3("accel_bias", d.accel_bias),
        seed=r.integer("seed", d.seed),
        wind=wind,
        gust_amplitude=gust_amplitude,
        gust_period=gust_period,
        home_lat_deg=r.number("home_lat_deg", d.home_lat_deg, lo=-90.0, hi=90.0),
        home_lon_deg=r.number("home_lon_deg", d.home_lon_deg, lo=-180.0, hi=180.0),
        home_alt_m=r.number("home_alt_m", d.home_alt_m),
    )


def vehicle_from_file(vf: VehicleFile) -> VehicleParams:
    """The SITL's plant from a parsed vehicle file, with its ``[sim]`` table read ([sim.autopilot] left to
    :mod:`sitl.autopilot`)."""
    sim_table = dict(vf.sim)
    autopilot = sim_table.pop("autopilot", None)
    if autopilot is not None and not isinstance(autopilot, dict):
        raise ConfigError(f"{vf.where}: sim.autopilot: must be a table [sim.autopilot]")
    return VehicleParams(
        name=vf.name,
        mass=vf.mass,
        inertia=vf.inertia,
        gravity=vf.gravity,
        positions=vf.positions,
        spin=vf.spin,
        u_min=vf.u_min,
        u_max=vf.u_max,
        kappa=vf.kappa,
        time_constant=vf.time_constant,
        thrust_model_factor=vf.thrust_model_factor,
        sim=_sim_params(vf.reader("sim", sim_table, _SIM_KEYS)),
        layout=vf.layout,
        arm_length=vf.arm_length,
    )


def load_vehicle(path: str | os.PathLike[str]) -> VehicleParams:
    """Read a vehicle file; raises :class:`ConfigError` (naming the file and the key) if it is unusable."""
    return vehicle_from_file(load_vehicle_file(path))
