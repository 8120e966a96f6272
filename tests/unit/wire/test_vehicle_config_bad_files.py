"""Bad vehicle files, fed to both readers (the SITL's sitl.config and the bridge's tiltlink.control.config, both
over the one parser tiltlink.wire.vehicle_config): both reject each one with one line naming the file and the
key; both accept every shipped config; the three command lines (``tiltlink run``, ``python -m sitl sim``,
``python -m sitl autopilot``) exit 2 with one line.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from sitl.config import load_vehicle, vehicle_from_file
from tests.harness.paths import ROOT
from tiltlink.control.config import config_from_file, load_config
from tiltlink.wire.vehicle_config import ConfigError, parse_vehicle_text

HB = (ROOT / "configs" / "hummingbird.toml").read_text()
SIH = (ROOT / "configs" / "sih_quadx.toml").read_text()
CUSTOM = HB.replace(
    'layout = "plus"\narm_length = 0.17                     # m, centre to rotor',
    'layout = "custom"\npositions = [[0.17, 0.0], [0.0, 0.17], [-0.17, 0.0], [0.0, -0.17]]\n'
    'spin = ["cw", "ccw", "cw", "ccw"]',
)


def sub(text: str, old: str, new: str) -> Callable[[], str]:
    def make() -> str:
        assert old in text, old
        return text.replace(old, new, 1)

    return make


# (id, file text, the key both must name)
BATTERY: list[tuple[str, Callable[[], str], str]] = [
    ("mass-zero", sub(HB, "mass = 0.523", "mass = 0.0"), "vehicle.mass"),
    ("mass-negative", sub(HB, "mass = 0.523", "mass = -1.0"), "vehicle.mass"),
    ("mass-huge", sub(HB, "mass = 0.523", "mass = 1e5"), "vehicle.mass"),
    ("mass-nan", sub(HB, "mass = 0.523", "mass = nan"), "vehicle.mass"),
    ("mass-string", sub(HB, "mass = 0.523", 'mass = "heavy"'), "vehicle.mass"),
    ("mass-int-overflow", sub(HB, "mass = 0.523", "mass = 1" + "0" * 400), "vehicle.mass"),
    ("mass-missing", sub(HB, "mass = 0.523", ""), "vehicle.mass"),
    ("name-number", sub(HB, 'name = "hummingbird"', "name = 3"), "vehicle.name"),
    ("inertia-zero", sub(HB, "[2.3e-3, 2.3e-3, 4.6e-3]", "[2.3e-3, 0.0, 4.6e-3]"), "vehicle.inertia"),
    ("inertia-inf", sub(HB, "[2.3e-3, 2.3e-3, 4.6e-3]", "[inf, 2.3e-3, 4.6e-3]"), "vehicle.inertia"),
    ("inertia-short", sub(HB, "[2.3e-3, 2.3e-3, 4.6e-3]", "[2.3e-3, 2.3e-3]"), "vehicle.inertia"),
    ("gravity-zero", sub(HB, "gravity = 9.81", "gravity = 0.0"), "vehicle.gravity"),
    ("arm-tiny", sub(HB, "arm_length = 0.17", "arm_length = 1e-300"), "rotors.arm_length"),
    ("arm-huge", sub(HB, "arm_length = 0.17", "arm_length = 1e300"), "rotors.arm_length"),
    ("arm-nan", sub(HB, "arm_length = 0.17", "arm_length = nan"), "rotors.arm_length"),
    ("u_max-1e308", sub(HB, "u_max = 3.4", "u_max = 1e308"), "rotors.u_max"),
    ("u_max-zero", sub(HB, "u_max = 3.4", "u_max = 0.0"), "rotors.u_max"),
    ("u_min-negative", sub(HB, "u_min = 0.2", "u_min = -0.1"), "rotors.u_min"),
    ("u_min-at-u_max", sub(HB, "u_min = 0.2", "u_min = 3.4"), "rotors.u_min"),
    ("kappa-zero", sub(HB, "kappa = 0.016", "kappa = 0"), "rotors.kappa"),
    ("kappa-negative", sub(HB, "kappa = 0.016", "kappa = -0.016"), "rotors.kappa"),
    ("tau-negative", sub(HB, "time_constant = 0.0", "time_constant = -0.01"), "rotors.time_constant"),
    ("tau-huge", sub(HB, "time_constant = 0.0", "time_constant = 100.0"), "rotors.time_constant"),
    ("thr-mdl-fac", sub(HB, "thrust_model_factor = 0.0", "thrust_model_factor = 1.5"), "rotors.thrust_model_factor"),
    ("positions-1e300", sub(CUSTOM, "[0.0, 0.17], [-0.17", "[0.0, 1e300], [-0.17"), "rotors.positions"),
    ("positions-nan", sub(CUSTOM, "[0.0, 0.17], [-0.17", "[0.0, nan], [-0.17"), "rotors.positions"),
    ("positions-centre", sub(CUSTOM, "[0.0, 0.17], [-0.17", "[0.0, 0.0], [-0.17"), "rotors.positions"),
    ("layout-hexa", sub(HB, 'layout = "plus"', 'layout = "hexa"'), "rotors.layout"),
    ("unknown-key", sub(HB, "kappa = 0.016", "kappa = 0.016\nkapa = 1.0"), "rotors.kapa"),
    ("kp-zero", sub(HB, "kp_xy = 3.286", "kp_xy = 0.0"), "attitude.kp_xy"),
    ("kd-huge", sub(HB, "kd_z = 0.046", "kd_z = 1e300"), "attitude.kd_z"),
    ("att-sigma-zero", sub(SIH, "sigma_xy = 0.1", "sigma_xy = 0.0"), "attitude.sigma_xy"),
    ("pos-sigma-zero", sub(HB, "sigma_xy = 0.35", "sigma_xy = 0.0"), "position.sigma_xy"),
    ("pos-zeta-nan", sub(HB, "zeta_z = 0.8", "zeta_z = nan"), "position.zeta_z"),
    ("unknown-table", sub(HB, "[position]", "[positon]"), "positon"),
]


def _reject(load: Callable[[Path], object], error: type[Exception], path: Path) -> str:
    with pytest.raises(error) as err:
        load(path)
    return str(err.value)


@pytest.mark.parametrize(("make", "key"), [(m, k) for _, m, k in BATTERY], ids=[i for i, _, _ in BATTERY])
def test_both_parsers_reject_naming_the_file_and_the_same_key(
    tmp_path: Path, make: Callable[[], str], key: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(make())
    for load, error in ((load_config, ConfigError), (load_vehicle, ConfigError)):
        msg = _reject(load, error, path)
        assert msg.startswith(f"{path}: {key}:"), (load.__module__, msg)
        assert "\n" not in msg


@pytest.mark.parametrize(
    ("content", "phrase"),
    [
        (bytes(range(256)) * 4, "not a TOML text file"),  # a binary file
        (b"mass = = 1", "not valid TOML"),
        (b"", "[vehicle]: missing table"),
    ],
    ids=["binary", "not-toml", "empty"],
)
def test_both_parsers_reject_unreadable_files_in_one_line(tmp_path: Path, content: bytes, phrase: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    for load, error in ((load_config, ConfigError), (load_vehicle, ConfigError)):
        msg = _reject(load, error, path)
        assert msg.startswith(f"{path}: ") and phrase in msg and "\n" not in msg, msg


@pytest.mark.parametrize("path", sorted((ROOT / "configs").glob("*.toml")), ids=lambda p: p.stem)
def test_both_parsers_accept_every_shipped_config(path: Path) -> None:
    load_config(path)
    load_vehicle(path)


@pytest.mark.parametrize(
    ("old", "new", "line"),
    [
        ("mass = 0.523", "mass = 0.0", "vehicle.mass: the value must be within (0, 10000] kg, got 0.0"),
        (
            "kappa = 0.016",
            "kappa = 0.016\nkapa = 1.0",
            "rotors.kapa: unknown key (known: arm_length, kappa, "
            "layout, positions, spin, thrust_model_factor, time_constant, u_max, u_min)",
        ),
        ("u_min = 0.2", "u_min = 3.4", "rotors.u_min: must be below rotors.u_max (3.4), got 3.4"),
        ("[position]", "[positon]", "positon: unknown table (known: attitude, position, rotors, sim, vehicle)"),
    ],
)
def test_the_error_line_is_file_key_why(old: str, new: str, line: str) -> None:
    """One format for both sides, fixed here as text: ``FILE: table.key: why``."""
    for build in (config_from_file, vehicle_from_file):
        with pytest.raises(ConfigError) as err:
            build(parse_vehicle_text(HB.replace(old, new), "v.toml"))
        assert str(err.value) == f"v.toml: {line}"


@pytest.mark.parametrize(
    "command",
    [
        ["-m", "tiltlink.app.cli", "run", "--no-record"],
        ["-m", "sitl", "sim", "--port", "0"],
        ["-m", "sitl", "autopilot", "--port", "0"],
    ],
    ids=["tiltlink-run", "sitl-sim", "sitl-autopilot"],
)
@pytest.mark.parametrize("bad", ["binary", "positions-1e300"])
def test_command_lines_exit_2_with_one_line(tmp_path: Path, command: list[str], bad: str) -> None:
    path = tmp_path / "bad.toml"
    if bad == "binary":
        path.write_bytes(bytes(range(256)) * 4)
    else:
        path.write_text(next(m for i, m, _ in BATTERY if i == bad)())
    out = subprocess.run(
        [sys.executable, *command, "--config", str(path)],
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2, out.stderr
    assert len(lines) == 1 and str(path) in lines[0] and "Traceback" not in out.stderr, out.stderr
