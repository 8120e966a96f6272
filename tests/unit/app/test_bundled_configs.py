"""``--config`` as a path or a bundled name, ``tiltlink configs``, ``tiltlink --version``."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.harness.paths import ROOT
from tiltlink.app.cli import main
from tiltlink.control.config import ConfigError, load_config
from tiltlink.data import CONFIGS_DIR, LAYOUT, UnknownConfig, bundled_configs, resolve_config


def test_the_clone_s_folders_are_the_bundled_ones() -> None:
    assert (ROOT / "configs").resolve() == CONFIGS_DIR.resolve()
    assert (ROOT / "layouts" / "tiltlink.json").resolve() == LAYOUT.resolve()
    assert list(bundled_configs()) == ["hummingbird", "sih_quadx"]


@pytest.mark.parametrize("text", ["sih_quadx", "sih_quadx.toml"])
def test_a_bundled_name_resolves_from_any_directory(text: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert resolve_config(text) == CONFIGS_DIR / "sih_quadx.toml"
    assert load_config(text).name == "sih_quadx"


def test_an_existing_file_wins_over_a_bundled_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    text = (CONFIGS_DIR / "hummingbird.toml").read_text().replace('name = "hummingbird"', 'name = "mine"')
    Path("sih_quadx.toml").write_text(text)
    assert resolve_config("sih_quadx.toml") == tmp_path / "sih_quadx.toml"
    cfg = load_config("sih_quadx.toml")
    assert cfg.name == "mine" and cfg.path == str(tmp_path / "sih_quadx.toml")  # absolute: the SITL runs elsewhere


@pytest.mark.parametrize(("text", "phrase"), [("nope", "no bundled config"), ("configs/x.toml", "cannot read")])
def test_neither_file_nor_name_lists_the_bundled_ones(text: str, phrase: str) -> None:
    with pytest.raises(UnknownConfig) as exc:
        resolve_config(text)
    msg = str(exc.value)
    assert msg.startswith(f"{text}: {phrase}") and "hummingbird, sih_quadx" in msg and "\n" not in msg
    with pytest.raises(ConfigError, match="hummingbird, sih_quadx"):
        load_config(text)


def test_run_with_an_unknown_name_exits_2_naming_the_bundled_ones(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--config", "quad9", "--no-record"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tiltlink: error: config: quad9: no bundled config") and "sih_quadx" in err


def test_configs_lists_one_line_per_bundled_config(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["configs"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["hummingbird", "sih_quadx"]
    hummingbird, sih = lines
    assert "0.523 kg, arm 0.170 m, 4 rotors (plus), thrust 0.2-3.4 N per rotor; PX4 airframe: none" in hummingbird
    assert "1 kg, arm 0.283 m, 4 rotors (x), thrust 0-5 N" in sih and "SYS_AUTOSTART 10040" in sih


def test_configs_says_which_bundled_file_is_broken(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from tiltlink.app.configs import configs_command

    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nmass = -1\n")
    assert configs_command({"bad": bad}) == 1
    assert capsys.readouterr().out.startswith("bad          unusable: ")


def test_version_names_the_installed_extras(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import tiltlink.app.cli as cli

    monkeypatch.setattr(cli, "installed_extras", lambda: ["plot"])
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == "tiltlink 0.1.0 (extras: plot; not installed: sweep, live)"
