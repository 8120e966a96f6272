"""``tiltlink configs``: the bundled vehicle configs, one line each, so that ``--config NAME`` can be chosen
without opening the files: mass, arm length, rotor count and layout, thrust range, the PX4 airframe it stands for.
"""

from __future__ import annotations

from pathlib import Path

from tiltlink.data import bundled_configs
from tiltlink.wire.vehicle_config import ConfigError, VehicleFile, load_vehicle_file

__all__ = ["config_line", "configs_command"]


def config_line(name: str, vf: VehicleFile) -> str:
    """One line: ``NAME  mass, arm, rotors (layout), thrust range per rotor, PX4 airframe``."""
    airframe = vf.px4_airframe or "none"
    return (
        f"{name:<12} {vf.mass:g} kg, arm {vf.arm_length:.3f} m, {len(vf.positions)} rotors ({vf.layout}), "
        f"thrust {vf.u_min:g}-{vf.u_max:g} N per rotor; PX4 airframe: {airframe}"
    )


def configs_command(configs: dict[str, Path] | None = None) -> int:
    """Print one line per bundled config (a broken one says why); 0, or 1 if a bundled file does not parse."""
    code = 0
    for name, path in (configs if configs is not None else bundled_configs()).items():
        try:
            print(config_line(name, load_vehicle_file(path)))
        except ConfigError as exc:
            print(f"{name:<12} unusable: {exc}")
            code = 1
    return code
