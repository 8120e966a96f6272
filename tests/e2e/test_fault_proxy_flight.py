"""End to end through the UDP fault proxy: ``tiltlink run --output rates --realtime`` against ``python -m sitl
autopilot`` in real time (tiltlink.experiments.faulty_flight; free ports, both processes stopped by PID).

- item 5: a 100 ms one-way delay each way is flagged (stale by the autopilot's sample time, exit 6, on the ground)
  instead of flown with a metre of error; 20 ms flies;
- item 6: ``--reconnect`` resumes after blackouts of 0.3, 1.5 and 3 s (the SITL's failsafe: return; for 3 s also
  hold), finishing the mission within 5 cm; a vehicle that the failsafe landed meanwhile is not taken off again.

Link tests, not flight-quality ones: the SITL reports its true state (``--estimator ideal``). With PX4's estimator
errors a 20 ms delay ends 5.0-5.2 cm off, and the rates set point held over the bridge's grace and PX4's
COM_OF_LOSS_T (1.2 s) once carried the vehicle 6 m away, so RTL had not landed it 7 s later.
"""

from __future__ import annotations

import pytest

from tiltlink.experiments.fault_proxy import Faults
from tiltlink.experiments.faulty_flight import FlightResult, faulty_flight

pytestmark = pytest.mark.e2e
IDEAL = ["--estimator", "ideal"]  # the SITL reports its true state
HOVER = 2.5  # [s]: the blackout starts 0.5 s into the hover; 2 s of it are left for the >= 1.5 s blend back


def _said(r: FlightResult, text: str) -> bool:
    return any(text in line for line in r.stderr)


def test_a_100_ms_delay_each_way_is_flagged_before_takeoff() -> None:
    r = faulty_flight(down=Faults(delay=0.1), up=Faults(delay=0.1), sitl_args=IDEAL)
    assert r.code == 6, "\n".join(r.stderr)
    assert _said(r, "stale by its sample time"), "\n".join(r.stderr)
    assert not _said(r, "armed; flying"), "\n".join(r.stderr)  # said on the ground, not after takeoff


def test_a_20_ms_delay_each_way_flies() -> None:
    r = faulty_flight(down=Faults(delay=0.02), up=Faults(delay=0.02), sitl_args=IDEAL)
    assert r.flew(), (r.code, r.final_error, "\n".join(r.stderr))


@pytest.mark.parametrize("seconds", [0.3, 1.5])
def test_reconnect_resumes_after_a_blackout(seconds: float) -> None:
    r = faulty_flight(blackout=(2.5, seconds), hover=HOVER, bridge_args=["--reconnect"], sitl_args=IDEAL)
    log = "\n".join(r.stderr)
    assert r.flew(), (r.code, r.final_error, log)
    assert r.summary["reconnects"] == 1 and _said(r, "resumed: mission time"), log
    assert r.proxy["down"]["blacked_out"] > 0.8 * 250 * seconds, r.proxy  # the blackout did happen


def test_reconnect_resumes_after_3_s_in_the_autopilots_hold() -> None:
    r = faulty_flight(
        blackout=(2.5, 3.0), hover=HOVER, bridge_args=["--reconnect"], sitl_args=[*IDEAL, "--failsafe", "hold"]
    )
    log = "\n".join(r.stderr)
    assert r.flew(), (r.code, r.final_error, log)
    assert _said(r, "switching to OFFBOARD again") and _said(r, "resumed: mission time"), log


def test_reconnect_does_not_take_off_again_after_the_failsafe_landed_it() -> None:
    r = faulty_flight(blackout=(2.5, 7.0), hover=HOVER, bridge_args=["--reconnect"], sitl_args=IDEAL)
    log = "\n".join(r.stderr)
    assert r.code == 4, log
    assert _said(r, "while the link was down") and not _said(r, "resumed: mission time"), log
