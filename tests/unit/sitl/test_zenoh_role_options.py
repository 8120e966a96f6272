"""The Zenoh role's options for a client that batches as PX4's does and for a stalled path: parsed, checked,
and the batch size accepted by zenoh.Config."""

from __future__ import annotations

import json

import pytest

from sitl.autopilot.server import build_parser, main
from sitl.zenoh.session import client_config


def test_the_batch_size_goes_into_the_client_config() -> None:
    c = client_config("tcp/127.0.0.1:7447", 0.2, 256)
    assert json.loads(c.get_json("transport/link/tx/batch_size")) == 256
    assert json.loads(client_config("tcp/127.0.0.1:7447", 0.2).get_json("transport/link/tx/batch_size")) == 65535


def test_the_options_parse() -> None:
    a = build_parser().parse_args(["--link", "zenoh", "--batch-size", "256", "--stall-after", "1.5"])
    assert a.batch_size == 256 and a.stall_after == 1.5
    assert build_parser().parse_args([]).batch_size is None


@pytest.mark.parametrize("size", ["16", "70000"])
def test_a_batch_size_zenoh_cannot_use_is_refused(size: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--link", "zenoh", "--batch-size", size]) != 0
    assert "--batch-size must be 64..65535" in capsys.readouterr().err
