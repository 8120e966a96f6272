"""Fig. 4 and 5: reorientation from rest with q_e = (0.37, 0.31, -0.39, 0.78) normalized, saturation off.

Plant: the attitude equations (11)-(12) with the desired torque applied directly (no rotors, so no clamping:
the paper turns saturation off, and the demanded roll/pitch torque of about 1.6 N m needs negative rotor
thrusts). Cases: ``proposed`` (21), ``conventional`` (35), their τz = 0 twins (Fig. 5), and the proposed law
with the exact-decoupling option (``ControllerOptions.exact_decoupling``: the feed-forward term of (23) taken
through the error frame, and τ_xy -= J_xx ω_e,z (e_z × ω_e,xy), which makes the decoupling exact, where the printed
law leaves about 0.02° of coupling in Fig. 5) with and without τz.
"""

from __future__ import annotations

import math

import numpy as np

from tiltlink.control import quat
from tiltlink.control.controller import ControllerOptions
from tiltlink.control.scenarios import FIG4_ERROR
from tiltlink.experiments.common import Result, load
from tiltlink.experiments.runner import claim, run_attitude, time_below
from tiltlink.progress import bar

CASES = {  # name: (law, yaw_torque_zero, exact_decoupling)
    "proposed": ("tilt", False, False),
    "conventional": ("conventional", False, False),
    "proposed_tz0": ("tilt", True, False),
    "conventional_tz0": ("conventional", True, False),
    "proposed_exact": ("tilt", False, True),
    "proposed_exact_tz0": ("tilt", True, True),
}
TWINS = {"proposed": "proposed_tz0", "conventional": "conventional_tz0", "proposed_exact": "proposed_exact_tz0"}


def run(
    quick: bool = False, config: str | None = None, through: str = "process", progress: bool | None = None, **_: object
) -> Result:
    if through != "process":
        raise ValueError(
            f"reorient --through {through}: Fig. 4/5 turn saturation off (demanded roll/pitch torque ~1.6 N m needs "
            "negative rotor thrusts), which no rotor model over MAVLink can fly; run it in-process"
        )
    cfg, _params = load(config)
    duration = 2.5 if quick else 4.0
    q0 = quat.inv(FIG4_ERROR)  # q_e = q_d ⊗ q⁻¹ with q_d = identity
    traces = {}
    with bar(len(CASES), "reorient", progress, unit="case") as shown:
        for name, (law, tz0, exact) in CASES.items():
            shown.set_postfix_str(name)
            opts = ControllerOptions(law=law, yaw_torque_zero=tz0, exact_decoupling=exact, saturation=False)
            traces[name] = run_attitude(name, cfg, opts, q0, quat.IDENTITY, duration)
            shown.update()
    cases: dict[str, dict[str, float]] = {}
    for name, tr in traces.items():
        red, yaw = np.degrees(tr.red_err), np.degrees(tr.yaw_err)
        m = {
            "t_red_below_5deg_s": time_below(tr.t, red, 5.0),
            "t_red_below_1deg_s": time_below(tr.t, red, 1.0),
            "t_yaw_below_5deg_s": time_below(tr.t, yaw, 5.0),
            "t_yaw_below_1deg_s": time_below(tr.t, yaw, 1.0),
            "final_yaw_err_deg": float(yaw[-1]),
            "max_tau_xy_demand_Nm": float(np.abs(tr.v_des[:, 1:3]).max()),
        }
        if name in TWINS:
            m["max_dphi_red_vs_tz0_deg"] = float(np.degrees(np.abs(tr.red_err - traces[TWINS[name]].red_err).max()))
        cases[name] = m
    p, c = cases["proposed"], cases["conventional"]
    pe = cases["proposed_exact"]
    claims = [
        claim("Fig. 4: the proposed law brings the reduced attitude below 5 deg sooner than the conventional one "
              "(value: conventional - proposed [s])",
              c["t_red_below_5deg_s"] - p["t_red_below_5deg_s"], p["t_red_below_5deg_s"] < c["t_red_below_5deg_s"]),
        claim("Fig. 4: ... and below 1 deg sooner (value: conventional - proposed [s])",
              c["t_red_below_1deg_s"] - p["t_red_below_1deg_s"], p["t_red_below_1deg_s"] < c["t_red_below_1deg_s"]),
        claim("Fig. 4: the proposed law corrects the yaw slower (5 deg; value: proposed - conventional [s])",
              p["t_yaw_below_5deg_s"] - c["t_yaw_below_5deg_s"], p["t_yaw_below_5deg_s"] > c["t_yaw_below_5deg_s"]),
        claim("Fig. 5: forcing tau_z = 0 barely changes the proposed law's reduced attitude, printed law "
              "(value: max |dphi_red| [deg], bound 0.05)",
              p["max_dphi_red_vs_tz0_deg"], p["max_dphi_red_vs_tz0_deg"] < 0.05),
        claim("Fig. 5: with the exact-decoupling option the change shrinks to the 1 kHz zero-order-hold error "
              "(value: max |dphi_red| [deg], bound 0.005)",
              pe["max_dphi_red_vs_tz0_deg"], pe["max_dphi_red_vs_tz0_deg"] < 0.005),
        claim("Fig. 5: forcing tau_z = 0 clearly changes the conventional law's reduced attitude "
              "(value: max |dphi_red| [deg], bound > 1)",
              c["max_dphi_red_vs_tz0_deg"], c["max_dphi_red_vs_tz0_deg"] > 1.0),
        claim("Fig. 5: ... and slows it (value: t_red<5deg with tau_z = 0 minus without [s])",
              cases["conventional_tz0"]["t_red_below_5deg_s"] - c["t_red_below_5deg_s"],
              cases["conventional_tz0"]["t_red_below_5deg_s"] > c["t_red_below_5deg_s"]),
    ]  # fmt: skip
    t0 = traces["proposed"]
    notes = [f"initial reduced-attitude error {math.degrees(t0.red_err[0]):.1f} deg, "
             f"yaw error {math.degrees(t0.yaw_err[0]):.1f} deg; horizon {duration} s at 1 kHz"]  # fmt: skip
    return Result("reorient", cases, claims, list(traces.values()), notes)
