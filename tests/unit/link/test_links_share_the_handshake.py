"""Every vehicle link asks PX4 the same way: its OFFBOARD, arm and disarm are ``tiltlink.px4.handshake``'s machine
run by ``tiltlink.link.handshake_driver`` over the link's own ``command_channel()``; no link has steps of its own.
The links are found, not listed, so a new one (the next wire) is held to the same rule."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import tiltlink.link
from tiltlink.link.handshake_driver import OffboardStepsOverChannel

STEPS = ("start_offboard", "arm", "disarm")


def link_classes() -> dict[str, type]:
    """Every concrete class under ``tiltlink.link`` that sends set points itself (defines ``send_setpoint``; the
    interface's protocols left out): the links."""
    found: dict[str, type] = {}
    for info in pkgutil.walk_packages(tiltlink.link.__path__, "tiltlink.link."):
        module = importlib.import_module(info.name)
        for name, cls in inspect.getmembers(module, inspect.isclass):
            protocol = getattr(cls, "_is_protocol", False)
            if cls.__module__ == module.__name__ and "send_setpoint" in vars(cls) and not protocol:
                found[f"{cls.__module__}.{name}"] = cls
    return found


def test_the_three_links_are_found() -> None:
    assert set(link_classes()) == {
        "tiltlink.link.mavlink.vehicle.MavlinkLink",
        "tiltlink.link.zenoh.vehicle.ZenohLink",
        "tiltlink.link.xrce.vehicle.XrceLink",
    }


def test_every_link_runs_the_shared_handshake_over_its_command_channel() -> None:
    for qualname, cls in link_classes().items():
        assert issubclass(cls, OffboardStepsOverChannel), qualname
        own = [c for c in cls.__mro__ if c is not OffboardStepsOverChannel and c is not object]
        overridden = [f"{c.__name__}.{step}" for c in own for step in STEPS if step in vars(c)]
        assert not overridden, f"{qualname} has handshake steps of its own: {overridden}"
        channel = [c for c in own if "command_channel" in vars(c)]
        assert channel, f"{qualname} has no command_channel()"
