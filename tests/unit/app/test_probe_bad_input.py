"""``tiltlink probe``'s bad input that needs no peer: an XRCE agent port another agent already holds, a number
out of range."""

from __future__ import annotations

import socket

import pytest

from tiltlink.app.cli import main


def test_probe_over_xrce_on_a_taken_port_exits_2_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 0))
        url = f"xrce:udp:127.0.0.1:{held.getsockname()[1]}"
        assert main(["probe", "--connect", url, "--config", "sih_quadx"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith(f"tiltlink: error: probe: {url}: cannot bind {url}: UDP port") and "in use" in err


@pytest.mark.parametrize(
    "option", [["--timeout", "-1"], ["--timeout", "nan"], ["--target-system", "0"], ["--zenoh-domain", "233"]]
)
def test_probe_with_a_number_out_of_range_is_a_usage_error(
    option: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["probe", *option])
    assert exc.value.code == 2
    assert f"argument {option[0]}: must be" in capsys.readouterr().err
