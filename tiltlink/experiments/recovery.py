"""Fig. 6-8: error recovery from hover, a 2 m x set-point step with a 0 -> 135 deg yaw step (Sec. VI-B1).

Closed loop: the core (position loop (48)-(52), law, allocation) against the SITL's rigid body at 1 kHz.
Cases: ``a`` proposed law, ``b`` proposed without the yaw step, ``c`` conventional law (35), all with the
prioritized allocation (41)-(47); ``a_clip`` the proposed law with per-rotor clipping instead.
"""

from __future__ import annotations

import numpy as np

from tiltlink.control.controller import ControllerOptions
from tiltlink.control.scenarios import Step
from tiltlink.experiments.common import Result, config_path, load
from tiltlink.experiments.runner import active_time, claim, run_vehicle, time_below
from tiltlink.experiments.through_link import run_vehicle_through
from tiltlink.progress import bar

CASES = {  # name: (law, yaw step [deg], allocation)
    "a": ("tilt", 135.0, "prioritized"),
    "b": ("tilt", 0.0, "prioritized"),
    "c": ("conventional", 135.0, "prioritized"),
    "a_clip": ("tilt", 135.0, "clip"),
}


def run(
    quick: bool = False,
    config: str | None = None,
    through: str = "process",
    progress: bool | None = None,
    position_integral: bool = False,
    **_: object,
) -> Result:
    cfg, params = load(config)
    duration = 3.0 if quick else 6.0
    traces = {}
    with bar(len(CASES), f"recovery ({through})", progress, unit="case") as shown:
        for name, (law, yaw, alloc) in CASES.items():
            shown.set_postfix_str(name)
            sc = Step(yaw_deg=yaw)
            opts = ControllerOptions(law=law, allocation=alloc, position_integral=position_integral)
            if through != "process":
                traces[name] = run_vehicle_through(
                    through, name, cfg, opts, Step(yaw_deg=yaw, duration=duration), config_path(config)
                )
            else:
                traces[name] = run_vehicle(name, cfg, params, opts, sc.reference, duration, sc.start)
            shown.update()
    x_goal = Step().origin[0] + Step().dx
    z_goal = Step().origin[2]
    cases: dict[str, dict[str, float]] = {}
    for name, tr in traces.items():
        both = tr.flags[:, 0]
        m = {
            "max_abs_y_m": float(np.abs(tr.p[:, 1]).max()),
            "t_settle_x_5cm_s": time_below(tr.t, np.abs(tr.p[:, 0] - x_goal), 0.05),
            "t_yaw_below_5deg_s": time_below(tr.t, np.degrees(tr.yaw_err), 5.0),
            "max_abs_z_err_m": float(np.abs(tr.p[:, 2] - z_goal).max()),
            "tilt_limited_s": active_time(tr, 0),
            "thrust_limited_s": active_time(tr, 1),
            "yaw_limited_s": active_time(tr, 2),
            "yaw_limited_when_tilt_limited": float(np.mean(tr.flags[both, 2])) if both.any() else 1.0,
        }
        if name == "b":
            # on a's time grid: through a link the scenario can start a step earlier or later in one case
            ta = traces["a"]
            m["max_abs_dx_vs_a_m"] = float(np.abs(np.interp(ta.t, tr.t, tr.p[:, 0]) - ta.p[:, 0]).max())
        cases[name] = m
    a, b, c = cases["a"], cases["b"], cases["c"]
    ratio = c["max_abs_y_m"] / max(a["max_abs_y_m"], 1e-9)
    tr_a = traces["a"]
    k = max(1, round(0.1 / tr_a.dt))  # the first 0.1 s
    yaw_share = float(np.abs(tr_a.v_app[:k, 3]).mean() / max(np.abs(tr_a.v_des[:k, 3]).mean(), 1e-12))
    cases["a"]["applied_over_desired_tau_z_first_100ms"] = yaw_share
    claims = [
        claim("Fig. 6: (a) and (b) give practically the same x response (value: max |x_a - x_b| [m], bound 0.02 = "
              "twice the 1.1 cm position resolution of HIL_STATE_QUATERNION over MAVLink)",
              b["max_abs_dx_vs_a_m"], b["max_abs_dx_vs_a_m"] < 0.02),
        claim("Fig. 6: (c) leaves the xz-plane far more than (a) (value: max|y|_c / max|y|_a, bound > 10)",
              ratio, ratio > 10.0 and c["max_abs_y_m"] > 0.1),
        claim("Fig. 8: in (a) the yaw torque is constrained whenever the roll/pitch torque is "
              "(value: fraction of tilt-limited steps also yaw-limited)",
              a["yaw_limited_when_tilt_limited"],
              a["yaw_limited_when_tilt_limited"] == 1.0 and a["tilt_limited_s"] > 0),
        claim("Fig. 8: in (a) the yaw torque stays constrained longer than the roll/pitch torque "
              "(value: yaw-limited minus tilt-limited time [s])",
              a["yaw_limited_s"] - a["tilt_limited_s"], a["yaw_limited_s"] > a["tilt_limited_s"]),
        claim("Fig. 8: while the roll/pitch demand is large, only a small part of the desired yaw torque is applied "
              "(value: mean |applied tau_z| / mean |desired tau_z| over the first 0.1 s, bound 0.5)",
              yaw_share, yaw_share < 0.5),
        claim("Fig. 7: the proposed law corrects the yaw slower than the conventional one "
              "(value: t_yaw<5deg (a) - (c) [s])",
              a["t_yaw_below_5deg_s"] - c["t_yaw_below_5deg_s"], a["t_yaw_below_5deg_s"] > c["t_yaw_below_5deg_s"]),
    ]  # fmt: skip
    notes = [f"horizon {duration} s at 1 kHz, through {through}"]
    return Result("recovery", cases, claims, list(traces.values()), notes)
