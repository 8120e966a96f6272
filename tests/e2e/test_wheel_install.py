"""The wheel a user installs flies from any directory: build it from a copy of this tree (``python -m build``),
install it into a fresh venv and run ``tiltlink demo`` from an empty directory, as issue 22's user did.

The venv sees the system's site-packages (``--system-site-packages``: numpy, pymavlink, ... without a download),
but tiltlink and sitl must be imported from the wheel, which the test checks first. The copy keeps a stale
``build/`` of the working tree out of the wheel. The demo flies at 250 Hz (3 s, against 20 s at its default 1 kHz):
what is checked is where the package, its configs and its logs are, not the rate, whose default
tests/e2e/test_cli.py flies. The demo runs with every extra's modules hidden (a folder of stand-ins that raise
ImportError, first on PYTHONPATH, so the SITL child sees it too): the system's numba or matplotlib cannot make a
flight work that the main install alone would not fly.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from tiltlink import __version__
from tiltlink.extras import EXTRAS

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: tests/<tier>/)
IGNORE = shutil.ignore_patterns(
    ".git", "build", "dist", "logs", "*.egg-info", "__pycache__", ".*_cache", ".hypothesis", "*.whl", "*.mcap"
)


def _run(argv: list[str], cwd: Path, env: dict[str, str], timeout: float) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    assert proc.returncode == 0, f"{argv}: exit {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """(the venv's bin directory, an environment without this tree on PYTHONPATH) with the wheel installed."""
    top = tmp_path_factory.mktemp("wheel")
    src = top / "src"
    shutil.copytree(ROOT, src, symlinks=True, ignore=IGNORE)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    _run([sys.executable, "-m", "build", "--wheel", "--outdir", str(top / "dist"), str(src)], top, env, 240)
    (wheel,) = (top / "dist").glob("tiltlink-*.whl")
    venv.create(top / "venv", system_site_packages=True, with_pip=False)  # this pip installs into it (--python)
    bindir = top / "venv" / "bin"
    pip = [sys.executable, "-m", "pip", "--python", str(bindir / "python"), "install", "-q", "--no-deps"]
    _run([*pip, str(wheel)], top, env, 120)
    return bindir, env


def test_the_wheel_holds_the_package_the_configs_and_the_layout(installed: tuple[Path, dict[str, str]]) -> None:
    bindir, env = installed
    probe = "import tiltlink, sitl, tiltlink.data as d; print(tiltlink.__file__, sitl.__file__, d.LAYOUT.is_file())"
    out = _run([str(bindir / "python"), "-c", probe], bindir, env, 60).stdout.split()
    venv_dir = str(bindir.parent)
    assert out[0].startswith(venv_dir) and out[1].startswith(venv_dir), out  # not the tree, not an editable install
    assert out[2] == "True"
    listing = _run([str(bindir / "tiltlink"), "configs"], bindir, env, 60).stdout.splitlines()
    assert [line.split()[0] for line in listing] == ["hummingbird", "sih_quadx"]


def test_the_wheel_s_version_is_the_package_s(installed: tuple[Path, dict[str, str]]) -> None:
    bindir, env = installed
    meta = "import importlib.metadata as m; print(m.version('tiltlink'))"
    assert _run([str(bindir / "python"), "-c", meta], bindir, env, 60).stdout.strip() == __version__
    line = _run([str(bindir / "tiltlink"), "--version"], bindir, env, 60).stdout.strip()
    assert line.startswith(f"tiltlink {__version__} (extras: "), line


def test_demo_flies_from_an_empty_directory(installed: tuple[Path, dict[str, str]], tmp_path: Path) -> None:
    bindir, env = installed
    empty = tmp_path / "empty"
    empty.mkdir()
    hidden = tmp_path / "no_extras"
    for module in {m for modules in EXTRAS.values() for m in modules} | {"dask", "llvmlite"}:
        (hidden / module).mkdir(parents=True)
        (hidden / module / "__init__.py").write_text(f"raise ImportError('{module} is hidden: the main install')\n")
    demo = [str(bindir / "tiltlink"), "demo", "-q", "--config", "sih_quadx", "--rate", "250"]  # 250 Hz: see above
    proc = _run(demo, empty, {**env, "PYTHONPATH": str(hidden)}, 150)
    assert "exit 0" in proc.stdout, proc.stdout
    assert list((empty / "logs").glob("demo-*.mcap")), "the log goes to ./logs of the working directory"
