"""``tiltlink probe``: the verdict from what PX4 said (pure), and the probe against the SITL's PX4 roles (MAVLink
px4-1.13 / px4-1.14, Zenoh), a vehicle whose rotors contradict the config, and nothing at the address."""

from __future__ import annotations

from tiltlink.px4.readiness import (
    Readiness,
    mavlink_outputs,
    offboard_loss,
    px4_version,
    uorb_missing,
    xrce_px4_version,
)


def test_px4_version_decodes_flight_sw_version() -> None:
    assert px4_version((1 << 24) | (14 << 16) | 0xFF) == ((1, 14, 0), "1.14.0")
    assert px4_version((1 << 24) | (16 << 16) | (2 << 8) | 0) == ((1, 16, 2), "1.16.2-dev")
    assert px4_version((1 << 24) | (15 << 16) | 192) == ((1, 15, 0), "1.15.0-rc")


def test_mavlink_outputs_per_px4_version() -> None:
    assert mavlink_outputs((1, 13, 0), 0) == ("torque-thrust", "rates")
    assert mavlink_outputs((1, 14, 0), 0) == ("rates",)
    assert mavlink_outputs((1, 14, 0), 1024) == ("torque-thrust", "rates")  # claims SET_ACTUATOR_TARGET
    assert mavlink_outputs(None, None) == ("rates",)


def test_offboard_loss_names_the_action_and_says_what_is_absent() -> None:
    values, line = offboard_loss({"COM_OF_LOSS_T": 0.5, "COM_OBL_RC_ACT": 4})
    assert values == {"COM_OF_LOSS_T": "0.5 s", "COM_OBL_RC_ACT": "land (4)", "COM_RC_IN_MODE": "absent"}
    assert line == "after 0.5 s without set points: land (4); manual control: absent"


def test_the_verdict_prefers_most_of_the_paper_and_blocks_on_any_problem() -> None:
    r = Readiness(url="udpin:127.0.0.1:14540", config="sih_quadx", protocol="MAVLink", outputs=("rates",))
    r.rate_gains_match = False
    assert r.verdict() == (
        "ready: tiltlink run --connect udpin:127.0.0.1:14540 --config sih_quadx --output rates --px4-rate-gains match"
    )
    r.outputs = ("torque-thrust", "rates")
    assert r.ready and r.verdict().endswith("--output torque-thrust")
    r.problems.append("rotor 0 disagrees")
    assert not r.ready and r.verdict() == "not ready: rotor 0 disagrees"
    assert not Readiness(url="u", config="c", protocol="Zenoh").ready  # no output PX4 takes


SETPOINTS = {"motors": ("thrust", "motors"), "torque-thrust": ("thrust", "torque"), "rates": ("rates",)}


def test_uorb_missing_names_per_output_what_px4_does_not_read() -> None:
    got = uorb_missing({"ocm", "command", "thrust", "torque"}, SETPOINTS, ("ocm", "command"))
    assert got == {"motors": ("motors",), "torque-thrust": (), "rates": ("rates",)}
    assert uorb_missing({"thrust", "motors", "torque"}, SETPOINTS, ("ocm", "command"))["rates"] == (
        "ocm", "command", "rates",
    )  # fmt: skip


def test_xrce_px4_version_says_which_versions_and_why() -> None:
    assert xrce_px4_version(("v1.16", "v1.17", "main"), True, True) == "PX4 v1.16, v1.17 or main (_vN topic names)"
    assert xrce_px4_version(("v1.15",), False, True) == "PX4 v1.15 (no _vN names, a vehicle_command replier)"
    assert xrce_px4_version(("v1.14",), False, False) == "PX4 v1.14 (no _vN names, no vehicle_command replier)"
    assert xrce_px4_version((), True, False) == "no PX4 version tiltlink carries (_vN topic names)"
