"""``--position-integral on|off``: on by default for ``tiltlink run`` and ``demo``, off for ``tiltlink
experiment`` (the paper's numbers), and what it sets is what the controller gets."""

from __future__ import annotations

from typing import Any

import pytest

from tiltlink.app import demo, experiment, flight
from tiltlink.app.cli import build_parser
from tiltlink.experiments.common import Result


def _fly_capture(monkeypatch: pytest.MonkeyPatch, module: Any) -> list[Any]:
    seen: list[Any] = []

    def fake_fly(opts: Any, config: Any, controller: Any, *rest: Any, **kw: Any) -> int:
        seen.append(controller.options)
        return 0

    monkeypatch.setattr(module, "fly", fake_fly)
    return seen


@pytest.mark.parametrize(("extra", "on"), [([], True), (["--position-integral", "off"], False)])
def test_run_is_on_by_default(monkeypatch: pytest.MonkeyPatch, extra: list[str], on: bool) -> None:
    seen = _fly_capture(monkeypatch, flight)
    argv = ["run", "--output", "rates", *extra]
    assert flight.run_command(build_parser().parse_args(argv), argv) == 0
    assert [o.position_integral for o in seen] == [on]


class FakeSitl:
    def __init__(self, argv: list[str]) -> None:
        self.lines: list[str] = []

    def wait_ready(self) -> int:
        return 12345

    def stop(self) -> None:
        pass


@pytest.mark.parametrize(("extra", "on"), [([], True), (["--position-integral", "off"], False)])
def test_demo_is_on_by_default(monkeypatch: pytest.MonkeyPatch, extra: list[str], on: bool) -> None:
    seen = _fly_capture(monkeypatch, demo)
    monkeypatch.setattr(demo, "SitlProcess", FakeSitl)
    argv = ["demo", "-q", *extra]
    assert demo.run_demo(build_parser().parse_args(argv), argv) == 0
    assert [o.position_integral for o in seen] == [on]


@pytest.mark.parametrize(("extra", "on"), [([], False), (["--position-integral", "on"], True)])
def test_experiments_are_off_by_default(monkeypatch: pytest.MonkeyPatch, extra: list[str], on: bool) -> None:
    seen: list[dict[str, Any]] = []

    def fake_run(name: str, quick: bool = False, **options: Any) -> Result:
        seen.append(options)
        return Result(name, {}, [])

    monkeypatch.setattr(experiment, "run_experiment", fake_run)
    assert experiment.main(["recovery", "--no-record", "-q", *extra]) == 0
    assert seen[0]["position_integral"] is on
