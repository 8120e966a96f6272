"""The layout's rules, checked: the SITL stands in for PX4 and imports nothing from tiltlink; the pure core
imports no I/O (no sockets, no pymavlink, no mcap); only two modules make pymavlink's process-global choice."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ("quat", "attitude_error", "laws", "geometry", "allocation", "config", "position", "reference", "controller")


def imported_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", f"{code}\nimport sys\nprint('\\n'.join(sorted(sys.modules)))"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return set(out.split())


def test_sitl_imports_nothing_from_tiltlink():
    mods = imported_after("import sitl.sim, sitl.autopilot, sitl.batch, sitl.wire")
    assert not {m for m in mods if m == "tiltlink" or m.startswith("tiltlink.")}


def test_the_core_is_pure():
    mods = imported_after("; ".join(f"import tiltlink.{m}" for m in CORE))
    for io in ("socket", "select", "pymavlink", "mcap", "sitl"):
        assert io not in mods, f"the core imports {io}"


def test_pymavlink_globals_are_set_in_one_place_per_package():
    setters = sorted(
        str(p.relative_to(ROOT))
        for p in [*ROOT.glob("tiltlink/**/*.py"), *ROOT.glob("sitl/**/*.py")]
        if 'environ["MAVLINK20"]' in p.read_text() or "set_dialect(" in p.read_text()
    )
    assert setters == ["sitl/mav.py", "tiltlink/mav.py"]
